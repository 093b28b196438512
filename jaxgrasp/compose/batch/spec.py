"""Batch specs: what a batch run evaluates, validated up front, hashed, cut into chunks.

A spec (``configs/batch/*.yaml``) is a mapping:

.. code-block:: yaml

    format_version: 1
    name: seed002_table1          # a label; the run folder is NAME-HASH12
    seed: 2011                    # root PRNG seed (every scene, noise and plan key folds it)
    chunk_size: 8                 # scenes per chunk (fixed: the last chunk is padded)
    render: egl                   # egl (mujoco.Renderer's OpenGL, CPU fast path) | mjx (mjx.ray)
    scenes:                       # scene generators, one group each (jaxgrasp.scene)
      - name: mug                 # group label (unique)
        layout: single            # jaxgrasp.scene.sampler.LAYOUTS
        families: [mug]           # jaxgrasp.scene.objects.FAMILIES (omitted: all)
        count: 20                 # scenes in the group
        num_objects: null         # default: the layout's range
        settle_time: 0.8          # seconds of settling in MuJoCo C
        camera: {height: 480, width: 640}   # CameraSpec fields
        noise: {}                 # SensorNoise fields ({} = the defaults; null = no noise)
    planners:                     # jaxgrasp.planners.REGISTRY names (depth planners)
      - {name: planar_slices, num_grasps: 16, options: {}}   # options: config fields
      - {name: templates, label: templates_A, options: {distance: A}}  # label: rows' name
    grippers: [pr2]               # names, configs/grippers/*.yaml or paths
    simulate:
      top_k: 4                    # best-scored grasps simulated per (scene, planner, gripper)
      backend: mujoco             # mujoco (MuJoCo C, mujoco.rollout threads) | mjx
      config: {}                  # SimConfig fields over configs/sim.yaml
    execution:                    # how, not what: not part of the hash
      devices: null               # local JAX devices to shard a chunk over (null = all)
      prefetch: true              # sample + render the next chunk while this one runs
      ray: {address: null, num_cpus: 1, num_gpus: 0, max_retries: 3}

Validation (:func:`load_spec`, :func:`spec_from_mapping`) runs before any work: an unknown
key, planner, layout, family or gripper, a planner that plans for none of the grippers, or a
bad number raises ``ValueError`` naming the field (``planners[1].name: ...``).

The spec's hash (:func:`spec_hash`) is a SHA-256 of the canonical JSON of every field that
changes a result row (everything but ``execution`` and ``simulate.config.num_threads``), so
a rerun of the same spec finds its run folder and resumes in it, and a changed spec starts a
new one.

Chunks (:func:`chunks`): group g's scenes ``[0, count)`` are cut into chunks of
``chunk_size``; a chunk never straddles two groups (its scenes share a camera, so the
depth maps stack into one batch). The chunk list is computed lazily, so a million scenes
cost nothing up front.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "BACKENDS",
    "RENDERERS",
    "SPEC_FORMAT_VERSION",
    "BatchSpec",
    "Chunk",
    "PlannerSpec",
    "RayOptions",
    "SceneGroup",
    "chunks",
    "load_spec",
    "num_chunks",
    "spec_from_mapping",
    "spec_hash",
]

SPEC_FORMAT_VERSION = 1
RENDERERS = ("egl", "mjx")
BACKENDS = ("mujoco", "mjx")

_TOP_KEYS = {"format_version", "name", "description", "seed", "chunk_size", "render", "scenes",
             "planners", "grippers", "simulate", "execution"}
_GROUP_KEYS = {"name", "layout", "families", "count", "num_objects", "settle_time", "camera",
               "noise", "table_height"}
_PLANNER_KEYS = {"name", "label", "num_grasps", "options"}
_SIM_KEYS = {"top_k", "backend", "config"}
_EXEC_KEYS = {"devices", "prefetch", "ray"}
_RAY_KEYS = {"address", "num_cpus", "num_gpus", "max_retries"}
_NOT_HASHED_SIM = {"num_threads"}  # how many threads, not what they compute


@dataclasses.dataclass(frozen=True)
class SceneGroup:
    """One scene generator of a spec (see the module docstring for the fields)."""

    name: str
    layout: str
    families: tuple[str, ...] | None
    count: int
    num_objects: int | None
    settle_time: float
    camera: tuple[tuple[str, Any], ...]  # CameraSpec fields, sorted (hashable)
    noise: tuple[tuple[str, Any], ...] | None  # SensorNoise fields, or None = no noise
    table_height: float

    def camera_spec(self):
        """The group's :class:`jaxgrasp.scene.spec.CameraSpec`."""
        from jaxgrasp.scene.spec import CameraSpec

        return CameraSpec(**dict(self.camera))

    def sensor_noise(self):
        """The group's :class:`jaxgrasp.scene.noise.SensorNoise`, or None."""
        from jaxgrasp.scene.noise import SensorNoise

        return None if self.noise is None else SensorNoise(**dict(self.noise))


