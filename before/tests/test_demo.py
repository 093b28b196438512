"""`jaxgrasp demo` end to end on the embedded default scene (the README's first command)."""

import json

from jaxgrasp.cli import main


def test_demo_writes_the_three_files_and_a_summary(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    for name in ("grasps.png", "grasps.json", "scene.glb"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "depth.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "OK" and summary["valid"] > 0
    assert len(summary["simulated"]) > 0
    grasps = json.loads((out / "grasps.json").read_text())
    assert grasps["format"] == "jaxgrasp.grasps"
    printed = capsys.readouterr().out
    assert "valid grasps" in printed and "plan (warm)" in printed
