"""jaxgrasp.compose.report: the failure table and the contact sheet."""

import jax.numpy as jnp
import numpy as np
import pytest
import reference_baselines as ref
from PIL import Image

from jaxgrasp.compose import report
from jaxgrasp.geometry import grasp_frame, matrix_to_quat
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.types import Camera, Failure, Grasps

F = Failure


def _records():
    return [
        {"object": "mug", "failure": F.NONE, "failure_paper": F.NONE},
        {"object": "mug", "failure": F.SLIP, "failure_paper": F.NONE},
        {"object": "mug", "failure": int(F.DROPPED), "failure_paper": int(F.DROPPED)},
        {"object": "bowl", "failure": "premature_contact", "failure_paper": "none"},
        {"object": "bowl", "failure": None, "failure_paper": None},  # planner found nothing
    ]


def _cells(table: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")]
            for line in table.strip().splitlines() if line.startswith("|")]


def test_failure_counts_by_hand():
    counts = report.failure_counts(_records(), row_key="object")
    assert list(counts) == ["mug", "bowl"]
    assert counts["mug"]["paper"]["success"] == 2 and counts["mug"]["paper"]["dropped"] == 1
    assert counts["mug"]["strict"]["success"] == 1 and counts["mug"]["strict"]["slip"] == 1
    assert counts["mug"]["strict"]["dropped"] == 1
    assert counts["bowl"]["paper"]["success"] == 1 and counts["bowl"]["paper"]["no grasp"] == 1
    assert counts["bowl"]["strict"]["premature contact"] == 1
    assert counts["bowl"]["strict"]["success"] == 0
    for c in counts.values():  # every trial counted once under each rule
        assert sum(c["paper"].values()) == sum(c["strict"].values())


def test_failure_table_columns_and_totals():
    table = report.failure_table(_records(), row_key="object", title="demo")
    assert table.startswith("**demo**")
    cells = _cells(table)
    head, body = cells[0], cells[2:]
    assert head[:3] == ["object", "trials", "paper: ok"]
    # the papers' columns come before the strict ones, empty classes dropped
    assert head.index("strict: ok") > head.index("paper: dropped")
    assert "paper: sim unstable" not in head and "strict: infeasible" not in head
    assert {"strict: slip", "strict: premature contact", "paper: no grasp"} <= set(head)
    rows = {r[0]: dict(zip(head, r)) for r in body}
    assert rows["mug"]["trials"] == "3" and rows["mug"]["paper: ok"] == "2 (67 %)"
    assert rows["mug"]["strict: ok"] == "1 (33 %)"
    assert rows["**total**"]["trials"] == "5"
    assert rows["**total**"]["paper: ok"] == "3 (60 %)"
    assert rows["**total**"]["strict: slip"] == "1"
    full = _cells(report.failure_table(_records(), row_key="object", drop_empty=False))[0]
    assert "paper: sim unstable" in full and "strict: infeasible" in full


def test_write_failure_table_is_versioned(tmp_path):
    path = report.write_failure_table(tmp_path / "t.md", _records(), row_key="object")
    text = path.read_text()
    assert report.FAILURE_TABLE_FORMAT in text.splitlines()[0]
    assert "| mug | 3 |" in text


@pytest.mark.parametrize("bad, match", [
    ([{"failure": 0, "failure_paper": 0}], "no 'object' field"),
    ([{"object": "a", "failure": 9, "failure_paper": 0}], "not a Failure code"),
    ([{"object": "a", "failure": "wobble", "failure_paper": 0}], "unknown failure name"),
    ([{"object": "a", "failure": 0, "failure_paper": None}], "both be codes or both None"),
    ([{"object": "a", "failure": 0, "failure_paper": int(F.DROPPED)}], "strict success"),
    ([{"object": "a", "failure": int(F.SLIP), "failure_paper": int(F.SLIP)}],
     "not a class of the papers' rule"),
    ([], "no trial records"),
])
def test_failure_table_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        report.failure_table(bad, row_key="object")


def test_failure_table_bad_row_key():
    with pytest.raises(ValueError, match="row_key"):
        report.failure_table(_records(), row_key="")


H, W, FOCAL = 60, 80, 70.0


