"""One chunk of a batch run: sample, render, plan, simulate, and the rows it gives.

The stages, each timed (``ChunkResult.timings``):

1. ``sample`` (host): scene i of group g comes from ``fold_in(fold_in(fold_in(root, 0), g),
   i)``, so a scene depends only on the spec's seed and its place, never on the chunking,
   the devices or the machine that runs it. A chunk's scenes are settled (MuJoCo C) on a
   thread pool with one thread per core.
2. ``render``: ``egl`` (:func:`~jaxgrasp.compose.batch.egl.render_chunk_egl`, one OpenGL
   model per chunk) or ``mjx`` (``mjx.ray`` through
   :func:`jaxgrasp.scene.render.render_scenes`, scenes of one topology batched), then the
   group's sensor noise, with each scene's own key.
3. ``plan``: for every planner, ``prepare`` once per gripper, the inputs stacked into a
   ``[G, S]`` batch (grippers x scenes: the gripper geometry is an array pytree, so all the
   grippers of a kind share ONE compile), sharded over the local devices along the scene
   axis (``jax.sharding.NamedSharding``), and one call of
   :func:`jaxgrasp.planners.batched`. A chunk always has ``chunk_size`` scenes (the last is
   padded by repeating its last scene, whose rows are dropped), so there is one compile per
   planner and group shape, and the key split over the ``G x S`` examples is the same
   whatever the device count: 1 device and 2 devices give the same rows.
4. ``simulate``: the ``top_k`` best-scored grasps of every (scene, planner, gripper) (an
   invalid slot is simulated too: it is INFEASIBLE, a failure under both rules, as the
   papers counted a trial without a grasp) are rolled out with :func:`jaxgrasp.sim.evaluate`,
   all the planners' grasps on one scene and gripper in one call: MuJoCo C through
   ``mujoco.rollout`` on ``SimConfig.num_threads`` threads, or MJX with the scenes of one
   topology batched. Layout ``single`` counts a lift of object 0; the others any object.

Rows (:data:`COLUMNS`): one per simulated grasp. ``object_family`` is the family of the
object whose centre is nearest to the grasp (object 0 for a grasp without a finite pose).
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Any

import numpy as np

from jaxgrasp.compose.batch.spec import BatchSpec, Chunk

__all__ = ["COLUMNS", "ChunkResult", "ChunkScenes", "compute_chunk", "plan_chunk",
           "prepare_scenes", "scene_key"]

COLUMNS: tuple[tuple[str, str], ...] = (
    ("chunk", "string"), ("scene_group", "string"), ("scene_index", "int64"),
    ("scene_id", "int64"), ("layout", "string"), ("num_objects", "int32"),
    ("object_family", "string"), ("object_index", "int32"), ("planner", "string"),
    ("gripper", "string"), ("gripper_kind", "string"), ("rank", "int32"),
    ("plan_status", "int32"), ("valid", "bool"), ("score", "float64"),
    ("pos_x", "float64"), ("pos_y", "float64"), ("pos_z", "float64"),
    ("quat_w", "float64"), ("quat_x", "float64"), ("quat_y", "float64"), ("quat_z", "float64"),
    ("width", "float64"), ("success_paper", "bool"), ("success_strict", "bool"),
    ("failure", "string"), ("failure_paper", "string"), ("lift_height", "float64"),
    ("slip", "float64"), ("num_lifted", "int32"),
)
"""The Parquet schema of a row: (column, Arrow type name)."""


@dataclasses.dataclass
class ChunkScenes:
    """Sampled and rendered scenes of one chunk (the prefetched half of the work)."""

    chunk: Chunk
    scenes: list  # the chunk's real scenes (stop - start)
    depth: Any  # DepthBatch [chunk_size, H, W] (padded)
    timings: dict


@dataclasses.dataclass
class ChunkResult:
    """Rows (column -> NumPy array) and per-stage seconds of one chunk."""

    chunk: Chunk
    rows: dict
    timings: dict
    num_scenes: int


def _root(seed: int):
    import jax

    return jax.random.key(seed)


def scene_key(spec: BatchSpec, group: int, index: int):
    """PRNG key of scene ``index`` of group ``group`` (split into sampling and noise)."""
    import jax

    return jax.random.fold_in(jax.random.fold_in(jax.random.fold_in(_root(spec.seed), 0),
                                                 group), index)


def _plan_key(spec: BatchSpec, chunk: Chunk, planner_index: int):
    import jax

    k = jax.random.fold_in(jax.random.fold_in(_root(spec.seed), 1), chunk.group)
    return jax.random.fold_in(jax.random.fold_in(k, chunk.index), planner_index)


def prepare_scenes(spec: BatchSpec, chunk: Chunk) -> ChunkScenes:
    """Stages 1 and 2 (sample, render + noise) of ``chunk``; host work, thread-safe."""
    import jax
    import jax.numpy as jnp

    from jaxgrasp.scene.build import camera_from_spec
    from jaxgrasp.scene.noise import apply_noise
    from jaxgrasp.scene.sampler import sample_scene
    from jaxgrasp.types import DepthBatch

    group = spec.scenes[chunk.group]
    camera_spec = group.camera_spec()
    t0 = time.perf_counter()
    keys = [jax.random.split(scene_key(spec, chunk.group, i)) for i in range(chunk.start,
                                                                            chunk.stop)]
    noise_keys = [k[1] for k in keys]

    def sample(k):
        return sample_scene(k[0], layout=group.layout, families=group.families,
                            camera=camera_spec, num_objects=group.num_objects,
                            table_height=group.table_height, settle_time=group.settle_time)

    # settling is MuJoCo C, which releases the GIL: the chunk's scenes settle on all cores
    scenes = list(_sampling_pool().map(sample, keys)) if len(keys) > 1 else [sample(keys[0])]
    t1 = time.perf_counter()
    if spec.render == "egl":
        from jaxgrasp.compose.batch.egl import render_chunk_egl

        depth, seg = render_chunk_egl(scenes)
    else:
        depth, seg = _render_mjx(scenes)
    noise = group.sensor_noise()
    if noise is not None:
        depth = np.stack([np.asarray(apply_noise(k, jnp.asarray(d), noise=noise))
                          for k, d in zip(noise_keys, depth, strict=True)])
    pad = spec.chunk_size - len(scenes)
    if pad:
        depth = np.concatenate([depth, np.repeat(depth[-1:], pad, 0)])
        seg = np.concatenate([seg, np.repeat(seg[-1:], pad, 0)])
    camera = camera_from_spec(camera_spec)
    camera = jax.tree.map(lambda x: np.broadcast_to(np.asarray(x), (spec.chunk_size,)
                                                    + np.shape(x)), camera)
    batch = DepthBatch(depth=np.asarray(depth, np.float32), camera=camera,
                       segmentation=np.asarray(seg, np.int32))
    t2 = time.perf_counter()
    return ChunkScenes(chunk, scenes, batch, {"sample_s": t1 - t0, "render_s": t2 - t1})


_POOL: list = []


def _sampling_pool():
    """One thread pool per process (as many threads as cores) for settling scenes."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(max_workers=os.cpu_count() or 1,
                                        thread_name_prefix="jaxgrasp-sample"))
    return _POOL[0]


