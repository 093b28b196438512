"""Scripted teacher for seed 004: demonstrations labelled by the simulator (a composition).

A person demonstrating a grasp (Herzog et al. 2014, section 2.4) moves the hand to a grasp
that they know will work. The scripted teacher does the same with the simulator as its
judgement: for each training object (``jaxgrasp.scene.objects`` families, resting in a
random stable pose drawn from an explicit PRNG key) it proposes a handful of human-like
grasps, simulates them all on MuJoCo C, and keeps the successful one it prefers most.
Proposals, in order of preference:

1. top-down at the centre of the object's top, closing across its narrow horizontal
   dimension (the minor principal axis of the points' xy projection); the parallel jaw
   goes as deep as its fingers reach with the fingertips 5 mm above the table (at most
   finger_depth - pad_height / 2 - 5 mm, where the palm would be 5 mm off the top), the
   3-finger hand 70% of the object's height below its top (1 cm to 0.8 finger depths: the
   fingers wrap below a round object's equator);
2. top-down closing along the major axis (if the object fits);
3. a side grasp from the camera's side at mid height, closing horizontally (the parallel
   jaw's origin no further in than the palm allows: 5 mm off the nearest visible point);
4. a side grasp along the major axis, closing across the narrow dimension (as 3.);
5. top-down across the narrow dimension, deeper (the fingers reach further down; the
   parallel jaw instead half as deep: half the object's height, 1 cm to its reach, never
   deeper than 1.);
6. top-down at the rim point nearest the camera, closing radially (how a person picks up a
   bowl or a wide mug).

The opening is the gripper's maximum aperture for the parallel jaw (as in the paper's PR2
demonstrations); for the 3-finger hand the object's extent across the closing axis plus
``BARRETT_OPENING_MARGIN`` (6 cm for rim grasps), with spread 0 and, as a further proposal,
0.5 rad.
The demonstration is then extracted with :func:`~jaxgrasp.planners.templates.library.
add_demonstration` from the object's points (the renderer's segmentation, as a person knows
which object they grasp), the camera centre and the table plane.

Paper counts: 15 demonstrations on 7 training objects for the parallel jaw
(``PR2_TRAINING``), 6 on 4 for the 3-finger hand (``BARRETT_TRAINING``: a box, a bowl, a
bottle and a handle-like flashlight, like the paper's flashlight demonstration).

Depth images are ray cast with MuJoCo C (``mujoco.mj_multiRay``; the same scene model as
``jaxgrasp.scene.render``, which is MJX and compiles per object topology). Everything here is
host-side and impure (simulation); planners never import this module.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from jaxgrasp.geometry import deproject, grasp_frame, matrix_to_quat
from jaxgrasp.grippers import GripperKind, GripperSpec
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.runtime import progress
from jaxgrasp.scene.build import build_model, camera_from_spec
from jaxgrasp.scene.sampler import sample_scene
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim import evaluate
from jaxgrasp.types import DepthBatch, Grasps

__all__ = [
    "BARRETT_OPENING_MARGIN",
    "BARRETT_TRAINING",
    "PR2_TRAINING",
    "make_library",
    "propose",
    "render_depth",
    "simulate",
    "world_points",
]

PR2_TRAINING = {"box": 3, "cylinder": 2, "cup": 2, "bottle": 2, "foam_block": 2, "link": 2,
                "tall_box": 2}
# The 3-finger hand's 4 training objects include a handle-like one, as the paper's flashlight.
BARRETT_TRAINING = {"box": 2, "bowl": 1, "bottle": 1, "flashlight": 2}
# The 3-finger hand's demonstrated pre-shape opening: the object's extent across the closing
# axis plus this margin (metres, both sides together). Reconstructed, the paper gives no number:
# the BH280 opens to its pre-shape and closes until contact (section 3.1.2), and a person
# demonstrating keeps the fingers well clear of the object, so the stored opening is the
# pre-shape, not the contact width. The former 2 cm (1 cm a side, the flashlight's diameter +
# 2 cm) made matched handle templates land their fingertips on top of wider flat objects
# (issue 13, dev seed 9000); 6 cm is the rim grasps' opening, 3 cm a side.
BARRETT_OPENING_MARGIN = 0.06


def render_depth(scene: SceneSpec) -> DepthBatch:
    """Depth and segmentation of a scene by MuJoCo C ray casting (one ray per pixel)."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    camera = camera_from_spec(scene.camera)
    pose = np.asarray(camera.world_from_camera, np.float64)
    h, w = scene.camera.height, scene.camera.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    dirs = np.stack([(u - float(camera.cx)) / float(camera.fx),
                     (v - float(camera.cy)) / float(camera.fy), np.ones_like(u)], -1)
    world = (dirs.reshape(-1, 3) @ pose[:3, :3].T).copy()
    n = world.shape[0]
    geomid = np.zeros(n, np.int32)
    dist = np.zeros(n, np.float64)
    mujoco.mj_multiRay(model, data, pose[:3, 3].copy(), world.ravel(), None, 1, -1, geomid,
                       dist, None, n, 10.0)
    depth = np.where(geomid >= 0, dist, 0.0)  # unit z in the camera: distance = depth
    body = np.where(geomid >= 0, model.geom_bodyid[np.maximum(geomid, 0)], -1)
    names = {b: model.body(b).name for b in np.unique(body) if b >= 0}
    seg = np.full(n, -1, np.int32)
    for b, name in names.items():
        seg[body == b] = int(name[len("object"):]) + 1 if name.startswith("object") else 0
    return DepthBatch(depth=jnp.asarray(depth.reshape(h, w), jnp.float32), camera=camera,
                      segmentation=jnp.asarray(seg.reshape(h, w)))


