"""What every reproduction reports beside its headline numbers: a failure table and a contact
sheet.

- :func:`failure_table`: per-trial records (one dict per simulated trial, holding the
  :class:`~jaxgrasp.types.Outcomes`' ``failure`` (strict rule) and ``failure_paper`` (papers'
  rule) codes, :class:`~jaxgrasp.types.Failure`) counted into a markdown table, one row per
  value of ``row_key`` (an object family, say) and, under each rule, the successes and one
  column per failure class. Trials where the planner returned nothing have no Outcomes: they
  are counted in a ``no grasp`` column (a record whose codes are None), so that the table
  adds up to the trials run.
- :func:`write_contact_sheet`: a PNG grid with one tile per trial, the chosen grasp drawn over
  the scene's depth map (:func:`jaxgrasp.viz.shade_depth`, :func:`jaxgrasp.viz.project_points`
  and its colours), coloured by outcome: sky blue a success under both rules, orange a success
  under the papers' rule only, vermillion a failure under both, white not simulated. Each tile
  is captioned with its title and both rules' outcome. Written atomically
  (:func:`jaxgrasp.io.atomic_write_bytes`) with the format name and version in a PNG text
  chunk.

Host-side NumPy/OpenCV/Pillow only; nothing here is traced.
"""

from __future__ import annotations

import io as _bytes_io
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.io import atomic_write_bytes, atomic_write_text
from jaxgrasp.types import Camera, Failure, Grasps
from jaxgrasp.viz import (
    FAILURE_RGB,
    NOT_SIMULATED,
    NOT_SIMULATED_RGB,
    PALETTE_RGB,
    SUCCESS_RGB,
    project_points,
    shade_depth,
)

__all__ = [
    "CONTACT_SHEET_FORMAT", "FAILURE_TABLE_FORMAT", "PAPER_ONLY_RGB", "PAPER_CLASSES",
    "STRICT_CLASSES", "Tile", "failure_counts", "failure_table", "render_tile",
    "write_contact_sheet", "write_failure_table",
]

FAILURE_TABLE_FORMAT = "jaxgrasp.failure_table/1"
CONTACT_SHEET_FORMAT = "jaxgrasp.contact_sheet/1"

STRICT_CLASSES: tuple[Failure, ...] = tuple(f for f in Failure if f != Failure.NONE)
"""Failure classes the strict rule can give (``Outcomes.failure``)."""
PAPER_CLASSES: tuple[Failure, ...] = (Failure.INFEASIBLE, Failure.NO_CONTACT, Failure.DROPPED,
                                      Failure.SIM_UNSTABLE)
"""Failure classes the papers' rule can give (``Outcomes.failure_paper``)."""
PAPER_ONLY_RGB: tuple[int, int, int] = PALETTE_RGB[0]  # orange
"""Tile colour of a grasp that succeeded under the papers' rule but not the strict one."""

_NO_GRASP = "no grasp"


def _class_name(code: Failure) -> str:
    return code.name.lower().replace("_", " ")


def _code(record: Mapping, field: str, index: int) -> int | None:
    """The record's Failure code for ``field`` (None: no simulation), checked."""
    value = record.get(field)
    if value is None:
        return None
    if isinstance(value, Failure):
        return int(value)
    if isinstance(value, str):
        try:
            return int(Failure[value.upper().replace(" ", "_")])
        except KeyError:
            raise ValueError(f"rows[{index}][{field!r}]: unknown failure name {value!r}") \
                from None
    try:
        code = int(np.asarray(value).reshape(()))
    except (TypeError, ValueError):
        raise ValueError(f"rows[{index}][{field!r}] must be a Failure code, name or None, got "
                         f"{value!r}") from None
    if code not in {int(f) for f in Failure}:
        raise ValueError(f"rows[{index}][{field!r}]: {code} is not a Failure code")
    return code


