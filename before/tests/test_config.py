"""The one YAML loader and validation helper."""

import dataclasses

import pytest

from jaxgrasp import config as cfg


@dataclasses.dataclass(frozen=True)
class _Toy:
    count: int = 3
    size: float = 0.5
    mode: str = "a"

    def __post_init__(self):
        cfg.validate(self, count=cfg.Bound(low=1, high=10, integer=True), size=cfg.POSITIVE,
                     mode=cfg.Bound(choices=("a", "b")))


def test_validate_names_the_class_field_and_bound():
    _Toy()
    with pytest.raises(ValueError, match=r"_Toy.count must be an int >= 1 and <= 10, got 0"):
        _Toy(count=0)
    with pytest.raises(ValueError, match=r"_Toy.count must be an int"):
        _Toy(count=2.0)
    with pytest.raises(ValueError, match=r"_Toy.count must be a number, not a bool"):
        _Toy(count=True)
    with pytest.raises(ValueError, match=r"_Toy.size must be a number > 0, got 0.0"):
        _Toy(size=0.0)
    with pytest.raises(ValueError, match=r"_Toy.size must be a number > 0, got nan"):
        _Toy(size=float("nan"))
    with pytest.raises(ValueError, match=r"_Toy.mode must be one of \['a', 'b'\]"):
        _Toy(mode="c")


def test_load_yaml_checks_version_and_keys_and_rereads_an_edited_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("format_version: 1\nconfig: {count: 2}\nparams: {w: 1.5}\n")
    data = cfg.load_yaml(path, format_version=1, keys=("config", "params"))
    data["config"]["count"] = 99  # a copy: the cache is not changed
    assert cfg.load_yaml(path)["config"]["count"] == 2
    with pytest.raises(ValueError, match="format_version 1, expected 2"):
        cfg.load_yaml(path, format_version=2)
    with pytest.raises(ValueError, match=r"unknown keys \['params'\]"):
        cfg.load_yaml(path, keys=("config",))
    with pytest.raises(FileNotFoundError, match="library: no such file"):
        cfg.load_yaml(tmp_path / "missing.yaml", what="library")
    path.write_text("- a list\n")
    with pytest.raises(ValueError, match="must hold a mapping"):
        cfg.load_yaml(path)


def test_split_config_routes_overrides_and_names_unknown_keys():
    data = {"config": {"count": 2}, "params": {"w": 1.0}}
    c, p = cfg.split_config(data, config_fields=["count", "size"], params_fields=["w"],
                            overrides={"size": 0.1, "w": 2.0})
    assert c == {"count": 2, "size": 0.1} and p == {"w": 2.0}
    with pytest.raises(ValueError, match="colour: unknown option"):
        cfg.split_config(data, config_fields=["count"], params_fields=["w"],
                         overrides={"colour": 1})
    with pytest.raises(ValueError, match=r"unknown keys \['x'\]"):
        cfg.split_config({"config": {"x": 1}}, config_fields=["count"], params_fields=[])
