"""Batch runs (jaxgrasp.compose.batch): spec validation before any work, the EGL chunk
renderer against the one-scene reference, durable Parquet chunks (kill and resume, a
corrupt chunk recomputed), the DuckDB summary's Wilson intervals, the CLI's light parser.

The multi-device and Ray equalities are in tests/test_batch_parallel.py (subprocesses).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from jaxgrasp.compose.batch import pipeline, store
from jaxgrasp.compose.batch.runner import read_rows, run_batch
from jaxgrasp.compose.batch.spec import chunks, num_chunks, spec_from_mapping, spec_hash
from jaxgrasp.compose.batch.summary import summarize, wilson_interval, write_summary

TINY = {
    "name": "tiny", "seed": 3, "chunk_size": 2,
    "scenes": [{"name": "parts", "layout": "single", "families": ["box", "cylinder"],
                "count": 3, "camera": {"height": 96, "width": 128}, "settle_time": 0.2,
                "noise": {}}],
    "planners": [{"name": "pca", "num_grasps": 4}],
    "grippers": ["pr2"],
    "simulate": {"top_k": 2, "config": {"num_threads": 2}},
    "execution": {"prefetch": True},
}


def _mapping(**changes):
    raw = json.loads(json.dumps(TINY))
    raw.update(changes)
    return raw


# ------------------------------------------------------------------------ spec validation

@pytest.mark.parametrize("changes, field", [
    ({"planners": [{"name": "no_such_planner"}]}, "planners[0].name"),
    ({"planners": [{"name": "industrial"}]}, "planners[0].name"),  # not a depth planner
    ({"grippers": ["pr2", "no_such_gripper"]}, "grippers[1]"),
    ({"grippers": ["vacuum"]}, "planners[0].name"),  # pca plans for no vacuum gripper
    ({"scenes": [dict(TINY["scenes"][0], families=["box", "unicorn"])]},
     "scenes[0].families[1]"),
    ({"scenes": [dict(TINY["scenes"][0], layout="heap")]}, "scenes[0].layout"),
    ({"scenes": [dict(TINY["scenes"][0], camera={"hieght": 4})]}, "scenes[0].camera"),
    ({"scenes": [dict(TINY["scenes"][0], noise={"dropout_prob": 2.0})]}, "scenes[0].noise"),
    ({"scenes": [dict(TINY["scenes"][0], count=0)]}, "scenes[0].count"),
    ({"simulate": {"top_k": 9}}, "simulate.top_k"),
    ({"simulate": {"backend": "bullet"}}, "simulate.backend"),
    ({"simulate": {"config": {"lift_hieght": 0.1}}}, "simulate.config"),
    ({"planners": [{"name": "pca", "options": {"no_field": 1}}]}, "planners[0].options"),
    ({"chunk_size": 3, "execution": {"devices": 2}}, "chunk_size"),
    ({"surprise": 1}, "surprise"),
])
def test_bad_spec_field_fails_before_any_work(changes, field, monkeypatch):
    def no_work(*args, **kwargs):
        raise AssertionError("work started before the spec was validated")

    monkeypatch.setattr(pipeline, "prepare_scenes", no_work)
    monkeypatch.setattr(pipeline, "compute_chunk", no_work)
    with pytest.raises(ValueError) as e:
        spec_from_mapping(_mapping(**changes))
    assert field in str(e.value)


def test_load_spec_names_the_file_and_field(tmp_path):
    from jaxgrasp.compose.batch.spec import load_spec

    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nscenes: [{name: a, layout: single, count: 1, families: [nope]}]\n"
                    "planners: [pca]\n")
    with pytest.raises(ValueError, match=r"bad\.yaml.*scenes\[0\]\.families\[0\]"):
        load_spec(path)
    with pytest.raises(FileNotFoundError):
        load_spec(tmp_path / "missing.yaml")


def test_spec_hash_covers_results_not_execution():
    base = spec_from_mapping(_mapping())
    assert spec_hash(base) == spec_hash(spec_from_mapping(_mapping(
        execution={"devices": 1, "prefetch": False, "ray": {"num_cpus": 2}})))
    assert spec_hash(base) == spec_hash(spec_from_mapping(_mapping(
        simulate={"top_k": 2, "config": {"num_threads": 1}})))
    assert spec_hash(base) != spec_hash(spec_from_mapping(_mapping(seed=4)))
    assert spec_hash(base) != spec_hash(spec_from_mapping(_mapping(chunk_size=3)))
    assert spec_from_mapping(base.to_mapping()) == base


def test_chunks_cover_every_scene_once_without_straddling_groups():
    raw = _mapping(chunk_size=4, scenes=[dict(TINY["scenes"][0], name="a", count=10),
                                         dict(TINY["scenes"][0], name="b", count=4)])
    spec = spec_from_mapping(raw)
    got = list(chunks(spec))
    assert len(got) == num_chunks(spec) == 4
    assert [(c.group, c.start, c.stop) for c in got] == [(0, 0, 4), (0, 4, 8), (0, 8, 10),
                                                         (1, 0, 4)]
    assert len({c.name for c in got}) == len(got)


def test_a_million_scenes_cost_nothing_up_front():
    spec = spec_from_mapping(_mapping(chunk_size=16, scenes=[dict(TINY["scenes"][0],
                                                                  count=1_000_000)]))
    assert num_chunks(spec) == 62_500
    first = next(iter(chunks(spec)))
    assert (first.start, first.stop) == (0, 16)


# ------------------------------------------------------------------------- EGL renderer

def test_egl_chunk_renderer_matches_the_one_scene_renderers():
    import jax

    from jaxgrasp.compose.batch.egl import render_chunk_egl
    from jaxgrasp.scene.render import render_depth_mujoco, render_scene
    from jaxgrasp.scene.sampler import sample_scene
    from jaxgrasp.scene.spec import CameraSpec

    camera = CameraSpec(height=48, width=64)
    scenes = [sample_scene(jax.random.key(i), layout=layout, camera=camera, settle_time=0.0)
              for i, layout in enumerate(["single", "cluttered", "single"])]
    depth, seg = render_chunk_egl(scenes)
    assert depth.shape == seg.shape == (3, 48, 64)
    for i, scene in enumerate(scenes):
        reference = render_depth_mujoco(scene)  # mujoco.Renderer, one model per scene
        np.testing.assert_allclose(depth[i], reference, atol=1e-5)
        assert set(np.unique(seg[i])) <= set(range(-1, len(scene.objects) + 1))
    ray = render_scene(scenes[1])  # mjx.ray's labels of the cluttered scene (one compile)
    agree = np.mean(np.asarray(ray.segmentation) == seg[1])
    assert agree > 0.995, agree
    assert set(np.unique(seg[1])) == set(np.unique(np.asarray(ray.segmentation)))
    assert len(set(np.unique(seg[1])) - {-1, 0}) >= 2  # several objects told apart


# ------------------------------------------------------------------------------ Wilson

def test_wilson_interval_known_values():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.27753, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.23659, 0.76341), abs=1e-4)
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(0.83887, abs=1e-4)
    assert all(np.isnan(wilson_interval(0, 0)))


# --------------------------------------------------------------- durable runs (one fixture)

@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """An uninterrupted run of the tiny spec (3 scenes, 2 chunks)."""
    spec = spec_from_mapping(_mapping())
    root = tmp_path_factory.mktemp("uninterrupted")
    result = run_batch(spec, root=root)
    return spec, result


def test_rows_are_one_per_simulated_grasp(reference_run):
    spec, result = reference_run
    assert result.complete and len(result.computed) == 2 and not result.reused
    table = result.table()
    assert table.num_rows == 3 * 1 * 1 * spec.top_k  # scenes x planners x grippers x top_k
    rows = table.to_pylist()
    assert sorted({r["scene_id"] for r in rows}) == [0, 1, 2]
    for r in rows:
        assert r["object_family"] in ("box", "cylinder")
        assert r["success_strict"] <= r["success_paper"]  # strict success is a paper success
        if not r["valid"]:
            assert not r["success_paper"] and r["failure"] == "infeasible"
        if r["success_paper"]:
            assert r["lift_height"] > 0.05 and np.isfinite(r["pos_x"])
        assert (r["failure"] == "none") == r["success_strict"]
    # the same spec again: everything is found on disk, nothing computed twice
    again = run_batch(spec, root=result.run_dir.parent)
    assert again.computed == [] and sorted(again.reused) == sorted(result.computed)
    assert again.table().equals(table)


def test_kill_and_resume_gives_the_uninterrupted_summary(reference_run, tmp_path):
    spec, reference = reference_run
    first = run_batch(spec, root=tmp_path, max_chunks=1)  # "killed" after one chunk
    assert len(first.computed) == 1 and len(first.pending) == 1
    # a kill in the middle of writing the next chunk leaves a temp file behind
    (first.run_dir / "chunks" / ".g000-c000001.parquet.abc.tmp").write_bytes(b"PAR1 half")
    resumed = run_batch(spec, root=tmp_path)
    assert resumed.computed == first.pending and resumed.reused == first.computed
    assert not list((resumed.run_dir / "chunks").glob(".*.tmp"))
    assert resumed.table().equals(reference.table())
    ours, theirs = summarize(resumed.run_dir), summarize(reference.run_dir)
    for key in ("top_grasp", "all_simulated", "failures", "scenes"):
        assert ours[key] == theirs[key]


def test_corrupt_chunk_is_detected_and_recomputed(reference_run, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    spec, reference = reference_run
    run = run_batch(spec, root=tmp_path).run_dir
    files = sorted((run / "chunks").glob("*.parquet"))
    # 1. a truncated file (a footer that does not read)
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 2])
    with pytest.raises(store.ChunkError, match="unreadable"):
        store.read_chunk(files[0])
    # 2. a readable file whose rows changed under the same metadata (checksum)
    table = pq.read_table(files[1])
    flipped = table.set_column(table.schema.get_field_index("success_paper"), "success_paper",
                               pa.array([not v for v in table["success_paper"].to_pylist()]))
    pq.write_table(flipped.replace_schema_metadata(table.schema.metadata), files[1])
    with pytest.raises(store.ChunkError, match="checksum"):
        store.read_chunk(files[1])
    good, corrupt = store.list_chunks(run)
    assert sorted(corrupt) == [f.stem for f in files] and not good
    redo = run_batch(spec, root=tmp_path)
    assert sorted(redo.recomputed) == sorted(f.stem for f in files)
    assert redo.table().equals(reference.table())


def test_summary_counts_match_the_rows_and_wilson(reference_run):
    _, result = reference_run
    summary = write_summary(result.run_dir, plots=True)
    rows = read_rows(result.run_dir).to_pylist()
    top = [r for r in rows if r["rank"] == 0]
    cells = {(c["planner"], c["object_family"], c["gripper"]): c for c in summary["top_grasp"]}
    assert sum(c["trials"] for c in cells.values()) == len(top) == 3
    for (planner, family, gripper), c in cells.items():
        mine = [r for r in top if (r["planner"], r["object_family"], r["gripper"])
                == (planner, family, gripper)]
        for rule in ("paper", "strict"):
            k = sum(r[f"success_{rule}"] for r in mine)
            assert c[f"successes_{rule}"] == k
            assert (c[f"ci_low_{rule}"], c[f"ci_high_{rule}"]) == pytest.approx(
                wilson_interval(k, len(mine)))
    folder = result.run_dir / "summary"
    for name in ("summary.json", "summary.md", "success.png", "throughput.png"):
        assert (folder / name).stat().st_size > 0
    assert json.loads((folder / "summary.json").read_text())["format_version"] == 1
    assert set(summary["stage_share"]) == {"sample_s", "render_s", "plan_s", "simulate_s"}


def test_a_run_folder_refuses_another_specs_chunks(reference_run, tmp_path):
    spec, result = reference_run
    other = spec_from_mapping(_mapping(seed=99))
    with pytest.raises(ValueError, match="another spec"):
        store.write_spec(result.run_dir, other)
    with pytest.raises(store.ChunkError, match="another spec"):
        path = next((result.run_dir / "chunks").glob("*.parquet"))
        store.read_chunk(path, spec_digest=spec_hash(other))


# ----------------------------------------------------------------------------------- CLI

def test_batch_help_imports_no_ray_pyarrow_duckdb():
    code = ("import sys; from jaxgrasp.cli import build_parser; p = build_parser(); "
            "p.parse_args(['batch', 'x.yaml']); "
            "print([m for m in ('ray', 'pyarrow', 'duckdb', 'matplotlib', 'mujoco') "
            "if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "[]"


def test_cli_summary_of_a_run(reference_run, capsys):
    from jaxgrasp.cli import main

    _, result = reference_run
    assert main(["batch", "--summary", str(result.run_dir), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "| pca |" in out and "papers' rule" in out


def test_cli_bad_spec_is_a_clear_error(tmp_path, capsys):
    from jaxgrasp.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nscenes: [{name: a, layout: single, count: 1}]\n"
                    "planners: [pca]\ngrippers: [nope]\n")
    assert main(["batch", str(path), "--out", str(tmp_path)]) == 2
    assert "grippers[0]" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not list(tmp_path.glob("x-*"))


def test_grippers_of_one_kind_share_one_batch_and_keep_their_own_geometry(tmp_path):
    """Two parallel jaws (pr2 and a narrow copy) are planned as one [G, S] batch: one
    compile, and each gripper's grasps respect its own stroke."""
    from jaxgrasp.planners import batched

    narrow = tmp_path / "narrow.yaml"
    narrow.write_text("name: narrow\nkind: parallel_jaw\nmax_width: 0.05\nfinger_depth: 0.045\n"
                      "pad_width: 0.022\npad_height: 0.03\nfinger_thickness: 0.01\n"
                      "palm_size: [0.12, 0.05, 0.04]\nmax_force: 30.0\nmass: 0.5\nfriction: 1.0\n")
    spec = spec_from_mapping(_mapping(grippers=["pr2", str(narrow)],
                                      scenes=[dict(TINY["scenes"][0], count=2)]))
    chunk = next(iter(chunks(spec)))
    prepared = pipeline.prepare_scenes(spec, chunk)
    grippers = spec.gripper_specs()
    _, planner = pipeline._planner_value(spec.planners[0])
    jitted = batched(planner)
    before = jitted._cache_size()
    planned = pipeline.plan_chunk(spec, prepared, grippers)
    assert jitted._cache_size() - before <= 1  # both grippers in one compiled call
    assert set(planned) == {(0, 0), (0, 1)}
    for (_, gi), (grasps, _) in planned.items():
        width = np.asarray(grasps.width)[np.asarray(grasps.valid)]
        assert np.all(width <= grippers[gi].max_width + 1e-6)
