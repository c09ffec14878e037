"""Disturbance-feedback horizons on the small decision space z = (v, M), as pure data.

The DF problem of `resmpc.offline.qp.df_qp` (feedback "full", bound "paper") written without
auxiliary variables. z = [v_0 .. v_{T-1} (T m entries), M entries], the M entries ordered
k = 1..T-1, j = 0..k-1, a = 0..m-1, s in S (S = the disturbance components with wbar_s > 0; the
columns of M_kj for wbar_s = 0 never enter a row or the cost and are dropped).

Every robust row r (input box k = 0..T-1, state box k = 1..T-1, terminal set k = T; the order of
`robust_rows`) reads

    a_r' z + cx_r' x0 + sum_t w_t |alpha_t' z + beta_t| <= b_r         (terms t of row r)

with, for a row f' y <= b on y = u_k: a_r' z = f' v_k, terms (j < k, s): alpha = f' M_kj[:, s], beta = 0;
on y = x_k: a_r' z = sum_{i<k} (f' A^(k-1-i) B) v_i, cx_r = f' A^k, terms (j < k, s):
alpha' z = sum_{i=j+1}^{k-1} (f' A^(k-1-i) B) M_ij[:, s], beta = (f' A^(k-1-j))_s; w_t = wbar_s.
Any sign vector sigma gives the valid linear cut (a_r + sum_t w_t sigma_t alpha_t)' z <=
b_r - cx_r' x0 - sum_t w_t sigma_t beta_t; the robust row is the max over sigma, attained at
sigma_t = sign(alpha_t' z + beta_t) (`cut`). The robust input rows imply the simple bounds
u_min <= v_k <= u_max and |M_kj[a, s]| <= (u_max_a - u_min_a) / (2 wbar_s) (add the +f and -f rows),
so every relaxation built from cuts and these bounds is bounded.

Cost (docs/FORMULATION.md §4, the value of qp.objective): 1/2 v' Hv v + (F x0)' v + x0' Y x0; M has no cost.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qp import fixed_feedback_m, readonly

__all__ = ["DFRows", "df_rows", "z_index", "cut", "evaluate", "to_standard", "min_violation"]


@dataclass(frozen=True, eq=False)
class DFRows:
    """Robust rows and cost of one (q, N_t) DF problem on z = (v, M) (module docstring).

    Terms are stored per row: term_ptr (nr+1,) offsets into term_alpha (nt, nz), term_beta (nt,),
    term_w (nt,). lo/hi (nz,): the implied simple bounds. idx_M (T, T, m, n): position of M_kj[a, s]
    in z (-1: not a variable). kind (nr,): 0 input box, 1 state box, 2 terminal; stage (nr,): k.
    m_centre (nz - T m,): the M entries of the fixed-feedback policy u = K x (M_kj = K (A + B K)^(k-1-j)),
    clipped to lo/hi: the proximal centre of a warm-started solve (docs/DF_SOLVER.md).
    """
    q_index: int
    n_t: int
    n: int
    m: int
    nz: int
    a: np.ndarray
    cx: np.ndarray
    b: np.ndarray
    term_ptr: np.ndarray
    term_alpha: np.ndarray
    term_beta: np.ndarray
    term_w: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    Hv: np.ndarray
    F: np.ndarray
    Y: np.ndarray
    idx_M: np.ndarray
    kind: np.ndarray
    stage: np.ndarray
    m_centre: np.ndarray

    @property
    def nr(self) -> int:
        return int(self.b.size)

    @property
    def nv(self) -> int:
        return self.n_t * self.m

    def hessian(self) -> np.ndarray:
        """Full (nz, nz) Hessian: Hv on the v block, zero on M."""
        H = np.zeros((self.nz, self.nz))
        H[:self.nv, :self.nv] = self.Hv
        return H


def z_index(n_t: int, m: int, wbar) -> tuple[int, np.ndarray]:
    """(nz, idx_M) of the z layout (module docstring) for horizon n_t, m inputs, weights wbar."""
    wbar = np.asarray(wbar, float)
    n = wbar.size
    idx = -np.ones((n_t, n_t, m, n), dtype=np.int64)
    pos = n_t * m
    for k in range(1, n_t):
        for j in range(k):
            for a in range(m):
                for s in range(n):
                    if wbar[s] > 0.0:
                        idx[k, j, a, s] = pos
                        pos += 1
    return pos, idx


def _cost(A, B, Q, R, QN, T):
    """(Hv, F, Y) with cost = 1/2 v'Hv v + (F x0)'v + x0'Y x0 (stages 0..T-1 and the terminal one)."""
    n, m = B.shape
    Phi = np.zeros(((T + 1) * n, n))
    Gam = np.zeros(((T + 1) * n, T * m))
    Ak = np.eye(n)
    for k in range(T + 1):
        Phi[k * n:(k + 1) * n] = Ak
        Ak = Ak @ A
    for k in range(1, T + 1):
        for i in range(k):
            Gam[k * n:(k + 1) * n, i * m:(i + 1) * m] = np.linalg.matrix_power(A, k - 1 - i) @ B
    Qb = np.zeros(((T + 1) * n, (T + 1) * n))
    for k in range(T):
        Qb[k * n:(k + 1) * n, k * n:(k + 1) * n] = Q
    Qb[T * n:, T * n:] = QN
    Rb = np.kron(np.eye(T), R)
    Hv = 2.0 * (Gam.T @ Qb @ Gam + Rb)
    Hv = 0.5 * (Hv + Hv.T)
    F = 2.0 * Gam.T @ Qb @ Phi
    Y = Phi.T @ Qb @ Phi
    return Hv, F, 0.5 * (Y + Y.T)


