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


def test_bad_depth_values_are_rejected(tmp_path, capsys):
    np.save(tmp_path / "neg.npy", np.full((24, 32), -1.0))
    assert _plan_pca(tmp_path, tmp_path / "neg.npy") == 2
    assert "depth" in capsys.readouterr().err
