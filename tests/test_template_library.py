"""Tests of the persistent template library (jaxgrasp.planners.templates.library)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import reference_templates as ref

from jaxgrasp.grippers import barrett_hand, pr2_gripper
from jaxgrasp.planners import templates as tp
from jaxgrasp.planners.templates import Heightmap
from jaxgrasp.planners.templates import library as tl

N = 6


def _library(num_entries=2, capacity=3):
    lib = tl.new_library(pr2_gripper(), num_tiles=N, failure_capacity=capacity)
    rng = np.random.default_rng(1)
    for k in range(num_entries):
        pose = np.eye(4)
        pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
        pose[2, 3] = 0.03 + 0.01 * k
        hm = Heightmap(rng.uniform(-0.02, 0.0, N * N), rng.integers(0, 4, N * N))
        lib = tl.add_entry(lib, hm, pose, [0.07 + 0.01 * k], name=f"entry{k}")
    return lib


def _assert_same(a: tl.TemplateLibrary, b: tl.TemplateLibrary):
    assert a.header() == b.header()
    for name in tl._ARRAYS:
        np.testing.assert_array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))


def test_save_load_round_trip(tmp_path):
    lib = _library()
    lib = tl.record_failure(lib, Heightmap(jnp.zeros(N * N), jnp.zeros(N * N, jnp.int32)), 1)
    path = tl.save_library(lib, tmp_path / "sub" / "lib.npz")
    back = tl.load_library(path)
    _assert_same(lib, back)
    assert back.names == ("entry0", "entry1")
    assert not list(path.parent.glob("*.tmp"))
    summary = tl.library_summary(back)
    assert summary["num_entries"] == 2 and summary["entries"][1]["failures"] == 1
    json.dumps(summary)


_SAVER = """
import sys
import numpy as np
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.planners.templates import Heightmap
lib = tl.new_library(pr2_gripper(), num_tiles=6)
lib = tl.add_entry(lib, Heightmap(np.zeros(36), np.zeros(36, int)), np.eye(4), [0.05],
                   name="new")