def robust_rows(sets, point, n_t: int):
    """Row list [(kind, k, f, b)] of the robust problem in the fixed order (module docstring)."""
    n, m = int(sets.n), int(sets.m)
    rows = []
    Im, In = np.eye(m), np.eye(n)
    for k in range(n_t):
        for a in range(m):
            rows.append((0, k, Im[a], float(sets.u_max[a])))
            rows.append((0, k, -Im[a], -float(sets.u_min[a])))
    for k in range(1, n_t):
        for s in range(n):
            rows.append((1, k, In[s], float(sets.x_max[s])))
            rows.append((1, k, -In[s], -float(sets.x_min[s])))
    H, h = np.asarray(point.H, float), np.asarray(point.h, float)
    for r in range(h.size):
        rows.append((2, n_t, H[r], float(h[r])))
    return rows


def df_rows(sets, point, n_t: int) -> DFRows:
    """Rows, bounds and cost of the DF problem of grid point `point`, horizon n_t >= 2."""
    if not point.certified:
        raise ValueError(f"grid point q={point.q} is not certified ({point.reason})")
    T = int(n_t)
    if T < 2:
        raise ValueError(f"df_rows needs n_t >= 2, got {n_t}")
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    n, m = B.shape
    wbar = np.asarray(point.wbar, float)
    nz, idx = z_index(T, m, wbar)
    S = [s for s in range(n) if wbar[s] > 0.0]
    Ap = [np.eye(n)]
    for _ in range(T):
        Ap.append(Ap[-1] @ A)
    rows = robust_rows(sets, point, T)
    nr = len(rows)
    a = np.zeros((nr, nz))
    cx = np.zeros((nr, n))
    b = np.zeros(nr)
    ptr = [0]
    al, be, ww = [], [], []
    kind = np.zeros(nr, np.int64)
    stage = np.zeros(nr, np.int64)
    for r, (kd, k, f, bb) in enumerate(rows):
        kind[r], stage[r], b[r] = kd, k, bb
        if kd == 0:
            a[r, k * m:(k + 1) * m] = f
            for j in range(k):
                for s in S:
                    t = np.zeros(nz)
                    t[idx[k, j, :, s]] = f
                    al.append(t); be.append(0.0); ww.append(wbar[s])
        else:
            g = [f @ Ap[k - 1 - i] @ B for i in range(k)]          # (m,) per i
            for i in range(k):
                a[r, i * m:(i + 1) * m] = g[i]
            cx[r] = f @ Ap[k]
            for j in range(k):
                fa = f @ Ap[k - 1 - j]
                for s in S:
                    t = np.zeros(nz)
                    for i in range(j + 1, k):
                        t[idx[i, j, :, s]] = g[i]
                    al.append(t); be.append(float(fa[s])); ww.append(wbar[s])
        ptr.append(len(al))
    lo = np.empty(nz)
    hi = np.empty(nz)
    for k in range(T):
        lo[k * m:(k + 1) * m] = sets.u_min
        hi[k * m:(k + 1) * m] = sets.u_max
    span = np.asarray(sets.u_max, float) - np.asarray(sets.u_min, float)
    for k in range(1, T):
        for j in range(k):
            for aa in range(m):
                for s in S:
                    bnd = span[aa] / (2.0 * wbar[s])
                    lo[idx[k, j, aa, s]] = -bnd
                    hi[idx[k, j, aa, s]] = bnd
    Hv, F, Y = _cost(A, B, np.asarray(sets.Q, float), np.asarray(sets.R, float), np.asarray(point.QN, float), T)
    centre = np.zeros(nz)                          # the M entries of u = K x, clipped to the box
    centre[idx[idx >= 0]] = fixed_feedback_m(A, B, np.asarray(point.K, float), T)[idx >= 0]
    centre = np.clip(centre, lo, hi)[T * m:]
    arrays = (a, cx, b, np.array(ptr, np.int64), np.array(al).reshape(-1, nz), np.array(be), np.array(ww), lo, hi,
              Hv, F, Y, idx, kind, stage, centre)
    return DFRows(int(point.q), T, n, m, nz, *map(readonly, arrays))