@dataclasses.dataclass(frozen=True)
class PlannerSpec:
    """One planner of a spec: registry name, K grasps per scene, config field overrides, and
    the label its rows carry (default: the name, with the options in brackets)."""

    name: str
    num_grasps: int
    options: tuple[tuple[str, Any], ...]
    label: str = ""


@dataclasses.dataclass(frozen=True)
class RayOptions:
    """Ray execution: cluster address (None = ``ray.init()``'s local cluster), resources per
    task (one chunk a task) and retries of a failed task."""

    address: str | None = None
    num_cpus: float = 1.0
    num_gpus: float = 0.0
    max_retries: int = 3


@dataclasses.dataclass(frozen=True)
class BatchSpec:
    """A validated batch spec (see the module docstring). Frozen and hashable."""

    name: str
    seed: int
    chunk_size: int
    render: str
    scenes: tuple[SceneGroup, ...]
    planners: tuple[PlannerSpec, ...]
    grippers: tuple[str, ...]
    top_k: int
    backend: str
    sim_overrides: tuple[tuple[str, Any], ...]
    devices: int | None = None
    prefetch: bool = True
    ray: RayOptions = RayOptions()
    description: str = ""

    def hashed(self) -> dict:
        """The fields that change a result row, as plain JSON data."""
        return {
            "format_version": SPEC_FORMAT_VERSION,
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            "render": self.render,
            "scenes": [dataclasses.asdict(g) for g in self.scenes],
            "planners": [dataclasses.asdict(p) for p in self.planners],
            "grippers": list(self.grippers),
            "top_k": self.top_k,
            "backend": self.backend,
            "sim": [[k, v] for k, v in self.sim_overrides if k not in _NOT_HASHED_SIM],
        }

    def to_mapping(self) -> dict:
        """A mapping that :func:`spec_from_mapping` turns back into this spec (for Ray tasks
        and the run folder's ``spec.json``)."""
        return {
            "format_version": SPEC_FORMAT_VERSION, "name": self.name,
            "description": self.description, "seed": self.seed,
            "chunk_size": self.chunk_size, "render": self.render,
            "scenes": [{"name": g.name, "layout": g.layout,
                        "families": None if g.families is None else list(g.families),
                        "count": g.count, "num_objects": g.num_objects,
                        "settle_time": g.settle_time, "camera": dict(g.camera),
                        "noise": None if g.noise is None else dict(g.noise),
                        "table_height": g.table_height} for g in self.scenes],
            "planners": [{"name": p.name, "label": p.label, "num_grasps": p.num_grasps,
                          "options": dict(p.options)} for p in self.planners],
            "grippers": list(self.grippers),
            "simulate": {"top_k": self.top_k, "backend": self.backend,
                         "config": dict(self.sim_overrides)},
            "execution": {"devices": self.devices, "prefetch": self.prefetch,
                          "ray": dataclasses.asdict(self.ray)},
        }

    @property
    def total_scenes(self) -> int:
        return sum(g.count for g in self.scenes)

    def sim_config(self):
        """The :class:`jaxgrasp.sim.SimConfig`: ``configs/sim.yaml`` with the spec's fields."""
        from jaxgrasp.sim import SimConfig

        return SimConfig.from_yaml(**dict(self.sim_overrides))

    def gripper_specs(self) -> tuple:
        """The :class:`~jaxgrasp.grippers.GripperSpec` of every gripper, in spec order."""
        from jaxgrasp.grippers import load_gripper

        return tuple(load_gripper(g) for g in self.grippers)


