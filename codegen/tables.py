"""Deterministic C literals for const tables.

Every double is written with ``%.17g`` (17 significant digits round-trip every
IEEE-754 double exactly), with a ``.0`` appended when the text would read as an
integer and ``-0.0`` kept as such, so the C compiler rebuilds the very same bits
and the same input always gives the same text (no locale, no platform repr).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["c_double", "c_int", "double_array", "int_array", "uchar_array", "pair_table", "TableError"]


class TableError(ValueError):
    """A value cannot be written as a C literal (NaN or infinity)."""


def c_double(x) -> str:
    """One double as a C literal that round-trips exactly."""
    f = float(x)
    if not math.isfinite(f):
        raise TableError(f"non-finite value {f!r} cannot be written into a C table")
    if f == 0.0:
        return "-0.0" if math.copysign(1.0, f) < 0 else "0.0"
    s = "%.17g" % f
    if float(s) != f:                      # cannot happen for IEEE doubles; guard anyway
        raise TableError(f"{f!r} does not round-trip through %.17g")
    if not any(ch in s for ch in ".eEn"):
        s += ".0"
    return s


def c_float(x) -> str:
    """One float32 value as a C float literal that round-trips exactly (x must be float32-representable)."""
    f = float(x)
    if not math.isfinite(f):
        raise TableError(f"non-finite value {f!r} cannot be written into a C table")
    if float(np.float32(f)) != f:
        raise TableError(f"{f!r} is not a float32 value")
    if f == 0.0:
        return "-0.0f" if math.copysign(1.0, f) < 0 else "0.0f"
    s = "%.9g" % f
    if float(np.float32(float(s))) != f:   # 9 significant digits round-trip every float32; guard anyway
        raise TableError(f"{f!r} does not round-trip through %.9g")
    if not any(ch in s for ch in ".eE"):
        s += ".0"
    return s + "f"


def c_int(x) -> str:
    return str(int(x))


def table_body(items: list[str], per_line: int, indent: str = "    ") -> str:
    """Comma-separated C initializer lines, per_line items each."""
    if not items:
        return ""
    lines = [indent + ", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n".join(lines)


def double_array(decl: str, values, per_line: int = 4) -> str:
    """`decl = { ... };` with the values of an array flattened in C (row-major) order.

    decl is the full declarator, e.g. ``static const resmpc_real resmpc_q0_rows[552]``.
    """
    a = np.asarray(values, dtype=float).reshape(-1)
    return f"{decl} = {{\n{table_body([c_double(v) for v in a], max(1, per_line))}\n}};\n"


def int_array(decl: str, values, per_line: int = 16) -> str:
    a = np.asarray(values).reshape(-1)
    return f"{decl} = {{\n{table_body([c_int(v) for v in a], per_line)}\n}};\n"


def uchar_array(decl: str, values, per_line: int = 32) -> str:
    a = np.asarray(values).reshape(-1)
    if np.any((a < 0) | (a > 255)):
        raise TableError("unsigned char table entries must be in 0..255")
    return f"{decl} = {{\n{table_body([c_int(v) for v in a], per_line)}\n}};\n"


def nested_double(values, inner: int) -> str:
    """Brace-nested initializer for a 2-D member (e.g. `{{1.0, 2.0}, {3.0, 4.0}}`)."""
    a = np.asarray(values, dtype=float).reshape(-1, inner)
    return "{" + ", ".join("{" + ", ".join(c_double(v) for v in row) + "}" for row in a) + "}"


def pair_table(nq: int, N: int, solvable, never, solver_entry, never_entry: str, none_entry: str) -> list[str]:
    """Initializer rows of a per-(q, N_t) dispatch table, q-major, N_t = 1..N (the N_t >= 2 solvers):
    solver_entry(q, h) for pairs with a solver, never_entry for pairs infeasible everywhere, none_entry else."""
    rows = []
    for q in range(nq):
        for h in range(1, N + 1):
            if (q, h) in solvable:
                rows.append("  " + solver_entry(q, h))
            elif (q, h) in never:
                rows.append("  " + never_entry)
            else:
                rows.append("  " + none_entry)
    return rows