def _render_mjx(scenes: list) -> tuple[np.ndarray, np.ndarray]:
    """``mjx.ray`` depth and segmentation, the scenes of one topology in one batch."""
    from jaxgrasp.scene.render import render_scenes

    def shape_key(sc):
        return (tuple(p.spec for p in sc.objects), sc.table_height, sc.table_half_size,
                sc.camera)

    h, w = scenes[0].camera.height, scenes[0].camera.width
    depth = np.zeros((len(scenes), h, w), np.float32)
    seg = np.full((len(scenes), h, w), -1, np.int32)
    groups: dict = {}
    for i, sc in enumerate(scenes):
        groups.setdefault(shape_key(sc), []).append(i)
    for members in groups.values():
        out = render_scenes([scenes[i] for i in members])
        depth[members] = np.asarray(out.depth)
        seg[members] = np.asarray(out.segmentation)
    return depth, seg


def _mesh(devices: int | None):
    """A 1-D mesh ``("scenes",)`` over the first ``devices`` local devices (all: None)."""
    import jax
    from jax.sharding import Mesh

    local = jax.local_devices()
    n = len(local) if devices is None else devices
    if n > len(local):
        raise ValueError(f"execution.devices: {n} asked, {len(local)} local devices present")
    return Mesh(np.asarray(local[:n]), ("scenes",))


