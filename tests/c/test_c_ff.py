"""Generated C fixed-feedback solver (resmpc_ff_solve on DAQP, N_t >= 2; NOT IN THE PAPER) against the
Python reference ReferenceSolver(feedback="fixed").

A session fixture emits the FF data (resmpc.codegen.ff_tables.emit) from the ACC fixture sets into a tmp dir,
compiles the fixed glue codegen/c/resmpc_ff.c and the generated resmpc_ff_data.c with the strict flags and DAQP's csrc/ (from its PyPI sdist, `make daqp`; DAQP's
own flags) into a static archive, links a shared library and calls resmpc_ff_solve through a test-only
ctypes binding. Every certified q and every N_t = 2..N, 200 seeded x0 each (uniform in X shrunk towards
the origin by r^2: inside and outside the feasible regions). Tolerances are the agreement target:
same verdict, |u_C - u_ref| <= 1e-6 (1 + |u_ref|), |cost_C - cost_ref| <= 1e-6 (1 + |cost_ref|).

Measured, named: the reference stops at Clarabel's 1e-10 relative gap, which on ACC costs of ~3e5 leaves
up to ~1e-5 absolute in the cost and up to 1.8e-6 relative in u_0 (2 of the 3539 feasible samples); there
DAQP's vertex solution has the LOWER cost. Such a sample passes only if the same reference with tight
Clarabel tolerances (TIGHT) agrees with C to 1e-6 and C's cost is not above the default reference's.

Sets: build/acc/sets.json when it is up to date (not older than configs/acc.toml and offline/*.py, the
Makefile's rule; it is byte-identical to the conftest grid run), else -- or with RESMPC_TEST_FRESH_SETS=1 --
the conftest `acc_sets_path` fixture (the ~1-2 min grid). Missing DAQP sources or compiler: the fixture
fails (never a silent skip).
"""
from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from resmpc.offline import daqp_settings, ldp
from resmpc.codegen.generate import fixed_c_dir, generate_c
from resmpc.capi.status import Status
from resmpc.offline.df_rows import min_violation
from resmpc.offline import qp as qpmod
from resmpc.runtime.control.reference import ReferenceSolver

pytestmark = [pytest.mark.c, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
RTOL = 1e-6
SAMPLES = 200
BOUNDARY_MARGIN = 1e-7          # a different verdict is allowed only this close to the feasibility boundary
TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13, tol_ktratio=1e-12, max_iter=400)
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
OK, INFEASIBLE, ERR_NONFINITE, ERR_BAD_Q = Status.OK, Status.INFEASIBLE, Status.ERR_NONFINITE, Status.ERR_BAD_Q
ERR_BAD_HORIZON, ERR_ITER, ERR_SOLVER, ERR_NULL = Status.ERR_BAD_HORIZON, Status.ERR_ITER, Status.ERR_SOLVER, Status.ERR_NULL
FF_FILES = ("resmpc_ff_config.h", "resmpc_ff_data.c", "resmpc_ff_manifest.json")
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "snprintf", "puts",
             "fopen", "fwrite", "abort", "exit")


def daqp_dir() -> Path:
    d = Path(os.environ.get("RESMPC_DAQP_DIR", REPO / "build" / "daqp_sdist" / f"daqp-{daqp_settings.DAQP_VERSION}"))
    if not (d / "csrc" / "src" / "daqp.c").is_file() or not (d / "csrc" / "include" / "daqp.h").is_file():
        pytest.fail(f"DAQP {daqp_settings.DAQP_VERSION}'s C sources are not in {d}: run `make daqp` "
                    "(pip download daqp --no-binary :all: into build/daqp_sdist) or set RESMPC_DAQP_DIR")
    return d


def need_compiler() -> None:
    for tool in ("gcc", "ar", "nm", "cmake"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} not available: install it (gcc, binutils, cmake) to run the C tests")


def run(cmd, **kw):
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if p.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p


