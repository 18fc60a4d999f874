"""The wheel: built from the tree, installed non-editable into a fresh venv, it runs from another directory and
records the commit it was built from."""

from __future__ import annotations

import glob
import os
import site
import subprocess
import sys
import sysconfig
import zipfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(out), ROOT], capture_output=True, text=True, cwd=out)
    assert build.returncode == 0, build.stderr
    assert "would be ignored" not in build.stderr and "Warning" not in build.stderr, build.stderr
    (path,) = glob.glob(str(out / "leglab-*.whl"))
    return path


def test_every_package_folder_is_in_the_wheel(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    for top in ("systems", "diagrams", "models", "training", "examples"):
        for folder, _dirs, files in os.walk(os.path.join(ROOT, top)):
            if "__pycache__" in folder:
                continue
            for f in files:
                if f.endswith(".py"):
                    rel = os.path.relpath(os.path.join(folder, f), ROOT)
                    assert f"leglab/{rel}" in names, f"{rel} is missing from the wheel"
    assert "leglab/_build_info.py" in names and "leglab/setup.py" not in names
    assert any(n.endswith("g1_legs.urdf") for n in names) and any(n.endswith("cartpole/policy.zip") for n in names)


@pytest.mark.slow
def test_wheel_installed_in_a_venv_runs_from_another_directory(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", wheel],
                   check=True, capture_output=True)
    # the dependencies (drake, torch, ...) come from the test's own environment, not leglab itself
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    deps = [p for p in site.getsitepackages() + [sysconfig.get_paths()["purelib"]] if os.path.isdir(p)]
    with open(os.path.join(purelib, "leglab_test_deps.pth"), "w") as f:
        f.write("\n".join(deps) + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH="")
    where = subprocess.run([str(python), "-c", "import leglab, leglab.provenance as p; print(leglab.__file__); "
                            "print(p.git_sha())"], capture_output=True, text=True, cwd=work, env=env, check=True)
    file, sha = where.stdout.split()
    assert file.startswith(str(venv)), file
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert sha == head
    leglab = str(venv / "bin" / "leglab")
    listed = subprocess.run([leglab, "list"], capture_output=True, text=True, cwd=work, env=env)
    assert listed.returncode == 0 and "humanoid-walk" in listed.stdout, listed.stderr
    walk = subprocess.run([leglab, "run", "humanoid-walk", "--duration", "0.3", "--record", "none"],
                          capture_output=True, text=True, cwd=work, env=env, timeout=300)
    assert "humanoid-walk straight" in walk.stdout, walk.stdout + walk.stderr
    assert "Traceback" not in walk.stderr