def _planner_value(planner_spec):
    from jaxgrasp.planners import REGISTRY

    entry = REGISTRY[planner_spec.name]
    config = dataclasses.replace(entry.default_config(planner_spec.num_grasps),
                                 **dict(planner_spec.options))
    return entry, entry.make(config)


def plan_chunk(spec: BatchSpec, prepared: ChunkScenes, grippers: tuple, *,
               devices: int | None = None) -> dict:
    """Stage 3: every planner on the chunk's depth maps, for every gripper it plans for.

    Returns:
      ``{(planner index, gripper index): (Grasps [S, K] as NumPy, status [S])}``.
    """
    import jax
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    from jaxgrasp.planners import batched

    mesh = _mesh(devices)
    if spec.chunk_size % mesh.size:
        raise ValueError(f"chunk_size: {spec.chunk_size} must be a multiple of the device count "
                         f"({mesh.size})")
    sharding = NamedSharding(mesh, P(None, "scenes"))
    out = {}
    for pi, planner_spec in enumerate(spec.planners):
        entry, planner = _planner_value(planner_spec)
        usable = [gi for gi, g in enumerate(grippers) if g.kind.value in entry.gripper_kinds]
        prepared_inputs = [planner.prepare(prepared.depth, gripper=grippers[gi]) for gi in usable]
        # grippers whose inputs share a tree structure go into one [G, S] batch
        by_structure: dict = {}
        for gi, inputs in zip(usable, prepared_inputs, strict=True):
            by_structure.setdefault(jax.tree.structure(inputs), []).append((gi, inputs))
        params = planner.init_params()
        for si, members in enumerate(by_structure.values()):
            stacked = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]),
                                   *[inp for _, inp in members])
            stacked = jax.device_put(stacked, sharding)
            key = jax.random.fold_in(_plan_key(spec, prepared.chunk, pi), si)
            result = batched(planner)(params, stacked, key)
            result = jax.tree.map(np.asarray, result)
            for row, (gi, _) in enumerate(members):
                out[(pi, gi)] = (jax.tree.map(lambda x, r=row: x[r], result.grasps),
                                 np.asarray(result.status)[row])
    return out


def _top(grasps, k: int) -> np.ndarray:
    """Indices ``[S, k]`` of the k best-scored grasps per scene (valid first, stable)."""
    score = np.asarray(grasps.score, np.float64)
    ok = np.asarray(grasps.valid, bool) & np.isfinite(score)
    key = np.where(ok, score, -np.inf)
    return np.argsort(-key, axis=-1, kind="stable")[..., :k]


def _simulate(spec: BatchSpec, scenes: list, selected: dict, grippers: tuple, config, *,
              target: int | None) -> dict:
    """Stage 4: outcomes ``{(planner, gripper): Outcomes [S, top_k] as NumPy}``."""
    import jax
    import jax.numpy as jnp

    from jaxgrasp.sim import evaluate
    from jaxgrasp.types import Grasps

    n = len(scenes)
    outcomes: dict = {}
    for gi, gripper in enumerate(grippers):
        keys = [k for k in selected if k[1] == gi]
        if not keys:
            continue
        parts = [selected[k] for k in keys]
        keep_fingers = all(p.fingers is not None for p in parts)
        grasps = Grasps(**{f: np.concatenate([np.asarray(getattr(p, f)) for p in parts], 1)
                           for f in ("position", "quaternion", "width", "score", "valid")},
                        fingers=np.concatenate([np.asarray(p.fingers) for p in parts], 1)
                        if keep_fingers else None)  # [S, P * top_k]
        if spec.backend == "mujoco":
            per_scene = [evaluate(scenes[s], jax.tree.map(lambda x, s=s: jnp.asarray(x[s]),
                                                          grasps),
                                  gripper=gripper, config=config, backend="mujoco",
                                  target=target) for s in range(n)]
            result = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *per_scene)
        else:
            # evaluate groups the scenes by model structure itself: one stacked rollout each
            out = evaluate(scenes, grasps, gripper=gripper, config=config, backend="mjx",
                           target=target)
            result = jax.tree.map(np.asarray, out)
        k = spec.top_k
        for j, key in enumerate(keys):
            outcomes[key] = jax.tree.map(lambda x, j=j, k=k: x[:, j * k:(j + 1) * k], result)
    return outcomes