def build_library(gen: Path, out: Path, daqp: Path, defines=()) -> Path:
    """codegen/c/resmpc_ff.c + gen/resmpc_ff_data.c (strict flags) + DAQP (its csrc/, own flags, static
    archive) -> shared library."""
    inc = daqp / "csrc" / "include"
    arch = out / "libdaqp_test.a"
    if not arch.exists():
        objs = []
        for f in sorted((daqp / "csrc" / "src").glob("*.c")):
            o = out / f"daqp_{f.stem}.o"
            run(["gcc", "-O2", "-fPIC", "-w", "-I", inc, "-c", f, "-o", o])
            objs.append(o)
        run(["ar", "rcs", arch, *objs])
    tag = "_".join(d.replace("=", "") for d in defines) or "default"
    objs = []
    for src in (fixed_c_dir() / "resmpc_ff.c", gen / "resmpc_ff_data.c"):
        o = out / f"{src.stem}_{tag}.o"
        run(["gcc", *STRICT, "-O2", "-fPIC", *[f"-D{d}" for d in defines], "-I", gen, "-I", fixed_c_dir(),
             "-isystem", inc, "-c", src, "-o", o])
        objs.append(o)
    lib = out / f"libresmpc_ff_{tag}.so"
    run(["gcc", "-shared", "-o", lib, *objs, arch, "-lm"])
    return lib


class FFLib:
    def __init__(self, path: Path, n: int, m: int):
        self.path, self.n, self.m = path, n, m
        self.so = ctypes.CDLL(str(path))
        D = ctypes.POINTER(ctypes.c_double)
        self.f = self.so.resmpc_ff_solve
        self.f.argtypes = [ctypes.c_int, ctypes.c_int, D, D, D, ctypes.POINTER(ctypes.c_int)]
        self.f.restype = ctypes.c_int
        self.so.resmpc_ff_available.argtypes = [ctypes.c_int, ctypes.c_int]
        self.so.resmpc_ff_available.restype = ctypes.c_int
        self._D = D

    def solve(self, q, n_t, x0):
        x = np.ascontiguousarray(x0, dtype=float)
        u = np.full(self.m, np.nan)
        c = ctypes.c_double(np.nan)
        it = ctypes.c_int(-1)
        st = self.f(q, n_t, x.ctypes.data_as(self._D), u.ctypes.data_as(self._D), ctypes.byref(c), ctypes.byref(it))
        return st, u, c.value, it.value


@pytest.fixture(scope="session")
def ff_sets_path(request) -> Path:
    p = REPO / "build" / "acc" / "sets.json"
    deps = [REPO / "configs" / "acc.toml", *sorted((REPO / "offline").glob("*.py"))]
    if os.environ.get("RESMPC_TEST_FRESH_SETS") != "1" and p.is_file() and \
            all(p.stat().st_mtime >= d.stat().st_mtime for d in deps):
        return p
    return request.getfixturevalue("acc_sets_path")


@pytest.fixture(scope="session")
def acc(ff_sets_path):
    """This module's ACC sets (overrides conftest's `acc`: see the module docstring)."""
    from resmpc.offline.artifact import load_sets
    return load_sets(ff_sets_path)


@pytest.fixture(scope="session")
def ff_build(acc, ff_sets_path, tmp_path_factory):
    need_compiler()
    daqp = daqp_dir()
    work = tmp_path_factory.mktemp("ff_c")
    gen = work / "gen"
    items = ldp.plan(acc)
    generate_c(ff_sets_path, gen, feedback="fixed", ff_items=items)       # the one entry point (make codegen)
    man = json.loads((gen / "resmpc_ff_manifest.json").read_text())
    lib = build_library(gen, work, daqp)
    return dict(gen=gen, work=work, items=items, manifest=man, lib=FFLib(lib, int(acc.n), int(acc.m)),
                daqp=daqp)


@pytest.fixture(scope="session")
def ref(acc):
    return ReferenceSolver(acc, feedback="fixed")


@pytest.fixture(scope="session")
def tight(acc):
    return ReferenceSolver(acc, feedback="fixed", settings=TIGHT)


def _samples(sets, q, n_t, k=SAMPLES):
    rng = np.random.default_rng(1000 * q + n_t)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    return (lo + (hi - lo) * rng.random((k, lo.size))) * rng.random((k, 1)) ** 2


def _pairs(sets):
    return [(p.q, h) for p in sets.points if p.certified for h in range(2, int(sets.N) + 1)]


# ----------------------------------------------------------------------------- agreement


