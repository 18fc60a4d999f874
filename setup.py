"""Package discovery for the one import root ``leglab`` (the repository root is the package).

Every folder under the design card's top-level folders becomes a ``leglab.*`` package (a new folder cannot
silently drop out of the wheel), and the build writes the commit it was built from into ``leglab/_build_info.py``
so that run directories record it also when leglab is installed from a wheel.
"""

import os
import subprocess

from setuptools import find_namespace_packages, setup
from setuptools.command.build_py import build_py

TOP_LEVEL = ("systems", "diagrams", "models", "training", "examples")
"""The design card's package folders (tests/, docs/ and the tooling are not installed)."""


def packages() -> list[str]:
    found = ["leglab"]
    for top in TOP_LEVEL:
        found += [f"leglab.{top}"] + [f"leglab.{top}.{p}" for p in find_namespace_packages(top)
                                      if "__pycache__" not in p]
    return found


def git_sha() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=os.path.dirname(os.path.abspath(__file__)),
                              capture_output=True, text=True, check=True).stdout.strip() or None
    except (OSError, subprocess.CalledProcessError):
        return None


NOT_INSTALLED = ("setup.py", "README.md")
"""Files of the repository root that are not part of the ``leglab`` package."""


class BuildWithInfo(build_py):
    """build_py that also writes leglab/_build_info.py (GIT_SHA of the source tree)."""

    def find_package_modules(self, package, package_dir):
        modules = super().find_package_modules(package, package_dir)
        return [m for m in modules if not (package == "leglab" and os.path.basename(m[2]) in NOT_INSTALLED)]

    def run(self):
        super().run()
        for name in NOT_INSTALLED:
            path = os.path.join(self.build_lib, "leglab", name)
            if os.path.exists(path):
                os.unlink(path)
        if not self.editable_mode:
            path = os.path.join(self.build_lib, "leglab", "_build_info.py")
            with open(path, "w") as f:
                f.write(f'"""Written at build time."""\n\nGIT_SHA = {git_sha()!r}\n')


setup(packages=packages(), package_dir={"leglab": "."}, cmdclass={"build_py": BuildWithInfo})
