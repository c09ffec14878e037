"""Generated C DF solver (codegen/c/resmpc_df.c on resmpc.codegen.df_tables data, N_t >= 2) against the
Python constraint-generation solver (runtime/control/df_reference.py) and Clarabel on the full standard form.

A session fixture emits the DF tables of the ACC fixture sets for PAIRS, compiles the solver (strict
flags) with DAQP's core (its own flags) into a shared library and calls it through ctypes. Checked:
same verdicts (a different verdict only where the LP margin of the full problem is within BOUNDARY of 0),
|u_C - u| <= 1e-8 (1 + |u|) and the same for the cost against both Python solvers (Clarabel at 1e-14),
every infeasible verdict with a Farkas margin > 0 verified in C and confirmed by the LP, zero
RESMPC_ERR_ITER / ERR_SOLVER, bit-identical repeated calls, the warm-start variant, bad arguments, no
malloc, deterministic emit. Every generated pair with 200 x0: `make agreement` (bench/agreement.py).
"""
from __future__ import annotations

import ctypes
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from resmpc.codegen import df_tables
from resmpc.codegen.generate import generate_c
from resmpc.offline import df_certificates as dcert
from resmpc.offline import df_rows as dr
from resmpc.offline.qp import df_qp
from resmpc.runtime.control import df_reference as df_ref
from resmpc.runtime.control.reference import ReferenceSolver

ROOT = Path(__file__).resolve().parents[2]
UTOL = 1e-8
BOUNDARY = 1e-6
TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13, tol_ktratio=1e-12, max_iter=400)
PAIRS = [(0, 2), (0, 3), (0, 4), (0, 5), (10, 5), (13, 3), (16, 2), (12, 5)]
SAMPLES = 25
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
OK, INFEASIBLE, ERR_ITER, ERR_SOLVER, ERR_BAD_HORIZON, ERR_BAD_Q, ERR_NONFINITE, ERR_NULL = 0, 1, 7, 8, 6, 5, 3, 9
DOMINATED = 12
ERR_ARG, BUDGET = 10, 13
DAQP_OBJS = ("daqp", "auxiliary", "factorization")      # what the solver pulls from DAQP's core


def daqp_dir() -> Path:
    d = ROOT / "build" / "daqp_sdist" / f"daqp-{df_tables.DAQP_VERSION}" / "csrc"
    if not (d / "src" / "daqp.c").is_file():
        pytest.fail(f"DAQP sources missing in {d}: run `make daqp` (no silent skip)")
    return d


def build_df_library(sets, out: Path, pairs=None) -> tuple[Path, dict]:
    """Emit the tables for `pairs` (None: all) into out/gen and link out/libresmpc_df_test.so."""
    gen, obj = out / "gen", out / "obj"
    obj.mkdir(parents=True, exist_ok=True)
    man = generate_c(sets, gen, feedback="full", only=pairs)["df_manifest"]
    d = daqp_dir()
    objs = []
    for name in DAQP_OBJS:
        o = obj / f"daqp_{name}.o"
        subprocess.run(["gcc", "-O2", "-fPIC", "-w", "-I", str(d / "include"), "-c", str(d / "src" / f"{name}.c"),
                        "-o", str(o)], check=True)
        objs.append(o)
    for src in (ROOT / "codegen" / "c" / "resmpc_df.c", gen / "resmpc_df_data.c"):
        o = obj / f"{src.stem}.o"
        subprocess.run(["gcc", *STRICT, "-O2", "-fPIC", "-I", str(ROOT / "codegen" / "c"), "-I", str(gen),
                        "-isystem", str(d / "include"), "-c", str(src), "-o", str(o)], check=True)
        objs.append(o)
    lib = out / "libresmpc_df_test.so"
    subprocess.run(["gcc", "-shared", "-o", str(lib), *map(str, objs), "-lm"], check=True)
    return lib, man


