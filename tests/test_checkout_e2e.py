"""One end-to-end checkout trial through the CLI at a small scan image (planar_slices, MuJoCo
C, renders, both decoders), and the command's parser staying light."""

import dataclasses
import json
import subprocess
import sys

import pytest
import yaml

from jaxgrasp.checkout.config import CheckoutConfig, default_config_path
from jaxgrasp.checkout.items import ITEMS
from jaxgrasp.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


def test_one_trial_end_to_end(tmp_path, capsys):
    config = yaml.safe_load(default_config_path().read_text())
    # 800 x 600 at half the field of view keeps the 2 MP camera's pixels per module.
    config.update(scan_width=800, scan_height=600, scan_fovy=15.0, workers=0)
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "run"
    code = main(["checkout", "--scene", "single", "--trials", "1", "--start", "1",
                 "--config", str(path), "--out", str(out), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "band_aid_1" in printed and "overall" in printed
    log = json.loads((out / "trials.json").read_text())
    assert log["format_version"] == 1 and log["kind"] == "jaxgrasp.checkout.trials"
    (trial,) = log["trials"]
    codes = {item.name: item.code for item in ITEMS}
    assert trial["codes"] == {"band_aid": codes["band_aid"]}
    for run in trial["runs"]:
        assert run["states"][0] == "perceive" and run["states"][-1] in ("done", "failed")
        # Every decoded code is the held item's own code.
        assert all(c in {codes[n] for n in run["held"]} for c in run["decoded"])
        for view in run["decoded_views"]:
            assert all(d["text"] == codes["band_aid"] for d in view["detections"])
        assert set(run["seconds_per_state"]) <= {"perceive", "plan", "grasp", "present",
                                                 "scan", "put_back", "bag"}
    assert trial["wrong_codes"] == 0
    assert set(trial["seconds"]) == {"plan", "simulate", "render", "decode"}
    assert trial["success"]["band_aid"], trial["runs"]
    assert (out / "contact_sheet.png").stat().st_size > 1000


def test_parser_imports_no_mujoco_nor_the_checkout_package():
    code = ("import sys; from jaxgrasp.cli import build_parser; "
            "build_parser().parse_args(['checkout', '--trials', '2']); "
            "print('mujoco' in sys.modules, 'jaxgrasp.checkout' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]


def test_bad_arguments_are_named(tmp_path, capsys):
    assert main(["checkout", "--trials", "0", "--out", str(tmp_path)]) == 2
    assert "--trials" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["checkout", "--scan-size", "big"])
    with pytest.raises(ValueError, match="scan_fovy"):
        CheckoutConfig(scan_fovy=0.0)
    with pytest.raises(ValueError, match="workers"):
        CheckoutConfig(workers=-1)


def test_yaml_defaults_equal_the_dataclass_defaults():
    # All but the planner's pinned settings, which only the YAML lists (the dataclass
    # default None plans with the planner's current defaults).
    pinned = CheckoutConfig.from_yaml()
    assert pinned.planner_settings is not None
    assert dataclasses.replace(pinned, planner_settings=None) == CheckoutConfig()
