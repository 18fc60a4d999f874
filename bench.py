"""`leglab bench`: medians, percentiles and ratios, measured in one run."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass
class BenchResult:
    """One benchmark line. `value` in `unit`; `ratio` compares against `baseline` when given."""

    name: str
    value: float
    unit: str
    p95: float | None = None
    ratio: float | None = None
    baseline: str = ""
    note: str = ""


def time_calls(fn: Callable[[], object], repeats: int, warmup: int = 3) -> np.ndarray:
    """Wall time of each call of fn, in seconds."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def vec_env_steps_per_sec(venv, steps: int, warmup: int = 1) -> float:
    """Env steps/s (all envs together) of an SB3 VecEnv stepped with zero actions, after ``warmup`` steps; the
    env is reset first and closed at the end."""
    try:
        venv.reset()
        zero = np.zeros((venv.num_envs,) + venv.action_space.shape, np.float32)
        for _ in range(warmup):
            venv.step(zero)
        t0 = time.perf_counter()
        for _ in range(steps):
            venv.step(zero)
        return venv.num_envs * steps / (time.perf_counter() - t0)
    finally:
        venv.close()


def format_results(results: list[BenchResult]) -> str:
    lines = [f"{'benchmark':48s} {'median':>12s} {'p95':>12s}  {'ratio':>8s}  note"]
    for r in results:
        p95 = f"{r.p95:.4g}" if r.p95 is not None else ""
        ratio = f"{r.ratio:.2f}x" if r.ratio is not None else ""
        note = (f"vs {r.baseline}; " if r.baseline else "") + r.note
        lines.append(f"{r.name:48s} {r.value:>9.4g} {r.unit:<2s} {p95:>12s}  {ratio:>8s}  {note}")
    return "\n".join(lines)
