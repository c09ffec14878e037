"""Condensing, LP row reduction and the DAQP LDP transformation of the fixed-feedback horizons
(NOT IN THE PAPER: docs/FORMULATION.md §4 option), the offline maths behind resmpc.codegen.ff_tables.


`feedback = "fixed"` (resmpc.offline.qp.df_qp): M_kj = K_q (A + B K_q)^(k-1-j) is fixed offline, only
the nominal inputs v are free -- pure constraint tightening. Per (q, N_t) the problem is condensed
offline to a small dense QP in v (n_v = N_t m variables):

    minimise   1/2 v' H v + (F x0 + f0)' v + x0' Y x0 + y1' x0 + c
    subject to lo + Lx x0 <= G v <= up + Ux x0          (one row per two-sided pair)

whose value is exactly the docs/FORMULATION.md §4 cost (qp.objective: x0' Q x0 included, as in
runtime/control/reference.py), and the rows are reduced offline:

* (q, N_t) that are infeasible for EVERY x0 in X (LP: min over (v, x0 in X) of the largest bound
  violation > FEAS_MARGIN) get no tables and return RESMPC_INFEASIBLE at once;
* structurally redundant row sides (never active for any x0 in X) are removed: cdd's LP-based
  redundancy test (`cdd.redundant_rows`, in C) on the lifted polytope {(v, x0): every side, x0 in X}
  proposes a maximal set whose removal leaves that polytope -- hence the feasible set at every x0 in X
  and the optimum -- unchanged; then every proposed side is proved by its own HiGHS LP over the kept
  sides and X (max of its left-hand side minus its bound <= REDUNDANCY_TOL (1 + |bound|), tolerances
  1e-10) and kept if the proof fails. ACC: 59-207 rows -> 16-45 (tests/c/test_c_ff.py re-checks removed
  sides with an independent interior-point LP).

The dense QP is then turned offline into DAQP's LDP (what DAQP's own setup would compute, done here
so that the C side has no setup, no malloc and no factorisation): H = R'R (R upper), Rinv = R^-1,
M = G Rinv with rows normalised (scaling_i = 1 / ||(G Rinv)_i||), v = Rinv' f(x0) and
d = scaling * bound(x0) + M v -- all affine in x0, so online d = d0 + D x0 (n_x flops per row),
v = V x0 + v0, DAQP's dual active-set core `daqp_ldp` on a workspace whose every array is a
static buffer of ours or one of our const tables, then x = Rinv (u - v) (`ldp2qp_solution`).
Every product is summed with math.fsum (correctly rounded), so the tables do not depend on the BLAS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from resmpc.offline import qp as qpmod
from resmpc.offline.daqp_settings import INF
from resmpc.progress import progress_bar

__all__ = ["FEAS_MARGIN", "REDUNDANCY_TOL", "CondensedQP", "condense", "lifted_sides", "never_feasible",
           "reduce_rows", "chol_upper", "inv_upper", "ldp_tables", "plan", "dot", "mm", "mv"]

FEAS_MARGIN = 1e-4          # LP min violation above this: infeasible for every x0 in X
REDUNDANCY_TOL = 1e-9       # a side is redundant when max(lhs - bound) <= REDUNDANCY_TOL (1 + |bound|)
_HIGHS = dict(primal_feasibility_tolerance=1e-10, dual_feasibility_tolerance=1e-10)


# ----------------------------------------------------------------------------- exact-rounded helpers


def dot(a, b) -> float:
    """Correctly rounded dot product (math.fsum of the exactly rounded products): no BLAS dependence."""
    return math.fsum(float(x) * float(y) for x, y in zip(a, b))


def mm(A, B) -> np.ndarray:
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    out = np.zeros((A.shape[0], B.shape[1]))
    Bt = B.T.tolist()
    for i, row in enumerate(A.tolist()):
        nz = [(k, a) for k, a in enumerate(row) if a != 0.0]
        for j, col in enumerate(Bt):
            out[i, j] = math.fsum(a * col[k] for k, a in nz)
    return out


def mv(A, x) -> np.ndarray:
    return mm(A, np.asarray(x, float).reshape(-1, 1))[:, 0]


# ----------------------------------------------------------------------------- condensing


@dataclass(frozen=True, eq=False)
class CondensedQP:
    """Dense QP in v of one fixed-feedback (q, N_t) problem (module docstring); rows are inequalities.

    Exactly qp.objective: cost(v, x0) = 1/2 v'Hv + (F x0 + f0)'v + x0'Y x0 + y1'x0 + c, and the
    standard-form decision vector is z = Z v + Zx x0 + z0 (nominal states from the equalities).
    """
    q: int
    n_t: int
    n: int
    m: int
    G: np.ndarray        # (r, nv)
    lo: np.ndarray       # (r,) -inf: none
    Lx: np.ndarray       # (r, n)
    up: np.ndarray       # (r,) +inf: none
    Ux: np.ndarray       # (r, n)
    H: np.ndarray        # (nv, nv)
    F: np.ndarray        # (nv, n)
    f0: np.ndarray       # (nv,)
    Y: np.ndarray        # (n, n)
    y1: np.ndarray       # (n,)
    c: float
    Z: np.ndarray        # (n_var, nv)
    Zx: np.ndarray       # (n_var, n)
    z0: np.ndarray       # (n_var,)

    @property
    def nv(self) -> int:
        return int(self.G.shape[1])

    @property
    def nr(self) -> int:
        return int(self.G.shape[0])

    def cost(self, v, x0) -> float:
        v, x0 = np.asarray(v, float), np.asarray(x0, float)
        return float(0.5 * v @ self.H @ v + (self.F @ x0 + self.f0) @ v + x0 @ self.Y @ x0 + self.y1 @ x0 + self.c)


def condense(qp) -> CondensedQP:
    """Eliminate the nominal states of a fixed-feedback StandardQP (its equalities, forward order)."""
    if qp.kind != "fixed":
        raise ValueError(f"condense needs a fixed-feedback problem (df_qp(..., feedback='fixed')), got {qp.kind!r}")
    n, m, ne = qp.n, qp.m, qp.n_eq
    A = qp.A.toarray()
    nvar = A.shape[1]
    iv = np.asarray(qp.idx_v, np.int64).reshape(-1)
    ix = np.setdiff1d(np.arange(nvar), iv)
    if len(ix) != ne:
        raise ValueError(f"(q={qp.q_index}, N_t={qp.n_t}): {ne} equalities for {len(ix)} state variables")
    E = A[:ne]
    Ev, Ex = E[:, iv], E[:, ix]
    if np.any(np.triu(Ex, 1) != 0.0) or np.any(np.diag(Ex) == 0.0):
        raise ValueError(f"(q={qp.q_index}, N_t={qp.n_t}): the dynamics equalities are not lower triangular "
                         "in the state variables (expected x_{k+1} - A x_k - B v_k = 0 in forward order)")
    if np.any(qp.l0[:ne] != qp.u0[:ne]) or (qp.Lx.tocsr()[:ne] != qp.Ux.tocsr()[:ne]).nnz:
        raise ValueError("equality rows with l != u")
    Lx_all, Ux_all = qp.Lx.toarray(), qp.Ux.toarray()
    rhs = np.hstack([-Ev, Lx_all[:ne], qp.l0[:ne].reshape(-1, 1)])     # Ex [Zv; Zxx; z0x] = rhs
    sol = np.zeros_like(rhs)
    for i in range(ne):                                                # forward substitution (fsum)
        nzj = [j for j in range(i) if Ex[i, j] != 0.0]
        for c in range(rhs.shape[1]):
            s = math.fsum([float(rhs[i, c])] + [-float(Ex[i, j]) * float(sol[j, c]) for j in nzj])
            sol[i, c] = s / Ex[i, i]
    nv = len(iv)
    Z = np.zeros((nvar, nv))
    Zx = np.zeros((nvar, n))
    z0 = np.zeros(nvar)
    Z[iv, np.arange(nv)] = 1.0
    Z[ix] = sol[:, :nv]
    Zx[ix] = sol[:, nv:nv + n]
    z0[ix] = sol[:, -1]
    Ai = A[ne:]
    G = mm(Ai, Z)
    Az0 = mv(Ai, z0)
    AZx = mm(Ai, Zx)
    lo = np.asarray(qp.l0[ne:], float) - Az0
    up = np.asarray(qp.u0[ne:], float) - Az0
    Lx = Lx_all[ne:] - AZx
    Ux = Ux_all[ne:] - AZx
    lo[~np.isfinite(qp.l0[ne:])] = -np.inf
    up[~np.isfinite(qp.u0[ne:])] = np.inf
    P = qp.P.toarray()
    qv = np.asarray(qp.q, float)
    PZ = mm(P, Z)
    H = mm(Z.T, PZ)
    H = 0.5 * (H + H.T)
    PZx = mm(P, Zx)
    Pz0q = mv(P, z0) + qv
    F = mm(Z.T, PZx)
    f0 = mv(Z.T, Pz0q)
    Y = 0.5 * mm(Zx.T, PZx) + np.asarray(qp.Qx0, float)
    Y = 0.5 * (Y + Y.T)
    y1 = mv(Zx.T, Pz0q)
    c = 0.5 * dot(z0, mv(P, z0)) + dot(qv, z0) + float(qp.c0)
    return CondensedQP(int(qp.q_index), int(qp.n_t), n, m, G, lo, Lx, up, Ux, H, F, f0, Y, y1, float(c),
                       Z, Zx, z0)


# ----------------------------------------------------------------------------- row reduction (LPs)


def lifted_sides(cq: CondensedQP, rows=None, keep_lo=None, keep_up=None):
    """Half-spaces a'y <= b over y = (v, x0): upper sides G v - Ux x0 <= up, lower -G v + Lx x0 <= -lo.

    Returns (Aub (k, nv + n), bub (k,), tags [(row, +1 upper | -1 lower)])."""
    rows = range(cq.nr) if rows is None else rows
    out, b, tags = [], [], []
    for i in rows:
        if np.isfinite(cq.up[i]) and (keep_up is None or keep_up[i]):
            out.append(np.r_[cq.G[i], -cq.Ux[i]]); b.append(cq.up[i]); tags.append((int(i), 1))
        if np.isfinite(cq.lo[i]) and (keep_lo is None or keep_lo[i]):
            out.append(np.r_[-cq.G[i], cq.Lx[i]]); b.append(-cq.lo[i]); tags.append((int(i), -1))
    width = cq.nv + cq.n
    return (np.array(out).reshape(-1, width), np.array(b, float), tags)


def never_feasible(cq: CondensedQP, x_min, x_max) -> tuple[bool, float]:
    """LP: min t s.t. every side violated by at most t, over (v, x0 in X). (infeasible for all x0, t*)."""
    Aub, bub, _ = lifted_sides(cq)
    k = len(bub)
    Aub = np.hstack([Aub, -np.ones((k, 1))])
    c = np.zeros(cq.nv + cq.n + 1)
    c[-1] = 1.0
    bnds = [(None, None)] * cq.nv + list(zip(map(float, x_min), map(float, x_max))) + [(0, None)]
    r = linprog(c, A_ub=Aub, b_ub=bub, bounds=bnds, method="highs")
    if r.status != 0:
        raise RuntimeError(f"(q={cq.q}, N_t={cq.n_t}) feasibility LP failed: {r.message}")
    return bool(r.fun > FEAS_MARGIN), float(r.fun)


def reduce_rows(cq: CondensedQP, x_min, x_max, verify: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """Redundant row sides (see the module docstring). Returns (keep_lo, keep_up, stats).

    cdd's redundancy test (one LP per side, in C: `cdd.redundant_rows`, a maximal set whose removal
    leaves the lifted polytope {(v, x0): sides, x0 in X} unchanged) proposes the removed sides; with
    verify, every removed side is then re-proved by a HiGHS LP (tight tolerances) over the kept sides and
    X -- max of its left-hand side minus its bound <= REDUNDANCY_TOL (1 + |bound|) -- and put back if not.
    """
    import cdd
    nv, n = cq.nv, cq.n
    x_min, x_max = np.asarray(x_min, float), np.asarray(x_max, float)
    Aall, ball, tags = lifted_sides(cq)
    Abox = np.hstack([np.zeros((2 * n, nv)), np.vstack([np.eye(n), -np.eye(n)])])
    bbox = np.r_[x_max, -x_min]
    rows = np.hstack([np.r_[ball, bbox][:, None], -np.vstack([Aall, Abox])])      # b - A y >= 0
    mat = cdd.matrix_from_array(rows.tolist(), rep_type=cdd.RepType.INEQUALITY)
    red = {int(k) for k in cdd.redundant_rows(mat) if k < len(ball)}
    alive = np.array([k not in red for k in range(len(ball))])
    n_lp = n_back = 0
    if verify:
        bnds = [(None, None)] * nv + list(zip(map(float, x_min), map(float, x_max)))
        Ak, bk = Aall[alive], ball[alive]
        for k in sorted(red):
            a, b = Aall[k], float(ball[k])
            r = linprog(-a, A_ub=np.vstack([Ak, a]), b_ub=np.r_[bk, b + 1.0], bounds=bnds, method="highs",
                        options=_HIGHS)                    # relaxed copy of itself keeps the LP bounded
            n_lp += 1
            if r.status != 0 or -r.fun > b + REDUNDANCY_TOL * (1.0 + abs(b)):
                alive[k] = True                            # not proved: keep it (adding a side is always safe)
                n_back += 1
    keep_lo = np.zeros(cq.nr, bool)
    keep_up = np.zeros(cq.nr, bool)
    for k, (i, sgn) in enumerate(tags):
        (keep_up if sgn > 0 else keep_lo)[i] = bool(alive[k])
    stats = dict(sides=len(tags), kept=int(alive.sum()), lp=n_lp, restored=n_back)
    return keep_lo, keep_up, stats


# ----------------------------------------------------------------------------- LDP tables


def chol_upper(H) -> np.ndarray:
    """Upper R with H = R'R (fsum, math.sqrt: platform independent)."""
    H = np.asarray(H, float)
    k = H.shape[0]
    R = np.zeros((k, k))
    for i in range(k):
        d = math.fsum([float(H[i, i])] + [-float(R[p, i]) ** 2 for p in range(i)])
        if not d > 0.0:
            raise ValueError("condensed Hessian is not positive definite")
        R[i, i] = math.sqrt(d)
        for j in range(i + 1, k):
            R[i, j] = math.fsum([float(H[i, j])] + [-float(R[p, i]) * float(R[p, j]) for p in range(i)]) / R[i, i]
    return R