def test_agreement_with_reference(acc, ff_build, ref, tight):
    lib = ff_build["lib"]
    never = {tuple(x) for x in ff_build["manifest"]["never"]}
    pairs = _pairs(acc)
    assert len({q for q, _ in pairs}) == 18 and len(pairs) == 72        # ACC: 18 certified points, N = 5
    tot = dict(samples=0, feasible=0, infeasible=0, arbitrated=0, boundary=0)
    worst_u = worst_c = 0.0
    lines = []
    for q, h in pairs:
        n_ok = n_inf = 0
        wu = wc = 0.0
        for x0 in _samples(acc, q, h):
            st, u, c, it = lib.solve(q, h, x0)
            r = ref.solve_one(q, h, x0)
            assert np.all(np.isfinite(u)) and np.isfinite(c) and it >= 0
            assert st in (OK, INFEASIBLE), (q, h, x0.tolist(), st, r.status, it)   # no solver failure at all
            assert r.status in ("ok", "infeasible"), (q, h, x0.tolist(), r.status, r.detail)
            tot["samples"] += 1
            if (st == OK) != (r.status == "ok"):
                margin = min_violation(ref.problem(q, h), x0)
                assert abs(margin) <= BOUNDARY_MARGIN, (q, h, x0.tolist(), st, r.status, margin)
                tot["boundary"] += 1
                continue
            if st != OK:
                assert (u.tolist(), c) == ([0.0] * acc.m, 0.0)
                n_inf += 1
                continue
            assert (q, h) not in never
            n_ok += 1
            eu = float(np.max(np.abs(u - r.v[0]) / (1 + np.abs(r.v[0]))))
            ec = abs(c - r.cost) / (1 + abs(r.cost))
            if eu > RTOL or ec > RTOL:                     # the reference's own accuracy (module docstring)
                t = tight.solve_one(q, h, x0)
                assert t.status == "ok", (q, h, x0.tolist(), t.status)
                eu = float(np.max(np.abs(u - t.v[0]) / (1 + np.abs(t.v[0]))))
                ec = abs(c - t.cost) / (1 + abs(t.cost))
                assert c <= r.cost + RTOL * 1e-3 * (1 + abs(r.cost)), (q, h, x0.tolist(), c, r.cost)
                tot["arbitrated"] += 1
            assert eu <= RTOL and ec <= RTOL, (q, h, x0.tolist(), u, r.v[0], c, r.cost)
            wu, wc = max(wu, eu), max(wc, ec)
        if (q, h) not in never:
            assert n_ok > 0, (q, h)                       # the samples reach the feasible region
        tot["feasible"] += n_ok
        tot["infeasible"] += n_inf
        worst_u, worst_c = max(worst_u, wu), max(worst_c, wc)
        lines.append(f"(q={q}, N_t={h}) {'never ' if (q, h) in never else ''}feasible {n_ok}/{SAMPLES}, "
                     f"worst rel err u {wu:.1e} cost {wc:.1e}")
    print("\n".join(lines))
    print(f"FF agreement: {tot}, worst rel err u {worst_u:.2e} cost {worst_c:.2e}")
    assert tot["samples"] == 72 * SAMPLES


# ----------------------------------------------------------------------------- offline data


def test_condensed_qp_is_the_standard_form(acc):
    """cost(v, x0) == qp.objective(z) and the condensed rows == the standard-form inequality rows."""
    rng = np.random.default_rng(7)
    for q, h in [(0, 2), (0, 5), (7, 4), (12, 2), (18, 3)]:
        qp = qpmod.df_qp(acc, acc.points[q], h, "fixed")
        cq = ldp.condense(qp)
        for _ in range(5):
            v = rng.normal(size=cq.nv) * 5
            x0 = np.asarray(acc.x_min) + (np.asarray(acc.x_max) - np.asarray(acc.x_min)) * rng.random(acc.n)
            z = cq.Z @ v + cq.Zx @ x0 + cq.z0
            l, u = qpmod.bounds(qp, x0)
            Az = qp.A @ z
            np.testing.assert_allclose(Az[:qp.n_eq], l[:qp.n_eq], atol=1e-9)            # dynamics hold
            ob = qpmod.objective(qp, z, x0)
            assert abs(cq.cost(v, x0) - ob) <= 1e-10 * (1 + abs(ob))
            ineq = Az[qp.n_eq:]
            Gv = cq.G @ v
            lo = cq.lo + cq.Lx @ x0
            up = cq.up + cq.Ux @ x0
            fin_l, fin_u = np.isfinite(lo), np.isfinite(up)
            np.testing.assert_allclose((Gv - lo)[fin_l], (ineq - l[qp.n_eq:])[fin_l], atol=1e-8, rtol=1e-10)
            np.testing.assert_allclose((up - Gv)[fin_u], (u[qp.n_eq:] - ineq)[fin_u], atol=1e-8, rtol=1e-10)