def failure_counts(rows: Iterable[Mapping], *, row_key: str, strict_field: str = "failure",
                   paper_field: str = "failure_paper") -> dict[str, dict[str, dict[str, int]]]:
    """Counts per ``row_key`` value: ``{"paper": {...}, "strict": {...}}`` of class counts.

    Args:
      rows: one mapping per trial, holding ``row_key`` and the two Failure codes (int, a
        :class:`Failure`, its name, or None where the trial was not simulated because the
        planner found no grasp).
      row_key: the field that names a table row (``"object"``, ``"family"``...).
      strict_field, paper_field: the fields of the strict and papers' codes.
    Returns:
      ``{row value: {"paper": counts, "strict": counts}}`` in first-seen order, each counts a
      dict from ``"success"``, ``"no grasp"`` and the failure class names to ints (all keys
      present).
    """
    if not isinstance(row_key, str) or not row_key:
        raise ValueError(f"row_key must be a non-empty field name, got {row_key!r}")
    out: dict[str, dict[str, dict[str, int]]] = {}
    for i, record in enumerate(rows):
        if not isinstance(record, Mapping):
            raise TypeError(f"rows[{i}] must be a mapping, got {type(record).__name__}")
        if row_key not in record:
            raise ValueError(f"rows[{i}] has no {row_key!r} field (row_key); fields: "
                             f"{sorted(record)}")
        name = str(record[row_key])
        strict, paper = _code(record, strict_field, i), _code(record, paper_field, i)
        if (strict is None) != (paper is None):
            raise ValueError(f"rows[{i}]: {strict_field!r} and {paper_field!r} must both be "
                             f"codes or both None, got {strict!r} and {paper!r}")
        if strict is not None and (strict == Failure.NONE) and paper != Failure.NONE:
            raise ValueError(f"rows[{i}]: a strict success must be a paper success, got "
                             f"{paper_field}={Failure(paper).name}")
        if paper is not None and paper not in {int(Failure.NONE), *map(int, PAPER_CLASSES)}:
            raise ValueError(f"rows[{i}][{paper_field!r}]: {Failure(paper).name} is not a "
                             f"class of the papers' rule")
        entry = out.setdefault(name, {
            "paper": {"success": 0, _NO_GRASP: 0, **{_class_name(c): 0 for c in PAPER_CLASSES}},
            "strict": {"success": 0, _NO_GRASP: 0,
                       **{_class_name(c): 0 for c in STRICT_CLASSES}},
        })
        for rule, code in (("paper", paper), ("strict", strict)):
            key = (_NO_GRASP if code is None else "success" if code == Failure.NONE
                   else _class_name(Failure(code)))
            entry[rule][key] += 1
    return out



def failure_table(rows: Iterable[Mapping], *, row_key: str, strict_field: str = "failure",
                  paper_field: str = "failure_paper", title: str | None = None,
                  drop_empty: bool = True) -> str:
    """A markdown table: one row per ``row_key`` value, and under each rule (papers' first,
    strict beside it) the trials, successes (count and %) and one column per failure class.

    Args:
      rows: per-trial records (see :func:`failure_counts`).
      row_key: the field naming a table row.
      strict_field, paper_field: fields of ``Outcomes.failure`` and ``Outcomes.failure_paper``.
      title: an optional heading line above the table.
      drop_empty: leave out failure-class columns that are zero in every row (the success
        columns always stay).
    Returns:
      The markdown text (ends with a newline), a ``total`` row last.
    """
    counts = failure_counts(rows, row_key=row_key, strict_field=strict_field,
                            paper_field=paper_field)
    if not counts:
        raise ValueError("rows: no trial records to tabulate")
    total = {rule: {k: sum(c[rule][k] for c in counts.values())
                    for k in next(iter(counts.values()))[rule]}
             for rule in ("paper", "strict")}
    columns: list[tuple[str, str]] = []
    for rule in ("paper", "strict"):
        for k in total[rule]:
            if k == "success" or not drop_empty or total[rule][k] > 0:
                columns.append((rule, k))
    head = [row_key, "trials"]
    for rule, k in columns:
        head.append(f"{rule}: {'ok' if k == 'success' else k}")
    lines = []
    if title:
        lines += [f"**{title}**", ""]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("| " + " | ".join(["---"] + ["---:"] * (len(head) - 1)) + " |")
    for name, c in [*counts.items(), ("total", total)]:
        n = sum(c["paper"].values())
        cells = [f"**{name}**" if name == "total" else name, str(n)]
        for rule, k in columns:
            v = c[rule][k]
            cells.append(f"{v} ({100 * v / max(n, 1):.0f} %)" if k == "success" else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_failure_table(path: str | os.PathLike, rows: Iterable[Mapping], *, row_key: str,
                        **kwargs: Any) -> Path:
    """Writes :func:`failure_table` as markdown, atomically, its format on the first line
    (an HTML comment, invisible when rendered)."""
    text = failure_table(rows, row_key=row_key, **kwargs)
    return atomic_write_text(path, f"<!-- format: {FAILURE_TABLE_FORMAT} -->\n\n{text}")


@dataclass(frozen=True)
class Tile:
    """One trial of a contact sheet.

    Attributes:
      depth: ``[H, W]`` metres, the depth map the planner saw (0/NaN = no reading).
      camera: its un-batched camera (grasps are in its world frame).
      grasps: the planner's un-batched ``Grasps`` ``[K]``; None when it returned nothing.
      gripper: the gripper (pad sizes of the drawn fingers).
      failure, failure_paper: the simulated grasp's strict and papers' Failure codes, None
        (or :data:`jaxgrasp.viz.NOT_SIMULATED`) when not simulated.
      chosen: index into ``grasps`` of the simulated grasp (default: the best valid one).
      title: caption (object, trial...).
    """

    depth: Any
    camera: Camera
    grasps: Grasps | None
    gripper: GripperSpec
    failure: int | None = None
    failure_paper: int | None = None
    chosen: int | None = None
    title: str = ""


def _outcome_text(code: int | None) -> str:
    if code is None or code == NOT_SIMULATED:
        return "not simulated"
    return "ok" if code == Failure.NONE else _class_name(Failure(int(code)))


def _tile_colour(strict: int | None, paper: int | None) -> tuple[int, int, int]:
    if strict is None or strict == NOT_SIMULATED:
        return NOT_SIMULATED_RGB
    if strict == Failure.NONE:
        return SUCCESS_RGB
    if paper == Failure.NONE:
        return PAPER_ONLY_RGB
    return FAILURE_RGB


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, np.float64) / max(float(np.linalg.norm(q)), 1e-12)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _chosen_index(tile: Tile, index: int) -> int | None:
    """Index of the grasp to draw (None: nothing drawable)."""
    if tile.grasps is None:
        return None
    valid = np.asarray(tile.grasps.valid, bool)
    if valid.ndim != 1:
        raise ValueError(f"tiles[{index}].grasps must be un-batched ([K]), got valid shape "
                         f"{valid.shape}")
    if tile.chosen is not None:
        if not 0 <= int(tile.chosen) < valid.shape[0]:
            raise ValueError(f"tiles[{index}].chosen = {tile.chosen} is outside [0, "
                             f"{valid.shape[0]})")
        return int(tile.chosen)
    score = np.where(valid, np.asarray(tile.grasps.score, np.float64), -np.inf)
    return int(np.argmax(score)) if valid.any() else None


