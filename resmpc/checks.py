"""Domain checks of the numeric arguments and output directories shared by the CLI and the Python API.

The CLI's argparse types (runtime/cli/args.py) and the library functions (run_simulation, run_experiment,
...) call these, so `--runs 0` and `run_simulation(..., runs=0)` are refused with the same words
("expected an integer >= 1, got 0"); the library raises UsageError, the CLI prints one line and exits 2.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

from resmpc.errors import UsageError

__all__ = ["integer_at_least", "positive_number", "number_in", "out_dir"]


def _is_int(v) -> bool:
    import numpy as np
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def integer_at_least(name: str, value, minimum: int) -> int:
    if not _is_int(value) or value < minimum:
        raise UsageError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def positive_number(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool) or not math.isfinite(v) or v <= 0:
        raise UsageError(f"{name}: expected a positive finite number, got {value!r}")
    return v


def number_in(name: str, value, lo: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool) or not math.isfinite(v) or not lo <= v <= hi:
        raise UsageError(f"{name}: expected a finite number in [{lo:g}, {hi:g}], got {value!r}")
    return v


def out_dir(path, name: str = "--out") -> Path:
    """The output directory `path` if it is one or can be created (nothing is created here): UsageError naming
    the path when it is a file, lies under a file or in a directory this process cannot write."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{p}: {name} is a file, not a directory")
    anc = p
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise UsageError(f"{p}: cannot create the {name} directory: {anc} is not a directory")
    if anc.exists() and not os.access(anc, os.W_OK | os.X_OK):
        raise UsageError(f"{p}: cannot create or write the {name} directory: {anc} is not writable")
    return p




def run_args(*, runs=None, seed=None, t_final=None, samples=None) -> None:
    """The common arguments of the closed-loop studies (None: not given / the default applies)."""
    if runs is not None:
        integer_at_least("runs", runs, 1)
    if seed is not None:
        integer_at_least("seed", seed, 0)
    if t_final is not None:
        positive_number("t_final", t_final)
    if samples is not None:
        integer_at_least("samples", samples, 1)
