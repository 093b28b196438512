"""``run_batch``: every chunk of a spec computed once, in process or as Ray tasks, resumable.

In process (``executor="local"``): the pending chunks run one after the other; with
``execution.prefetch`` the next chunk is sampled and rendered on one helper thread while
the current one is planned (JAX, sharded over the local devices) and simulated (MuJoCo C
threads), so the host stages overlap the device stages. Not a process pool: one thread,
one chunk ahead.

On Ray (``executor="ray"``): one chunk a task (``ray.remote`` with the spec's
``execution.ray`` CPUs / GPUs as resources and ``max_retries`` retries, exceptions included),
each task writing its own Parquet file, at most a few tasks per worker in flight so a
million chunks are never submitted at once. ``ray.init()`` without an address starts a local
cluster, so the same command runs on a laptop; ``address="auto"`` or ``ray://HOST:10001``
joins an existing cluster (every node needs jaxgrasp installed and the run folder on a
shared filesystem).

Resume: finished chunks are listed and checked first (:func:`store.list_chunks`); a corrupt
file is deleted and its chunk computed again; only missing chunks are run. Progress: a tqdm
bar with rates and ETA locally, one line per finished task on Ray (and the driver's bar).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from jaxgrasp.compose.batch import store
from jaxgrasp.compose.batch.spec import BatchSpec, Chunk, chunks, num_chunks, spec_hash

__all__ = ["BatchRun", "run_batch"]

logger = logging.getLogger("jaxgrasp.batch")

_FORWARDED_ENV = ("PYTHONPATH", "JAX_PLATFORMS", "MUJOCO_GL", "XLA_FLAGS", "JAX_ENABLE_X64",
                  "JAXGRASP_NO_JAXTYPING", "JAXGRASP_NO_COMPILE_CACHE")


@dataclasses.dataclass
class BatchRun:
    """What :func:`run_batch` did.

    Attributes:
      run_dir: the run folder (``ROOT/NAME-HASH12``).
      spec: the spec.
      computed: chunk names computed by this call.
      reused: chunk names found finished on disk.
      recomputed: chunk names whose file was corrupt and was computed again.
      pending: chunk names still missing (``max_chunks`` stopped early).
      wall_s: seconds of this call; ``scenes``: scenes computed by it.
      timings: per computed chunk, the stage seconds.
    """

    run_dir: Path
    spec: BatchSpec
    computed: list[str]
    reused: list[str]
    recomputed: list[str]
    pending: list[str]
    wall_s: float
    scenes: int
    timings: dict

    @property
    def complete(self) -> bool:
        return not self.pending

    @property
    def scenes_per_s(self) -> float:
        return self.scenes / self.wall_s if self.wall_s > 0 else float("nan")

    def table(self):
        """Every row of the run (all good chunk files), sorted, as one Arrow table."""
        return read_rows(self.run_dir, spec_digest=spec_hash(self.spec))


def read_rows(run: str | Path, *, spec_digest: str | None = None):
    """The rows of every good chunk of a run folder, sorted by chunk, planner, gripper,
    scene and rank (a stable order, whatever order the chunks were written in)."""
    import pyarrow as pa

    good, _ = store.list_chunks(run, spec_digest=spec_digest)
    tables = [store.read_chunk(path)[0].replace_schema_metadata(None)
              for path, _ in good.values()]
    if not tables:
        return pa.table({})
    table = pa.concat_tables(tables)
    return table.sort_by([("scene_id", "ascending"), ("planner", "ascending"),
                          ("gripper", "ascending"), ("rank", "ascending")])


def _chunk_line(name: str, scenes: int, timings: dict) -> str:
    total = sum(timings.values())
    rate = scenes / total if total > 0 else float("nan")
    stages = ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in timings.items())
    return f"chunk {name}: {scenes} scenes in {total:.2f} s ({rate:.2f} scenes/s; {stages})"


def _progress_bar(total: int, initial: int):
    from tqdm import tqdm

    from jaxgrasp import runtime

    enabled = getattr(runtime, "_progress_enabled", None)
    import sys

    return tqdm(total=total, initial=initial, unit="scene", desc="batch", file=sys.stderr,
                disable=None if enabled is None else not enabled, dynamic_ncols=True,
                smoothing=0.1)


def _run_local(spec: BatchSpec, run: Path, todo: list[Chunk], bar, devices) -> dict:
    from jaxgrasp.compose.batch.pipeline import compute_chunk, prepare_scenes

    grippers = spec.gripper_specs()
    done: dict = {}
    pool = ThreadPoolExecutor(max_workers=1) if spec.prefetch and len(todo) > 1 else None
    try:
        ahead = pool.submit(prepare_scenes, spec, todo[0]) if pool and todo else None
        for i, chunk in enumerate(todo):
            prepared = ahead.result() if ahead is not None else None
            ahead = (pool.submit(prepare_scenes, spec, todo[i + 1])
                     if pool is not None and i + 1 < len(todo) else None)
            result = compute_chunk(spec, chunk, prepared=prepared, devices=devices,
                                   grippers=grippers)
            store.write_chunk(run, spec, result)
            done[chunk.name] = (result.num_scenes, result.timings)
            logger.info(_chunk_line(chunk.name, result.num_scenes, result.timings))
            bar.update(result.num_scenes)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return done


def _ray_task(spec_mapping: dict, chunk: tuple, run: str, devices: int | None) -> dict:
    """One chunk on a Ray worker: computed, written, one progress line printed."""
    from jaxgrasp.compose.batch.pipeline import compute_chunk
    from jaxgrasp.compose.batch.spec import spec_from_mapping

    spec = spec_from_mapping(spec_mapping)
    ch = Chunk(*chunk)
    start = time.perf_counter()
    result = compute_chunk(spec, ch, devices=devices)
    store.write_chunk(run, spec, result)
    line = _chunk_line(ch.name, result.num_scenes, result.timings)
    print(f"[jaxgrasp batch, pid {os.getpid()}] {line}; task {time.perf_counter() - start:.2f} s",
          flush=True)
    return {"chunk": ch.name, "scenes": result.num_scenes, "timings": result.timings}


def _run_ray(spec: BatchSpec, run: Path, todo: list[Chunk], bar, devices,
             ray_address: str | None, ray_workers: int | None) -> dict:
    import ray

    env = {k: os.environ[k] for k in _FORWARDED_ENV if k in os.environ}
    address = ray_address if ray_address is not None else spec.ray.address
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env}, "log_to_driver": True,
                                  "include_dashboard": False}
        if address is None:
            kwargs["num_cpus"] = ray_workers if ray_workers is not None else os.cpu_count()
        ray.init(address=address, **kwargs)
    try:
        task = ray.remote(num_cpus=spec.ray.num_cpus, num_gpus=spec.ray.num_gpus,
                          max_retries=spec.ray.max_retries, retry_exceptions=True)(_ray_task)
        slots = max(1, int(ray.cluster_resources().get("CPU", 1) // max(spec.ray.num_cpus,
                                                                          1e-9)))
        window = 2 * slots
        mapping = spec.to_mapping()
        pending = list(todo)
        in_flight: list = []
        done: dict = {}
        while pending or in_flight:
            while pending and len(in_flight) < window:
                ch = pending.pop(0)
                in_flight.append(task.remote(mapping, dataclasses.astuple(ch), str(run),
                                             devices))
            ready, in_flight = ray.wait(in_flight, num_returns=1)
            info = ray.get(ready[0])
            done[info["chunk"]] = (info["scenes"], info["timings"])
            bar.update(info["scenes"])
        return done
    finally:
        if started_here:
            ray.shutdown()


def run_batch(spec: BatchSpec, *, root: str | Path = "out/batch", executor: str = "local",
              max_chunks: int | None = None, devices: int | None = None,
              ray_address: str | None = None, ray_workers: int | None = None) -> BatchRun:
    """Runs (or resumes) a batch spec; results land in ``run_dir(spec, root=root)``.

    Args:
      spec: a validated :class:`BatchSpec` (``load_spec``).
      root: folder of run folders.
      executor: ``"local"`` (this process, chunks sharded over the local JAX devices) or
        ``"ray"`` (one chunk a Ray task).
      max_chunks: compute at most this many missing chunks, then stop (the rest stay
        pending; a later call resumes).
      devices: local devices per chunk (default ``spec.devices``, else all).
      ray_address: a Ray cluster address (default ``spec.ray.address``; None: a local one).
      ray_workers: CPUs of the local Ray cluster (default: all cores).

    Returns:
      :class:`BatchRun`; ``.table()`` reads every row.
    """
    if not isinstance(spec, BatchSpec):
        raise TypeError(f"spec must be a BatchSpec (load_spec), got {type(spec).__name__}")
    if executor not in ("local", "ray"):
        raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")
    if max_chunks is not None and (isinstance(max_chunks, bool) or int(max_chunks) < 0):
        raise ValueError(f"max_chunks must be >= 0, got {max_chunks!r}")
    devices = spec.devices if devices is None else devices
    if devices is not None and spec.chunk_size % devices:
        raise ValueError(f"devices: chunk_size {spec.chunk_size} is not a multiple of {devices}")
    start = time.perf_counter()
    run = store.run_dir(spec, root=root)
    store.write_spec(run, spec)
    digest = spec_hash(spec)
    good, corrupt = store.list_chunks(run, spec_digest=digest, remove_corrupt=True)
    for name in corrupt:
        logger.warning("chunk %s: corrupt file removed; computing it again", name)
    todo = [c for c in chunks(spec) if c.name not in good]
    reused = sorted(good)
    limit = len(todo) if max_chunks is None else min(len(todo), int(max_chunks))
    selected, rest = todo[:limit], todo[limit:]
    done_scenes = sum(int(meta.get("num_scenes", 0)) for _, meta in good.values())
    logger.info("batch %s: %d chunks, %d finished on disk, %d to compute (%s)", run.name,
                num_chunks(spec), len(good), len(selected), executor)
    bar = _progress_bar(spec.total_scenes, done_scenes)
    try:
        if not selected:
            done = {}
        elif executor == "local":
            done = _run_local(spec, run, selected, bar, devices)
        else:
            done = _run_ray(spec, run, selected, bar, devices, ray_address, ray_workers)
    finally:
        bar.close()
    return BatchRun(run_dir=run, spec=spec, computed=sorted(done), reused=reused,
                    recomputed=sorted(set(corrupt) & set(done)),
                    pending=[c.name for c in rest], wall_s=time.perf_counter() - start,
                    scenes=sum(n for n, _ in done.values()),
                    timings={k: t for k, (_, t) in done.items()})
