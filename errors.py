"""Errors that reach the user as one clear line (the CLI turns them into exit code 2)."""


class UsageError(ValueError):
    """Bad input from the user: names the bad value and what is allowed."""


def check_range(name: str, value: float, low: float | None = None, high: float | None = None) -> None:
    """Raises UsageError unless low <= value <= high (either bound may be None)."""
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise UsageError(f"{name}={value!r} is out of range; allowed: [{lo}, {hi}]")


def check_choice(name: str, value: object, allowed: "list | tuple | set | dict") -> None:
    """Raises UsageError unless value is one of allowed."""
    if value not in allowed:
        raise UsageError(f"{name}={value!r} is not known; allowed: {', '.join(map(str, allowed))}")
