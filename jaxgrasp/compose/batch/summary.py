"""Summaries of a run folder: DuckDB queries with Wilson intervals, matplotlib plots.

``summarize(run)`` reads the good chunk files of a run (each checked, see
:mod:`~jaxgrasp.compose.batch.store`) and queries them with DuckDB:

- success by planner x object family x gripper, for the top grasp (``rank = 0``, what the
  papers' tables count: one trial per scene) and over all ``top_k`` simulated grasps, under
  both rules side by side (``success_paper``: lifted and held; ``success_strict``: also no
  touch on the approach, no slip), each with a 95 % Wilson score interval;
- failure classes (strict rule) per planner and gripper;
- throughput per chunk (scenes/s end to end and seconds per stage, from the chunk files'
  metadata).

The Wilson interval of k successes in n trials at z = 1.96 is
``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with p = k/n; it is computed
in the SQL and again in :func:`wilson_interval` (NumPy) for callers and tests.

``write_summary`` writes ``summary.json`` (format_version 1), ``summary.md`` and two PNG
plots (success with intervals, throughput per chunk) into ``RUN/summary/``, all atomically.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

from jaxgrasp.compose.batch import store

__all__ = ["SUMMARY_FORMAT_VERSION", "summarize", "wilson_interval", "write_summary"]

SUMMARY_FORMAT_VERSION = 1
Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, *, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (``(nan, nan)`` for 0 trials)."""
    if trials <= 0:
        return float("nan"), float("nan")
    p = successes / trials
    denom = 1 + z * z / trials
    centre = p + z * z / (2 * trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    return max(0.0, (centre - half) / denom), min(1.0, (centre + half) / denom)


def _wilson_sql(k: str, n: str) -> tuple[str, str]:
    z = f"{Z95!r}"
    p = f"({k}::DOUBLE / {n})"
    centre = f"({p} + {z}*{z}/(2.0*{n}))"
    half = f"({z} * sqrt({p}*(1-{p})/{n} + {z}*{z}/(4.0*{n}*{n})))"
    denom = f"(1 + {z}*{z}/{n})"
    return (f"greatest(0.0, ({centre} - {half}) / {denom})",
            f"least(1.0, ({centre} + {half}) / {denom})")


def _success_query(files: str, where: str) -> str:
    lines = []
    for rule in ("paper", "strict"):
        lo, hi = _wilson_sql(f"sum(success_{rule}::INT)", "count(*)")
        lines.append(f"sum(success_{rule}::INT) AS successes_{rule}, "
                     f"avg(success_{rule}::INT) AS rate_{rule}, {lo} AS ci_low_{rule}, "
                     f"{hi} AS ci_high_{rule}")
    return (f"SELECT planner, object_family, gripper, count(*) AS trials, "
            f"{', '.join(lines)} FROM read_parquet({files}) {where} "
            "GROUP BY planner, object_family, gripper "
            "ORDER BY planner, object_family, gripper")


def _records(con, query: str) -> list[dict]:
    cursor = con.execute(query)
    names = [d[0] for d in cursor.description]
    return [dict(zip(names, row, strict=True)) for row in cursor.fetchall()]


def summarize(run: str | Path) -> dict:
    """Success tables, failure classes and throughput of a run folder (see the module doc).

    Raises:
      FileNotFoundError: ``run`` is not a run folder (no ``spec.json``).
    """
    import duckdb

    run = Path(run)
    spec_file = run / "spec.json"
    if not spec_file.is_file():
        raise FileNotFoundError(f"run: {str(run)!r} is not a batch run folder (no spec.json)")
    meta = json.loads(spec_file.read_text())
    good, corrupt = store.list_chunks(run, spec_digest=meta.get("spec_hash"))
    out: dict = {"format_version": SUMMARY_FORMAT_VERSION, "run": str(run),
                 "spec_hash": meta.get("spec_hash"), "name": meta["spec"]["name"],
                 "chunks_done": len(good), "chunks_corrupt": sorted(corrupt),
                 "top_grasp": [], "all_simulated": [], "failures": [], "throughput": []}
    if not good:
        return out
    files = "[" + ", ".join("'" + str(p).replace("'", "''") + "'" for p, _ in
                            sorted(good.values())) + "]"
    con = duckdb.connect()
    try:
        out["top_grasp"] = _records(con, _success_query(files, "WHERE rank = 0"))
        out["all_simulated"] = _records(con, _success_query(files, ""))
        out["failures"] = _records(con, (
            f"SELECT planner, gripper, failure, count(*) AS count FROM read_parquet({files}) "
            "WHERE NOT success_strict GROUP BY planner, gripper, failure "
            "ORDER BY planner, gripper, count DESC, failure"))
        out["scenes"] = con.execute(
            f"SELECT count(DISTINCT scene_id) FROM read_parquet({files})").fetchone()[0]
    finally:
        con.close()
    for name, (_, m) in sorted(good.items()):
        t = m["timings"]
        total = sum(t.values())
        out["throughput"].append({"chunk": name, "scenes": m["num_scenes"], **t,
                                  "total_s": total,
                                  "scenes_per_s": m["num_scenes"] / total if total else None})
    total_s = sum(r["total_s"] for r in out["throughput"])
    out["scenes_per_s"] = out["scenes"] / total_s if total_s else None
    stages = list(next(iter(good.values()))[1]["timings"])
    out["stage_share"] = {k: sum(r[k] for r in out["throughput"]) / total_s for k in stages}
    return out


def _markdown(summary: dict) -> str:
    lines = [f"# Batch run {summary['name']} ({summary['spec_hash'][:12]})", "",
             f"{summary.get('scenes', 0)} scenes in {summary['chunks_done']} chunks; "
             f"corrupt chunks: {summary['chunks_corrupt'] or 'none'}.", "",
             "Top grasp per scene (rank 0). Each cell: rate [95 % Wilson interval], papers' "
             "rule (lifted and held) | strict rule (no touch on the approach, no slip).", "",
             "| planner | object family | gripper | trials | papers' rule | strict rule |",
             "|---|---|---|---|---|---|"]
    for r in summary["top_grasp"]:
        cells = [f"{100 * r[f'rate_{k}']:.0f}% [{100 * r[f'ci_low_{k}']:.0f}, "
                 f"{100 * r[f'ci_high_{k}']:.0f}] ({r[f'successes_{k}']}/{r['trials']})"
                 for k in ("paper", "strict")]
        lines.append(f"| {r['planner']} | {r['object_family']} | {r['gripper']} | "
                     f"{r['trials']} | {cells[0]} | {cells[1]} |")
    if summary.get("scenes_per_s"):
        share = ", ".join(f"{k[:-2]} {100 * v:.0f}%" for k, v in summary["stage_share"].items())
        lines += ["", f"Throughput (sum of chunk times): {summary['scenes_per_s']:.2f} scenes/s;"
                  f" time per stage: {share}."]
    return "\n".join(lines) + "\n"


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    return buffer.getvalue()


def write_summary(run: str | Path, *, plots: bool = True) -> dict:
    """:func:`summarize`, written to ``RUN/summary/`` (JSON, Markdown, PNG plots)."""
    from jaxgrasp.io import atomic_write_bytes, atomic_write_text

    run = Path(run)
    summary = summarize(run)
    folder = run / "summary"
    atomic_write_text(folder / "summary.json", json.dumps(summary, indent=1, default=float))
    atomic_write_text(folder / "summary.md", _markdown(summary))
    if plots and summary["top_grasp"]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        rows = summary["top_grasp"]
        labels = [f"{r['planner']}\n{r['object_family']}\n{r['gripper']}" for r in rows]
        fig, ax = plt.subplots(figsize=(max(6, 0.8 * len(rows)), 4))
        x = range(len(rows))
        for offset, rule in ((-0.2, "paper"), (0.2, "strict")):
            rate = [r[f"rate_{rule}"] for r in rows]
            err = [[r[f"rate_{rule}"] - r[f"ci_low_{rule}"] for r in rows],
                   [r[f"ci_high_{rule}"] - r[f"rate_{rule}"] for r in rows]]
            ax.bar([i + offset for i in x], rate, width=0.4, yerr=err, capsize=2,
                   label="papers' rule" if rule == "paper" else "strict rule")
        ax.set_xticks(list(x), labels, fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_ylabel("top-grasp success (95 % Wilson)")
        ax.legend()
        atomic_write_bytes(folder / "success.png", _png(fig))
        plt.close(fig)
        tp = summary["throughput"]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        stages = list(summary["stage_share"])
        bottom = [0.0] * len(tp)
        for stage in stages:
            per_scene = [r[stage] / max(r["scenes"], 1) for r in tp]
            ax.bar(range(len(tp)), per_scene, bottom=bottom, label=stage[:-2])
            bottom = [b + v for b, v in zip(bottom, per_scene, strict=True)]
        ax.set_xlabel("chunk")
        ax.set_ylabel("seconds per scene")
        ax.set_title(f"{summary['scenes_per_s']:.2f} scenes/s overall")
        ax.legend()
        atomic_write_bytes(folder / "throughput.png", _png(fig))
        plt.close(fig)
    return summary