def world_points(batch: DepthBatch, *, object_id: int | None = None) -> np.ndarray:
    """World points of the pixels with a reading (of one object when ``object_id`` given)."""
    pts = np.asarray(deproject(batch.depth, batch.camera, world=True)).reshape(-1, 3)
    ok = np.array(batch.valid).ravel()
    if object_id is not None:
        ok &= np.asarray(batch.segmentation).ravel() == object_id
    return pts[ok]


def _frame(approach, closing) -> np.ndarray:
    return np.asarray(grasp_frame(jnp.asarray(approach, jnp.float32),
                                  jnp.asarray(closing, jnp.float32)), np.float64)


def propose(points: np.ndarray, camera_pos: np.ndarray, *, gripper: GripperSpec,
            table_height: float = 0.0) -> list[tuple[str, np.ndarray, float, float]]:
    """Human-like grasp proposals: (kind, world-from-grasp [4, 4], width, spread)."""
    centre_xy = 0.5 * (points[:, :2].min(0) + points[:, :2].max(0))
    xy = points[:, :2] - centre_xy
    _, vecs = np.linalg.eigh(xy.T @ xy)
    minor = np.r_[vecs[:, 0], 0.0]
    major = np.r_[vecs[:, 1], 0.0]
    top = points[:, 2].max()
    height = top - table_height
    margin = 0.02 if gripper.kind != GripperKind.THREE_FINGER else BARRETT_OPENING_MARGIN
    ext = lambda axis: float(np.ptp(points @ axis)) + margin
    depth = float(np.clip(0.7 * height, 0.01, 0.8 * gripper.finger_depth))
    jaw = gripper.kind == GripperKind.PARALLEL_JAW
    # Parallel jaw: the grasp origin lies pad_height / 2 behind the fingertips and
    # finger_depth - pad_height / 2 in front of the palm; keep the palm 5 mm off the object.
    reach = gripper.finger_depth - 0.5 * gripper.pad_height - 0.005
    if jaw:  # as deep as the fingers reach, the fingertips 5 mm above the table
        depth = float(np.clip(height - 0.5 * gripper.pad_height - 0.005, 0.003, reach))
    down = np.array([0.0, 0.0, -1.0])
    to_obj = np.r_[centre_xy - camera_pos[:2], 0.0]
    to_obj /= max(np.linalg.norm(to_obj), 1e-9)
    mid = table_height + max(0.5 * height, 0.5 * gripper.pad_height + 0.005)
    sideways = np.cross([0.0, 0.0, 1.0], to_obj)
    facing_major = major if major @ to_obj > 0 else -major

    def side(approach):  # the centre, or as far in as the palm allows (parallel jaw)
        centre = np.r_[centre_xy, mid]
        if not jaw:
            return centre
        near = float(np.min(points @ approach))
        return centre - max(0.0, centre @ approach - (near + reach)) * approach

    deep = min(height - 0.005, reach if jaw else gripper.finger_depth)
    out = [
        ("top_narrow", down, minor, [*centre_xy, top - depth]),
        ("top_wide", down, major, [*centre_xy, top - depth]),
        ("side_camera", to_obj, sideways, side(to_obj)),
        ("side_major", facing_major, minor, side(facing_major)),
        ("top_narrow_deep", down, minor, [*centre_xy, top - deep]) if not jaw else
        ("top_narrow_half", down, minor,
         [*centre_xy, top - min(float(np.clip(0.5 * height, 0.01, reach)), depth)]),
    ]
    # Rim grasp (bowls, mugs, cups): top-down at the rim point nearest the camera, closing
    # radially across the wall.
    rim_pts = points[points[:, 2] > top - 0.01]
    rim = rim_pts[np.argmin(np.linalg.norm(rim_pts[:, :2] - camera_pos[:2], axis=1))]
    radial = np.r_[rim[:2] - centre_xy, 0.0]
    radial /= max(np.linalg.norm(radial), 1e-9)
    out.append(("top_rim", down, radial, [rim[0], rim[1], top - min(0.015, 0.5 * height)]))
    proposals = []
    for kind, approach, closing, pos in out:
        pose = np.eye(4)
        pose[:3, :3] = _frame(approach, closing)
        pose[:3, 3] = pos
        if gripper.kind == GripperKind.PARALLEL_JAW:  # paper: maximum aperture on the PR2
            width = 0.999 * gripper.max_width  # (float32-safe below the stroke)
        else:
            width = min(ext(pose[:3, 0]) if kind != "top_rim" else 0.06,
                        0.999 * gripper.max_width)
        proposals.append((kind, pose, width, 0.0))
        if gripper.kind == GripperKind.THREE_FINGER:
            proposals.append((kind + "_spread", pose, width, 0.5))
    return proposals


