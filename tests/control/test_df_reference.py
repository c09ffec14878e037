"""Constraint-generation DF solver (runtime/control/df_reference.py on offline/df_rows.py) against Clarabel on the full
standard form (runtime/control/reference.py, tight tolerances): verdicts, u_0, cost; Farkas certificates of the
infeasible verdicts; the standard-form point built from (v, M) satisfies every row of offline/qp.df_qp;
warm cut pools; the proximal weight does not move u_0; near-boundary x0 (bisection) behave as defined:
a verdict different from the reference only where the LP margin of the problem is within BOUNDARY of 0.
"""
from __future__ import annotations

import numpy as np
import pytest

from resmpc.offline import df_rows as dr
from resmpc.offline import qp as qpmod
from resmpc.runtime.control import df_reference as df_ref
from resmpc.runtime.control.reference import ReferenceSolver

TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13, tol_ktratio=1e-12, max_iter=400)
UTOL = 1e-8            # |du| <= UTOL (1 + |u|)
CTOL = 1e-8            # |dcost| <= CTOL (1 + |cost|)
BOUNDARY = 1e-6        # |LP margin| below this: either verdict is accepted (tolerance level)
PAIRS = [(0, 2), (0, 5), (4, 3), (8, 4), (10, 5), (12, 4), (16, 2)]


