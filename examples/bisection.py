"""The largest disturbance a controller survives, by bisection: one implementation for every push table."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass
class Bisection:
    """Outcome of ``largest_passing``."""

    passed: float | None
    """Largest magnitude that passed (None: even the lower bound failed)."""
    failed: float | None
    """Smallest magnitude seen failing (None: none failed)."""
    failure: str | None
    """How the trial at ``failed`` ended."""
    probes: list[tuple[float, str]] = field(default_factory=list)
    """Every (magnitude, outcome) tried, in order."""


def largest_passing(trial: Callable[[float], tuple[bool, str]], high: float, iterations: int, *, low: float = 0.0,
                    probe_high: bool = True, probe_low: bool = False,
                    log: Callable[[str], None] | None = None) -> Bisection:
    """Bisects [low, high] for the largest magnitude whose ``trial(m) -> (passed, outcome)`` passes, assuming
    passing is monotone. ``probe_high`` tries ``high`` first (a pass ends the search); ``probe_low`` tries
    ``low`` first (a failure ends it)."""
    result = Bisection(passed=low, failed=None, failure=None)

    def run(m: float) -> bool:
        ok, outcome = trial(m)
        result.probes.append((m, outcome))
        if log is not None:
            log(f"    {m:6.1f} -> {'passed' if ok else outcome}")
        if not ok:
            result.failed, result.failure = m, outcome
        return ok

    if probe_low and not run(low):
        result.passed = None
        return result
    if probe_high:
        if run(high):
            result.passed = high
            return result
    bad = high
    for _ in range(iterations):
        mid = 0.5 * (result.passed + bad)
        if run(mid):
            result.passed = mid
        else:
            bad = mid
    return result