def simulate(scene: SceneSpec, poses, widths, spreads, *, gripper: GripperSpec):
    """Outcomes of world-from-grasp poses on the scene (MuJoCo C)."""
    poses = np.asarray(poses)
    k = len(poses)
    grasps = Grasps(
        position=jnp.asarray(poses[:, :3, 3], jnp.float32),
        quaternion=matrix_to_quat(jnp.asarray(poses[:, :3, :3], jnp.float32)),
        width=jnp.asarray(widths, jnp.float32), score=jnp.zeros(k), valid=jnp.ones(k, bool),
        fingers=jnp.asarray(np.asarray(spreads)[:, None], jnp.float32),
    )
    return evaluate(scene, grasps, gripper=gripper, backend="mujoco", target=0)


def make_library(gripper: GripperSpec, training: dict[str, int], *, seed: int,
                 log: list | None = None) -> tl.TemplateLibrary:
    """A template library of demonstrations on the training families (impure: simulates).

    Args:
      gripper: the hand demonstrating (``pr2_gripper()``, ``barrett_hand()``).
      training: ``{family: count}``, demonstrations per object family, each on a new pose.
      seed: the scene of attempt ``a`` on family ``f`` comes from
        ``jax.random.key(seed * 1000 + 50 f + a)`` (at most 12 attempts per demonstration).
      log: a list that receives one record per attempt (proposals, outcomes, kept one).
    Returns:
      The library (deterministic for a given seed, gripper and training dict).
    """
    log = [] if log is None else log
    library = tl.new_library(gripper)
    families = progress(training.items(), total=len(training), desc=f"demos {gripper.name}",
                        unit="family")
    for f_index, (family, count) in enumerate(families):
        made, attempt = 0, 0
        while made < count and attempt < 12 * count:
            key = jax.random.key(seed * 1000 + f_index * 50 + attempt)
            attempt += 1
            scene = sample_scene(key, layout="single", families=[family])
            batch = render_depth(scene)
            pts = world_points(batch, object_id=1)
            if len(pts) < 20:
                continue
            cam = np.asarray(scene.camera.pos)
            props = propose(pts, cam, gripper=gripper, table_height=scene.table_height)
            out = simulate(scene, [p[1] for p in props], [p[2] for p in props],
                           [p[3] for p in props], gripper=gripper)
            success = np.asarray(out.success_strict)  # demos keep the strict rule's grasps
            record = {"family": family, "attempt": attempt, "proposals": [p[0] for p in props],
                      "success": success.tolist(), "failure": np.asarray(out.failure).tolist(),
                      "success_paper": np.asarray(out.success_paper).tolist()}
            if not success.any():
                log.append({**record, "kept": None})
                continue
            # Prefer the first successful proposal not used on this family yet.
            used = {e["kept"] for e in log if e.get("family") == family and e.get("kept")}
            order = [i for i in np.flatnonzero(success) if props[i][0] not in used]
            best = order[0] if order else int(np.flatnonzero(success)[0])
            kind, pose, width, spread = props[best]
            try:
                library = tl.add_demonstration(
                    library, pts, cam, pose, [width, spread],
                    table=(np.array([0.0, 0.0, 1.0]), scene.table_height),
                    name=f"{family}:{kind}:{attempt}",
                )
            except ValueError as e:  # no usable template at this grasp
                log.append({**record, "kept": None, "error": str(e)})
                continue
            log.append({**record, "kept": kind, "width": width, "spread": spread})
            made += 1
    return library