def _tile(failure, failure_paper, *, valid=True, title="t"):
    pose = ref.look_down_pose(0.5)
    cam = Camera.create(fx=FOCAL, fy=FOCAL, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W,
                        world_from_camera=pose)
    depth, _ = ref.render_boxes(pose, FOCAL, FOCAL, (W - 1) / 2, (H - 1) / 2, H, W,
                                [((0.0, 0.0, 0.03), (0.05, 0.025, 0.03))])
    rot = grasp_frame(jnp.array([0.0, 0.0, -1.0]), jnp.array([0.0, 1.0, 0.0]))
    grasps = Grasps(position=jnp.array([[0.0, 0.0, 0.04]]),
                    quaternion=matrix_to_quat(rot)[None], width=jnp.array([0.05]),
                    score=jnp.array([1.0]), valid=jnp.array([valid]))
    return report.Tile(depth=depth, camera=cam, grasps=grasps, gripper=pr2_gripper(),
                       failure=failure, failure_paper=failure_paper, title=title)


def _has(img, rgb):
    return bool(np.all(img == np.array(rgb, np.uint8), -1).any())


@pytest.mark.parametrize("strict, paper, colour", [
    (F.NONE, F.NONE, report.SUCCESS_RGB),
    (F.SLIP, F.NONE, report.PAPER_ONLY_RGB),
    (F.DROPPED, F.DROPPED, report.FAILURE_RGB),
])
def test_tile_is_coloured_by_outcome(strict, paper, colour):
    img = report.render_tile(_tile(int(strict), int(paper)), size=120, crop=1.0)
    assert img.shape == (160, 120, 3)
    np.testing.assert_array_equal(img[1, 60], colour)  # the frame
    inner = img[6:114, 6:114]  # inside the frame, above the caption
    assert _has(inner, colour)  # the pads are drawn in the outcome colour
    for other in {report.SUCCESS_RGB, report.PAPER_ONLY_RGB, report.FAILURE_RGB} - {colour}:
        assert not _has(inner, other)


def test_tile_without_grasp_draws_nothing():
    img = report.render_tile(_tile(None, None, valid=False), size=120, crop=1.0)
    inner = img[6:114, 6:114]
    for colour in (report.SUCCESS_RGB, report.PAPER_ONLY_RGB, report.FAILURE_RGB):
        assert not _has(inner, colour)
    np.testing.assert_array_equal(img[1, 60], report.NOT_SIMULATED_RGB)


def test_contact_sheet_grid_and_format(tmp_path):
    tiles = [_tile(0, 0), _tile(int(F.SLIP), 0), _tile(int(F.DROPPED), int(F.DROPPED)),
             _tile(None, None, valid=False)]
    path = tmp_path / "sheet.png"
    out = report.write_contact_sheet(path, tiles, columns=3, tile_size=64, title="x")
    with Image.open(path) as im:
        assert im.text["format"] == report.CONTACT_SHEET_FORMAT
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), out)
    gap, head, th, tw = 4, 48, 64 + 40, 64
    assert out.shape == (head + 2 * (th + gap), 3 * (tw + gap) + gap, 3)
    # the first tile's frame is sky blue, the third's vermillion, the fourth's white
    np.testing.assert_array_equal(out[head + 1, gap + 30], report.SUCCESS_RGB)
    np.testing.assert_array_equal(out[head + 1, gap + 2 * (tw + gap) + 30], report.FAILURE_RGB)
    np.testing.assert_array_equal(out[head + th + gap + 1, gap + 30], report.NOT_SIMULATED_RGB)


@pytest.mark.parametrize("kwargs, match", [
    ({"columns": 0}, "columns"), ({"tile_size": 8}, "tile_size"), ({"crop": 0.0}, "crop"),
])
def test_contact_sheet_bad_input(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        report.write_contact_sheet(tmp_path / "s.png", [_tile(0, 0)], **kwargs)
    with pytest.raises(ValueError, match="at least one"):
        report.write_contact_sheet(tmp_path / "s.png", [])
    with pytest.raises(TypeError, match=r"tiles\[0\]"):
        report.write_contact_sheet(tmp_path / "s.png", ["not a tile"])