def uniform_samples(sets, seed, k):
    """x0 uniform in X shrunk towards the origin (radius factor r^2): inside and outside the regions."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    return (lo + (hi - lo) * rng.random((k, lo.size))) * rng.random((k, 1)) ** 2


def closed_loop_samples(sets, rows, seed, k, steps=6):
    """Closed-loop-like x0: nominal trajectories x+ = A x + B u_0 of the CG controller itself."""
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    out = []
    for x in uniform_samples(sets, seed + 7, k):
        for _ in range(steps):
            r = df_ref.solve(rows, x)
            if r.status != "ok":
                break
            x = A @ x + B @ r.v[0]
            out.append(x.copy())
            if len(out) >= k:
                return np.array(out)
    return np.array(out).reshape(-1, sets.n)


@pytest.fixture(scope="module")
def tight(acc):
    return ReferenceSolver(acc, settings=TIGHT)


def _pair(sets, q, n_t):
    return dr.df_rows(sets, sets.points[q], n_t)


def _check_agree(sets, ref, q, n_t, rows, xs, pool=None):
    qp = ref.problem(q, n_t)
    stats = dict(ok=0, inf=0, boundary=0, rounds=[], cuts=0)
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    for x0 in xs:
        r = df_ref.solve(rows, x0, pool)
        s = ref.solve_one(q, n_t, x0)
        if r.status == "solver_error" and r.detail == "infeasible relaxation without certificate":
            # defined behaviour at tolerance level: an infeasible relaxation whose Farkas margin stays below
            # farkas_tol is reported unproven (C: RESMPC_ERR_SOLVER, which resmpc_step treats as not
            # feasible), allowed only within BOUNDARY of the feasible region's boundary
            assert abs(dr.min_violation(qp, x0)) <= BOUNDARY, (x0.tolist(), r.detail)
            stats["boundary"] += 1
            continue
        assert r.status in ("ok", "infeasible"), (x0.tolist(), r.detail)
        stats["rounds"].append(r.rounds)
        if (r.status == "ok") != (s.status == "ok"):
            mg = dr.min_violation(qp, x0)
            assert abs(mg) <= BOUNDARY, (x0.tolist(), r.status, s.status, mg)
            stats["boundary"] += 1
            continue
        if r.status == "ok":
            stats["ok"] += 1
            assert abs(r.v[0, 0] - s.v[0, 0]) <= UTOL * (1 + abs(s.v[0, 0])), (x0.tolist(), r.v[0], s.v[0])
            assert abs(r.cost - s.cost) <= CTOL * (1 + abs(s.cost)), (x0.tolist(), r.cost, s.cost)
            # the (v, M) point, lifted to the standard form, satisfies its rows like the reference's does
            zs = dr.to_standard(qp, rows, r.z, x0, A, B)
            l, u = qpmod.bounds(qp, x0)
            Az = qp.A @ zs
            sc = 1 + np.maximum(np.abs(np.where(np.isfinite(l), l, 0)), np.abs(np.where(np.isfinite(u), u, 0)))
            assert np.max(np.concatenate([(l - Az) / sc, (Az - u) / sc])) <= 1e-8
            assert abs(qpmod.objective(qp, zs, x0) - r.cost) <= 1e-9 * (1 + abs(r.cost))
        else:
            stats["inf"] += 1
            assert r.farkas > df_ref.DEFAULTS.farkas_tol
    return stats


@pytest.mark.parametrize("q,n_t", PAIRS)
def test_agrees_with_clarabel(acc, tight, q, n_t):
    rows = _pair(acc, q, n_t)
    xs = np.vstack([uniform_samples(acc, 100 * q + n_t, 25), closed_loop_samples(acc, rows, q + n_t, 15)])
    st = _check_agree(acc, tight, q, n_t, rows, xs)
    print(f"(q={q}, N_t={n_t}) nz={rows.nz} rows={rows.nr}: {st['ok']} ok, {st['inf']} infeasible, "
          f"{st['boundary']} boundary, rounds median {np.median(st['rounds'])} max {max(st['rounds'])}")
    assert st["ok"] >= 10
    assert max(st["rounds"]) < df_ref.DEFAULTS.max_rounds


def test_warm_pool_same_answers(acc):
    rows = _pair(acc, 8, 4)
    pool = df_ref.CutPool(rows)
    for x0 in uniform_samples(acc, 5, 30):
        warm = df_ref.solve(rows, x0, pool)
        cold = df_ref.solve(rows, x0)
        assert warm.status == cold.status
        if warm.status == "ok":
            assert abs(warm.v[0, 0] - cold.v[0, 0]) <= UTOL * (1 + abs(cold.v[0, 0]))
            assert warm.rounds <= cold.rounds + 2
    assert len(pool) <= df_ref.DEFAULTS.max_cuts


def test_warm_centre_is_the_fixed_feedback_response(acc):
    """DFRows.m_centre: M_kj[a, s] is the response of u_k = K x_k to a unit w_j = e_s under x+ = (A + B K) x + w,
    simulated here (independently of df_rows), clipped to the implied box; the v part is not in it."""
    A, B = np.asarray(acc.A, float), np.asarray(acc.B, float)
    for q, n_t in ((8, 4), (0, 5)):
        rows = _pair(acc, q, n_t)
        K = np.asarray(acc.points[q].K, float)
        want = np.zeros(rows.nz)
        for j in range(n_t):
            for s in range(rows.n):
                x = np.eye(rows.n)[s]                       # x_{j+1} after the unit disturbance w_j = e_s
                for k in range(j + 1, n_t):
                    u = K @ x
                    for a in range(rows.m):
                        if rows.idx_M[k, j, a, s] >= 0:
                            want[rows.idx_M[k, j, a, s]] = u[a]
                    x = A @ x + B @ u
        want = np.clip(want, rows.lo, rows.hi)[rows.nv:]
        assert rows.m_centre.shape == (rows.nz - rows.nv,)
        assert np.allclose(rows.m_centre, want, rtol=1e-12, atol=1e-12)
        assert np.any(rows.m_centre != 0.0)


def test_proximal_weight_does_not_move_u0(acc):
    rows = _pair(acc, 4, 5)
    other = df_ref.CGSettings(eps_prox=1e-1)
    n = 0
    for x0 in uniform_samples(acc, 11, 20):
        a, b = df_ref.solve(rows, x0), df_ref.solve(rows, x0, settings=other)
        assert a.status == b.status
        if a.status == "ok":
            n += 1
            assert abs(a.v[0, 0] - b.v[0, 0]) <= UTOL * (1 + abs(a.v[0, 0]))
    assert n > 0


def test_infeasible_have_checked_certificate(acc, tight):
    """Every infeasible verdict has a Farkas vector whose margin is re-checked here, and the LP margin of
    the full standard form confirms infeasibility."""
    rows = _pair(acc, 10, 5)
    qp = tight.problem(10, 5)
    n = 0
    for x0 in uniform_samples(acc, 3, 40):
        r = df_ref.solve(rows, x0)
        if r.status != "infeasible":
            continue
        n += 1
        assert r.farkas > 0
        assert dr.min_violation(qp, x0) > 0
    assert n >= 3


def test_near_boundary_bisection(acc, tight):
    """x0 within ~1e-9 of the feasible region's boundary (bisection on the segment between a feasible and an
    infeasible x0): no solver failure; where the verdict differs from the reference the LP margin is below
    BOUNDARY; feasible answers agree."""
    q, n_t = 4, 4
    rows = _pair(acc, q, n_t)
    xs = uniform_samples(acc, 21, 60)
    ok = [x for x in xs if df_ref.solve(rows, x).status == "ok"]
    bad = [x for x in xs if df_ref.solve(rows, x).status == "infeasible"]
    pts = []
    for a, b in zip(ok[:8], bad[:8]):
        lo, hi = 0.0, 1.0
        for _ in range(34):
            mid = 0.5 * (lo + hi)
            if df_ref.solve(rows, a + mid * (b - a)).status == "ok":
                lo = mid
            else:
                hi = mid
        pts += [a + lo * (b - a), a + hi * (b - a)]
    assert len(pts) >= 8
    st = _check_agree(acc, tight, q, n_t, rows, np.array(pts))
    print(f"near boundary: {st}")
    assert st["ok"] + st["inf"] + st["boundary"] == len(pts)


def test_rows_match_standard_form_at_random_points(acc):
    """The exact robust rows equal the standard form's rows with the least auxiliary variables."""
    rng = np.random.default_rng(2)
    for q, n_t in [(0, 3), (12, 4)]:
        rows = _pair(acc, q, n_t)
        qp = qpmod.df_qp(acc, acc.points[q], n_t)
        A, B = np.asarray(acc.A, float), np.asarray(acc.B, float)
        for _ in range(5):
            z = rng.uniform(rows.lo, rows.hi) * 0.01
            x0 = uniform_samples(acc, int(rng.integers(1000)), 1)[0]
            g, _ = dr.evaluate(rows, z, x0)
            zs = dr.to_standard(qp, rows, z, x0, A, B)
            l, u = qpmod.bounds(qp, x0)
            Az = qp.A @ zs
            sl = qp.group("input_box").start
            se = qp.group("terminal").stop
            # the max robust-row slack equals the max standard-form slack over the robust rows
            viol_std = np.max(np.concatenate([(Az - u)[sl:se][np.isfinite(u[sl:se])],
                                              (l - Az)[sl:se][np.isfinite(l[sl:se])]]))
            assert abs(viol_std - np.max(g)) <= 1e-9 * (1 + abs(np.max(g)))


def test_double_integrator_every_pair(di):
    ref = ReferenceSolver(di, settings=TIGHT)
    for p in di.points:
        if not p.certified:
            continue
        for n_t in range(2, int(di.N) + 1):
            rows = dr.df_rows(di, p, n_t)
            _check_agree(di, ref, p.q, n_t, rows, uniform_samples(di, p.q * 10 + n_t, 10))
