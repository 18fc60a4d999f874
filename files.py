"""Output files written atomically: a reader (or a resumed run) never sees half a file."""

from __future__ import annotations

import json
import os
from typing import Any, Callable


def atomic_write(path: str, write: Callable[[str], None], suffix: str = "") -> None:
    """write(tmp_path) then os.replace(tmp_path, path); the file gets the user's umask like any output."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = os.path.join(folder, f".tmp-{os.getpid()}-{os.path.basename(path)}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_json(path: str, data: Any) -> None:
    """``data`` as indented JSON at ``path``, atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2)

    atomic_write(path, write)