def render_tile(tile: Tile, *, size: int = 240, crop: float = 0.5, index: int = 0
                ) -> np.ndarray:
    """RGB uint8 ``[size + caption, size, 3]`` of one trial: the depth map cropped to a
    square ``crop`` times its short side around the chosen grasp (the image centre when none),
    scaled to ``size``, the grasp's pads, closing line and centre drawn in its outcome colour
    (black outlines), and a two-line caption (title; both rules' outcome)."""
    import cv2
    from PIL import Image, ImageDraw, ImageFont

    if not isinstance(tile, Tile):
        raise TypeError(f"tiles[{index}] must be a Tile, got {type(tile).__name__}")
    if not isinstance(tile.camera, Camera) or np.shape(tile.camera.fx) != ():
        raise ValueError(f"tiles[{index}].camera must be an un-batched Camera")
    depth = np.asarray(tile.depth, np.float64)
    if depth.shape != (tile.camera.height, tile.camera.width):
        raise ValueError(f"tiles[{index}].depth: shape {depth.shape} does not match its camera "
                         f"({tile.camera.height}, {tile.camera.width})")
    img = shade_depth(depth)
    h, w = depth.shape
    i = _chosen_index(tile, index)
    pts = None
    if i is not None:
        g = tile.grasps
        pos = np.asarray(g.position, np.float64).reshape(-1, 3)[i]
        quat = np.asarray(g.quaternion, np.float64).reshape(-1, 4)[i]
        width = float(np.asarray(g.width, np.float64).reshape(-1)[i])
        if np.all(np.isfinite(pos)) and np.all(np.isfinite(quat)) and np.isfinite(width) \
                and np.linalg.norm(quat) > 1e-9:
            rot = _quat_matrix(quat)
            x, y, z = rot[:, 0], rot[:, 1], rot[:, 2]
            t, pw = tile.gripper.finger_thickness, tile.gripper.pad_width
            pads = [pos + s * (width / 2 + t / 2) * x + a * (t / 2) * x + b * (pw / 2) * y
                    for s in (-1.0, 1.0) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            pts3 = np.stack([*pads, pos - 0.5 * width * x, pos + 0.5 * width * x,
                             pos - 0.03 * z, pos])
            uv, front = project_points(pts3, tile.camera)
            pts = uv if front.all() else None
    side = max(8, int(round(crop * min(h, w))))
    centre = pts[-1] if pts is not None else np.array([(w - 1) / 2, (h - 1) / 2])
    u0 = int(np.clip(round(centre[0] - side / 2), 0, max(w - side, 0)))
    v0 = int(np.clip(round(centre[1] - side / 2), 0, max(h - side, 0)))
    sub = img[v0:v0 + side, u0:u0 + side]
    scale_u, scale_v = size / sub.shape[1], size / sub.shape[0]
    out = np.ascontiguousarray(cv2.resize(sub, (size, size), interpolation=cv2.INTER_NEAREST))
    strict = None if tile.failure is None else int(tile.failure)
    paper = None if tile.failure_paper is None else int(tile.failure_paper)
    colour = _tile_colour(strict, paper)
    if pts is not None:
        def px(p):
            return (int(round((p[0] - u0 + 0.5) * scale_u - 0.5)),
                    int(round((p[1] - v0 + 0.5) * scale_v - 0.5)))
        quads = [np.array([px(p) for p in pts[j:j + 4]], np.int32) for j in (0, 4)]
        c1, c2, back, origin = (px(p) for p in pts[8:])
        for col, extra in (((0, 0, 0), 2), (colour, 0)):
            cv2.line(out, c1, c2, col, 2 + extra, cv2.LINE_AA)
            cv2.line(out, back, origin, col, 2 + extra, cv2.LINE_AA)
            for quad in quads:
                if extra:
                    cv2.polylines(out, [quad], True, col, 1 + extra, cv2.LINE_AA)
                else:
                    cv2.fillConvexPoly(out, quad, col, cv2.LINE_AA)
            cv2.circle(out, origin, 4, col, 2 + extra, cv2.LINE_AA)
    caption = 40
    canvas = np.full((size + caption, size, 3), 246, np.uint8)
    canvas[:size] = out
    cv2.rectangle(canvas, (0, 0), (size - 1, size + caption - 1), colour, 3)
    pil = Image.fromarray(canvas)
    draw = ImageDraw.Draw(pil)
    font = ImageFont.load_default(size=13)
    if i is None:
        second = "no grasp (planner)"
    else:
        second = f"paper {_outcome_text(paper)} | strict {_outcome_text(strict)}"
    draw.text((6, size + 3), tile.title[:40], fill=(0, 0, 0), font=font)
    draw.text((6, size + 20), second, fill=(0, 0, 0), font=font)
    return np.asarray(pil)


def write_contact_sheet(path: str | os.PathLike, tiles: Sequence, *, columns: int = 8,
                        tile_size: int = 240, crop: float = 0.5,
                        title: str | None = None) -> np.ndarray:
    """Writes a PNG grid of trials, one :class:`Tile` each (see :func:`render_tile`).

    Args:
      path: output ``.png`` (written atomically; the format name and version are in its
        ``format`` text chunk).
      tiles: the trials, laid out row by row.
      columns: tiles per row.
      tile_size: pixels per tile side (the caption adds 40 rows).
      crop: fraction of the depth map's short side shown around the chosen grasp.
      title: a header line (the key to the colours is always printed under it).
    Returns:
      The RGB image written, ``[rows, columns, 3]`` uint8.
    """
    from PIL import Image, ImageDraw, ImageFont
    from PIL.PngImagePlugin import PngInfo

    tiles = list(tiles)
    if not tiles:
        raise ValueError("tiles must hold at least one Tile")
    for name, value, lo in (("columns", columns, 1), ("tile_size", tile_size, 32)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise ValueError(f"{name} must be an int >= {lo}, got {value!r}")
    if not (isinstance(crop, (int, float)) and 0.0 < float(crop) <= 1.0):
        raise ValueError(f"crop must be in (0, 1], got {crop!r}")
    for k, tile in enumerate(tiles):
        if not isinstance(tile, Tile):
            raise TypeError(f"tiles[{k}] must be a Tile, got {type(tile).__name__}")
    images = [render_tile(t, size=tile_size, crop=float(crop), index=k)
              for k, t in enumerate(tiles)]
    cols = min(columns, len(images))
    rows = -(-len(images) // cols)
    th, tw = images[0].shape[:2]
    gap, head = 4, 48
    sheet = np.full((head + rows * (th + gap), cols * (tw + gap) + gap, 3), 255, np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        y, x = head + r * (th + gap), gap + c * (tw + gap)
        sheet[y:y + th, x:x + tw] = im
    pil = Image.fromarray(sheet)
    draw = ImageDraw.Draw(pil)
    font = ImageFont.load_default(size=14)
    draw.text((6, 4), title or f"{len(images)} trials", fill=(0, 0, 0), font=font)
    x = 6
    for colour, text in ((SUCCESS_RGB, "success, both rules"),
                         (PAPER_ONLY_RGB, "papers' rule only"),
                         (FAILURE_RGB, "failure, both rules"),
                         (NOT_SIMULATED_RGB, "not simulated")):
        draw.rectangle((x, 26, x + 14, 40), fill=colour, outline=(0, 0, 0))
        draw.text((x + 20, 25), text, fill=(0, 0, 0), font=font)
        x += 40 + int(draw.textlength(text, font=font))
    info = PngInfo()
    info.add_text("format", CONTACT_SHEET_FORMAT)
    buf = _bytes_io.BytesIO()
    pil.save(buf, format="PNG", pnginfo=info)
    atomic_write_bytes(path, buf.getvalue())
    return np.asarray(pil)