@pytest.mark.parametrize("q,n_t", [(0, 2), (0, 3), (0, 4), (0, 5), (6, 5), (12, 2)])
def test_removed_rows_are_redundant(acc, ff_build, q, n_t):
    """Every removed row side is implied by the kept ones over x0 in X: an independent LP (HiGHS interior
    point, on the final kept set, not the sequential one) maximises its left-hand side minus bound."""
    it = next(i for i in ff_build["items"] if (i["q"], i["n_t"]) == (q, n_t))
    cq = it["cq"]
    A_all, b_all, tags = ldp.lifted_sides(cq)
    Akeep, bkeep, _ = ldp.lifted_sides(cq, keep_lo=it["keep_lo"], keep_up=it["keep_up"])
    kept = {(i, s) for i, s in tags if (it["keep_up"] if s > 0 else it["keep_lo"])[i]}
    bnds = [(None, None)] * cq.nv + list(zip(map(float, acc.x_min), map(float, acc.x_max)))
    removed = 0
    for k, tag in enumerate(tags):
        if tag in kept:
            continue
        a, b = A_all[k], b_all[k]
        r = linprog(-a, A_ub=Akeep, b_ub=bkeep, bounds=bnds, method="highs-ipm")
        assert r.status == 0, (q, n_t, tag, r.message)
        assert -r.fun <= b + 1e-7 * (1 + abs(b)), (q, n_t, tag, -r.fun, b)
        removed += 1
    assert removed > 0 and len(kept) == it["stats"]["kept"]
    assert len(it["rows"]) < cq.nr                                         # it helps: fewer DAQP rows


def test_never_feasible_pairs(acc, ff_build):
    """Pairs certified infeasible for every x0 in X (LP margin > FEAS_MARGIN) return INFEASIBLE at once,
    and their reference agrees on x0 = 0 and the vertices of X."""
    man = ff_build["manifest"]
    never = [tuple(x) for x in man["never"]]
    assert (18, 2) in never and not {(0, h) for h in range(2, 6)} & set(never)
    assert len(never) + len(man["solvable"]) == 72
    lib = ff_build["lib"]
    for q, h in never:
        assert man["tmin"][f"{q},{h}"] > ldp.FEAS_MARGIN
        assert lib.so.resmpc_ff_available(q, h) == 2
        st, u, c, it = lib.solve(q, h, np.zeros(acc.n))
        assert (st, u.tolist(), c, it) == (INFEASIBLE, [0.0] * acc.m, 0.0, 0)
    for q, h in man["solvable"]:
        assert lib.so.resmpc_ff_available(q, h) == 1


def test_bad_arguments(acc, ff_build):
    lib = ff_build["lib"]
    z = np.zeros(acc.n)
    uncert = next(p.q for p in acc.points if not p.certified)
    assert lib.solve(0, 1, z)[0] == ERR_BAD_HORIZON
    assert lib.solve(0, acc.N + 1, z)[0] == ERR_BAD_HORIZON
    assert lib.solve(-1, 2, z)[0] == ERR_BAD_Q
    assert lib.solve(len(acc.points), 2, z)[0] == ERR_BAD_Q
    assert lib.solve(uncert, 2, z)[0] == ERR_BAD_Q
    for bad in (np.nan, np.inf, -np.inf):
        st, u, c, it = lib.solve(0, 2, np.array([bad, 0.0, 0.0]))
        assert (st, u.tolist(), c, it) == (ERR_NONFINITE, [0.0], 0.0, 0)
    assert lib.f(0, 2, None, None, None, None) == ERR_NULL
    assert lib.so.resmpc_ff_available(0, 1) == 0 and lib.so.resmpc_ff_available(-1, 2) == 0


def test_history_independent(acc, ff_build):
    """Cold start on a static workspace: a result does not depend on the calls before it (bit for bit)."""
    lib = ff_build["lib"]
    xs = _samples(acc, 0, 4, 30)
    first = [lib.solve(0, 4, x) for x in xs]
    for x in xs[::-1]:
        lib.solve(5, 3, x)
        lib.solve(0, 2, -x)
    again = [lib.solve(0, 4, x) for x in xs]
    assert [(s, u.tobytes(), c, i) for s, u, c, i in first] == [(s, u.tobytes(), c, i) for s, u, c, i in again]


