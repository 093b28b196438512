"""The jaxgrasp command line: help, error reporting and the end-to-end plan command."""

import json
import subprocess
import sys

import numpy as np
import pytest

from jaxgrasp.cli import build_parser, main


def test_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for command in ("demo", "plan", "render", "evaluate"):
        assert command in out


def test_no_subcommand_prints_help_and_fails(capsys):
    assert main([]) == 2


def test_unknown_planner_is_rejected(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(
            ["plan", "--depth", "d.npy", "--intrinsics", "c.json", "--planner", "nope"]
        )
    assert e.value.code == 2
    assert "--planner" in capsys.readouterr().err


def _plan_pca(tmp_path, depth_path):
    """Runs `jaxgrasp plan --planner pca` on ``depth_path`` with a small camera file."""
    cam = tmp_path / "cam.json"
    cam.write_text(
        json.dumps({"fx": 100, "fy": 100, "cx": 15.5, "cy": 11.5, "width": 32, "height": 24})
    )
    argv = [
        "plan",
        "--depth",
        str(depth_path),
        "--intrinsics",
        str(cam),
        "--planner",
        "pca",
        "--out",
        str(tmp_path / "out"),
    ]
    return main(argv)


def test_missing_depth_file_is_a_clear_error(tmp_path, capsys):
    assert _plan_pca(tmp_path, tmp_path / "missing.npy") == 2
    assert "missing.npy" in capsys.readouterr().err


def test_console_script_entry_point_runs():
    out = subprocess.run(
        [sys.executable, "-m", "jaxgrasp.cli", "--help"], capture_output=True, text=True, check=True
    )
    assert "jaxgrasp" in out.stdout


def test_plan_writes_grasps_png_and_scene_glb(tmp_path, capsys):
    import cv2
    import trimesh

    from jaxgrasp import viz

    depth = np.full((24, 32), 0.6)
    depth[8:16, 10:22] = 0.55  # a 5 cm block on a flat table seen from above
    np.save(tmp_path / "d.npy", depth)
    assert _plan_pca(tmp_path, tmp_path / "d.npy") == 0
    summary = json.loads(capsys.readouterr().out)
    out = tmp_path / "out"
    assert summary["wrote"] == [str(out / n) for n in ("grasps.json", "grasps.png", "scene.glb")]
    png = cv2.imread(str(out / "grasps.png"))
    assert png.shape[1] == 32 * 20 + viz.PANEL_WIDTH  # scaled x20 to a 480-pixel short side
    glb = trimesh.load(str(out / "scene.glb"), force="scene")
    assert "mesh0" in glb.graph.nodes_geometry  # the depth map as a surface
    assert {f"grasp{i}" for i in range(summary["valid_grasps"])} <= set(glb.graph.nodes_geometry)


def test_bad_depth_values_are_rejected(tmp_path, capsys):
    np.save(tmp_path / "neg.npy", np.full((24, 32), -1.0))
    assert _plan_pca(tmp_path, tmp_path / "neg.npy") == 2
    assert "depth" in capsys.readouterr().err


# --- evaluate -------------------------------------------------------------------------------

_BOX_SCENE = {"format_version": 1, "name": "one_box", "settle_time": 0.3,
              "objects": [{"family": "box", "seed": 1, "xy": [0.0, 0.0], "yaw": 0.0,
                           "pose_index": 0}]}  # a 7.1 x 7.8 x 3.7 cm box at the origin


def _evaluate_inputs(tmp_path, gripper):
    """A one-box scene and 6 grasps: a good top-down one, four infeasible, one invalid."""
    import jax.numpy as jnp
    import yaml

    from jaxgrasp import io
    from jaxgrasp.types import Grasps

    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(_BOX_SCENE))
    nan = float("nan")
    down, up = [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]  # approach -z / +z
    grasps = Grasps(
        position=jnp.array([[0, 0, 0.02], [0, 0, 0.02], [nan, 0, 0.02], [0, 0, 0.02],
                            [0.2, 0, -0.05], [0, 0, 0.02]], jnp.float32),
        quaternion=jnp.array([down, down, down, up, down, down], jnp.float32),
        width=jnp.array([0.075, 0.2, 0.07, 0.07, 0.07, 0.07], jnp.float32),
        score=jnp.array([0.9, 0.8, 0.7, 0.6, 0.5, 1.0], jnp.float32),
        valid=jnp.array([True, True, True, True, True, False]))
    path = tmp_path / "grasps.json"
    io.write_grasps_json(path, grasps, gripper=gripper, status=0)
    return scene, path


