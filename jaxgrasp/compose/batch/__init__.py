"""Batch evaluation at scale: ``run_batch(spec)`` and ``jaxgrasp batch SPEC.yaml``.

A spec (:mod:`~jaxgrasp.compose.batch.spec`, ``configs/batch/*.yaml``) names scene generators,
planners, grippers and the simulation protocol. The work is cut into fixed-size chunks, each
sampled, rendered, planned and simulated in a stream (:mod:`~jaxgrasp.compose.batch.pipeline`;
the EGL chunk renderer in :mod:`~jaxgrasp.compose.batch.egl`), in process with the chunks
sharded over the local JAX devices or as Ray tasks (:mod:`~jaxgrasp.compose.batch.runner`),
and written atomically as one Parquet file per chunk under a run folder keyed by the spec's
hash (:mod:`~jaxgrasp.compose.batch.store`); a killed run resumes. Summaries are DuckDB
queries with Wilson intervals and matplotlib plots (:mod:`~jaxgrasp.compose.batch.summary`).

Submodules are imported on use: ``spec`` is light (no JAX until a spec is validated).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "BatchSpec": "spec", "Chunk": "spec", "chunks": "spec", "load_spec": "spec",
    "spec_from_mapping": "spec", "spec_hash": "spec", "num_chunks": "spec",
    "BatchRun": "runner", "run_batch": "runner", "read_rows": "runner",
    "ChunkError": "store", "read_chunk": "store", "run_dir": "store",
    "summarize": "summary", "wilson_interval": "summary",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxgrasp.compose.batch' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"jaxgrasp.compose.batch.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = sorted(_EXPORTS)
