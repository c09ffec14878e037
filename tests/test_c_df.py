"""Generated C disturbance-feedback solver (resmpc_df_solve, N_t >= 2) against the Python reference.

A session fixture emits our DF C (resmpc.codegen.df_osqp.emit) from the ACC fixture sets for a
seeded subset of grid points, runs OSQP's generator into the same tmp build dir, compiles with
gcc (our files with the strict flags, OSQP's with -w) into a shared library and calls
resmpc_df_solve through a test-only ctypes binding.

Subset (time budget of `make test`, ~1 min): q0 (smallest) for every N_t = 2..5 with SAMPLES_SMALL x0, the
slowest pairs (q10 N_t = 4/5, q13 N_t = 3, q16 N_t = 2) with SAMPLES_LARGE, and q18 (every N_t >= 2
certified infeasible for all x0 in X). Every generated pair with 200 x0: `make agreement`
(bench/agreement.py). x0 drawn uniformly in X and shrunk towards the origin (radius factor r^2), so both
feasible and infeasible x0 occur. Tolerances are the agreement target, not loosened:
|u_C - u_ref| <= 1e-6 (1 + |u_ref|), |cost_C - cost_ref| <= 1e-6 (1 + |cost_ref|), same verdict.
"""
from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from resmpc.codegen import df_osqp
from resmpc.runtime.reference import ReferenceSolver

pytestmark = [pytest.mark.c, pytest.mark.slow]

RTOL = 1e-6
# No solver failure (ERR_ITER / ERR_SOLVER) is allowed where the reference finds a solution. Measured open
# limitation, named: on ~1% of the x0 the reference calls INFEASIBLE, ADMM neither reaches eps 1e-2 nor
# certifies infeasibility within the 4000-iteration stage cap -> RESMPC_ERR_ITER (a failure status, which
# resmpc_step treats like "not feasible": the same decision as the reference). Allowed there only. A verdict different from the reference is allowed
# only for x0 provably on the boundary of the feasible region: the LP minimal bound violation of the
# problem at x0 (relative, as in the reference's acceptance test) within BOUNDARY_MARGIN of 0.
BOUNDARY_MARGIN = 1e-7
SAMPLES_SMALL = 200
SAMPLES_LARGE = 40
# q0 (smallest, every N_t), the slowest pairs of the bench (q10 N_t = 4/5, q13 N_t = 3, q16 N_t = 2: the
# largest solvable DF problem, 1073 variables, 2600 rows) and q18 (every N_t >= 2 certified infeasible
# for all x0 in X -> no workspace). `make agreement` runs every generated pair with 200 x0.
PAIRS = [(0, h) for h in (2, 3, 4, 5)] + [(10, 4), (10, 5), (13, 3), (16, 2)] + \
        [(18, h) for h in (2, 3, 4, 5)]
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
OK, INFEASIBLE, ERR_ITER, ERR_SOLVER, ERR_BAD_HORIZON, ERR_BAD_Q, ERR_NONFINITE, ERR_NULL = 0, 1, 7, 8, 6, 5, 3, 9

def build_df_library(sets, out: Path, pairs) -> tuple[Path, dict]:
    gen, osq, obj = out / "gen", out / "osqp", out / "obj"
    obj.mkdir(parents=True, exist_ok=True)
    man = df_osqp.emit(sets, gen, only=set(pairs))
    df_osqp.osqp_generate(sets, osq, [tuple(x) for x in man["solvable"]])
    objs = []
    inc3 = ["-I", str(osq / "inc" / "public"), "-I", str(osq / "inc" / "private"), "-I", str(osq)]
    for f in sorted((osq / "src").glob("*.c")) + sorted(osq.glob("*_workspace.c")):
        o = obj / f"osqp_{f.stem}.o"
        subprocess.run(["gcc", "-O2", "-fPIC", "-w", *inc3, "-c", str(f), "-o", str(o)], check=True)
        objs.append(o)
    for f in sorted(gen.glob("resmpc_df*.c")):
        o = obj / f"{f.stem}.o"
        subprocess.run(["gcc", *STRICT, "-O2", "-fPIC", "-I", str(gen), "-I", str(osq / "inc" / "public"),
                        "-c", str(f), "-o", str(o)], check=True)
        objs.append(o)
    lib = out / "libresmpc_df_test.so"
    subprocess.run(["gcc", "-shared", "-o", str(lib), *map(str, objs), "-lm"], check=True)
    return lib, man


