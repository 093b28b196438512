"""Per-trial logs (JSON, atomic, versioned), the tables beside the paper's, the contact sheet."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxgrasp.checkout.items import PAPER_NAMES
from jaxgrasp.checkout.pipeline import SceneResult

__all__ = ["LOG_FORMAT_VERSION", "PAPER_TABLE_II", "PAPER_TABLE_III", "contact_sheet",
           "trial_record", "write_contact_sheet", "write_log"]

LOG_FORMAT_VERSION = 1

PAPER_TABLE_II = {  # item: (grasping, barcode identified, overall), out of 5
    "band_aid": ("5/5", "5/5", "5/5"), "hydrocortisone": ("5/5", "5/5", "5/5"),
    "glue": ("5/5", "5/5", "5/5"), "cotton_rounds": ("4/5", "4/4", "4/5"),
    "deodorant": ("5/5", "5/5", "5/5"), "soap": ("5/5", "5/5", "5/5"),
    "duct_tape": ("5/5", "5/5", "5/5"), "apricot_scrub": ("5/5", "5/5", "5/5"),
    "soda_bottle": ("5/5", "5/5", "5/5"), "tums": ("5/5", "5/5", "5/5"),
}
PAPER_TABLE_III = [("cluttered", "4/4"), ("cluttered", "4/4"), ("cluttered", "4/4"),
                   ("cluttered", "4/5"), ("cluttered", "4/4"), ("very_cluttered", "6/6"),
                   ("very_cluttered", "5/5"), ("very_cluttered", "4/5"),
                   ("very_cluttered", "5/6"), ("very_cluttered", "6/7")]


def trial_record(result: SceneResult) -> dict:
    """The JSON-ready record of one trial: every machine run's states, regrasps, decoded
    codes, the time per stage."""
    runs = []
    for r in result.runs:
        runs.append(dict(
            states=[s.value for s in r.run.visited], events=[e.value for e in r.run.events],
            final=r.run.final.value if r.run.final else None, reason=r.run.reason,
            attempts=r.run.attempts, regrasps=r.run.regrasps,
            regrasps_label_hidden_by_gripper=r.hidden_regrasps,
            two_items_lifted=r.two_lifted, repeated_grasps_skipped=r.repeats_skipped,
            covering_grasps_skipped=r.covering_skipped,
            views_rendered=r.views_rendered, held=r.held,
            decoded=r.decoded, bagged=r.bagged, unconfirmed_reads=r.unconfirmed,
            seconds_per_state={k: round(v, 4) for k, v in r.run.seconds.items()},
            decoded_views=[dict(roll_deg=v.roll_deg, pitch_deg=v.pitch_deg,
                                detections=[dict(text=d.text, decoder=d.decoder,
                                                 rotation_deg=d.rotation)
                                            for d in v.detections]) for v in r.views],
        ))
    return dict(scene=result.scene, items=result.items, codes=result.codes,
                success=result.success, successes=sum(result.success.values()),
                num_items=len(result.items), wrong_codes=result.wrong_codes,
                seconds={k: round(v, 4) for k, v in result.seconds.items()},
                simulated_seconds=round(result.sim_seconds, 3),
                simulator_resets=result.resets, off_table=result.off_table, runs=runs)


def write_log(path: str | Path, records: list[dict], *, meta: dict) -> Path:
    """Writes the trial records to ``path`` (JSON, atomic, ``format_version``)."""
    from jaxgrasp.io import atomic_write_text

    doc = dict(format_version=LOG_FORMAT_VERSION, kind="jaxgrasp.checkout.trials", **meta,
               trials=records)
    return atomic_write_text(path, json.dumps(doc, indent=1))


def contact_sheet(results: list[SceneResult], *, columns: int = 6,
                  max_views: int = 60) -> np.ndarray | None:
    """A grid of the decoded views' thumbnails, each captioned (item code, decoder, wrist
    pose); None when nothing was decoded. RGB uint8."""
    import cv2

    tiles = []
    for res in results:
        for r in res.runs:
            for v in r.views:
                if not v.detections:
                    continue
                tile = np.ascontiguousarray(v.thumbnail)
                d = v.detections[0]
                caption = f"{res.scene} {d.text} {d.decoder} r{v.roll_deg:.0f} p{v.pitch_deg:.0f}"
                cv2.putText(tile, caption, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                            (255, 255, 0), 1, cv2.LINE_AA)
                tiles.append(tile)
    tiles = tiles[:max_views]
    if not tiles:
        return None
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    rows = (len(tiles) + columns - 1) // columns
    sheet = np.zeros((rows * h, min(columns, len(tiles)) * w, 3), np.uint8)
    for k, t in enumerate(tiles):
        y, x = divmod(k, columns)
        sheet[y * h:y * h + t.shape[0], x * w:x * w + t.shape[1]] = t
    return sheet


def write_contact_sheet(path: str | Path, results: list[SceneResult]) -> Path | None:
    """Writes :func:`contact_sheet` as a PNG (atomic); None when nothing was decoded."""
    import cv2

    from jaxgrasp.io import atomic_write_bytes

    sheet = contact_sheet(results)
    if sheet is None:
        return None
    ok, buf = cv2.imencode(".png", sheet[:, :, ::-1])
    if not ok:
        raise RuntimeError("PNG encoding of the contact sheet failed")
    return atomic_write_bytes(path, buf.tobytes())


def paper_name(item: str) -> str:
    """The item's row name in Table II."""
    return PAPER_NAMES.get(item, item)
