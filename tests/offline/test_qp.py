"""Online problems (offline/qp.py) solved by the reference (runtime/control/reference.py).

- the single-input N_t = 1 interval clip equals the general standard-form QP (Clarabel)
  on the same problem: same verdict, u and cost within 1e-6 relative (ACC, every
  certified q, random x0);
- N_t > 1 solutions are robust, checked by an independent rollout written here (no
  code of qp.py is reused): box disturbances (vertices and random) and the actual
  uncertain model x+ = (A+dA)x + (B+dB)u + d (vertex and random convex combinations,
  |d| <= delta), constraints X (k = 1..N_t-1), U (k = 0..N_t-1), X_N (k = N_t), tol 1e-7;
- structure: only l, u depend on x0, no auxiliary variable for a structurally zero or
  constant entry, fixed-feedback M = K (A+BK)^(k-1-j), cost = formulation cost, determinism.
"""
import itertools

import numpy as np
import pytest

from resmpc.offline import qp as Q
from resmpc.offline.artifact import load_sets
from resmpc.runtime.control.reference import ReferenceSolver

TOL = 1e-7


def sample_states(sets, k, rng, scales=(1.0, 0.3)):
    """k x0 samples, uniform in the state box scaled by each of `scales` in turn."""
    lo, hi = np.asarray(sets.x_min), np.asarray(sets.x_max)
    return np.array([rng.uniform(scales[i % len(scales)] * lo, scales[i % len(scales)] * hi)
                     for i in range(k)])


# ------------------------------------------------------------------ clip vs general QP


def _compare_clip(sets, n_per_q, seed):
    rng = np.random.default_rng(seed)
    clip = ReferenceSolver(sets, horizons=[1], exact_clip=True)
    gen = ReferenceSolver(sets, horizons=[1], exact_clip=False)
    n_feas = n_tot = 0
    for p in sets.certified:
        vc = clip.clip(p.q)
        for x0 in sample_states(sets, n_per_q, rng):
            a = clip.solve_one(p.q, 1, x0)
            b = gen.solve_one(p.q, 1, x0)
            r = Q.clip_solve(vc, x0)
            margin = r.hi - r.lo
            if a.status != b.status and abs(margin) < 1e-7 * (1 + abs(r.hi)):
                continue            # degenerate (interval of width ~0): verdicts may differ by tolerance
            assert b.status in ("ok", "infeasible"), (p.q, x0, b.detail)
            assert a.status == b.status, (p.q, x0, a.status, b.status, r)
            n_tot += 1
            if a.status == "ok":
                n_feas += 1
                np.testing.assert_allclose(a.v, b.v, rtol=1e-6, atol=1e-6 * max(1, abs(sets.u_max[0])))
                assert abs(a.cost - b.cost) <= 1e-6 * max(1.0, abs(a.cost)), (a.cost, b.cost)
    return n_feas, n_tot


def test_clip_equals_general_qp_acc(acc):
    n_feas, n_tot = _compare_clip(acc, 24, seed=1)
    assert n_tot >= 0.95 * 24 * len(acc.certified)
    assert 0.1 * n_tot < n_feas < n_tot, (n_feas, n_tot)       # both verdicts exercised


def test_clip_equals_general_qp_small(di, bj):
    for s in (di, bj):
        n_feas, n_tot = _compare_clip(s, 30, seed=2)
        assert n_feas > 0 and n_tot > n_feas


def test_clip_zero_row_rule(acc):
    """g_jr = 0 rows: feasible iff c_r >= 0 (constructed by zeroing one row's coefficients)."""
    p = acc.certified[0]
    vc = Q.vertex_clip(acc, p)
    g = np.array(vc.g)
    g[:, 0] = 0.0
    x0 = np.zeros(acc.n)
    c0 = np.array(vc.c0)
    ok = Q.clip_solve(Q.VertexClip(**{**vc.__dict__, "g": g}), x0)
    assert ok.feasible and ok.zero_rows_ok
    c0[0] = -1e-3 + float(np.max(vc.HA[:, 0] @ x0))       # c_0(x0) = -1e-3 < 0
    bad = Q.clip_solve(Q.VertexClip(**{**vc.__dict__, "g": g, "c0": c0}), x0)
    assert not bad.feasible and not bad.zero_rows_ok


# ------------------------------------------------------------------ independent robustness check


def _box_vertices_sample(wbar, T, rng, n_rand):
    """Disturbance sequences (T, n): all-vertex sequences (random subset), random interior ones."""
    n = len(wbar)
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    seqs = []
    for _ in range(n_rand):
        seqs.append(signs[rng.integers(len(signs), size=T)] * wbar)           # vertex sequence
        seqs.append(rng.uniform(-1, 1, size=(T, n)) * wbar)                  # interior
    seqs.append(np.zeros((T, n)))
    for s in signs:                                                          # constant vertices
        seqs.append(np.tile(s * wbar, (T, 1)))
    return seqs