def inv_upper(R) -> np.ndarray:
    k = R.shape[0]
    X = np.zeros((k, k))
    for j in range(k):                                   # R X[:, j] = e_j, back substitution
        for i in range(j, -1, -1):
            s = math.fsum([1.0 if i == j else 0.0] + [-float(R[i, p]) * float(X[p, j]) for p in range(i + 1, j + 1)])
            X[i, j] = s / R[i, i]
    return X


def ldp_tables(cq: CondensedQP, rows, keep_lo, keep_up) -> dict:
    """DAQP LDP data of the kept rows (module docstring). rows: indices with some side kept."""
    R = chol_upper(cq.H)
    Rinv = inv_upper(R)
    G = cq.G[rows]
    Mraw = mm(G, Rinv)
    M = np.zeros_like(Mraw)
    scaling = np.zeros(len(rows))
    for k in range(len(rows)):
        s2 = math.fsum(float(x) * float(x) for x in Mraw[k])
        if not s2 > 0.0:
            raise ValueError(f"(q={cq.q}, N_t={cq.n_t}) row {rows[k]} has no v dependence after condensing")
        scaling[k] = 1.0 / math.sqrt(s2)
        M[k] = Mraw[k] * scaling[k]
    RinvT = Rinv.T
    V = mm(RinvT, cq.F)
    v0 = mv(RinvT, cq.f0)
    MV = mm(M, V)
    Mv0 = mv(M, v0)
    lo = np.where(keep_lo[rows], cq.lo[rows], -np.inf)
    up = np.where(keep_up[rows], cq.up[rows], np.inf)
    Du = scaling[:, None] * cq.Ux[rows] + MV
    Dl = scaling[:, None] * cq.Lx[rows] + MV
    du0 = np.where(np.isfinite(up), scaling * np.where(np.isfinite(up), up, 0.0) + Mv0, INF)
    dl0 = np.where(np.isfinite(lo), scaling * np.where(np.isfinite(lo), lo, 0.0) + Mv0, -INF)
    # an infinite side keeps the row's x0 map (|D x0| << 1e30 leaves +-1e30 unchanged): D can be shared
    Dl = np.where(np.isfinite(lo)[:, None], Dl, Du)
    Du = np.where(np.isfinite(up)[:, None], Du, Dl)
    iu = np.triu_indices(cq.nv)
    return dict(M=M, scaling=scaling, Du=Du, Dl=Dl, du0=du0, dl0=dl0, Rinv=Rinv, Rinv_packed=Rinv[iu],
                V=V, v0=v0, H=cq.H, F=cq.F, f0=cq.f0, Y=cq.Y, y1=cq.y1, c=cq.c, shared_D=bool(np.array_equal(Du, Dl)))


