"""Config layering: defaults, YAML file, --set overrides; bad input raises UsageError."""

from __future__ import annotations

import dataclasses

import pytest

from leglab.config import dump_config, load_config, replace_fields
from leglab.errors import UsageError, check_choice, check_range


@dataclasses.dataclass
class Inner:
    gain: float = 1.0
    """Proportional gain [1/s]."""


@dataclasses.dataclass
class Outer:
    name: str = "walk"
    steps: int = 20
    inner: Inner = dataclasses.field(default_factory=Inner)
    slope_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])


def test_defaults_file_and_sets_layer(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("steps: 30\ninner:\n  gain: 2.5\n")
    config = load_config(Outer, str(path), ["inner.gain=4", "slope_deg=[3, 1]"])
    assert config.steps == 30
    assert config.inner.gain == 4.0
    assert config.slope_deg == [3.0, 1.0]
    assert config.name == "walk"


def test_round_trip(tmp_path):
    config = load_config(Outer, None, ["steps=7"])
    out = tmp_path / "resolved.yaml"
    dump_config(config, str(out))
    assert load_config(Outer, str(out)) == config


@pytest.mark.parametrize(
    "sets, fragment",
    [
        (["nope=1"], "unknown key 'nope'"),
        (["inner.nope=1"], "unknown key 'nope' in inner"),
        (["steps=abc"], "steps"),
        (["steps"], "expected key=value"),
        (["name.x=1"], "has no sub-keys"),
    ],
)
def test_bad_sets_name_the_value(sets, fragment):
    with pytest.raises(UsageError, match=fragment):
        load_config(Outer, None, sets)


def test_missing_file():
    with pytest.raises(UsageError, match="no such file"):
        load_config(Outer, "/nonexistent/x.yaml")


def test_unknown_key_in_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("stepz: 3\n")
    with pytest.raises(UsageError, match="stepz"):
        load_config(Outer, str(path))


def test_checks():
    check_range("x", 0.5, 0.0, 1.0)
    with pytest.raises(UsageError, match=r"x=2 is out of range; allowed: \[0, 1\]"):
        check_range("x", 2, 0.0, 1.0)
    with pytest.raises(UsageError, match="allowed: a, b"):
        check_choice("mode", "c", ["a", "b"])


def test_replace_fields_by_name_own_and_nested():
    """The keyword overrides of the tasks' make_env: own fields and a sub-config's, unknown names refused."""
    c = replace_fields(Outer(), {"steps": 3, "gain": 2.5}, nested="inner")
    assert c == Outer(steps=3, inner=Inner(gain=2.5))
    assert replace_fields(Outer(), {}, nested="inner") == Outer()
    assert replace_fields(Outer(), {"steps": 4}) == Outer(steps=4)
    with pytest.raises(TypeError, match=r"unknown keyword\(s\) \['gain'\]"):
        replace_fields(Outer(), {"gain": 2.0})  # no nested config named: only its own fields
    with pytest.raises(TypeError, match="allowed: .*'gain'.*'steps'"):
        replace_fields(Outer(), {"nope": 1}, nested="inner")