def _violations(sets, point, xs, us, T):
    """Max violation of X (k=1..T-1), U (k=0..T-1), X_N (k=T) along a rollout (independent code)."""
    worst = 0.0
    for k in range(T):
        worst = max(worst, float(np.max(us[k] - sets.u_max)), float(np.max(sets.u_min - us[k])))
    for k in range(1, T):
        worst = max(worst, float(np.max(xs[k] - sets.x_max)), float(np.max(sets.x_min - xs[k])))
    worst = max(worst, float(np.max(point.H @ xs[T] - point.h)))
    return worst


def _rollout_additive(A, B, x0, v, M, w):
    T = len(v)
    xs, us = [x0], []
    for k in range(T):
        u = v[k] + sum(M[k, j] @ w[j] for j in range(k))
        us.append(u)
        xs.append(A @ xs[-1] + B @ u + w[k])
    return xs, us


def _rollout_uncertain(sets, point, x0, v, M, rng, how):
    """True uncertain model; w_k = realised x_{k+1} - A x_k - B u_k feeds the causal policy."""
    A, B = sets.A, sets.B
    T = len(v)
    xs, us, ws = [x0], [], []
    for k in range(T):
        if how == "vertex":
            dA = point.dA[rng.integers(len(point.dA))]
            dB = point.dB[rng.integers(len(point.dB))]
            d = rng.choice([-1.0, 1.0], size=sets.n) * point.delta
        else:
            dA = np.tensordot(rng.dirichlet(np.ones(len(point.dA))), point.dA, axes=1)
            dB = np.tensordot(rng.dirichlet(np.ones(len(point.dB))), point.dB, axes=1)
            d = rng.uniform(-1, 1, size=sets.n) * point.delta
        u = v[k] + sum(M[k, j] @ ws[j] for j in range(k))
        x = xs[-1]
        xn = (A + dA) @ x + (B + dB) @ u + d
        w = xn - A @ x - B @ u
        inside = np.all(x >= sets.x_min - TOL) and np.all(x <= sets.x_max + TOL) \
            and np.all(u >= sets.u_min - TOL) and np.all(u <= sets.u_max + TOL)
        if inside:        # wbar bounds dA x + dB u + d over X x U only
            assert np.all(np.abs(w) <= point.wbar + 1e-9), (w, point.wbar)
        us.append(u)
        ws.append(w)
        xs.append(xn)
    return xs, us


def _check_robust(sets, qs, n_x0, seed, feedback="full", n_rand=20, need=1):
    rng = np.random.default_rng(seed)
    solver = ReferenceSolver(sets, feedback=feedback)
    checked = 0
    for q in qs:
        p = sets.points[q]
        for x0 in sample_states(sets, n_x0, rng, scales=(0.03, 0.1, 0.2)):
            for T in range(2, sets.N + 1):
                sol = solver.solve_one(q, T, x0)
                if sol.status != "ok":
                    continue
                checked += 1
                v, M = sol.v, sol.M
                assert np.all(M[np.triu_indices(T)[0], np.triu_indices(T)[1]] == 0)   # strictly lower
                for w in _box_vertices_sample(p.wbar, T, rng, n_rand):
                    xs, us = _rollout_additive(sets.A, sets.B, x0, v, M, w)
                    assert _violations(sets, p, xs, us, T) <= TOL, (q, T, x0)
                for how in ("vertex", "convex"):
                    for _ in range(n_rand):
                        xs, us = _rollout_uncertain(sets, p, x0, v, M, rng, how)
                        assert _violations(sets, p, xs, us, T) <= TOL, (q, T, x0, how)
    assert checked >= need, checked
    return checked


def test_df_robust_acc(acc):
    qs = [p.q for p in acc.certified]
    sel = sorted({qs[0], qs[len(qs) // 3], qs[2 * len(qs) // 3], qs[-1]})
    print("checked", _check_robust(acc, sel, 6, seed=3, need=10))


def test_checker_detects_non_robust_solution(di):
    """Control of the checker: solutions of the nominal problem (wbar = 0) violate under the real wbar."""
    import dataclasses
    rng = np.random.default_rng(10)
    worst = 0.0
    for p in di.certified:
        nom = dataclasses.replace(p, wbar=0 * p.wbar)
        for T in (2, di.N):
            qp = Q.df_qp(di, nom, T)
            from resmpc.runtime.control.reference import ClarabelQP
            cq = ClarabelQP(qp)
            for x0 in sample_states(di, 6, rng, scales=(0.5, 1.0)):
                sol = cq.solve(x0)
                if sol.status != "ok":
                    continue
                for w in _box_vertices_sample(p.wbar, T, rng, 5):
                    xs, us = _rollout_additive(di.A, di.B, x0, sol.v, sol.M, w)
                    worst = max(worst, _violations(di, p, xs, us, T))
    assert worst > 100 * TOL, worst


def test_fixed_feedback_robust(acc, di):
    _check_robust(di, [p.q for p in di.certified], 6, seed=6, feedback="fixed", need=5)
    _check_robust(acc, [acc.certified[0].q], 12, seed=7, feedback="fixed", need=1)


def test_vertex_solution_robust(acc):
    """N_t = 1: x1 = (A+dA)x0 + (B+dB)v + d in X_N for vertex models and disturbance vertices."""
    rng = np.random.default_rng(8)
    solver = ReferenceSolver(acc, horizons=[1])
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=acc.n)))
    n_ok = 0
    for p in acc.certified[::4]:
        for x0 in sample_states(acc, 10, rng):
            s = solver.solve_one(p.q, 1, x0)
            if s.status != "ok":
                continue
            n_ok += 1
            u = s.v[0]
            for dA in p.dA:
                for dB in p.dB:
                    X1 = ((acc.A + dA) @ x0 + (acc.B + dB) @ u)[None, :] + signs * p.delta
                    assert np.max(X1 @ p.H.T - p.h) <= TOL
    assert n_ok > 0


