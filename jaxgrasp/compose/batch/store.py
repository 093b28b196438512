"""Durable batch results: a run folder keyed by the spec's hash, one Parquet file a chunk.

Layout of a run folder ``ROOT/NAME-HASH12/``::

    spec.json                  the spec (format_version, full hash, the mapping)
    chunks/g000-c000000.parquet  one file per finished chunk, one row per simulated grasp
    summary/                   what ``jaxgrasp batch --summary`` writes

A chunk file is written through :func:`jaxgrasp.io.atomic_write` (temp file, fsync, rename),
so a killed run leaves either the whole file or none (stray ``.*.tmp`` files are ignored and
removed). Its Parquet key-value metadata holds ``jaxgrasp.batch`` = JSON with the format
version, the spec hash, the chunk name, the row count, the stage timings and a SHA-256 of
the rows (:func:`rows_checksum`). :func:`read_chunk` checks the footer (pyarrow reads it),
the metadata and the checksum; a file that fails is reported as corrupt, and the runner
computes that chunk again. Nothing is counted twice: one chunk has exactly one file name.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from jaxgrasp.compose.batch.pipeline import COLUMNS, ChunkResult
from jaxgrasp.compose.batch.spec import BatchSpec, Chunk, spec_hash

__all__ = ["CHUNK_FORMAT_VERSION", "ChunkError", "chunk_path", "list_chunks", "read_chunk",
           "rows_checksum", "run_dir", "write_chunk", "write_spec"]

CHUNK_FORMAT_VERSION = 1
_META_KEY = b"jaxgrasp.batch"


class ChunkError(ValueError):
    """A chunk file that is truncated, unreadable, or whose metadata or rows do not check."""


def run_dir(spec: BatchSpec, *, root: str | Path = "out/batch") -> Path:
    """``root/NAME-HASH12`` for the spec."""
    return Path(root) / f"{spec.name}-{spec_hash(spec)[:12]}"


def chunk_path(run: str | Path, chunk: Chunk) -> Path:
    """``RUN/chunks/NAME.parquet``: the one file a chunk is written to."""
    return Path(run) / "chunks" / f"{chunk.name}.parquet"


def write_spec(run: str | Path, spec: BatchSpec) -> Path:
    """Writes (or checks) ``spec.json``: a run folder holds the results of one spec only."""
    from jaxgrasp.io import atomic_write_text

    path = Path(run) / "spec.json"
    digest = spec_hash(spec)
    if path.exists():
        try:
            stored = json.loads(path.read_text()).get("spec_hash")
        except (json.JSONDecodeError, AttributeError):
            stored = None
        if stored is not None and stored != digest:
            raise ValueError(f"run folder {str(run)!r} holds results of another spec "
                             f"(hash {stored[:12]}, this spec {digest[:12]})")
    atomic_write_text(path, json.dumps({"format_version": CHUNK_FORMAT_VERSION,
                                        "spec_hash": digest, "spec": spec.to_mapping()},
                                       indent=1))
    return path


def _schema():
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "int32": pa.int32(),
             "bool": pa.bool_(), "float64": pa.float64()}
    return pa.schema([(name, types[kind]) for name, kind in COLUMNS])


def rows_checksum(table) -> str:
    """SHA-256 of the rows of an Arrow table, column by column in schema order."""
    digest = hashlib.sha256()
    for name in table.column_names:
        column = table.column(name).combine_chunks()
        digest.update(name.encode() + b"\0")
        values = column.to_numpy(zero_copy_only=False)
        if values.dtype == object:
            digest.update("\0".join(map(str, values.tolist())).encode())
        else:
            digest.update(np.ascontiguousarray(values).tobytes())
    return digest.hexdigest()


def write_chunk(run: str | Path, spec: BatchSpec, result: ChunkResult) -> Path:
    """Writes one finished chunk atomically as Parquet (see the module docstring)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from jaxgrasp.io import atomic_write

    table = pa.Table.from_pydict(result.rows, schema=_schema())
    meta = {"format_version": CHUNK_FORMAT_VERSION, "spec_hash": spec_hash(spec),
            "chunk": result.chunk.name, "num_rows": table.num_rows,
            "num_scenes": result.num_scenes, "timings": result.timings,
            "rows_sha256": rows_checksum(table)}
    table = table.replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
    path = chunk_path(run, result.chunk)
    atomic_write(path, lambda f: pq.write_table(table, f))
    return path


def read_chunk(path: str | Path, *, spec_digest: str | None = None) -> tuple[Any, dict]:
    """``(Arrow table, metadata)`` of a chunk file, checked.

    Raises:
      ChunkError: unreadable footer or data, missing or foreign metadata (another spec's
        hash), a row count or checksum that does not match.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except Exception as e:  # pyarrow raises ArrowInvalid, OSError... for a damaged file
        raise ChunkError(f"{path}: unreadable Parquet file ({type(e).__name__}: {e})") from e
    raw = (table.schema.metadata or {}).get(_META_KEY)
    if raw is None:
        raise ChunkError(f"{path}: no jaxgrasp.batch metadata")
    try:
        meta = json.loads(raw)
    except json.JSONDecodeError as e:
        raise ChunkError(f"{path}: metadata is not JSON") from e
    if meta.get("format_version") != CHUNK_FORMAT_VERSION:
        raise ChunkError(f"{path}: format_version {meta.get('format_version')!r}, expected "
                         f"{CHUNK_FORMAT_VERSION}")
    if spec_digest is not None and meta.get("spec_hash") != spec_digest:
        raise ChunkError(f"{path}: written for another spec")
    if meta.get("chunk") != path.stem:
        raise ChunkError(f"{path}: holds chunk {meta.get('chunk')!r}")
    if meta.get("num_rows") != table.num_rows:
        raise ChunkError(f"{path}: {table.num_rows} rows, metadata says {meta.get('num_rows')}")
    if rows_checksum(table.replace_schema_metadata(None)) != meta.get("rows_sha256"):
        raise ChunkError(f"{path}: rows do not match their checksum")
    return table, meta


def list_chunks(run: str | Path, *, spec_digest: str | None = None,
                remove_corrupt: bool = False) -> tuple[dict, list[str]]:
    """The good chunk files of a run, ``{chunk name: (path, metadata)}``, and the names of
    corrupt ones (deleted when ``remove_corrupt``). Stray temp files are removed."""
    folder = Path(run) / "chunks"
    good: dict = {}
    corrupt: list[str] = []
    if not folder.is_dir():
        return good, corrupt
    for tmp in folder.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)  # a write that a kill interrupted
    for path in sorted(folder.glob("*.parquet")):
        try:
            _, meta = read_chunk(path, spec_digest=spec_digest)
        except ChunkError:
            corrupt.append(path.stem)
            if remove_corrupt:
                path.unlink(missing_ok=True)
            continue
        good[path.stem] = (path, meta)
    return good, corrupt
