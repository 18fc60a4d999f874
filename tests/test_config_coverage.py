"""Every number in every verb's config is validated: an absurd value (+-1e15) of any numeric field is refused
with a one-line error naming its key, and NaN in any float field is refused too."""

from __future__ import annotations

import contextlib
import dataclasses
import io

import pytest

from leglab import cli
from leglab.config import ConfigPrinted, validate_config
from leglab.errors import UsageError
from leglab.registry import RUNS, TASKS

VERBS = [("run", n) for n in RUNS] + [("train", n) for n in TASKS] + [("eval", n) for n in TASKS]


def resolved_config(verb: str, name: str):
    parser, handler = cli.verb_parser(verb, name, [])
    with contextlib.redirect_stdout(io.StringIO()), pytest.raises(ConfigPrinted) as printed:
        handler(parser.parse_args(["--print-config"]))
    return printed.value.config


def numeric_fields(config, prefix: str = ""):
    """(owner dataclass, field name, dotted key) of every int/float field, depth first."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            yield from numeric_fields(value, f"{prefix}{f.name}.")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            yield config, f.name, f"{prefix}{f.name}"


def _rejected(root, owner, name: str, value) -> str | None:
    old = getattr(owner, name)
    object.__setattr__(owner, name, value)
    try:
        validate_config(root)
    except UsageError as e:
        return str(e)
    finally:
        object.__setattr__(owner, name, old)
    return None


@pytest.mark.parametrize("verb, name", VERBS)
def test_every_numeric_field_has_a_range(verb, name):
    root = resolved_config(verb, name)
    validate_config(root)  # the defaults are valid
    unchecked = []
    for owner, field_name, key in numeric_fields(root):
        kind = type(getattr(owner, field_name))
        messages = [_rejected(root, owner, field_name, kind(v)) for v in (-1e15, 1e15)]
        if not any(messages):
            unchecked.append(key)
        for m in messages:
            assert m is None or (key in m and len(m.splitlines()) == 1), m
        if kind is float:
            assert key in (_rejected(root, owner, field_name, float("nan")) or ""), key
    assert not unchecked, f"{verb} {name}: fields without a range check: {unchecked}"