# ------------------------------------------------------------------ structure


def test_structure_and_cost(acc):
    p = acc.certified[len(acc.certified) // 2]
    T = acc.N
    qp = Q.df_qp(acc, p, T)
    # only the bounds depend on x0; equalities first; the x0 dependence is only in dynamics rows
    assert qp.Lx.shape == (qp.n_row, acc.n) and qp.Ux.shape == (qp.n_row, acc.n)
    assert np.all(qp.l0[:qp.n_eq] == qp.u0[:qp.n_eq])
    dyn = qp.group("dynamics")
    assert dyn == slice(0, qp.n_eq)
    assert (qp.Lx[qp.n_eq:].nnz, qp.Ux[qp.n_eq:].nnz) == (0, 0)
    # every auxiliary variable is tied to at least one M entry (no aux for constant entries)
    lam = qp.group("lambda")
    Al = qp.A[lam].tocsc()
    mcols = set(qp.idx_M[qp.idx_M >= 0].tolist())
    for c in qp.idx_lambda:
        rows = Al[:, c].nonzero()[0]
        assert len(rows) == 2
        cols = set(Al[rows].nonzero()[1].tolist()) - {int(c)}
        assert cols and cols <= mcols
    assert qp.n_lambda == Al.shape[0] // 2
    # cost equals the formulation cost of the nominal rollout
    rng = np.random.default_rng(9)
    z = rng.standard_normal(qp.n_var)
    x0 = rng.standard_normal(acc.n)
    v = z[qp.idx_v]
    xs = [x0] + [z[qp.idx_x[k]] for k in range(T)]
    ref = sum(xs[k] @ acc.Q @ xs[k] + v[k] @ acc.R @ v[k] for k in range(T)) + xs[T] @ p.QN @ xs[T]
    assert abs(Q.objective(qp, z, x0) - ref) <= 1e-9 * abs(ref)
    # l, u affine in x0
    l1, u1 = Q.bounds(qp, x0)
    l2, u2 = Q.bounds(qp, 2 * x0)
    l0, u0 = Q.bounds(qp, 0 * x0)
    fin = np.isfinite(l1)
    np.testing.assert_allclose(l2[fin] - l0[fin], 2 * (l1[fin] - l0[fin]), atol=1e-12)
    assert np.array_equal(np.isfinite(u1), np.isfinite(qp.u0))


def test_fixed_feedback_matrices(acc):
    p = acc.certified[0]
    qp = Q.df_qp(acc, p, 4, "fixed")
    Acl = acc.A + acc.B @ p.K
    for k in range(4):
        for j in range(4):
            want = p.K @ np.linalg.matrix_power(Acl, k - 1 - j) if j < k else np.zeros_like(p.K)
            np.testing.assert_allclose(qp.M_const[k, j], want, atol=1e-14)
    assert qp.n_lambda == 0 and np.all(qp.idx_M == -1)
    assert qp.n_var == 4 * (acc.m + acc.n)


def test_deterministic(acc_sets_path):
    a, b = load_sets(acc_sets_path), load_sets(acc_sets_path)
    p, p2 = a.certified[-1], b.certified[-1]
    for T in (1, 3):
        x, y = Q.build_problems(a, p, horizons=[T])[T], Q.build_problems(b, p2, horizons=[T])[T]
        for name in ("P", "A", "Lx", "Ux"):
            m1, m2 = getattr(x, name), getattr(y, name)
            assert np.array_equal(m1.indptr, m2.indptr) and np.array_equal(m1.indices, m2.indices)
            assert np.array_equal(m1.data, m2.data)
        for name in ("q", "l0", "u0", "idx_v", "idx_x", "idx_M", "idx_lambda"):
            assert np.array_equal(getattr(x, name), getattr(y, name))


def test_uncertified_point_rejected(acc):
    bad = [p for p in acc.points if not p.certified][0]
    with pytest.raises(ValueError, match="not certified"):
        Q.vertex_qp(acc, bad)
    with pytest.raises(ValueError, match="n_t >= 2"):
        Q.df_qp(acc, acc.certified[0], 1)
