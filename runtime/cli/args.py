"""argparse types of every numeric flag of the command line (one place; resmpc.checks has the domains).

    p.add_argument("--runs", type=positive_int)       # 0, -1, "ten" -> resmpc: error: simulate: argument --runs: ...

A bad value becomes one line `resmpc: error: <command>: argument --flag: expected ..., got '...'` and exit 2
(the parser's error(), runtime/cli/__init__.py); the library functions refuse the same values with the
same words (UsageError from resmpc.checks).
"""
from __future__ import annotations

import argparse

from resmpc import checks
from resmpc.errors import UsageError

__all__ = ["positive_int", "nonneg_int", "int_at_least", "positive_float", "fraction", "horizons"]


def int_at_least(minimum: int):
    def check(text: str) -> int:
        try:
            v = int(text)
        except (TypeError, ValueError):
            v = None
        if v is None or v < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return v
    check.__name__ = f"integer >= {minimum}"
    return check


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def positive_float(text: str) -> float:
    try:
        return checks.positive_number("", float(text))
    except (ValueError, UsageError):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}") from None


def fraction(text: str) -> float:
    """A finite number in [0, 1] (an omega)."""
    try:
        return checks.number_in("", float(text), 0.0, 1.0)
    except (ValueError, UsageError):
        raise argparse.ArgumentTypeError(f"expected a finite number in [0, 1], got {text!r}") from None


def horizons(text: str) -> list[int]:
    """'1,2,3' -> [1, 2, 3] (horizons N_t >= 1)."""
    try:
        hs = [int(t) for t in str(text).split(",") if t.strip()]
    except ValueError:
        hs = []
    if not hs or min(hs) < 1:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 1, got {text!r}")
    return hs