def test_iteration_cap(acc, ff_build):
    """Built with RESMPC_FF_MAX_ITER=2: a problem that needs more DAQP iterations returns RESMPC_ERR_ITER with
    every output written (u0 = 0, cost = 0, iterations = 2); one that needs <= 2 still solves."""
    capped = FFLib(build_library(ff_build["gen"], ff_build["work"], ff_build["daqp"], ("RESMPC_FF_MAX_ITER=2",)),
                   int(acc.n), int(acc.m))
    lib = ff_build["lib"]
    n_cap = n_ok = 0
    for x0 in _samples(acc, 0, 5, 100):
        st, u, c, it = lib.solve(0, 5, x0)
        st2, u2, c2, it2 = capped.solve(0, 5, x0)
        if st == OK and it > 2:
            assert (st2, u2.tolist(), c2, it2) == (ERR_ITER, [0.0], 0.0, 2)
            n_cap += 1
        elif st == OK:
            assert (st2, u2.tolist(), c2, it2) == (st, u.tolist(), c, it)
            n_ok += 1
        else:
            assert st2 in (INFEASIBLE, ERR_ITER) and u2.tolist() == [0.0] and c2 == 0.0
    assert n_cap > 0 and n_ok > 0
    assert max(lib.solve(0, 5, x0)[3] for x0 in _samples(acc, 0, 5, 100)) < daqp_settings.DAQP_SETTINGS["max_iter"]


def test_library_has_no_heap_or_stdio(ff_build):
    out = run(["nm", "-u", ff_build["lib"].path]).stdout
    syms = {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}
    assert not syms & set(FORBIDDEN), sorted(syms & set(FORBIDDEN))
    assert syms <= {"memset", "_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable", "__gmon_start__",
                    "__cxa_finalize"}, sorted(syms)


# ----------------------------------------------------------------------------- emitter and build


def test_emit_is_deterministic(acc, tmp_path):
    only = {(0, 2), (0, 5), (12, 2), (18, 3)}
    a = generate_c(acc, tmp_path / "a", feedback="fixed", only=only)["ff_manifest"]
    b = generate_c(acc, tmp_path / "b", feedback="fixed", only=only)["ff_manifest"]
    assert a == b
    names = sorted(f.name for f in (tmp_path / "a").iterdir())
    assert set(FF_FILES) | {"resmpc_prefix.h", "resmpc_status.h"} <= set(names)
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes(), n


def test_committed_files_match(ff_build):
    """generated_c/resmpc_ff* is byte-identical to a fresh emission from configs/acc.toml's sets."""
    committed = REPO / "generated_c"
    diff = [n for n in FF_FILES
            if not (committed / n).is_file() or (committed / n).read_bytes() != (ff_build["gen"] / n).read_bytes()]
    assert not diff, f"generated_c/{diff} differ from `resmpc codegen --feedback fixed`: regenerate (make codegen)"


def test_cmake_module(ff_sets_path, ff_build, tmp_path):
    """cmake/daqp_ff.cmake: ON builds resmpc_daqp + resmpc_ff_solve into libresmpc (strict flags) and the
    timing loop; ON without the DAQP sources fails with a message naming `make daqp`; AUTO then is OFF."""
    from resmpc.codegen import build
    from resmpc.codegen.generate import generate_c
    from resmpc.errors import BuildError
    gen = tmp_path / "generated_c"
    generate_c(ff_sets_path, gen, feedback=())
    for n in FF_FILES:
        shutil.copy(ff_build["gen"] / n, gen / n)
    # the CMake module itself (raw -D options, configure only): ON without DAQP fails, AUTO is then OFF
    base = ["-DCMAKE_BUILD_TYPE=Release", f"-DRESMPC_GENERATED_DIR={gen}", "-DRESMPC_WITH_DF=OFF"]
    with pytest.raises(BuildError) as bad:
        build.build_project(REPO, tmp_path / "b_bad", configure_only=True,
                            cmake_args=[*base, "-DRESMPC_WITH_FF=ON", f"-DRESMPC_DAQP_DIR={tmp_path / 'none'}"])
    assert "make daqp" in str(bad.value).replace("\n", " ")
    auto = build.build_project(REPO, tmp_path / "b_auto", configure_only=True,
                               cmake_args=[*base, "-DRESMPC_WITH_FF=AUTO", f"-DRESMPC_DAQP_DIR={tmp_path / 'none'}"])
    assert "RESMPC_WITH_FF=0" in auto
    bdir = tmp_path / "b_on"
    build.build(gen, bdir, feedback=("fixed",), daqp_dir=ff_build["daqp"], tests=True,
                targets=("resmpc_ff_time", "resmpc_shared"))
    so = ctypes.CDLL(str(bdir / "libresmpc.so"))
    st = so.resmpc_ff_available(ctypes.c_int(0), ctypes.c_int(2))
    assert st == 1
    out = run(["nm", "-u", bdir / "resmpc_ff_time"]).stdout
    assert not any(f" {s}@" in out or out.endswith(f" {s}") for s in ("malloc", "calloc", "free", "realloc")), out