def _nearest_object(scene, position: np.ndarray) -> int:
    if not np.all(np.isfinite(position)):
        return 0
    centres = np.asarray([p.pos for p in scene.objects], np.float64)
    return int(np.argmin(np.linalg.norm(centres - position, axis=-1)))


def compute_chunk(spec: BatchSpec, chunk: Chunk, *, prepared: ChunkScenes | None = None,
                  devices: int | None = None, grippers: tuple | None = None) -> ChunkResult:
    """All four stages of ``chunk`` (stages 1-2 skipped when ``prepared`` is given)."""
    from jaxgrasp.types import Failure

    grippers = spec.gripper_specs() if grippers is None else grippers
    config = spec.sim_config()
    if prepared is None:
        prepared = prepare_scenes(spec, chunk)
    timings = dict(prepared.timings)
    t0 = time.perf_counter()
    planned = plan_chunk(spec, prepared, grippers, devices=devices)
    t1 = time.perf_counter()
    n = chunk.stop - chunk.start
    scenes = prepared.scenes
    selected, statuses = {}, {}
    for key, (grasps, status) in planned.items():
        order = _top(grasps, spec.top_k)[:n]  # [n, top_k]; padding scenes dropped
        selected[key] = type(grasps)(**{
            f: np.take_along_axis(np.asarray(getattr(grasps, f))[:n],
                                  order.reshape(order.shape + (1,) * (np.ndim(
                                      getattr(grasps, f)) - 2)), axis=1)
            for f in ("position", "quaternion", "width", "score", "valid")},
            fingers=None if grasps.fingers is None else np.take_along_axis(
                np.asarray(grasps.fingers)[:n], order[..., None], axis=1))
        statuses[key] = np.asarray(status)[:n]
    target = 0 if spec.scenes[chunk.group].layout == "single" else None
    outcomes = _simulate(spec, scenes, selected, grippers, config, target=target)
    t2 = time.perf_counter()
    timings.update(plan_s=t1 - t0, simulate_s=t2 - t1)

    group = spec.scenes[chunk.group]
    offset = sum(g.count for g in spec.scenes[:chunk.group])
    rows: dict[str, list] = {name: [] for name, _ in COLUMNS}
    for (pi, gi), g in sorted(selected.items()):
        out = outcomes[(pi, gi)]
        for s in range(n):
            for r in range(spec.top_k):
                pos = np.asarray(g.position[s, r], np.float64)
                quat = np.asarray(g.quaternion[s, r], np.float64)
                obj = _nearest_object(scenes[s], pos)
                values = dict(
                    chunk=chunk.name, scene_group=group.name, scene_index=chunk.start + s,
                    scene_id=offset + chunk.start + s, layout=group.layout,
                    num_objects=len(scenes[s].objects),
                    object_family=scenes[s].objects[obj].spec.family, object_index=obj,
                    planner=spec.planners[pi].label, gripper=grippers[gi].name,
                    gripper_kind=grippers[gi].kind.value, rank=r,
                    plan_status=int(statuses[(pi, gi)][s]), valid=bool(g.valid[s, r]),
                    score=float(g.score[s, r]), pos_x=pos[0], pos_y=pos[1], pos_z=pos[2],
                    quat_w=quat[0], quat_x=quat[1], quat_y=quat[2], quat_z=quat[3],
                    width=float(g.width[s, r]),
                    success_paper=bool(out.success_paper[s, r]),
                    success_strict=bool(out.success_strict[s, r]),
                    failure=Failure(int(out.failure[s, r])).name.lower(),
                    failure_paper=Failure(int(out.failure_paper[s, r])).name.lower(),
                    lift_height=float(out.lift_height[s, r]), slip=float(out.slip[s, r]),
                    num_lifted=int(out.num_lifted[s, r]))
                for name, value in values.items():
                    rows[name].append(value)
    return ChunkResult(chunk, rows, timings, n)