class DFLib:
    """ctypes binding of the test library (resmpc_df_solve, _solve_ws, _last_info)."""

    def __init__(self, lib: Path, m: int):
        self.so = ctypes.CDLL(str(lib))
        D = ctypes.POINTER(ctypes.c_double)
        I = ctypes.POINTER(ctypes.c_int)
        self.D = D
        self.m = m
        self.so.resmpc_df_solve.argtypes = [ctypes.c_int, ctypes.c_int, D, D, D, I]
        self.so.resmpc_df_solve_ws.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, D, D, D, I]
        self.so.resmpc_df_last_info.argtypes = [I, I, D]
        self.so.resmpc_df_solve_below.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, D, ctypes.c_double,
                                                  D, D, I]
        self.so.resmpc_df_solve_limited.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, D, ctypes.c_double,
                                                    ctypes.c_int, ctypes.c_int, D, D, I]
        self.so.resmpc_df_last_work.argtypes = [I]

    def solve(self, q, n_t, x0, warm=None):
        x = np.ascontiguousarray(x0, dtype=float)
        u = np.full(self.m, np.nan)
        c = ctypes.c_double(np.nan)
        it = ctypes.c_int(-1)
        args = (q, n_t, x.ctypes.data_as(self.D), u.ctypes.data_as(self.D), ctypes.byref(c), ctypes.byref(it))
        st = self.so.resmpc_df_solve_ws(warm, *args) if warm is not None else self.so.resmpc_df_solve(*args)
        return st, u, c.value, it.value

    def solve_below(self, q, n_t, x0, bound, warm=None):
        x = np.ascontiguousarray(x0, dtype=float)
        u = np.full(self.m, np.nan)
        c = ctypes.c_double(np.nan)
        it = ctypes.c_int(-1)
        st = self.so.resmpc_df_solve_below(warm, q, n_t, x.ctypes.data_as(self.D), bound, u.ctypes.data_as(self.D),
                                           ctypes.byref(c), ctypes.byref(it))
        return st, u, c.value, it.value

    def solve_limited(self, q, n_t, x0, max_rounds, max_work, warm=None):
        x = np.ascontiguousarray(x0, dtype=float)
        u = np.full(self.m, np.nan)
        c = ctypes.c_double(np.nan)
        it = ctypes.c_int(-1)
        st = self.so.resmpc_df_solve_limited(warm, q, n_t, x.ctypes.data_as(self.D), float("inf"), max_rounds,
                                             max_work, u.ctypes.data_as(self.D), ctypes.byref(c), ctypes.byref(it))
        return st, u, c.value, it.value

    def work(self):
        w = ctypes.c_int(-1)
        self.so.resmpc_df_last_work(ctypes.byref(w))
        return w.value

    def info(self):
        r, k, f = ctypes.c_int(), ctypes.c_int(), ctypes.c_double()
        self.so.resmpc_df_last_info(ctypes.byref(r), ctypes.byref(k), ctypes.byref(f))
        return r.value, k.value, f.value

    def warm(self):
        buf = ctypes.create_string_buffer(1 << 16)
        self.so.resmpc_df_warm_reset(buf)
        return buf


def samples(sets, q, n_t, k):
    """x0 uniform in X shrunk towards the origin (radius factor r^2): inside and outside the regions."""
    rng = np.random.default_rng(1000 * q + n_t)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    return (lo + (hi - lo) * rng.random((k, lo.size))) * rng.random((k, 1)) ** 2


@pytest.fixture(scope="session")
def df_lib(acc, tmp_path_factory):
    lib, man = build_df_library(acc, tmp_path_factory.mktemp("df_c"), PAIRS)
    return DFLib(lib, int(acc.m)), lib, man


@pytest.fixture(scope="module")
def tight(acc):
    return ReferenceSolver(acc, settings=TIGHT)


def test_library_has_no_malloc(df_lib):
    out = subprocess.run(["nm", "-u", str(df_lib[1])], capture_output=True, text=True, check=True).stdout
    bad = [s for s in ("malloc", "calloc", "realloc", "free", "printf") if s in out]
    assert not bad, out


