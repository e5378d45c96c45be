from dataclasses import dataclass, field

import pytest

from mgslam.config import check, config_from_dict, config_to_dict, doc_field, dump_yaml, load_yaml
from mgslam.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    rate: float = doc_field(0.5, "a rate in (0, 1]")

    def __post_init__(self):
        check(0 < self.rate <= 1, "Inner", "rate", f"must be in (0, 1], got {self.rate}")


@dataclass(frozen=True)
class Outer:
    name: str = doc_field("x", "a name")
    sizes: tuple[int, ...] = doc_field((1, 2), "sizes")
    inner: Inner = field(default_factory=Inner, metadata={"doc": "nested"})


def test_yaml_round_trip(tmp_path):
    cfg = Outer(name="y", sizes=(3,), inner=Inner(rate=1))
    (tmp_path / "c.yaml").write_text(dump_yaml(cfg))
    assert load_yaml(Outer, tmp_path / "c.yaml") == cfg
    assert config_to_dict(cfg) == {"name": "y", "sizes": [3], "inner": {"rate": 1}}


def test_unknown_key_and_bad_value_are_named():
    with pytest.raises(ConfigError, match=r"Outer.inner: unknown key\(s\) rat"):
        config_from_dict(Outer, {"inner": {"rat": 1}})
    with pytest.raises(ConfigError, match=r"Inner.rate: must be in"):
        config_from_dict(Outer, {"inner": {"rate": 2}})


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_yaml(Outer, tmp_path / "none.yaml")
