"""Every planner out of the box: `plan --planner templates`, `plan --library`,
`templates plan` and `industrial` with the packaged data (no other step)."""

import json

import jax
import numpy as np
import pytest

from jaxgrasp import io
from jaxgrasp.cli import main
from jaxgrasp.commands.evaluate import read_grasps
from jaxgrasp.data import template_library_path

VALVE = "configs/objects/valve_housing.yaml"


@pytest.fixture(scope="module")
def depth_files(tmp_path_factory):
    """depth.npy + intrinsics.json of one box on the table, 160x120 (MuJoCo C ray casting)."""
    from jaxgrasp.compose.demos import render_depth
    from jaxgrasp.scene.sampler import sample_scene

    scene = sample_scene(jax.random.key(3), layout="single", families=["box"])
    batch = render_depth(scene)
    assert batch.depth.shape == (120, 160)
    folder = tmp_path_factory.mktemp("depth")
    io.write_depth(folder / "depth.npy", np.asarray(batch.depth))
    io.write_intrinsics(folder / "intrinsics.json", batch.camera)
    return folder / "depth.npy", folder / "intrinsics.json"


def _plan(depth_files, out, *extra):
    depth, intrinsics = depth_files
    return main(["plan", "--depth", str(depth), "--intrinsics", str(intrinsics), "--planner",
                 "templates", "--num-grasps", "4", "--out", str(out), *extra])


def test_plan_templates_uses_the_packaged_library(depth_files, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("JAXGRASP_TEMPLATE_LIBRARY", raising=False)
    assert _plan(depth_files, tmp_path / "default") == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["planner"] == "templates" and summary["status"] == "OK"
    assert summary["valid_grasps"] >= 1
    doc = json.loads((tmp_path / "default" / "grasps.json").read_text())
    assert doc["format"] == io.GRASPS_FORMAT and doc["version"] == io.GRASPS_VERSION
    assert doc["gripper"]["name"] == "pr2" and doc["num_grasps"] == 4
    # --library with the same file gives the same grasps; another gripper's library is
    # refused (so the flag is really used).
    assert _plan(depth_files, tmp_path / "explicit", "--library",
                 str(template_library_path("pr2"))) == 0
    capsys.readouterr()
    again = json.loads((tmp_path / "explicit" / "grasps.json").read_text())
    assert again["grasps"] == doc["grasps"]
    assert _plan(depth_files, tmp_path / "x", "--library",
                 str(template_library_path("barrett"))) == 2
    assert "library: built for" in capsys.readouterr().err  # the barrett library's width
    assert _plan(depth_files, tmp_path / "x", "--library", str(tmp_path / "none.npz")) == 2
    assert "no such file" in capsys.readouterr().err
    depth, intrinsics = depth_files
    assert main(["plan", "--depth", str(depth), "--intrinsics", str(intrinsics),
                 "--planner", "pca", "--library", "x.npz"]) == 2
    assert "--library" in capsys.readouterr().err


def test_plan_templates_barrett_default_and_no_default_for_vacuum(depth_files, tmp_path,
                                                                   capsys, monkeypatch):
    monkeypatch.delenv("JAXGRASP_TEMPLATE_LIBRARY", raising=False)
    assert _plan(depth_files, tmp_path / "b", "--gripper", "barrett") == 0
    capsys.readouterr()
    doc = json.loads((tmp_path / "b" / "grasps.json").read_text())
    assert doc["gripper"]["name"] == "barrett"
    assert _plan(depth_files, tmp_path / "v", "--gripper", "vacuum") == 2
    err = capsys.readouterr().err
    # a vacuum cup is not a hand the template planner plans for (checked before any library)
    assert "gripper:" in err and "vacuum" in err and "parallel_jaw, three_finger" in err


def test_templates_plan_prints_only_json_and_writes_grasps_json(depth_files, tmp_path, capsys):
    depth, intrinsics = depth_files
    code = main(["templates", "plan", "--depth", str(depth), "--intrinsics", str(intrinsics),
                 "--num-grasps", "4", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads(out)  # the whole of stdout is one JSON document
    assert summary["library"] == str(template_library_path("pr2"))
    doc = json.loads((tmp_path / "grasps.json").read_text())
    assert doc["format"] == io.GRASPS_FORMAT and doc["metadata"]["planner"] == "templates"
    valid = [g["valid"] for g in doc["grasps"]]
    assert sum(valid) == summary["valid_grasps"] == len(summary["grasps"])
    names = [e for e in doc["metadata"]["entries"] if e is not None]
    assert len(names) == sum(valid) and all(n.count(":") == 2 for n in names)
    grasps = read_grasps(tmp_path / "grasps.json")  # what `jaxgrasp evaluate` reads
    assert grasps.position.shape == (4, 3)
    assert main(["templates", "info"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["num_entries"] == 15 and info["gripper"] == "pr2"


def test_industrial_prints_poses_and_writes_grasps_json(tmp_path, capsys):
    assert main(["industrial", "--object", VALVE, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert "packaged" in lines[0] and "position_mm" in lines[1]
    rows = [ln.split() for ln in lines[2:] if ln.split()[0].isdigit()]
    assert len(rows) > 10 and rows[0][0] == "1"
    files = sorted(p.name for p in tmp_path.glob("grasps_*.json"))
    assert "grasps_two_jaw.json" in files and "grasps_vacuum.json" in files
    assert "grasps_magnetic.json" in files
    total = 0
    for name in files:
        doc = json.loads((tmp_path / name).read_text())
        meta = doc["metadata"]
        assert doc["format"] == io.GRASPS_FORMAT and meta["planner"] == "industrial"
        assert meta["object"] == "valve_housing" and doc["gripper"]["name"] in (
            "pr2", "expandable", "vacuum", "magnetic", "barrett")
        assert [g["valid"] for g in doc["grasps"]] == [r["executable"] for r in meta["ranked"]]
        grasps = read_grasps(tmp_path / name)
        quat = np.asarray(grasps.quaternion)
        np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)
        assert np.all(np.isfinite(np.asarray(grasps.position)))
        total += len(doc["grasps"])
    assert total == len(rows)
    assert f"wrote {tmp_path / 'grasps_two_jaw.json'}" in out
