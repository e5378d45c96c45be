from dataclasses import dataclass, field, replace

import pytest

from mgslam.config import (
    FieldError,
    apply_diff,
    check,
    config_from_dict,
    config_to_dict,
    doc_field,
    dump_yaml,
    load_yaml,
    validate_fields,
)
from mgslam.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    rate: float = doc_field(0.5, "a rate in (0, 1]", gt=0, le=1)
    count: int = doc_field(3, "a count", ge=1)

    def __post_init__(self):
        validate_fields(self)
        check(self.count >= 2 * self.rate, "Inner", "count", f"must be >= 2 rate, got {self.count}")


@dataclass(frozen=True)
class Outer:
    name: str = doc_field("x", "a name", choices=("x", "y"))
    sizes: tuple[int, ...] = doc_field((1, 2), "sizes", ge=0)
    colour: tuple[float, float, float] = doc_field((0.0, 0.5, 1.0), "RGB", ge=0, le=1)
    limit: float | None = doc_field(None, "an optional limit", gt=0)
    flag: bool = doc_field(True, "a switch")
    inner: Inner = field(default_factory=lambda: Inner(rate=0.25), metadata={"doc": "nested"})

    def __post_init__(self):
        validate_fields(self)


@dataclass(frozen=True)
class Legacy:
    """A class written the old way (doc_field + check only) still loads and is type-checked from files."""

    n: int = doc_field(4, "a number")

    def __post_init__(self):
        check(self.n < 100, "Legacy", "n", f"must be < 100, got {self.n}")


def test_yaml_round_trip(tmp_path):
    cfg = Outer(name="y", sizes=(3,), limit=2.0, inner=Inner(rate=1))
    (tmp_path / "c.yaml").write_text(dump_yaml(cfg))
    assert load_yaml(Outer, tmp_path / "c.yaml") == cfg
    assert config_to_dict(cfg)["inner"] == {"rate": 1, "count": 3}
    assert config_to_dict(cfg)["colour"] == [0.0, 0.5, 1.0]


def test_a_partial_dict_is_a_diff_onto_the_base_at_every_depth():
    base = Outer(name="y", inner=Inner(rate=0.75, count=5))
    changed = apply_diff(base, {"inner": {"count": 7}}, "f.yaml")
    assert changed == replace(base, inner=Inner(rate=0.75, count=7))
    # config_from_dict diffs onto the class defaults, including a nested default factory.
    assert config_from_dict(Outer, {"inner": {"count": 9}}).inner == Inner(rate=0.25, count=9)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"inner": {"count": "lots"}}, r"^f.yaml: inner.count: must be an integer >= 1, got 'lots'$"),
        ({"inner": {"count": 1.5}}, r"inner.count: must be an integer >= 1, got 1.5"),
        ({"inner": {"count": True}}, r"inner.count: must be an integer >= 1, got True"),
        ({"inner": {"rate": 0}}, r"inner.rate: must be a number in \(0, 1\], got 0"),
        ({"inner": {"rate": float("nan")}}, r"inner.rate: must be a number in \(0, 1\], got nan"),
        ({"flag": "no"}, r"^f.yaml: flag: must be true or false, got 'no'$"),
        ({"flag": 1}, r"flag: must be true or false, got 1"),
        ({"name": "z"}, r"name: must be one of 'x', 'y', got 'z'"),
        ({"sizes": [1, -1]}, r"sizes: must be a list of any number of values, each an integer >= 0"),
        ({"colour": [0, 1]}, r"colour: must be a list of 3 values, each a number in \[0, 1\]"),
        ({"colour": [0, 1, 2]}, r"colour: must be a list of 3 values"),
        ({"limit": 0}, r"limit: must be null or a number > 0, got 0.0"),
        ({"limit": "big"}, r"limit: must be null or a number > 0, got 'big'"),
        ({"inner": 5}, r"^f.yaml: inner: must be a mapping of Inner keys, got 5$"),
        ({"inner": {"rat": 1}}, r"^f.yaml: inner: unknown key\(s\) rat; did you mean rate\?$"),
        ({"inner": {"qqq": 1}}, r"inner: unknown key\(s\) qqq; known: rate, count$"),
        # a cross-field check() in __post_init__ is reported at its key path too
        ({"inner": {"rate": 1.0, "count": 1}}, r"^f.yaml: inner.count: must be >= 2 rate, got 1$"),
    ],
)
def test_every_bad_value_is_one_sentence_naming_the_file_and_key(data, message):
    with pytest.raises(ConfigError, match=message):
        apply_diff(Outer(), data, "f.yaml")


def test_good_values_are_normalised():
    cfg = apply_diff(Outer(), {"limit": 3, "colour": [0, 1, 1], "sizes": [], "inner": {"rate": 1}}, "f")
    assert cfg.limit == 3.0 and isinstance(cfg.limit, float)
    assert cfg.colour == (0.0, 1.0, 1.0) and cfg.sizes == ()
    assert apply_diff(Outer(limit=2.0), {"limit": None}, "f").limit is None


def test_programmatic_construction_is_checked_by_the_same_rules():
    with pytest.raises(FieldError, match=r"^config Inner.count: must be an integer >= 1, got 0$") as info:
        Inner(count=0)
    assert (info.value.name, info.value.problem) == ("count", "must be an integer >= 1, got 0")
    with pytest.raises(ConfigError, match=r"config Outer.flag: must be true or false, got 'no'"):
        Outer(flag="no")


def test_a_class_without_rules_keeps_working_and_is_type_checked_from_files():
    assert config_from_dict(Legacy, {"n": 5}) == Legacy(n=5)
    with pytest.raises(ConfigError, match=r"^Legacy: n: must be an integer, got 'five'$"):
        config_from_dict(Legacy, {"n": "five"})
    with pytest.raises(ConfigError, match=r"^Legacy: n: must be < 100, got 100$"):
        config_from_dict(Legacy, {"n": 100})


def test_doc_field_keeps_its_two_argument_form_and_default_factory():
    f = doc_field(3, "doc")
    assert f.default == 3 and dict(f.metadata) == {"doc": "doc"}
    g = doc_field(doc="nested", default_factory=Inner, ge=0)
    assert g.default_factory is Inner and dict(g.metadata) == {"doc": "nested", "ge": 0}


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_yaml(Outer, tmp_path / "none.yaml")