tl.save_library(lib, sys.argv[1])
"""


def test_kill_during_save_leaves_previous_library_intact(tmp_path):
    path = tmp_path / "lib.npz"
    old = _library()
    tl.save_library(old, path)
    env = dict(os.environ, JAXGRASP_TEST_SAVE_PAUSE="60", JAX_PLATFORMS="cpu")
    proc = subprocess.Popen([sys.executable, "-c", _SAVER, str(path)], env=env)
    try:
        deadline = time.time() + 60
        while not list(tmp_path.glob(".lib.npz.*.tmp")):
            assert proc.poll() is None, "saver exited before writing its temp file"
            assert time.time() < deadline, "saver never opened its temp file"
            time.sleep(0.05)
        tmp = list(tmp_path.glob(".lib.npz.*.tmp"))[0]
        while tmp.stat().st_size == 0 and time.time() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    _assert_same(old, tl.load_library(path))  # the previous file is intact


def test_corrupt_truncated_and_foreign_files_raise_clear_errors(tmp_path):
    lib = _library()
    good = tl.save_library(lib, tmp_path / "good.npz")
    data = Path(good).read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        tl.load_library(tmp_path / "trunc.npz")
    (tmp_path / "noise.npz").write_bytes(b"\x00garbage" * 50)
    with pytest.raises(ValueError, match="corrupt or truncated"):
        tl.load_library(tmp_path / "noise.npz")
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a jaxgrasp template library"):
        tl.load_library(tmp_path / "foreign.npz")
    header = lib.header()
    header["format"] = "something.else"
    arrays = {n: np.asarray(getattr(lib, n)) for n in tl._ARRAYS}
    np.savez(tmp_path / "other.npz", header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="format 'something.else'"):
        tl.load_library(tmp_path / "other.npz")
    header = lib.header()
    header["version"] = tl.FORMAT_VERSION + 1
    np.savez(tmp_path / "newer.npz", header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="format version"):
        tl.load_library(tmp_path / "newer.npz")
    with pytest.raises(FileNotFoundError):
        tl.load_library(tmp_path / "missing.npz")


def test_record_failure_updates_gamma_and_wraps_around():
    lib = _library(capacity=2)
    rng = np.random.default_rng(2)
    fails = [Heightmap(rng.uniform(-0.02, 0.0, N * N), rng.integers(0, 4, N * N))
             for _ in range(3)]
    assert np.all(np.isinf(np.asarray(lib.gamma)))
    lib1 = tl.record_failure(lib, fails[0], 0)
    env = np.asarray(lib.envelope[0])
    lh, lt = ref.apply_envelope(np.asarray(lib.heights[0]), np.asarray(lib.types[0]), env)
    fh, ft = ref.apply_envelope(np.asarray(fails[0].heights), np.asarray(fails[0].types), env)
    surface = int(tp.TileType.SURFACE)
    expected = ref.distance_b(lh, lt, fh, ft) if surface in lt and surface in ft else np.inf
    assert float(lib1.gamma[0]) == pytest.approx(expected, rel=1e-4)
    assert np.isinf(float(lib1.gamma[1]))
    lib3 = tl.record_failure(tl.record_failure(lib1, fails[1], 1), fails[2], 1)
    # Capacity 2: the third failure overwrote the first (entry 0 has none left).
    assert int(lib3.failure_count) == 3
    np.testing.assert_array_equal(np.asarray(lib3.failure_entry), [1, 1])
    assert np.isinf(float(lib3.gamma[0]))
    compact = tl.compact_failures(lib1)
    assert compact.failure_valid.shape == (1,) and bool(compact.failure_valid[0])
    with pytest.raises(ValueError, match="entry"):
        tl.record_failure(lib, fails[0], 5)


def test_add_demonstration_uses_the_facet_closest_to_the_palm():
    rng = np.random.default_rng(0)
    # A 6 x 6 x 4 cm box (points on its five visible faces) on the table z = 0.
    faces = []
    for _ in range(400):
        u, v = rng.uniform(-1, 1, 2)
        faces.append([0.03 * u, 0.03 * v, 0.04])
        faces.append([0.03 * u, -0.03, 0.02 + 0.02 * v])
    pts = np.array(faces)
    vp = np.array([0.0, -0.4, 0.5])
    lib = tl.new_library(barrett_hand())
    top = np.eye(4)
    top[:3, :3] = np.diag([1.0, -1.0, -1.0])
    top[:3, 3] = [0.0, 0.0, 0.03]
    side = np.eye(4)
    side[:3, :3] = np.stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]], 1)  # approach +y
    side[:3, 3] = [0.0, 0.0, 0.02]
    lib = tl.add_demonstration(lib, pts, vp, top, [0.1, 0.3], name="top")
    lib = tl.add_demonstration(lib, pts, vp, side, [0.1], name="side")
    assert lib.num_entries == 2 and lib.template_width == pytest.approx(0.25)
    # The grasp's approach (+z) expressed in each template frame points into the object.
    for k in range(2):
        approach = np.asarray(lib.template_from_grasp[k])[:3, 2]
        assert approach[2] < -0.95, approach
    np.testing.assert_allclose(np.asarray(lib.fingers[0]), [0.1, 0.3])
    types = np.asarray(lib.types[0])
    assert (types == int(tp.TileType.SURFACE)).sum() > 50
    with pytest.raises(ValueError, match="hand_pose"):
        tl.add_demonstration(lib, pts, vp, np.eye(3), [0.1])
    with pytest.raises(ValueError, match="points"):
        tl.add_demonstration(lib, pts[:2], vp, top, [0.1])


def test_point_triangle_distance_matches_a_dense_sampling():
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(40, 3, 3))
    # barycentric grid over each triangle (a plain reference: the nearest sampled point)
    g = np.linspace(0.0, 1.0, 121)
    u, v = np.meshgrid(g, g)
    keep = (u + v) <= 1.0
    u, v = u[keep], v[keep]
    for p in rng.normal(size=(6, 3)) * 1.5:
        got = tl._point_triangle_distance(p, tri)
        samples = (tri[:, None, 0] + u[None, :, None] * (tri[:, None, 1] - tri[:, None, 0])
                   + v[None, :, None] * (tri[:, None, 2] - tri[:, None, 0]))
        want = np.linalg.norm(samples - p, axis=-1).min(1)
        assert np.all(got <= want + 1e-9)  # exact minimum never above a sampled point
        np.testing.assert_allclose(got, want, atol=0.02)
    # a point straight above the triangle's interior: the plane distance
    flat = np.array([[[0.0, 0, 0], [1.0, 0, 0], [0.0, 1.0, 0]]])
    assert tl._point_triangle_distance(np.array([0.2, 0.2, 0.5]), flat)[0] == pytest.approx(0.5)
    assert tl._point_triangle_distance(np.array([2.0, 0.0, 0.0]), flat)[0] == pytest.approx(1.0)


def test_cli_templates_info(tmp_path, capsys):
    from jaxgrasp.cli import main

    path = tl.save_library(_library(), tmp_path / "lib.npz")
    assert main(["templates", "info", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == tl.FORMAT_NAME and info["num_entries"] == 2
    assert main(["templates", "info", str(tmp_path / "missing.npz")]) == 2
