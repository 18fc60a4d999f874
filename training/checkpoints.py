"""Training checkpoints that cannot be half-written: one directory per checkpoint, made whole, then renamed.

Layout of a run directory ``out``::

    out/checkpoints/step_000012000/   a complete checkpoint (the newest KEEP are kept; ``keep=0``: all)
        manifest.json                 {"timesteps", "algo", ..., "files": {name: {"bytes", "sha256"}}}
        model.zip, replay_buffer.pkl, vecnormalize.pkl   (the parts a run has)

Writing: every part goes into ``out/checkpoints/.tmp-<pid>-<n>/``, each file is fsync'd, the manifest is
written last, the directory is fsync'd and renamed to its final name (atomic on POSIX), then the parent
is fsync'd. An interrupt (SIGINT, crash) at any moment leaves the previous checkpoint untouched and at
most a hidden temporary directory, which the next write removes. Old checkpoints are removed by
renaming them to a hidden name first, so a half-deleted one is never mistaken for a checkpoint.

Reading (``latest``) checks the manifest against every file (size and SHA-256) and raises a one-line
UsageError naming the broken file and the previous intact checkpoint, if one is kept.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from dataclasses import dataclass
from typing import Callable

from leglab.errors import UsageError

KEEP = 2
"""Complete checkpoints kept per run (the newest ones)."""
MANIFEST = "manifest.json"
_NAME = re.compile(r"^step_(\d{9,})$")
REQUIRED_META = ("timesteps", "algo")
"""Manifest fields every checkpoint has."""


@dataclass(frozen=True)
class Checkpoint:
    """A complete, verified checkpoint directory."""

    path: str
    meta: dict

    @property
    def timesteps(self) -> int:
        return int(self.meta["timesteps"])

    def file(self, name: str) -> str | None:
        """Path of part ``name`` (e.g. "model.zip"), or None if this checkpoint has no such part."""
        return os.path.join(self.path, name) if name in self.meta["files"] else None


def folder(out: str) -> str:
    return os.path.join(out, "checkpoints")


def _fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _remove(path: str) -> None:
    """Removes a directory so that no half-deleted copy keeps a checkpoint's name."""
    hidden = os.path.join(os.path.dirname(path), f".old-{os.getpid()}-{os.path.basename(path)}")
    os.rename(path, hidden)
    shutil.rmtree(hidden, ignore_errors=True)


def _clean_hidden(base: str) -> None:
    for name in os.listdir(base):
        if name.startswith((".tmp-", ".old-")):
            shutil.rmtree(os.path.join(base, name), ignore_errors=True)


def save(out: str, timesteps: int, parts: dict[str, Callable[[str], None]], meta: dict, keep: int = KEEP) -> str:
    """Writes one checkpoint atomically; returns its directory.

    :param parts: file name -> ``write(path)`` (e.g. ``{"model.zip": model.save}``).
    :param meta: JSON-serializable fields of the manifest ("algo" at least); "timesteps" and "files" are added.
    :param keep: the newest complete checkpoints kept after this one is written (0: all).
    """
    base = folder(out)
    os.makedirs(base, exist_ok=True)
    _clean_hidden(base)
    final = os.path.join(base, f"step_{int(timesteps):09d}")
    tmp = os.path.join(base, f".tmp-{os.getpid()}-{int(timesteps)}")
    os.makedirs(tmp)
    files = {}
    for name, write in parts.items():
        path = os.path.join(tmp, name)
        write(path)
        with open(path, "rb+") as f:
            os.fsync(f.fileno())
        files[name] = {"bytes": os.path.getsize(path), "sha256": _digest(path)}
    manifest = dict(meta, timesteps=int(timesteps), files=files)
    with open(os.path.join(tmp, MANIFEST), "w") as f:
        json.dump(manifest, f, indent=2)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    _fsync_dir(tmp)
    if os.path.isdir(final):  # the same step written again (e.g. the end of a resumed run)
        _remove(final)
    os.rename(tmp, final)
    _fsync_dir(base)
    for old in _complete_names(base)[:-keep] if keep > 0 else []:
        _remove(os.path.join(base, old))
    return final


def _complete_names(base: str) -> list[str]:
    if not os.path.isdir(base):
        return []
    return sorted(n for n in os.listdir(base) if _NAME.match(n))


def _verify(path: str) -> Checkpoint:
    """The checkpoint at ``path``, or UsageError naming its first broken file."""
    manifest = os.path.join(path, MANIFEST)
    try:
        with open(manifest) as f:
            meta = json.load(f)
    except FileNotFoundError:
        raise UsageError(f"checkpoint {manifest!r}: missing") from None
    except (OSError, ValueError) as e:
        raise UsageError(f"checkpoint {manifest!r}: not valid JSON ({e})") from None
    if not isinstance(meta, dict) or any(k not in meta for k in REQUIRED_META + ("files",)):
        raise UsageError(f"checkpoint {manifest!r}: lacks one of {', '.join(REQUIRED_META + ('files',))}")
    for name, info in meta["files"].items():
        file = os.path.join(path, name)
        if not os.path.isfile(file):
            raise UsageError(f"checkpoint {file!r}: missing")
        if os.path.getsize(file) != info.get("bytes") or _digest(file) != info.get("sha256"):
            raise UsageError(f"checkpoint {file!r}: corrupted (size or SHA-256 differs from {MANIFEST})")
    return Checkpoint(path, meta)


def read(path: str) -> Checkpoint:
    """The checkpoint folder at ``path`` (verified against its manifest); UsageError naming a broken file."""
    return _verify(path)


def latest(out: str) -> Checkpoint | None:
    """The newest checkpoint of run ``out`` (verified), None if the run has none.

    A broken newest checkpoint raises UsageError naming the file and the previous intact one."""
    base = folder(out)
    names = _complete_names(base)
    if not names:
        return None
    try:
        return _verify(os.path.join(base, names[-1]))
    except UsageError as e:
        previous = None
        for name in reversed(names[:-1]):
            try:
                previous = _verify(os.path.join(base, name)).path
                break
            except UsageError:
                continue
        hint = (f"; the previous checkpoint {previous!r} is intact: remove {os.path.join(base, names[-1])!r} "
                f"to resume from it") if previous else "; no intact earlier checkpoint is kept"
        raise UsageError(f"{e}{hint}") from None


def run_config_path(policy_path: str) -> str | None:
    """The config.yaml a policy file was trained with: the one next to it (a run folder's final.zip, a shipped
    policy folder) or, for a checkpoint's RUN/checkpoints/step_N/model.zip, the run's RUN/config.yaml; None if
    neither exists."""
    here = os.path.dirname(os.path.abspath(policy_path))
    candidates = [here]
    if os.path.basename(os.path.dirname(here)) == "checkpoints":
        candidates.append(os.path.dirname(os.path.dirname(here)))
    for candidate in candidates:
        path = os.path.join(candidate, "config.yaml")
        if os.path.isfile(path):
            return path
    return None
