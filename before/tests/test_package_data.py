"""Package data (jaxgrasp/data): default template libraries, industrial networks, the build."""

import hashlib
import json

import numpy as np
import pytest

from jaxgrasp import data
from jaxgrasp.grippers import barrett_hand, pr2_gripper, vacuum_cup
from jaxgrasp.planners import templates as tp
from jaxgrasp.planners.industrial import rbf
from jaxgrasp.planners.templates import library as tl


def test_default_libraries_load_for_pr2_and_barrett(monkeypatch):
    monkeypatch.delenv("JAXGRASP_TEMPLATE_LIBRARY", raising=False)
    for gripper, entries in ((pr2_gripper(), 15), (barrett_hand(), 6)):
        path = tp.default_library_path(gripper)
        assert path == data.template_library_path(gripper.name)
        assert path.parent == data.DATA_DIR / "templates"
        header = json.loads(str(np.load(path)["header"]))
        assert header["format"] == tl.FORMAT_NAME and header["version"] == tl.FORMAT_VERSION
        lib = tl.load_library(path)
        t = lib.num_tiles ** 2
        assert lib.gripper == gripper.name and lib.num_entries == entries  # the paper's counts
        assert lib.heights.shape == lib.types.shape == lib.envelope.shape == (entries, t)
        assert lib.template_from_grasp.shape == (entries, 4, 4)
        assert lib.fingers.shape == (entries, 2) and len(lib.names) == entries
        assert abs(lib.template_width - gripper.template_width) < 1e-9
        assert np.all(np.isfinite(np.asarray(lib.template_from_grasp)))
        assert not np.any(np.asarray(lib.failure_valid))  # shipped without failures
        assert np.all(np.asarray(lib.types) >= 0)


def test_gripper_without_a_default_library_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("JAXGRASP_TEMPLATE_LIBRARY", raising=False)
    with pytest.raises(ValueError, match="gripper: no default template library for 'vacuum'.*"
                                         "pr2, barrett"):
        tp.default_library_path(vacuum_cup())


def test_networks_load_with_format_version_and_provenance():
    for name in data.NETWORK_CLASSES:
        path = data.networks_dir() / f"{name}.npz"
        params, gripper, meta = rbf.load_network(path)
        assert gripper == name
        header = json.loads(bytes(np.load(path)["header"]).decode())
        assert header["format_version"] == rbf.FORMAT_VERSION
        m = params.centres.shape[0]
        assert params.centres.shape == (m, 12) and params.weights.shape == (m, 5)
        assert 0 < int(np.sum(np.asarray(params.active))) == meta["table5"]["neurons"]
        assert meta["small"] is False and meta["seed"] == 0
        assert "simulator" in meta["labels"] and "Issue 14" in meta["labels_note"]
        assert np.all(np.isfinite(np.asarray(params.weights)))


def test_manifest_matches_the_files_and_they_are_small():
    manifest = json.loads((data.DATA_DIR / data.MANIFEST).read_text())
    assert manifest["format"] == "jaxgrasp.package_data" and manifest["format_version"] == 1
    assert set(manifest["files"]) == {f"templates/{g}.npz" for g in data.TEMPLATE_GRIPPERS} | {
        f"industrial/{c}.npz" for c in data.NETWORK_CLASSES}
    total = 0
    for rel, entry in manifest["files"].items():
        raw = (data.DATA_DIR / rel).read_bytes()
        assert hashlib.sha256(raw).hexdigest() == entry["sha256"], rel
        assert len(raw) == entry["bytes"]
        total += len(raw)
    assert total < 3 * 2**20


def test_small_build_is_deterministic(tmp_path):
    from jaxgrasp.data.build import build

    lines = []
    first = build(out=tmp_path / "a", seed=1, small=True, workers=1, log=lines.append)
    second = build(out=tmp_path / "b", seed=1, small=True, workers=1, log=lines.append)
    assert first == second
    for rel in [*first["files"], data.MANIFEST]:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    lib = tl.load_library(tmp_path / "a" / "templates" / "pr2.npz")
    assert lib.num_entries == 1 and lib.names[0].startswith("box:")
    params, gripper, meta = rbf.load_network(tmp_path / "a" / "industrial" / "vacuum.npz")
    assert gripper == "vacuum" and meta["small"] is True
    assert any("templates/pr2" in line for line in lines)


def test_saves_do_not_depend_on_the_time(tmp_path, monkeypatch):
    import time

    lib = tl.load_library(data.template_library_path("barrett"))
    a = tl.save_library(lib, tmp_path / "a.npz").read_bytes()
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 86400.0)
    b = tl.save_library(lib, tmp_path / "b.npz").read_bytes()
    assert a == b
    params, gripper, meta = rbf.load_network(data.networks_dir() / "magnetic.npz")
    x = rbf.save_network(tmp_path / "x.npz", params, gripper=gripper, metadata=meta)
    assert x.read_bytes() == (data.networks_dir() / "magnetic.npz").read_bytes()