@pytest.fixture(scope="session")
def df_lib(acc, tmp_path_factory):
    lib, man = build_df_library(acc, tmp_path_factory.mktemp("df_c"), PAIRS)
    so = ctypes.CDLL(str(lib))
    f = so.resmpc_df_solve
    D = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [ctypes.c_int, ctypes.c_int, D, D, D, ctypes.POINTER(ctypes.c_int)]
    f.restype = ctypes.c_int

    def solve(q, n_t, x0):
        x = np.ascontiguousarray(x0, dtype=float)
        u = np.full(int(acc.m), np.nan)
        c = ctypes.c_double(np.nan)
        it = ctypes.c_int(-1)
        st = f(q, n_t, x.ctypes.data_as(D), u.ctypes.data_as(D), ctypes.byref(c), ctypes.byref(it))
        return st, u, c.value, it.value

    return dict(solve=solve, lib=lib, manifest=man, so=so)


@pytest.fixture(scope="session")
def ref(acc):
    return ReferenceSolver(acc)


def _samples(sets, q, n_t, k):
    rng = np.random.default_rng(1000 * q + n_t)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    return (lo + (hi - lo) * rng.random((k, lo.size))) * rng.random((k, 1)) ** 2


def test_library_has_no_malloc(df_lib):
    out = subprocess.run(["nm", "-u", str(df_lib["lib"])], capture_output=True, text=True, check=True).stdout
    bad = [s for s in ("malloc", "calloc", "realloc", "free", "printf") if s in out]
    assert not bad, out


def test_never_feasible_pairs_certified(acc, df_lib):
    never = {tuple(x) for x in df_lib["manifest"]["never"]}
    assert {(18, h) for h in (2, 3, 4, 5)} <= never            # docs/FORMULATION.md §4: q18 DF infeasible everywhere
    assert not never & {(0, h) for h in (2, 3, 4, 5)}
    st, u, c, it = df_lib["solve"](18, 3, np.zeros(acc.n))
    assert (st, u.tolist(), c, it) == (INFEASIBLE, [0.0], 0.0, 0)


def test_bad_arguments(acc, df_lib):
    solve = df_lib["solve"]
    assert solve(0, 1, np.zeros(acc.n))[0] == ERR_BAD_HORIZON
    assert solve(0, acc.N + 1, np.zeros(acc.n))[0] == ERR_BAD_HORIZON
    assert solve(-1, 2, np.zeros(acc.n))[0] == ERR_BAD_Q
    assert solve(len(acc.points), 2, np.zeros(acc.n))[0] == ERR_BAD_Q
    assert solve(1, 2, np.zeros(acc.n))[0] == ERR_BAD_HORIZON            # not generated in the subset
    st, u, c, it = solve(0, 2, np.array([np.nan, 0.0, 0.0]))
    assert (st, u.tolist(), c, it) == (ERR_NONFINITE, [0.0], 0.0, 0)
    f = df_lib["so"].resmpc_df_solve
    assert f(0, 2, None, None, None, None) == ERR_NULL


def test_emit_is_deterministic(acc, tmp_path):
    a = df_osqp.emit(acc, tmp_path / "a", only={(0, 2)})
    b = df_osqp.emit(acc, tmp_path / "b", only={(0, 2)})
    assert a == b
    for f in sorted((tmp_path / "a").iterdir()):
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name


@pytest.mark.parametrize("q,n_t", [p for p in PAIRS if p[0] != 18])
def test_agreement_with_reference(acc, df_lib, ref, q, n_t):
    k = SAMPLES_SMALL if q == 0 else SAMPLES_LARGE
    worst_u = worst_c = 0.0
    n_ok = 0
    fails, wrong = [], []
    r_qp = ref.problem(q, n_t)
    for x0 in _samples(acc, q, n_t, k):
        st, u, c, it = df_lib["solve"](q, n_t, x0)
        r = ref.solve_one(q, n_t, x0)
        assert np.all(np.isfinite(u)) and np.isfinite(c)
        assert st in (OK, INFEASIBLE, ERR_ITER, ERR_SOLVER)
        if st in (ERR_ITER, ERR_SOLVER):
            fails.append((x0.tolist(), st, r.status, it))
            assert u.tolist() == [0.0] and c == 0.0
            continue
        if (st == OK) != (r.status == "ok"):
            wrong.append((x0.tolist(), st, r.status, it, df_osqp.min_violation(r_qp, x0)))
            continue
        if st == OK:
            n_ok += 1
            worst_u = max(worst_u, abs(u[0] - r.v[0, 0]) / (1 + abs(r.v[0, 0])))
            worst_c = max(worst_c, abs(c - r.cost) / (1 + abs(r.cost)))
    print(f"(q={q}, N_t={n_t}) {k} x0: {n_ok} feasible agree, worst rel err u {worst_u:.2e} cost {worst_c:.2e}, "
          f"solver failures {len(fails)} {[(f[1], f[2], f[3]) for f in fails]}, wrong verdicts {wrong}")
    assert worst_u <= RTOL and worst_c <= RTOL
    assert all(f[2] == "infeasible" for f in fails), fails
    assert all(abs(w[4]) <= BOUNDARY_MARGIN for w in wrong), wrong
    assert 0 < n_ok < k