def _canonical(value: Any) -> Any:
    """JSON-ready, key-sorted, tuples as lists (for the hash)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, float) and value.is_integer():
        return value  # json writes 1.0; kept as float so 1 and 1.0 differ only by type
    return value


def spec_hash(spec: BatchSpec) -> str:
    """SHA-256 (hex) of the canonical JSON of :meth:`BatchSpec.hashed`."""
    text = json.dumps(_canonical(spec.hashed()), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class Chunk:
    """Scenes ``[start, stop)`` of scene group ``group``; ``index`` numbers the chunk within
    the group. Chunks of a spec are named ``g{group:03d}-c{index:06d}``."""

    group: int
    index: int
    start: int
    stop: int

    @property
    def name(self) -> str:
        return f"g{self.group:03d}-c{self.index:06d}"


def num_chunks(spec: BatchSpec) -> int:
    """How many chunks the spec is cut into."""
    return sum(math.ceil(g.count / spec.chunk_size) for g in spec.scenes)


def chunks(spec: BatchSpec) -> Iterator[Chunk]:
    """Every chunk of the spec, group by group (a generator: nothing is materialised)."""
    for gi, group in enumerate(spec.scenes):
        for ci in range(math.ceil(group.count / spec.chunk_size)):
            start = ci * spec.chunk_size
            yield Chunk(gi, ci, start, min(group.count, start + spec.chunk_size))


# ------------------------------------------------------------------------------- validation


def _keys(mapping: Any, known: set[str], where: str) -> dict:
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {type(mapping).__name__}")
    unknown = sorted(set(mapping) - known)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(known)}")
    return dict(mapping)


def _int(value: Any, where: str, *, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{where}: must be an integer >= {low}, got {value!r}")
    return int(value)


def _number(value: Any, where: str, *, low: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}: must be a finite number, got {value!r}")
    if low is not None and value < low:
        raise ValueError(f"{where}: must be >= {low}, got {value!r}")
    return float(value)


def _fields_of(cls, values: Any, where: str) -> tuple[tuple[str, Any], ...]:
    """``values`` checked against ``cls``'s dataclass fields (built once to validate)."""
    values = _keys(values or {}, {f.name for f in dataclasses.fields(cls)}, where)
    for k in ("pos", "lookat", "up"):
        if k in values and isinstance(values[k], list):
            values[k] = tuple(float(v) for v in values[k])
    try:
        cls(**values)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from e
    return tuple(sorted(values.items()))


def _scene_group(raw: Any, where: str) -> SceneGroup:
    from jaxgrasp.scene.noise import SensorNoise
    from jaxgrasp.scene.objects import FAMILIES
    from jaxgrasp.scene.sampler import LAYOUTS
    from jaxgrasp.scene.spec import CameraSpec

    raw = _keys(raw, _GROUP_KEYS, where)
    for required in ("name", "layout", "count"):
        if required not in raw:
            raise ValueError(f"{where}.{required}: required")
    name = raw["name"]
    if not isinstance(name, str) or not name:
        raise ValueError(f"{where}.name: must be a non-empty string, got {name!r}")
    layout = raw["layout"]
    if layout not in LAYOUTS:
        raise ValueError(f"{where}.layout: unknown layout {layout!r}; known: {', '.join(LAYOUTS)}")
    families = raw.get("families")
    if families is not None:
        if isinstance(families, str):
            families = [families]
        if not isinstance(families, list) or not families:
            raise ValueError(f"{where}.families: must be a non-empty list of family names")
        for i, fam in enumerate(families):
            if fam not in FAMILIES:
                raise ValueError(f"{where}.families[{i}]: unknown family {fam!r}; known: "
                                 f"{', '.join(sorted(FAMILIES))}")
        families = tuple(families)
    num_objects = raw.get("num_objects")
    if num_objects is not None:
        num_objects = _int(num_objects, f"{where}.num_objects")
        if layout == "single" and num_objects != 1:
            raise ValueError(f"{where}.num_objects: layout 'single' takes 1, got {num_objects}")
        if layout in ("stacked", "touching") and num_objects < 2:
            raise ValueError(f"{where}.num_objects: layout {layout!r} needs >= 2, got "
                             f"{num_objects}")
    noise = raw.get("noise", {})
    return SceneGroup(
        name=name, layout=layout, families=families,
        count=_int(raw["count"], f"{where}.count"), num_objects=num_objects,
        settle_time=_number(raw.get("settle_time", 0.8), f"{where}.settle_time", low=0.0),
        camera=_fields_of(CameraSpec, raw.get("camera"), f"{where}.camera"),
        noise=None if noise is None or noise is False else _fields_of(
            SensorNoise, {} if noise is True else noise, f"{where}.noise"),
        table_height=_number(raw.get("table_height", 0.0), f"{where}.table_height"),
    )