def test_bad_arguments(acc, df_lib):
    lib = df_lib[0]
    z = np.zeros(acc.n)
    assert lib.solve(0, 1, z)[0] == ERR_BAD_HORIZON
    assert lib.solve(0, acc.N + 1, z)[0] == ERR_BAD_HORIZON
    assert lib.solve(-1, 2, z)[0] == ERR_BAD_Q
    assert lib.solve(len(acc.points), 2, z)[0] == ERR_BAD_Q
    assert lib.solve(1, 2, z)[0] == ERR_BAD_HORIZON               # not emitted in this subset
    st, u, c, it = lib.solve(0, 2, np.array([np.nan, 0.0, 0.0]))
    assert (st, u.tolist(), c, it) == (ERR_NONFINITE, [0.0], 0.0, 0)
    assert lib.so.resmpc_df_solve(0, 2, None, None, None, None) == ERR_NULL


def test_emit_is_deterministic(acc, tmp_path):
    a = generate_c(acc, tmp_path / "a", feedback="full", only={(0, 2), (10, 5)})["df_manifest"]
    b = generate_c(acc, tmp_path / "b", feedback="full", only={(0, 2), (10, 5)})["df_manifest"]
    assert a == b
    for f in sorted((tmp_path / "a").iterdir()):
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name
    assert "%.17g" and "sha256" in (tmp_path / "a" / "resmpc_df_data.c").read_text()[:200]


@pytest.mark.parametrize("q,n_t", PAIRS)
def test_agreement(acc, df_lib, tight, q, n_t):
    lib = df_lib[0]
    rows = dr.df_rows(acc, acc.points[q], n_t)
    qp = tight.problem(q, n_t)
    n_ok = n_inf = 0
    for x0 in samples(acc, q, n_t, SAMPLES):
        st, u, c, it = lib.solve(q, n_t, x0)
        rounds, cuts, farkas = lib.info()
        assert st in (OK, INFEASIBLE), (x0.tolist(), st, rounds, cuts)
        assert np.all(np.isfinite(u)) and np.isfinite(c)
        again = lib.solve(q, n_t, x0)                       # bit-identical repeated call
        assert again[0] == st and again[1].tobytes() == u.tobytes() and again[2] == c and again[3] == it
        py = df_ref.solve(rows, x0)
        ref = tight.solve_one(q, n_t, x0)
        assert (st == OK) == (py.status == "ok"), (x0.tolist(), st, py.status)
        if (st == OK) != (ref.status == "ok"):
            assert abs(dr.min_violation(qp, x0)) <= BOUNDARY
            continue
        if st == OK:
            n_ok += 1
            for v, cost in ((py.v[0], py.cost), (ref.v[0], ref.cost)):
                assert np.all(np.abs(u - v) <= UTOL * (1 + np.abs(v))), (x0.tolist(), u, v)
                assert abs(c - cost) <= UTOL * (1 + abs(cost)), (x0.tolist(), c, cost)
        else:
            n_inf += 1
            assert farkas > df_tables.SETTINGS["farkas_tol"] and u.tolist() == [0.0] and c == 0.0
            assert dr.min_violation(qp, x0) > 0
    print(f"(q={q}, N_t={n_t}) {SAMPLES} x0: {n_ok} ok, {n_inf} infeasible")
    assert n_ok + n_inf == SAMPLES
    assert n_ok > 0 or (q, n_t) == (12, 5)          # (12, 5): infeasible at every sample (certified each time)


def test_cost_bound_stops_only_above_the_optimum(acc, df_lib, tight):
    """resmpc_df_solve_below: the weak-duality lower bound never exceeds the optimal cost (Clarabel at 1e-14), in
    any round: a bound just above the optimum never stops the solve, which then gives the unbounded solve's bits;
    a bound below it stops it (RESMPC_DOMINATED) with a cost bound between the two; infeasible stays a verdict
    or stops, never OK."""
    lib = df_lib[0]
    n_dom = n_stop_early = 0
    for q, n_t in PAIRS:
        for x0 in samples(acc, q, n_t, 12):
            base = lib.solve(q, n_t, x0)
            base_rounds = lib.info()[0]
            ref = tight.solve_one(q, n_t, x0)
            if base[0] != OK or ref.status != "ok":
                st = lib.solve_below(q, n_t, x0, -1e300)
                assert st[0] in (INFEASIBLE, DOMINATED) and st[1].tolist() == [0.0] * acc.m, (q, n_t, x0, st)
                continue
            c = ref.cost
            above = lib.solve_below(q, n_t, x0, c + 1e-9 * (1 + abs(c)))
            assert above[0] == OK, (q, n_t, x0.tolist(), above, c)
            assert above[1].tobytes() == base[1].tobytes() and above[2] == base[2] and above[3] == base[3]
            bound = c - 1e-3 * (1 + abs(c))
            below = lib.solve_below(q, n_t, x0, bound)
            assert below[0] == DOMINATED, (q, n_t, x0.tolist(), below, c)
            assert bound < below[2] <= c + 1e-9 * (1 + abs(c)) and below[1].tolist() == [0.0] * acc.m
            n_dom += 1
            n_stop_early += lib.info()[0] < base_rounds
    print(f"{n_dom} feasible x0 stopped below their optimum, {n_stop_early} before the unbounded solve's last round")
    assert n_dom > 20 and n_stop_early > 0