def test_evaluate_uses_the_stored_gripper_and_explains_infeasible_grasps(tmp_path, capsys):
    from jaxgrasp.grippers import pr2_gripper

    scene, grasps = _evaluate_inputs(tmp_path, pr2_gripper())
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(grasps)]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line for line in out.splitlines() if line[:4].strip().isdigit()}
    assert sorted(rows) == ["1", "2", "3", "4", "5"]  # the invalid grasp is not simulated
    assert rows["1"].split()[1:5] == ["0", "0.900", "0.075", "success"]
    assert "infeasible" in rows["2"] and "width 0.200 m beyond the stroke 0.090 m" in rows["2"]
    assert "NaN" in rows["3"]
    assert "out of reach: approach points +90 deg up" in rows["4"]
    assert "below the table" in rows["5"]
    assert "gripper pr2 (parallel_jaw, from the grasps file)" in out
    summary = [line for line in out.splitlines() if line.startswith("summary:")]
    assert summary == ["summary: 5 valid of 6 grasps simulated (4 infeasible); strict: 1/5 "
                       "succeeded; lifted and held: 1/5 succeeded"]


def test_evaluate_gripper_override_must_agree_in_kind(tmp_path, capsys):
    import dataclasses

    from jaxgrasp.grippers import pr2_gripper

    wide = dataclasses.replace(pr2_gripper(), name="wide", max_width=0.25)
    scene, grasps = _evaluate_inputs(tmp_path, wide)
    # another kind is an error naming both grippers
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(grasps),
                 "--gripper", "vacuum"]) == 2
    err = capsys.readouterr().err
    assert "--gripper" in err and "vacuum" in err and "'wide', a parallel_jaw" in err
    # the stored (wide) gripper is used: the 0.2 m grasp is within its stroke ...
    main(["evaluate", "--scene", str(scene), "--grasps", str(grasps)])
    out = capsys.readouterr().out
    assert "beyond the stroke" not in out and "gripper wide" in out
    # ... and an override of the same kind replaces it
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(grasps),
                 "--gripper", "pr2"]) == 0
    out = capsys.readouterr().out
    assert "width 0.200 m beyond the stroke 0.090 m of pr2" in out and "from the --gripper" in out
    # a plain list of records stores no gripper: --gripper is required
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps([{"position": [0, 0, 0.02], "quaternion": [0, 1, 0, 0],
                                  "width": 0.07}]))
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(plain)]) == 2
    assert "stores no gripper" in capsys.readouterr().err


def test_evaluate_maps_camera_frame_grasps_with_the_camera_pose(tmp_path, capsys):
    """Grasps planned without a pose are in the camera frame: evaluate needs --camera-pose,
    and with it simulates the same outcome as the world-frame file."""
    import json

    import jax.numpy as jnp
    import numpy as np

    from jaxgrasp import io
    from jaxgrasp.grippers import pr2_gripper
    from jaxgrasp.perception.frames import invert_pose, transform_grasps

    scene, world_file = _evaluate_inputs(tmp_path, pr2_gripper())
    world = io.read_grasps_json(world_file)
    pose = np.eye(4)
    pose[:3, :3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]  # looks down
    pose[:3, 3] = [0.05, -0.02, 0.6]
    in_camera = transform_grasps(world, invert_pose(jnp.asarray(pose, jnp.float32)))
    camera_file = tmp_path / "camera_grasps.json"
    io.write_grasps_json(camera_file, in_camera, gripper=pr2_gripper(), status=0,
                         frame="camera", world_from_camera=pose)
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps(pose.tolist()))
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(camera_file)]) == 2
    assert "--camera-pose" in capsys.readouterr().err
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(camera_file),
                 "--camera-pose", str(pose_file)]) == 0
    mapped = [line for line in capsys.readouterr().out.splitlines()
              if line.startswith("summary:")]
    assert main(["evaluate", "--scene", str(scene), "--grasps", str(world_file)]) == 0
    direct = [line for line in capsys.readouterr().out.splitlines()
              if line.startswith("summary:")]
    assert mapped == direct and "strict: 1/5" in direct[0]