def _planner(raw: Any, where: str) -> PlannerSpec:
    from jaxgrasp.planners import REGISTRY, InputKind, check_num_grasps

    if isinstance(raw, str):
        raw = {"name": raw}
    raw = _keys(raw, _PLANNER_KEYS, where)
    name = raw.get("name")
    if name not in REGISTRY:
        raise ValueError(f"{where}.name: unknown planner {name!r}; known: "
                         f"{', '.join(sorted(REGISTRY))}")
    entry = REGISTRY[name]
    if entry.input_kind != InputKind.DEPTH:
        raise ValueError(f"{where}.name: planner {name!r} plans on {entry.input_kind.value}, "
                         "not on depth maps; a batch run renders depth")
    try:
        num_grasps = check_num_grasps(raw.get("num_grasps", 16))
    except ValueError as e:
        raise ValueError(f"{where}.num_grasps: {e}") from e
    options = _keys(raw.get("options") or {}, {f.name for f in dataclasses.fields(
        entry.default_config(num_grasps))}, f"{where}.options")
    try:
        dataclasses.replace(entry.default_config(num_grasps), **options)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}.options: {e}") from e
    label = raw.get("label")
    if label is None:
        label = name + ("[" + ",".join(f"{k}={v}" for k, v in sorted(options.items())) + "]"
                        if options else "")
    if not isinstance(label, str) or not label:
        raise ValueError(f"{where}.label: must be a non-empty string, got {label!r}")
    return PlannerSpec(name, num_grasps, tuple(sorted(options.items())), label)


def _check_unique(values: list, where: str, field: str) -> None:
    """ValueError naming ``where[i].field`` when a value repeats an earlier entry's."""
    for i, value in enumerate(values):
        first = values.index(value)
        if first != i:
            raise ValueError(f"{where}[{i}].{field}: {value!r} is used by {where}[{first}] too")


