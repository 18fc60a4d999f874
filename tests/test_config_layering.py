"""One layering for every verb: defaults < base < each --config < flags and --set in command-line order.

For every run/train/eval verb in the registry: each config flag resolves to exactly the config of its
``--set`` spelling (so a flag is an alias that applies only when given, and no flag left at its default
overwrites a ``--set``), and ``--config`` and ``--set`` take effect, ``--set`` over ``--config``.
"""

from __future__ import annotations

import pytest
import yaml

from leglab import cli
from leglab.config import ConfigPrinted, config_flags
from leglab.registry import RUNS, TASKS

VERBS = [("run", n) for n in RUNS] + [("train", n) for n in TASKS] + [("eval", n) for n in TASKS]


def resolve(verb: str, name: str, argv: list[str]) -> ConfigPrinted:
    """What ``leglab VERB NAME ARGV --print-config`` resolves (its YAML and the --set items applied)."""
    parser, handler = cli.verb_parser(verb, name, argv)
    args = parser.parse_args(argv + ["--print-config"])
    with pytest.raises(ConfigPrinted) as printed:
        handler(args)
    return printed.value


def leaf(tree, dotted: str):
    for key in dotted.split("."):
        tree = tree[key]
    return tree


def sets_of(assignments: list[str]) -> list[str]:
    return [arg for item in assignments for arg in ("--set", item)]


@pytest.mark.parametrize("verb, name", VERBS)
def test_every_flag_is_its_set_spelling(verb, name, capsys):
    parser, _ = cli.verb_parser(verb, name)
    flags = config_flags(parser)
    for flag in flags:
        argv = [flag.option] + ([flag.example] if flag.example is not None else [])
        via_flag = resolve(verb, name, argv)
        assert via_flag.assignments, f"{verb} {name} {flag.option} assigned nothing"
        via_set = resolve(verb, name, sets_of(via_flag.assignments))
        assert via_set.text == via_flag.text, f"{verb} {name}: {flag.option} differs from {via_flag.assignments}"
        tree = yaml.safe_load(via_set.text)
        for item in via_flag.assignments:  # each --set value is in the resolved config, nothing overwrote it
            key, text = item.split("=", 1)
            assert leaf(tree, key) == yaml.safe_load(text), f"{verb} {name}: {item} lost"


def _int_key(tree, prefix: str = "") -> str | None:
    """A dotted key of an integer seed in the config (else any integer leaf)."""
    found = None
    for key, value in tree.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            inner = _int_key(value, dotted + ".")
            if inner and (found is None or inner.endswith("seed")):
                found = inner
        elif isinstance(value, int) and not isinstance(value, bool):
            if key == "seed":
                return dotted
            found = found or dotted
    return found


@pytest.mark.parametrize("verb, name", VERBS)
def test_config_file_and_set_take_effect_in_order(verb, name, tmp_path, capsys):
    default = yaml.safe_load(resolve(verb, name, []).text)
    key = _int_key(default)
    assert key is not None, f"{verb} {name}: no integer key to test with"
    tree: dict = {}
    node = tree
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = 12345
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(tree))
    from_file = yaml.safe_load(resolve(verb, name, ["--config", str(path)]).text)
    assert leaf(from_file, key) == 12345
    # --set wins over --config wherever it stands on the command line
    for argv in (["--set", f"{key}=54321", "--config", str(path)], ["--config", str(path), "--set", f"{key}=54321"]):
        assert leaf(yaml.safe_load(resolve(verb, name, argv).text), key) == 54321


def test_flags_and_sets_apply_in_command_line_order(capsys):
    first = resolve("run", "humanoid-walk", ["--seed", "4", "--set", "random_forces.seed=9"])
    last = resolve("run", "humanoid-walk", ["--set", "random_forces.seed=9", "--seed", "4"])
    assert leaf(yaml.safe_load(first.text), "random_forces.seed") == 9
    assert leaf(yaml.safe_load(last.text), "random_forces.seed") == 4


def test_print_config_exits_0_and_prints_yaml(capsys):
    assert cli.main(["run", "humanoid-walk", "--set", "g1.slope_x_rad=0.05", "--print-config"]) == 0
    tree = yaml.safe_load(capsys.readouterr().out)
    assert tree["g1"]["slope_x_rad"] == 0.05