# ----------------------------------------------------------------------------- plan


def plan(sets, only=None, verify: bool = True, progress=None) -> list[dict]:
    """Every (q, N_t >= 2) of the certified grid points (or those in `only`): condensed problem, verdict,
    reduced rows, LDP. progress: a stream for the bar over the pairs, or None."""
    todo = [(p, h) for p in sets.points if p.certified for h in range(2, int(sets.N) + 1)
            if only is None or (p.q, h) in only]
    out = []
    with progress_bar(len(todo), "  FF tables (q, N_t)", progress, unit="pair") as bar:
        for p, h in todo:
            bar.set_postfix_str(f"q = {p.q}, N_t = {h}")
            out.append(_plan_pair(sets, p, h, verify))
            bar.update(1)
    return out


def _plan_pair(sets, p, h: int, verify: bool) -> dict:
    """One (q, N_t): condensed problem, verdict, reduced rows and LDP tables."""
    cq = condense(qpmod.df_qp(sets, p, h, "fixed"))
    nf, tmin = never_feasible(cq, sets.x_min, sets.x_max)
    it = dict(q=int(p.q), n_t=h, cq=cq, never=nf, tmin=tmin, rows0=cq.nr)
    if not nf:
        zero = [i for i in range(cq.nr) if not np.any(cq.G[i])]
        if zero:
            raise ValueError(f"(q={p.q}, N_t={h}): rows {zero} do not depend on v (x0-only rows are "
                             "not supported by the generated fixed-feedback solver)")
        keep_lo, keep_up, st = reduce_rows(cq, sets.x_min, sets.x_max, verify)
        rows = [i for i in range(cq.nr) if keep_lo[i] or keep_up[i]]
        it.update(keep_lo=keep_lo, keep_up=keep_up, rows=rows, stats=st,
                  ldp=ldp_tables(cq, rows, keep_lo, keep_up))
    return it
