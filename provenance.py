"""Where a result came from: the commit of the code that made it."""

from __future__ import annotations

import os
import time


def git_sha() -> str | None:
    """The commit leglab runs from: the repository's HEAD read from .git (no subprocess) for a source tree or
    an editable install, else the commit written into ``leglab/_build_info.py`` when the wheel was built."""
    root = os.path.dirname(os.path.abspath(__file__))
    sha = _head(root)
    if sha is not None:
        return sha
    try:
        from leglab._build_info import GIT_SHA
    except ImportError:
        return None
    return GIT_SHA


def _head(root: str) -> str | None:
    head = os.path.join(root, ".git", "HEAD")
    try:
        with open(head) as f:
            ref = f.read().strip()
        if not ref.startswith("ref: "):
            return ref
        ref_path = os.path.join(root, ".git", ref[5:])
        if os.path.isfile(ref_path):
            with open(ref_path) as f:
                return f.read().strip()
        with open(os.path.join(root, ".git", "packed-refs")) as f:
            for line in f:
                if line.strip().endswith(ref[5:]):
                    return line.split()[0]
    except OSError:
        return None
    return None


def stamp() -> str:
    """"commit <sha12>, <UTC date and time>" for the head of a generated report."""
    sha = git_sha()
    return f"commit {sha[:12] if sha else 'unknown'}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