def test_warm_start_same_answers(acc, df_lib):
    lib = df_lib[0]
    w = lib.warm()
    q, n_t = 10, 5
    for x0 in samples(acc, 7, 3, 30):
        cold = lib.solve(q, n_t, x0)
        warm = lib.solve(q, n_t, x0, warm=w)
        assert warm[0] == cold[0]
        if cold[0] == OK:
            assert abs(warm[1][0] - cold[1][0]) <= UTOL * (1 + abs(cold[1][0]))
            assert abs(warm[2] - cold[2]) <= UTOL * (1 + abs(cold[2]))


def _walk(sets, q, n_t, seed, k=40):
    """A slow random walk through X (consecutive x0 close, as in closed loop): warm starts reuse cuts."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    x = (lo + (hi - lo) * rng.random(lo.size)) * 0.05
    out = []
    for _ in range(k):                       # drifts out and back through the feasible region's boundary
        x = np.clip(0.97 * x + 0.004 * (hi - lo) * rng.standard_normal(lo.size), lo, hi)
        out.append(x.copy())
    return out


@pytest.mark.parametrize("q,n_t", [(0, 5), (12, 5), (16, 2)])
def test_warm_walk_reuses_certificates_and_agrees(acc, df_lib, q, n_t):
    """Along a walk the warm pool (and a re-checked infeasibility certificate) gives the cold verdicts and u."""
    lib = df_lib[0]
    w = lib.warm()
    n_inf = n_reused = n_ok = 0
    for x0 in _walk(acc, q, n_t, seed=100 * q + n_t):
        cold = lib.solve(q, n_t, x0)
        warm = lib.solve(q, n_t, x0, warm=w)
        rounds = lib.info()[0]
        assert warm[0] == cold[0], (x0, cold[0], warm[0])
        assert warm[0] in (OK, INFEASIBLE)
        if cold[0] == OK:
            n_ok += 1
            assert abs(warm[1][0] - cold[1][0]) <= UTOL * (1 + abs(cold[1][0]))
            assert abs(warm[2] - cold[2]) <= UTOL * (1 + abs(cold[2]))
        else:
            n_inf += 1
            n_reused += rounds == 0                    # certified by the previous period's Farkas vector
            assert lib.info()[2] > df_tables.SETTINGS["farkas_tol"]
        again = lib.solve(q, n_t, x0, warm=ctypes.create_string_buffer(bytes(w), len(w)))
        assert again[0] == warm[0]
    print(f"(q, N_t) = ({q}, {n_t}): {n_ok} OK, {n_inf} infeasible, {n_reused} by a reused certificate")
    assert n_ok + n_inf == 40


def test_warm_pool_walk_exercises_reuse(acc, df_lib):
    """The certificate reuse is exercised: some walk reuses the previous period's certificate at an x0 where no
    offline certificate holds (the cold solve there needs rounds)."""
    lib = df_lib[0]
    reused = 0
    for q, n_t in ((0, 5), (10, 5), (13, 3)):
        for seed in range(4):
            w = lib.warm()
            for x0 in _walk(acc, q, n_t, seed=seed, k=25):
                st = lib.solve(q, n_t, x0, warm=w)[0]
                warm_rounds = lib.info()[0]
                if st == INFEASIBLE and warm_rounds == 0 and lib.solve(q, n_t, x0)[0] == INFEASIBLE \
                        and lib.info()[0] > 0:
                    reused += 1
    assert reused > 0


def test_offline_facets_decide_in_one_round(acc, df_lib):
    """(12, 5) is infeasible on all of X: its one offline certificate's cuts prove every sample cold in one round;
    at (0, 5) every sample the Python mirror finds clearly beyond a stored facet is decided in one round too, and
    every such verdict has a checked margin."""
    lib = df_lib[0]
    for x0 in samples(acc, 12, 5, 20):
        assert lib.solve(12, 5, x0)[0] == INFEASIBLE
        rounds, cuts, farkas = lib.info()
        assert rounds == 1 and cuts > 0 and farkas > df_tables.SETTINGS["farkas_tol"]
    rows = dr.df_rows(acc, acc.points[0], 5)
    cs = dcert.certificates(rows, acc.x_min, acc.x_max, df_tables.SETTINGS["warm_cuts"]).certificates
    n1 = 0
    for x0 in samples(acc, 0, 5, SAMPLES):
        if max(c.distance(x0) for c in cs) > 1e-6:
            assert lib.solve(0, 5, x0)[0] == INFEASIBLE
            rounds, _, farkas = lib.info()
            assert rounds == 1 and farkas > df_tables.SETTINGS["farkas_tol"]
            n1 += 1
    assert n1 > 0


def test_facet_pool_without_certificate_falls_back(acc, df_lib):
    """x0 clearly beyond a stored facet of (16, 2) (LP margin 0.038) whose cuts DAQP finds infeasible: before
    issue 28 C's phase 1 certified no margin for them (it read DAQP's multipliers from a stale buffer), so the
    solver started once more without the facets (6 rounds; before that fallback this was RESMPC_ERR_SOLVER, the
    one failure of a `make agreement` run). Now DAQP's ray proves it in the facets' first round."""
    lib = df_lib[0]
    x0 = np.array([-3.941241865582964, 9.813081644358318, 10.988147031022551])
    qp = df_qp(acc, acc.points[16], 2, feedback="full", bound="paper")
    assert dr.min_violation(qp, x0) > 1e-2
    assert lib.solve(16, 2, x0)[0] == INFEASIBLE
    assert lib.info()[2] > df_tables.SETTINGS["farkas_tol"] and lib.info()[0] == 1


def test_limited_solve_stops_within_its_budget(acc, df_lib):
    """resmpc_df_solve_limited: a budget that covers a solve's rounds and work gives its bits; one round or half
    the work less stops it with RESMPC_BUDGET (u0, cost 0) within the budget (work: plus at most one round's
    prediction and separation and one DAQP iteration); the cuts it found leave a warm pool that gives the cold verdict; negative
    limits are a bad argument."""
    lib = df_lib[0]
    n_stopped = 0
    for q, n_t in PAIRS:
        for x0 in samples(acc, q, n_t, 8):
            base = lib.solve(q, n_t, x0)
            rounds, work = lib.info()[0], lib.work()
            assert work > 0
            same = lib.solve_limited(q, n_t, x0, rounds, work)
            assert same[0] == base[0] and same[1].tobytes() == base[1].tobytes() and same[2:] == base[2:]
            assert lib.info()[0] == rounds and lib.work() == work
            if rounds < 2:
                continue
            for limits in ((rounds - 1, 0), (0, work // 2)):
                w = lib.warm()
                st = lib.solve_limited(q, n_t, x0, *limits, warm=w)
                assert st[0] == BUDGET and st[1].tolist() == [0.0] * acc.m and st[2] == 0.0, (q, n_t, limits, st)
                assert lib.info()[0] <= rounds - 1 if limits[0] else lib.work() < work
                n_stopped += 1
                again = lib.solve(q, n_t, x0, warm=w)
                assert again[0] == base[0], (q, n_t, x0, again, base)
                if base[0] == OK:
                    assert abs(again[1][0] - base[1][0]) <= UTOL * (1 + abs(base[1][0]))
    assert n_stopped > 20
    x0 = samples(acc, 0, 5, 1)[0]
    for limits in ((-1, 0), (0, -1)):
        assert lib.solve_limited(0, 5, x0, *limits)[0] == ERR_ARG


def test_warm_garbage_pool_is_harmless(acc, df_lib):
    """A corrupted caller-owned pool (random rows, signs, multipliers, count) never changes a verdict."""
    lib = df_lib[0]
    rng = np.random.default_rng(7)
    wc = df_tables.SETTINGS["warm_cuts"]
    for x0 in samples(acc, 12, 5, 30):
        cold = lib.solve(12, 5, x0)
        rows = rng.integers(-5, 400, wc).astype(np.int32)
        signs = rng.integers(0, 2 ** 63, wc, dtype=np.uint64)
        ys = rng.choice([0.0, 1.0, 1e300, -3.0, np.nan, np.inf], wc)
        head = np.array([12, 5, int(rng.integers(-3, wc + 4))], np.int32)
        buf = head.tobytes() + rows.tobytes() + (b"\0" * (-(12 + 4 * wc) % 8)) + signs.tobytes() + ys.tobytes()
        warm = lib.solve(12, 5, x0, warm=ctypes.create_string_buffer(buf, 1 << 16))
        assert warm[0] == cold[0]
        if cold[0] == OK:
            assert abs(warm[1][0] - cold[1][0]) <= UTOL * (1 + abs(cold[1][0]))



# pairs and rays (tests/near_boundary.ray_states, seed 0, the first 2 rays) where the solver before issue 28 gave
# RESMPC_ERR_SOLVER at LP margins of 2e-6 to 1.6e-5 (6 of these 32 x0): DAQP's multipliers were read from a buffer
# DAQP had swapped out, and the Farkas margin was not invariant to the scale of the multipliers
NEAR_PAIRS = [(7, 4), (11, 2), (10, 2), (3, 5)]


@pytest.fixture(scope="module")
def near_lib(acc, tmp_path_factory):
    lib, _ = build_df_library(acc, tmp_path_factory.mktemp("df_near"), NEAR_PAIRS)
    return DFLib(lib, int(acc.m))


@pytest.mark.slow
def test_decides_near_the_boundary(acc, near_lib, tight):
    """Issue 28 item 4: x0 at relative offsets 1e-6 and 1e-4 inside and outside each pair's feasible region along
    random rays (tests/near_boundary.py, from sets.json with HiGHS): every x0 whose LP margin is >= 1e-6 in
    magnitude gets a verdict (no RESMPC_ERR_SOLVER / ERR_ITER), every verdict agrees with the sign of the LP
    margin (an OK beyond the boundary or an INFEASIBLE inside would be wrong at any margin > 1e-9), infeasible
    ones carry a checked Farkas margin, and the Python solver decides them the same way. `make bench` runs the
    same check on every pair (bench/df_near.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    import near_boundary as nb
    n = {"ok": 0, "infeasible": 0, "undecided": 0, "decided_at_1e-6": 0}
    for q, n_t in NEAR_PAIRS:
        rs = nb.ray_states(acc, q, n_t, 2, offsets=(1e-6, 1e-4), seed=0, qp=tight.problem(q, n_t))
        assert rs is not None and len(rs.x) == 8, (q, n_t)
        rows = dr.df_rows(acc, acc.points[q], n_t)
        for x0, m in zip(rs.x, rs.margin):
            st, u, c, _ = near_lib.solve(q, n_t, x0)
            farkas = near_lib.info()[2]
            if abs(m) >= BOUNDARY:
                assert st in (OK, INFEASIBLE), (q, n_t, x0.tolist(), m, st)
                n["decided_at_1e-6"] += 1
            if st == OK:
                assert m <= 1e-9, (q, n_t, x0.tolist(), m)
                n["ok"] += 1
            elif st == INFEASIBLE:
                assert m >= -1e-9 and farkas > df_tables.SETTINGS["farkas_tol"], (q, n_t, x0.tolist(), m, farkas)
                n["infeasible"] += 1
            else:
                n["undecided"] += 1
            if abs(m) >= BOUNDARY:
                py = df_ref.solve(rows, x0)
                assert py.status == ("ok" if st == OK else "infeasible"), (q, n_t, x0.tolist(), m, py.status)
    print(f"near boundary, {len(NEAR_PAIRS)} pairs: {n}")
    assert n["ok"] > 0 and n["infeasible"] > 0 and n["decided_at_1e-6"] >= 12
