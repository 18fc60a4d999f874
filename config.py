"""Typed run configuration: dataclasses loaded with Drake's YAML loader, layered and validated once.

One layering for every verb (later wins):
  1. the dataclass defaults (or a verb's base config, e.g. a scenario YAML),
  2. each ``--config FILE.yaml``, in command-line order,
  3. the flags and ``--set key=value`` items, in command-line order. A flag is an alias of config
     assignments (``add_config_flag``) and applies only when it is given.
The result is validated once (``validate_config``): unknown keys, wrong types, non-finite numbers and
out-of-range values raise UsageError naming the key as the user typed it and what is allowed.

Each config dataclass may define ``validate(self, check: Check) -> None``; ``Check`` knows the key
path of that dataclass inside the whole config, so messages read ``mpc.horizon=1 is out of range``.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import math
import numbers
import os
import types
import typing
from dataclasses import dataclass
from typing import Any, Callable, Sequence, TypeVar

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from leglab.errors import ConfigError, UsageError, check_choice, check_range

T = TypeVar("T")


# --- validation ----------------------------------------------------------------------------------
class Check:
    """Validates the fields of one config dataclass; errors name ``prefix + field``."""

    def __init__(self, config: Any, prefix: str = ""):
        self.config = config
        self.prefix = prefix

    def key(self, name: str) -> str:
        """The dotted key of a field, as the user types it."""
        return f"{self.prefix}{name}"

    def fail(self, name: str, why: str) -> typing.NoReturn:
        """Rejects field ``name``; ``why`` says what is wrong and what is allowed."""
        raise ConfigError(self.key(name), f"{self.key(name)}={getattr(self.config, name, None)!r}: {why}")

    def _wrap(self, name: str, fn: Callable[[], None]) -> None:
        try:
            fn()
        except ConfigError:
            raise
        except UsageError as e:
            raise ConfigError(self.key(name), str(e)) from None

    def range(self, name: str, low: float | None = None, high: float | None = None) -> None:
        """Field ``name`` (a number, or each number of a list) is finite and within [low, high]."""
        value = getattr(self.config, name)
        if value is None:
            return
        values = value if isinstance(value, (list, tuple)) else [value]
        for i, v in enumerate(values):
            label = self.key(name) if values is not value else f"{self.key(name)}[{i}]"
            self._wrap(name, lambda v=v, label=label: check_range(label, v, low, high))

    def interval(self, name: str, low: float | None = None, high: float | None = None) -> None:
        """Field ``name`` is a list [lo, hi] with low <= lo <= hi <= high."""
        self.range(name, low, high)
        value = getattr(self.config, name)
        if len(value) != 2 or value[0] > value[1]:
            self.fail(name, "needs [low, high] with low <= high")

    def bounded(self, *names: str, limit: float = 1e6) -> None:
        """Fields with no natural range (weights, gains, offsets) are still finite and within +-limit."""
        for name in names:
            self.range(name, -limit, limit)

    def choice(self, name: str, allowed: Sequence | set | dict) -> None:
        """Field ``name`` (or each entry of a list) is one of ``allowed``."""
        value = getattr(self.config, name)
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            self._wrap(name, lambda v=v: check_choice(self.key(name), v, allowed))


def _non_finite(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        if isinstance(value, (list, tuple)):
            return any(_non_finite(v) for v in value)
        return False
    return not math.isfinite(value)


def validate_config(config: Any, prefix: str = "") -> None:
    """Validates a (nested) config dataclass: every number finite, then each dataclass's own
    ``validate(check)``, depth first. Raises ConfigError naming the dotted key."""
    if not dataclasses.is_dataclass(config):
        return
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if _non_finite(value):
            raise ConfigError(f"{prefix}{f.name}", f"{prefix}{f.name}={value!r} is not a finite number")
        if dataclasses.is_dataclass(value):
            validate_config(value, f"{prefix}{f.name}.")
        elif isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                validate_config(item, f"{prefix}{f.name}[{i}].")
    own = getattr(config, "validate", None)
    if callable(own):
        own(Check(config, prefix))


def replace_fields(config: T, overrides: dict[str, Any], nested: str | None = None) -> T:
    """``config`` with fields replaced by name (the keyword overrides of a task's ``make_env``): its own fields,
    and, with ``nested``, those of its sub-config of that name. Raises TypeError naming unknown names."""
    own = {f.name for f in dataclasses.fields(config)}
    sub = getattr(config, nested) if nested else None
    inner = {f.name for f in dataclasses.fields(sub)} if sub is not None else set()
    unknown = set(overrides) - own - inner
    if unknown:
        raise TypeError(f"make_env: unknown keyword(s) {sorted(unknown)}; allowed: {sorted(own | inner)}")
    changes = {k: v for k, v in overrides.items() if k in own}
    if inner and any(k in inner for k in overrides):
        changes[nested] = dataclasses.replace(sub, **{k: v for k, v in overrides.items() if k in inner})
    return dataclasses.replace(config, **changes)


# --- loading -------------------------------------------------------------------------------------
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


def _dataclass_of(tp: Any) -> type | None:
    """The dataclass a field type is (``X`` or ``X | None``; not a list of them), else None."""
    candidates = [tp] if typing.get_origin(tp) is None else (
        [a for a in typing.get_args(tp) if a is not type(None)] if typing.get_origin(tp) in (typing.Union, types.UnionType)
        else [])
    for inner in candidates:
        if isinstance(inner, type) and dataclasses.is_dataclass(inner):
            return inner
    return None


def _has_defaults(cls: type) -> bool:
    return all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
               for f in dataclasses.fields(cls))


def _type_name(tp: Any) -> str:
    return str(tp).replace("typing.", "")


def _nested_set(tree: dict, dotted: str, value: Any, cls: type, where: str) -> None:
    keys = dotted.split(".")
    node, node_cls = tree, cls
    for i, key in enumerate(keys):
        if node_cls is None:
            raise UsageError(f"{where}: '{'.'.join(keys[:i])}' is a value and has no sub-keys")
        names = field_names(node_cls)
        if key not in names:
            at = ".".join(keys[:i]) or "the top level"
            raise UsageError(f"{where}: unknown key '{key}' in {at}; allowed: {', '.join(names)}")
        hint = typing.get_type_hints(node_cls)[key]
        inner = _dataclass_of(hint)
        if i == len(keys) - 1:
            if typing.get_origin(hint) is list and not isinstance(value, list):
                current = getattr(node_cls(), key, None) if _has_defaults(node_cls) else None
                example = f"; now {current!r}" if current is not None else ""
                raise UsageError(f"{where}: '{dotted}' is a list ({_type_name(hint)}), not {value!r}; "
                                 f"write it as {dotted}=[...]{example}")
            if inner is not None and not isinstance(value, dict):
                raise UsageError(f"{where}: '{dotted}' is a group of settings ({inner.__name__}), not a value; "
                                 f"set one of its keys: {', '.join(f'{dotted}.{n}' for n in field_names(inner))}")
            node[key] = value
        else:
            node = node.setdefault(key, {})
            node_cls = inner


def parse_set(cls: type, item: str, where: str | None = None) -> tuple[str, dict]:
    """Turns "a.b=1" into ("a.b", {"a": {"b": 1}}), checking the keys against cls."""
    where = where or f"--set {item}"
    if "=" not in item:
        raise UsageError(f"--set {item!r}: expected key=value")
    key, text = item.split("=", 1)
    key = key.strip()
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError as e:
        raise UsageError(f"{where}: cannot parse value {text!r} as YAML ({getattr(e, 'problem', e)})") from None
    tree: dict = {}
    _nested_set(tree, key, _spelled_numbers(value), cls, where)
    return key, tree


def _spelled_numbers(value: Any) -> Any:
    """"nan", "inf", "-inf" as typed on a command line (YAML reads them as strings) -> floats, so that the
    finite-number check names them, also inside lists."""
    if isinstance(value, str) and value.strip().lower() in ("nan", "inf", "+inf", "-inf", "infinity", "-infinity"):
        return float(value)
    if isinstance(value, list):
        return [_spelled_numbers(v) for v in value]
    return value


def _load_yaml(cls: type[T], *, defaults: T, where: str, filename: str | None = None, data: str | None = None) -> T:
    try:
        if filename is not None:
            return yaml_load_typed(schema=cls, filename=filename, defaults=defaults)
        return yaml_load_typed(schema=cls, data=data, defaults=defaults)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise UsageError(f"{where}: not valid YAML{at} ({getattr(e, 'problem', None) or type(e).__name__})") from None
    except KeyError as e:
        raise UsageError(f"{where}: missing key {e}") from None
    except (RuntimeError, ValueError, TypeError, AssertionError, AttributeError) as e:
        # Drake's message names the key and the expected type; keep its first line only.
        lines = str(e).strip().splitlines()
        message = lines[0] if lines else type(e).__name__
        raise UsageError(f"{where}: {message}") from None


def _load_file(cls: type[T], path: str, defaults: T, label: str) -> T:
    """``label`` names the file in errors (e.g. ``--config PATH``)."""
    if not os.path.isfile(path):
        raise UsageError(f"--config {path!r}: no such file")
    return _load_yaml(cls, filename=path, defaults=defaults, where=label)


def _file_keys(path: str) -> list[str]:
    """Dotted keys a YAML file sets (for naming the source of a bad value)."""
    try:
        with open(path) as f:
            tree = yaml.safe_load(f)
    except (OSError, yaml.YAMLError):
        return []
    keys: list[str] = []

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                keys.append(f"{prefix}{k}")
                walk(v, f"{prefix}{k}.")

    walk(tree, "")
    return keys


def _validate_naming_sources(config: Any, sources: list[tuple[str, list[str]]]) -> None:
    """validate_config, with the message prefixed by the --config/--set/flag that set the bad key."""
    try:
        validate_config(config)
    except ConfigError as e:
        for where, keys in reversed(sources):
            if any(e.key == k or e.key.startswith(k + ".") or e.key.startswith(k + "[")
                   or k.startswith(e.key + ".") for k in keys):
                raise UsageError(f"{where}: {e}") from None
        raise UsageError(str(e)) from None


def load_config(cls: type[T], file: str | None = None, sets: Sequence[str] = (), *, defaults: T | None = None,
                validate: bool = True, file_label: str | None = None) -> T:
    """Loads a config dataclass from defaults, an optional YAML file, and --set overrides; validated.
    ``file_label`` names the file in errors (default ``--config FILE``)."""
    resolve_annotations(cls)
    config = defaults if defaults is not None else cls()
    sources: list[tuple[str, list[str]]] = []
    if file is not None:
        label = file_label or f"--config {file}"
        config = _load_file(cls, file, config, label)
        sources.append((label, _file_keys(file)))
    for item in sets:  # one at a time, so that an error names its key
        key, tree = parse_set(cls, item)
        config = _load_yaml(cls, data=yaml.safe_dump(tree), defaults=config, where=f"--set {item}")
        sources.append((f"--set {item}", [key]))
    if validate:
        _validate_naming_sources(config, sources)
    return config


def dump_config(config: Any, path: str) -> None:
    """Writes the resolved config (for the run directory)."""
    with open(path, "w") as f:
        f.write(config_yaml(config))


def config_yaml(config: Any) -> str:
    """The resolved config as YAML (what ``--print-config`` prints and run directories keep)."""
    resolve_annotations(type(config))
    return yaml_dump_typed(config)


# --- the command line ----------------------------------------------------------------------------
class ConfigPrinted(Exception):
    """``--print-config``: the resolved config was printed; the command stops (exit code 0).

    ``text`` is the YAML printed; ``assignments`` the ``--set`` items the flags and ``--set`` expanded to,
    in the order they were applied."""

    def __init__(self, text: str, assignments: list[str], config: Any = None):
        super().__init__("config printed")
        self.text, self.assignments, self.config = text, assignments, config


ToSets = Callable[..., list[str]]
"""(parsed flag value[, config resolved so far[, the parsed arguments]]) -> ``--set`` items ("key=value").
It may take one, two or three arguments; it is called with as many as it takes."""


def _call_to_sets(to_sets: ToSets, value: Any, config: Any, args: argparse.Namespace) -> list[str]:
    n = len(inspect.signature(to_sets).parameters)
    return list(to_sets(*(value, config, args)[:max(1, min(n, 3))]))


@dataclass(frozen=True)
class ConfigFlag:
    """A command-line flag that is an alias of config assignments."""

    option: str
    """The flag, e.g. "--slope"."""
    to_sets: ToSets
    """Its ``--set`` spelling, from the parsed value and the config resolved before it."""
    example: str | None
    """A valid value as typed on the command line (None for a flag without a value), for tests."""


class _Assignment(argparse.Action):
    """Appends (where, to_sets, value) to ``namespace.config_assignments`` in command-line order."""

    def __init__(self, option_strings, dest, to_sets: ToSets, convert: Callable[[str], Any] | None = None,
                 const: Any = None, allowed: Sequence | None = None, **kwargs):
        self.to_sets, self.convert, self.allowed = to_sets, convert, allowed
        super().__init__(option_strings, dest, const=const, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if self.nargs == 0:
            value, where = self.const, option_string
        else:
            text = values
            try:
                value = self.convert(text) if self.convert else text
            except (ValueError, TypeError) as e:
                parser.error(f"argument {option_string}: invalid value {text!r} ({e})")
            if self.allowed is not None and value not in self.allowed:
                parser.error(f"argument {option_string}: {text!r} is not known; allowed: "
                             f"{', '.join(map(str, self.allowed))}")
            where = f"{option_string} {text}"
        items = list(getattr(namespace, "config_assignments", None) or [])
        items.append((where, self.to_sets, value))
        setattr(namespace, "config_assignments", items)


class _ConfigFile(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        files = list(getattr(namespace, "config_files", None) or [])
        files.append(values)
        setattr(namespace, "config_files", files)


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config`` (repeatable), ``--set`` (repeatable) and ``--print-config``."""
    parser.set_defaults(config_files=[], config_assignments=[])
    parser.add_argument("--config", metavar="FILE.yaml", action=_ConfigFile, dest="config_files",
                        help="YAML file layered over the defaults; repeatable (in order)")
    parser.add_argument("--set", metavar="KEY=VALUE", action=_Assignment, dest="config_assignments",
                        to_sets=lambda text: [text],
                        help="override one config field (dotted keys for nested fields); repeatable; "
                             "flags and --set apply in command-line order, after every --config")
    parser.add_argument("--print-config", action="store_true",
                        help="print the resolved config as YAML and exit")


def add_config_flag(parser: argparse.ArgumentParser, option: str, *, to_sets: ToSets, example: str | None,
                    help: str, type: Callable[[str], Any] | None = None, metavar: str | None = None,
                    choices: Sequence | None = None, takes_value: bool = True, const: Any = True) -> ConfigFlag:
    """Adds a flag that is an alias of config assignments: ``to_sets(value[, config[, args]])`` gives its
    ``--set`` items. It applies only when given, in command-line order with ``--set``. ``takes_value=False`` makes a
    switch (its value is ``const``)."""
    kwargs: dict[str, Any] = dict(dest="config_assignments", to_sets=to_sets, help=help)
    if takes_value:
        kwargs.update(convert=type, allowed=choices,
                      metavar=metavar or ("{" + ",".join(map(str, choices)) + "}" if choices else None))
    else:
        kwargs.update(nargs=0, const=const)
    parser.add_argument(option, action=_Assignment, **kwargs)
    flag = ConfigFlag(option, to_sets, example)
    flags = getattr(parser, "leglab_config_flags", [])
    parser.leglab_config_flags = flags + [flag]
    return flag


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low`` (argparse reports a bad one in one line)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is out of range; allowed: >= {low}")
        return value

    return parse


def config_flags(parser: argparse.ArgumentParser) -> list[ConfigFlag]:
    """The config-aliasing flags of a parser (for tests and help)."""
    return list(getattr(parser, "leglab_config_flags", []))


def resolve_config(cls: type[T], args: argparse.Namespace, *, base: T | None = None) -> T:
    """The config a command line describes: base (or defaults) < each --config < flags and --set in
    command-line order; validated. With ``--print-config`` prints it and raises ConfigPrinted."""
    resolve_annotations(cls)
    config = base if base is not None else cls()
    sources: list[tuple[str, list[str]]] = []
    expanded: list[str] = []
    for path in getattr(args, "config_files", None) or []:
        label = f"--config {path}"
        config = _load_file(cls, path, config, label)
        sources.append((label, _file_keys(path)))
    for where, to_sets, value in getattr(args, "config_assignments", None) or []:
        for item in _call_to_sets(to_sets, value, config, args):
            key, tree = parse_set(cls, item, where)
            config = _load_yaml(cls, data=yaml.safe_dump(tree), defaults=config, where=where)
            sources.append((where, [key]))
            expanded.append(item)
    _validate_naming_sources(config, sources)
    if getattr(args, "print_config", False):
        text = config_yaml(config)
        print(text, end="")
        raise ConfigPrinted(text, expanded, config)
    return config
