"""Errors that reach the user as one clear line (the CLI turns them into exit code 2), and the one
validation helper every config and command-line value goes through."""

from __future__ import annotations

import math
import numbers
import os
from typing import Any


class UsageError(ValueError):
    """Bad input from the user: names the bad value and what is allowed."""


NON_FINITE_MESSAGE = "non-finite state (NaN or inf)"
"""Message of a simulation failure caused by a NaN/inf state (reported as ``sim_failure``)."""


class SimulationFailure(RuntimeError):
    """A simulation reached a state it cannot go on from (e.g. NaN): reported as ``sim_failure``, never a hang."""


class WorkerFailure(RuntimeError):
    """A vector env's worker process died or stopped answering (``leglab.training.watched_vec_env``): one line,
    exit 4; a training run then says which checkpoint it resumes from."""


class ResourceUnavailable(RuntimeError):
    """Something the command needs outside leglab (a local Ray node, a cluster) did not come up: one line, exit 3."""


class ConfigError(UsageError):
    """A bad config value; ``key`` is its dotted path in the config the user typed (e.g. ``mpc.horizon``)."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


def _bound(value: float | None, default: str) -> str:
    return default if value is None else f"{value:g}"


def check_range(name: str, value: Any, low: float | None = None, high: float | None = None) -> None:
    """Raises UsageError unless value is a finite number with low <= value <= high (either bound may be
    None: unbounded on that side). NaN and +-inf are always rejected: a finite number is meant."""
    allowed = f"[{_bound(low, '-inf')}, {_bound(high, 'inf')}]"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name}={value!r} is not a number; allowed: {allowed}")
    if not math.isfinite(value):
        raise UsageError(f"{name}={value!r} is not a finite number; allowed: {allowed}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise UsageError(f"{name}={value!r} is out of range; allowed: {allowed}")


def check_choice(name: str, value: object, allowed: list | tuple | set | dict) -> None:
    """Raises UsageError unless value is one of allowed."""
    if value not in allowed:
        raise UsageError(f"{name}={value!r} is not known; allowed: {', '.join(map(str, allowed))}")


def check_output_dir(name: str, path: str) -> str:
    """Creates directory ``path`` if needed; UsageError naming the flag unless it is writable. Call it before
    any work, so that a run never fails at its end on a path."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{name} {path!r}: cannot create the directory ({e.strerror})") from None
    if not os.path.isdir(path) or not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"{name} {path!r}: not a writable directory")
    return path


def check_output_file(name: str, path: str, suffix: str | None = None) -> str:
    """UsageError naming the flag unless ``path`` (with ``suffix``, e.g. ".html") can be written: its folder
    is created if needed and must be writable, and an existing ``path`` must be a writable file."""
    if suffix is not None and not path.endswith(suffix):
        raise UsageError(f"{name} {path!r}: expected a {suffix} file name")
    folder = os.path.dirname(os.path.abspath(path))
    check_output_dir(name, folder)
    if os.path.isdir(path) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise UsageError(f"{name} {path!r}: not a writable file")
    return path