def evaluate(rows: DFRows, z: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lhs - b per row, term values alpha' z + beta) at z, x0: the exact robust rows."""
    z = np.asarray(z, float)
    e = rows.term_alpha @ z + rows.term_beta
    tw = rows.term_w * np.abs(e)
    rid = np.repeat(np.arange(rows.nr), np.diff(rows.term_ptr))
    absum = np.bincount(rid, weights=tw, minlength=rows.nr)
    return rows.a @ z + rows.cx @ np.asarray(x0, float) + absum - rows.b, e


def cut(rows: DFRows, r: int, sigma: np.ndarray) -> tuple[np.ndarray, float]:
    """(d, e) of the cut of row r for signs sigma (one per term): d' z <= e - cx_r' x0."""
    t0, t1 = int(rows.term_ptr[r]), int(rows.term_ptr[r + 1])
    ws = rows.term_w[t0:t1] * np.asarray(sigma, float)
    d = rows.a[r] + ws @ rows.term_alpha[t0:t1]
    e = float(rows.b[r] - ws @ rows.term_beta[t0:t1])
    return d, e


def to_standard(qp, rows: DFRows, z: np.ndarray, x0: np.ndarray, A, B) -> np.ndarray:
    """The standard-form decision vector of `qp` (offline/qp.df_qp, full, paper) for (v, M) = z:
    nominal states x_{k+1} = A x_k + B v_k, every auxiliary variable at its least value |e|."""
    z = np.asarray(z, float)
    T, m, n = rows.n_t, rows.m, rows.n
    out = np.zeros(qp.n_var)
    v = z[:T * m].reshape(T, m)
    out[qp.idx_v.reshape(-1)] = v.reshape(-1)
    M = np.zeros((T, T, m, n))
    selr = rows.idx_M >= 0
    M[selr] = z[rows.idx_M[selr]]
    sel = qp.idx_M >= 0
    out[qp.idx_M[sel]] = M[sel]
    xk = np.asarray(x0, float)
    for k in range(T):
        xk = A @ xk + B @ v[k]
        out[qp.idx_x[k]] = xk
    g = qp.group("lambda")
    base = qp.A.tocsr()[g] @ out                 # lambda columns are still 0 here
    l0 = qp.l0[g]
    for p, lam in enumerate(qp.idx_lambda):       # rows 2p, 2p+1: lambda -/+ lin >= +/-C
        out[lam] = max(l0[2 * p] - base[2 * p], l0[2 * p + 1] - base[2 * p + 1], 0.0)
    return out


def min_violation(qp, x0) -> float:
    """LP margin of a standard-form problem at x0: min t s.t. l - t s <= A z <= u + t s on the
    inequality rows, equalities exact, s = 1 + max(|l|, |u|) (the reference's acceptance scale).
    t* > 0: infeasible by t*; t* < 0: strictly feasible; |t*| tiny: x0 on the feasible region's boundary."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    from .qp import bounds
    l, u = bounds(qp, x0)
    A = qp.A.tocsr()
    ne = qp.n_eq
    sc = 1 + np.maximum(np.abs(np.where(np.isfinite(l), l, 0)), np.abs(np.where(np.isfinite(u), u, 0)))
    fl, fu = np.isfinite(l), np.isfinite(u)
    fl[:ne] = False
    fu[:ne] = False
    G = sp.vstack([sp.hstack([-A[fl], -sp.csr_matrix(sc[fl]).T]),
                   sp.hstack([A[fu], -sp.csr_matrix(sc[fu]).T])]).tocsc()
    h = np.r_[-l[fl], u[fu]]
    Aeq = sp.hstack([A[:ne], sp.csr_matrix((ne, 1))]).tocsc()
    c = np.zeros(qp.n_var + 1)
    c[-1] = 1.0
    r = linprog(c, A_ub=G, b_ub=h, A_eq=Aeq, b_eq=l[:ne], bounds=[(None, None)] * (qp.n_var + 1), method="highs")
    return float(r.fun) if r.status == 0 else float("nan")
