"""Typed run configuration: dataclasses loaded with Drake's YAML loader.

A config is a (nested) dataclass. It is built by layering, in order:
  1. the dataclass defaults,
  2. a YAML file (``--config FILE.yaml``),
  3. ``--set key=value`` overrides (dotted keys for nested fields; values parsed as YAML).
Unknown keys, wrong types and missing files raise UsageError naming the bad value.
"""

from __future__ import annotations

import dataclasses
import os
import typing
from typing import Any, Sequence, TypeVar

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from leglab.errors import UsageError

T = TypeVar("T")


def resolve_annotations(cls: type) -> None:
    """Replaces string annotations (``from __future__ import annotations``) of a dataclass, and of
    the dataclasses nested in it, by real types: Drake's YAML loader reads ``field.type`` as is."""
    if not dataclasses.is_dataclass(cls) or getattr(cls, "__leglab_resolved__", None) is cls:
        return
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        f.type = hints[f.name]
        for inner in _walk_types(f.type):
            resolve_annotations(inner)
    cls.__leglab_resolved__ = cls


def _walk_types(tp: Any):
    yield tp
    for arg in typing.get_args(tp):
        yield from _walk_types(arg)


def field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _nested_set(tree: dict, dotted: str, value: Any, cls: type) -> None:
    keys = dotted.split(".")
    node, node_cls = tree, cls
    for i, key in enumerate(keys):
        if not (dataclasses.is_dataclass(node_cls)):
            raise UsageError(f"--set {dotted}: '{'.'.join(keys[:i])}' has no sub-keys")
        names = field_names(node_cls)
        if key not in names:
            where = ".".join(keys[:i]) or node_cls.__name__
            raise UsageError(f"--set {dotted}: unknown key '{key}' in {where}; allowed: {', '.join(names)}")
        if i == len(keys) - 1:
            node[key] = value
        else:
            hints = typing.get_type_hints(node_cls)
            node = node.setdefault(key, {})
            node_cls = hints[key]


def parse_sets(cls: type, sets: Sequence[str]) -> dict:
    """Turns ["a.b=1", "c=[1, 2]"] into a nested dict, checking the keys against cls."""
    tree: dict = {}
    for item in sets:
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected key=value")
        key, text = item.split("=", 1)
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError as e:
            raise UsageError(f"--set {key}: cannot parse value {text!r} as YAML ({e.problem})") from None
        _nested_set(tree, key.strip(), value, cls)
    return tree


def load_config(cls: type[T], file: str | None = None, sets: Sequence[str] = (), *, defaults: T | None = None) -> T:
    """Loads a config dataclass from defaults, an optional YAML file, and --set overrides."""
    resolve_annotations(cls)
    config = defaults if defaults is not None else cls()
    if file is not None:
        if not os.path.isfile(file):
            raise UsageError(f"--config {file!r}: no such file")
        config = _load_yaml(cls, filename=file, defaults=config, where=file)
    for item in sets:  # one at a time, so that an error names its key
        tree = parse_sets(cls, [item])
        config = _load_yaml(cls, data=yaml.safe_dump(tree), defaults=config, where=f"--set {item}")
    return config


def _load_yaml(cls: type[T], *, defaults: T, where: str, filename: str | None = None, data: str | None = None) -> T:
    try:
        if filename is not None:
            return yaml_load_typed(schema=cls, filename=filename, defaults=defaults)
        return yaml_load_typed(schema=cls, data=data, defaults=defaults)
    except (RuntimeError, ValueError, TypeError, AssertionError) as e:
        # Drake's message names the key and the expected type; keep its first line only.
        lines = str(e).strip().splitlines()
        message = lines[0] if lines else type(e).__name__
        raise UsageError(f"{where}: {message}") from None


def dump_config(config: Any, path: str) -> None:
    """Writes the resolved config (for the run directory)."""
    resolve_annotations(type(config))
    with open(path, "w") as f:
        f.write(yaml_dump_typed(config))
