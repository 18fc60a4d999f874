"""Static checks of the whole tree: ruff (configured in pyproject.toml), imports at module top, no upward imports."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("systems", "diagrams", "models", "training", "examples")
LAYER = {"systems": 1, "models": 0, "diagrams": 2, "training": 3, "examples": 4}
"""Import layers: a module may import its own layer and those below (models < systems < diagrams < training <
examples); the top-level modules (config, errors, cli, registry, ...) are foundations, except cli and registry."""
LAZY_IMPORTS = ("torch", "stable_baselines3", "ray", "matplotlib", "tqdm", "daqp", "cma", "trimesh", "tensorboard",
                "example_robot_data", "leglab._build_info", "pandas", "pyarrow")
"""Heavy or optional modules that may be imported inside a function (so that a light import stays light)."""


def _sources():
    for top in (".",) + PACKAGES:
        base = os.path.join(ROOT, top)
        for folder, dirs, files in os.walk(base):
            dirs[:] = [d for d in dirs if d not in ("__pycache__",)] if top != "." else []
            for f in files:
                if f.endswith(".py") and not (top == "." and f == "setup.py"):
                    yield os.path.relpath(os.path.join(folder, f), ROOT)


def _module(node) -> str:
    return node.names[0].name if isinstance(node, ast.Import) else (node.module or "")


@pytest.mark.skipif(shutil.which("ruff") is None and not os.path.exists(os.path.join(os.path.dirname(sys.executable), "ruff")),
                    reason="ruff is not installed (it comes with the test extras: pip install -e '.[test]')")
def test_ruff_is_clean():
    ruff = os.path.join(os.path.dirname(sys.executable), "ruff")
    result = subprocess.run([ruff if os.path.exists(ruff) else "ruff", "check", "--quiet", ROOT],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_imports_at_module_top_except_heavy_optional_ones():
    inside = []
    for path in _sources():
        tree = ast.parse(open(os.path.join(ROOT, path)).read())
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, (ast.Import, ast.ImportFrom)):
                        m = _module(node)
                        if not any(m == lazy or m.startswith(lazy + ".") for lazy in LAZY_IMPORTS):
                            inside.append(f"{path}:{node.lineno} {m}")
    assert not inside, "imports inside functions (move them to the top):\n" + "\n".join(inside)


def test_no_module_imports_a_layer_above_its_own():
    upward = []
    for path in _sources():
        layer = LAYER.get(path.split(os.sep)[0])
        if layer is None:
            continue
        for node in ast.walk(ast.parse(open(os.path.join(ROOT, path)).read())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                parts = _module(node).split(".")
                if parts[0] == "leglab" and len(parts) > 1 and LAYER.get(parts[1], -1) > layer:
                    upward.append(f"{path}:{node.lineno} imports {_module(node)}")
    assert not upward, "\n".join(upward)