def spec_from_mapping(raw: Any, *, source: str = "spec") -> BatchSpec:
    """Validates a spec mapping (the YAML schema of the module docstring) and returns it.

    Raises:
      ValueError naming the field (``scenes[0].families[2]``, ``planners[1].name``,
      ``grippers[0]``...) for anything unknown or out of range; nothing is computed.
    """
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners import REGISTRY
    from jaxgrasp.sim import SimConfig

    raw = _keys(raw, _TOP_KEYS, source)
    version = raw.get("format_version", SPEC_FORMAT_VERSION)
    if version != SPEC_FORMAT_VERSION:
        raise ValueError(f"format_version: must be {SPEC_FORMAT_VERSION}, got {version!r}")
    name = raw.get("name", "batch")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise ValueError(f"name: must be a non-empty string without '/', '\\' or spaces, got "
                         f"{name!r}")
    seed = _int(raw.get("seed", 0), "seed", low=0)
    chunk_size = _int(raw.get("chunk_size", 8), "chunk_size")
    render = raw.get("render", "egl")
    if render not in RENDERERS:
        raise ValueError(f"render: must be one of {RENDERERS}, got {render!r}")

    scenes_raw = raw.get("scenes")
    if not isinstance(scenes_raw, list) or not scenes_raw:
        raise ValueError("scenes: must be a non-empty list of scene groups")
    scenes = tuple(_scene_group(g, f"scenes[{i}]") for i, g in enumerate(scenes_raw))
    _check_unique([g.name for g in scenes], "scenes", "name")

    planners_raw = raw.get("planners")
    if not isinstance(planners_raw, list) or not planners_raw:
        raise ValueError("planners: must be a non-empty list of planners")
    planners = tuple(_planner(p, f"planners[{i}]") for i, p in enumerate(planners_raw))
    _check_unique([p.label for p in planners], "planners", "label")

    grippers_raw = raw.get("grippers", ["pr2"])
    if isinstance(grippers_raw, str):
        grippers_raw = [grippers_raw]
    if not isinstance(grippers_raw, list) or not grippers_raw:
        raise ValueError("grippers: must be a non-empty list of gripper names or YAML paths")
    specs = []
    for i, g in enumerate(grippers_raw):
        if not isinstance(g, str):
            raise ValueError(f"grippers[{i}]: must be a gripper name or a YAML path, got {g!r}")
        try:
            specs.append(load_gripper(g))
        except (ValueError, FileNotFoundError) as e:
            raise ValueError(f"grippers[{i}]: {e}") from e
    gripper_names = [s.name for s in specs]
    for i, n in enumerate(gripper_names):
        if gripper_names.index(n) != i:
            raise ValueError(f"grippers[{i}]: gripper name {n!r} is listed twice")
    for i, p in enumerate(planners):
        kinds = REGISTRY[p.name].gripper_kinds
        if not any(s.kind.value in kinds for s in specs):
            raise ValueError(f"planners[{i}].name: {p.name!r} plans for {', '.join(kinds)} "
                             f"grippers; the spec's grippers are "
                             f"{', '.join(f'{s.name} ({s.kind.value})' for s in specs)}")

    sim = _keys(raw.get("simulate") or {}, _SIM_KEYS, "simulate")
    top_k = _int(sim.get("top_k", 1), "simulate.top_k")
    for i, p in enumerate(planners):
        if top_k > p.num_grasps:
            raise ValueError(f"simulate.top_k: {top_k} is more than planners[{i}].num_grasps "
                             f"({p.num_grasps})")
    backend = sim.get("backend", "mujoco")
    if backend not in BACKENDS:
        raise ValueError(f"simulate.backend: must be one of {BACKENDS}, got {backend!r}")
    sim_cfg = _keys(sim.get("config") or {}, {f.name for f in dataclasses.fields(SimConfig)},
                    "simulate.config")
    try:
        SimConfig.from_yaml(**sim_cfg)
    except (TypeError, ValueError) as e:
        raise ValueError(f"simulate.config: {e}") from e

    ex = _keys(raw.get("execution") or {}, _EXEC_KEYS, "execution")
    devices = ex.get("devices")
    if devices is not None:
        devices = _int(devices, "execution.devices")
        if chunk_size % devices:
            raise ValueError(f"chunk_size: {chunk_size} must be a multiple of execution.devices "
                             f"({devices}) so that every device gets the same share")
    ray_raw = _keys(ex.get("ray") or {}, _RAY_KEYS, "execution.ray")
    ray = RayOptions(
        address=ray_raw.get("address"),
        num_cpus=_number(ray_raw.get("num_cpus", 1.0), "execution.ray.num_cpus", low=0.0),
        num_gpus=_number(ray_raw.get("num_gpus", 0.0), "execution.ray.num_gpus", low=0.0),
        max_retries=_int(ray_raw.get("max_retries", 3), "execution.ray.max_retries", low=0),
    )
    if ray.address is not None and not isinstance(ray.address, str):
        raise ValueError(f"execution.ray.address: must be a string, got {ray.address!r}")
    return BatchSpec(name=name, seed=seed, chunk_size=chunk_size, render=render, scenes=scenes,
                     planners=planners, grippers=tuple(grippers_raw), top_k=top_k,
                     backend=backend, sim_overrides=tuple(sorted(sim_cfg.items())),
                     devices=devices, prefetch=bool(ex.get("prefetch", True)), ray=ray,
                     description=str(raw.get("description", "")))


def load_spec(path: str | Path, **overrides: Any) -> BatchSpec:
    """Reads and validates a spec YAML; ``overrides`` replace top-level keys first.

    Raises:
      FileNotFoundError for a missing file; ValueError naming the file and the field.
    """
    from jaxgrasp.config import load_yaml

    path = Path(path)
    raw = load_yaml(path, what="spec")  # the one YAML loader: names the argument and the file
    raw.update(overrides)
    try:
        return spec_from_mapping(raw, source=str(path))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from e
