"""States placed at relative offsets from a DF horizon's feasible region boundary along random rays (issue 28).

For a pair (q, N_t) the feasible region F = {x0 : the DF problem (offline/df_rows.py) is feasible} is a
polytope, the projection of the lifted robust problem (offline/df_certificates._lifted: one variable per
absolute-value term). Built from sets.json alone, with HiGHS:
- a centre: the x0 in X of largest uniform slack of the robust rows (phase-1 LP, min t s.t. rows <= b + t);
  no centre (F empty in X) when that slack is not negative;
- per ray (direction uniform on the sphere of the box-scaled state space): t* = max t s.t. centre + t d in F;
  a ray whose states are not all in X is drawn again (the step rejects x0 outside X, RESMPC_ERR_OUTSIDE_X);
- the states centre + t* (1 -+ delta) d for every offset delta: inside (-) and outside (+) the boundary.
Each state's scaled LP margin of the full standard form (offline/df_rows.min_violation: < 0 strictly feasible,
> 0 infeasible) is what its verdict is judged by, not the side it was placed on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from resmpc.offline import df_certificates as dcert
from resmpc.offline import df_rows as dr

OFFSETS = (1e-7, 1e-6, 1e-4)
MAX_DRAWS = 20                      # directions drawn per ray kept (rays leaving F through a face of X are redrawn)
T_MAX = 1e6                         # ray length cap in box-scaled units (F is bounded: the input rows)


@dataclass(frozen=True)
class RayStates:
    """States of one pair: x (k, n), side (+1 outside, -1 inside), offset (relative), ray index, margin (LP)."""
    q: int
    n_t: int
    x: np.ndarray
    side: np.ndarray
    offset: np.ndarray
    ray: np.ndarray
    margin: np.ndarray


def _centre(rows, x_min, x_max):
    """The deepest x0 in X (largest uniform slack of the robust rows), None when F misses X."""
    n = rows.n
    A, ub, lo, hi = dcert._lifted(rows, x_min, x_max, with_t=True)
    cost = np.zeros(A.shape[1])
    cost[-1] = 1.0
    h = dcert._highs(A, ub, lo, hi, cost)
    if dcert._solve(h) is None or h.getInfo().objective_function_value >= -1e-9:
        return None
    return np.asarray(h.getSolution().col_value[:n], float)


def _ray_model(rows, centre):
    """HiGHS model of max t s.t. centre + t d in F (d set per ray by changing column t's coefficients)."""
    n = rows.n
    A, ub, lo, hi = dcert._lifted(rows, np.full(n, -np.inf), np.full(n, np.inf), with_t=False)
    A = A.tocsc()
    ub = ub - A[:, :n] @ centre
    Ax = A[:, :n].tocsc()
    B = sp.hstack([sp.csc_matrix((A.shape[0], n)), A[:, n:], sp.csc_matrix((A.shape[0], 1))]).tocsc()
    lo = np.r_[np.zeros(n), lo[n:], 0.0]
    hi = np.r_[np.zeros(n), hi[n:], T_MAX]
    cost = np.zeros(B.shape[1])
    cost[-1] = -1.0
    return dcert._highs(B, ub, lo, hi, cost), Ax


def _ray_length(h, Ax, d) -> float | None:
    """t* along d (None when the LP is not solved or the cap binds)."""
    import highspy
    col = Ax @ d
    nz = np.flatnonzero(col)
    j = h.getNumCol() - 1
    h.deleteCols(1, np.array([j], dtype=np.int32))                   # column t of the previous ray
    h.addCol(-1.0, 0.0, T_MAX, nz.size, nz.astype(np.int32), col[nz])
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    t = float(h.getSolution().col_value[j])
    return t if 0.0 < t < 0.999 * T_MAX else None


def ray_states(sets, q: int, n_t: int, rays: int, offsets=OFFSETS, seed: int = 0, qp=None) -> RayStates | None:
    """The states of the module docstring for pair (q, n_t): `rays` rays x offsets x (inside, outside), with
    their LP margins (qp: the pair's standard form, offline/qp.df_qp; built when None). None: F misses X."""
    from resmpc.offline.qp import df_qp
    rows = dr.df_rows(sets, sets.points[q], n_t)
    x_min, x_max = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    c = _centre(rows, x_min, x_max)
    if c is None:
        return None
    qp = qp if qp is not None else df_qp(sets, sets.points[q], n_t)
    h, Ax = _ray_model(rows, c)
    rng = np.random.default_rng([seed, q, n_t])
    half = (x_max - x_min) / 2.0
    xs, side, off, ray = [], [], [], []
    k = 0
    for _ in range(MAX_DRAWS * rays):
        if k == rays:
            break
        d = rng.standard_normal(rows.n)
        d = d / np.linalg.norm(d) * half
        t = _ray_length(h, Ax, d)
        if t is None:
            continue
        pts = [(c + t * (1.0 + s * delta) * d, s, delta) for delta in offsets for s in (-1.0, 1.0)]
        if not all(np.all(p >= x_min) and np.all(p <= x_max) for p, _, _ in pts):
            continue                              # the boundary of F there is (near) a face of X
        for p, s, delta in pts:
            xs.append(p)
            side.append(s)
            off.append(delta)
            ray.append(k)
        k += 1
    x = np.array(xs).reshape(-1, rows.n)
    lpm = LPMargin(qp)
    margin = np.array([lpm(xi) for xi in x])
    return RayStates(q, n_t, x, np.array(side), np.array(off), np.array(ray, int), margin)


class LPMargin:
    """offline/df_rows.min_violation of one standard-form problem, re-solved warm in one HiGHS model (same LP:
    min t s.t. l - t s <= A z <= u + t s on the inequality rows, equalities exact, s = 1 + max(|l|, |u|));
    about 10x faster than linprog's cold solve on nearby states."""

    def __init__(self, qp):
        import highspy
        from resmpc.offline.qp import bounds
        self.qp, self._bounds = qp, bounds
        l, u = bounds(qp, np.zeros(qp.n))
        A = qp.A.tocsr()
        ne = qp.n_eq
        fl, fu = np.isfinite(l), np.isfinite(u)
        fl[:ne] = False
        fu[:ne] = False
        self.fl, self.fu, self.ne = fl, fu, ne
        G = sp.vstack([A[:ne], -A[fl], A[fu]]).tocsc()
        self.nrow = G.shape[0]
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        inf = highspy.kHighsInf
        lp = highspy.HighsLp()
        nv = qp.n_var
        lp.num_col_, lp.num_row_ = nv, self.nrow
        lp.col_cost_ = np.zeros(nv)
        lp.col_lower_ = np.full(nv, -inf)
        lp.col_upper_ = np.full(nv, inf)
        lp.row_lower_ = np.full(self.nrow, -inf)
        lp.row_upper_ = np.zeros(self.nrow)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = G.indptr.astype(np.int32)
        lp.a_matrix_.index_ = G.indices.astype(np.int32)
        lp.a_matrix_.value_ = G.data.astype(float)
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = nv, self.nrow
        h.passModel(lp)
        h.addCol(1.0, -inf, inf, 0, np.zeros(0, np.int32), np.zeros(0))
        self.h, self.inf = h, inf

    def __call__(self, x0) -> float:
        import highspy
        l, u = self._bounds(self.qp, x0)
        ne, fl, fu = self.ne, self.fl, self.fu
        sc = 1 + np.maximum(np.abs(np.where(np.isfinite(l), l, 0)), np.abs(np.where(np.isfinite(u), u, 0)))
        rows = np.arange(self.nrow, dtype=np.int32)
        lo = np.r_[l[:ne], np.full(self.nrow - ne, -self.inf)]
        hi = np.r_[l[:ne], -l[fl], u[fu]]
        h = self.h
        h.changeRowsBounds(self.nrow, rows, lo, hi)
        j = h.getNumCol() - 1
        h.deleteCols(1, np.array([j], dtype=np.int32))
        col = np.r_[-sc[fl], -sc[fu]]
        h.addCol(1.0, -self.inf, self.inf, col.size, np.arange(ne, self.nrow, dtype=np.int32), col)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return float("nan")
        return float(h.getInfo().objective_function_value)
