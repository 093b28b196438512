"""Batch runs across devices and processes give the rows of the plain in-process run.

One child process (XLA sees 2 CPU devices only if told before JAX starts:
``XLA_FLAGS=--xla_force_host_platform_device_count=2``) runs the same tiny spec three
ways, each into its own run root: in process on 1 device, in process sharded over 2 devices
(``jax.sharding``), and as Ray tasks on a local cluster (``ray.init()``; the workers get the
same XLA flags). It prints each run's rows; the tests compare them.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CHILD = r"""
import json, sys
import jax
from jaxgrasp.compose.batch.runner import run_batch
from jaxgrasp.compose.batch.spec import spec_from_mapping

spec = spec_from_mapping(json.loads(sys.argv[1]))
root = sys.argv[2]
out = {"devices": jax.local_device_count()}
for label, kwargs in (("one_device", {"devices": 1}), ("two_devices", {"devices": 2}),
                      ("ray", {"executor": "ray", "ray_workers": 1})):
    result = run_batch(spec, root=f"{root}/{label}", **kwargs)
    out[label] = {"rows": result.table().to_pylist(), "computed": result.computed}
print("RESULT " + json.dumps(out, default=str))
"""

SPEC = {
    "name": "parallel", "seed": 11, "chunk_size": 2,
    "scenes": [{"name": "parts", "layout": "single", "families": ["box", "cylinder", "can"],
                "count": 4, "camera": {"height": 96, "width": 128}, "settle_time": 0.2,
                "noise": {}}],
    "planners": [{"name": "pca", "num_grasps": 4}],
    "grippers": ["pr2"],
    "simulate": {"top_k": 2},
    "execution": {"prefetch": False},
}


def assert_same_rows(ours: list[dict], theirs: list[dict]) -> None:
    """Same rows: every discrete field (scene, planner, rank, validity, status, both success
    rules, failure classes) equal; float fields equal to float32 rounding (XLA compiles the
    sharded program for a per-device batch of another size, which reorders float32 sums:
    differences of about 1e-7 were seen, never a different grasp or outcome)."""
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], float):
                assert a[key] == pytest.approx(b[key], rel=1e-4, abs=1e-5), (key, a, b)
            else:
                assert a[key] == b[key], (key, a, b)


@pytest.fixture(scope="module")
def three_runs(tmp_path_factory):
    pytest.importorskip("ray")
    root = tmp_path_factory.mktemp("parallel")
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2")
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parents[1])] + [p for p in [env.get("PYTHONPATH")] if p])
    env["RAY_DISABLE_USAGE_STATS"] = "1"
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(SPEC), str(root)],
                          capture_output=True, text=True, env=env, timeout=600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-4000:]
    return json.loads(lines[-1][len("RESULT "):]), proc.stdout + proc.stderr


def test_two_devices_give_the_rows_of_one(three_runs):
    out, _ = three_runs
    assert out["devices"] == 2
    one, two = out["one_device"], out["two_devices"]
    assert len(one["computed"]) == len(two["computed"]) == 2
    assert len(one["rows"]) == 4 * 2  # scenes x top_k
    assert_same_rows(one["rows"], two["rows"])


def test_local_ray_gives_the_rows_of_the_in_process_run(three_runs):
    out, log = three_runs
    assert len(out["ray"]["computed"]) == 2
    # the Ray worker sees the child's 2 devices, so its rows are the 2-device rows exactly
    assert out["ray"]["rows"] == out["two_devices"]["rows"]
    assert_same_rows(out["ray"]["rows"], out["one_device"]["rows"])
    assert "[jaxgrasp batch, pid" in log  # each Ray task reported its chunk's rates
