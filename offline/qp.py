"""Online problems per grid point q and horizon N_t (docs/FORMULATION.md §4), as pure data.

Every problem is exposed in one solver-neutral standard form

    minimise   1/2 z' P z + q' z + c0 + x0' Qx0 x0
    subject to l(x0) <= A z <= u(x0),   l = l0 + Lx x0,  u = u0 + Ux x0,

where only the bounds depend on the measured state x0 (affinely); P, q, A are
constant per (q, N_t, feedback). Rows 0..n_eq-1 are equalities (l == u for every
x0, the nominal dynamics); the other rows are inequalities, one-sided rows use
+/-inf. The objective value (including c0 and x0'Qx0 x0) equals the docs/FORMULATION.md §4 cost

    sum_{k=0}^{N_t-1} (x_k' Q x_k + v_k' R v_k) + x_{N_t}' Q^N x_{N_t}

exactly, so costs of different N_t are comparable (x0' Q x0 is in every one).

Problems
--------
* N_t = 1, exact vertex problem (`vertex_qp`): z = [v_0, x_1]; for every vertex
  pair (dA_i, dB_j) and facet r of X_N^q = {H x <= h}:
      H_r (B + dB_j) v_0 <= h_r - |H_r| delta_q - H_r (A + dA_i) x0,   v_0 in U.
  Rows are ordered (i, j, r) (dA vertex major). For a single input the same
  problem is an interval clip (`vertex_clip`, `clip_solve`) once the rows are
  reduced by the max over the dA vertices: g_jr v <= min_i c_ir(x0).
* N_t > 1, disturbance feedback (Goulart et al. 2006) on the net-additive box
  |w_j| <= wbar_q (`df_qp`): u_k = v_k + sum_{j<k} M_kj w_j, M strictly block
  lower triangular. z = [v_0..v_{T-1}, x_1..x_T (nominal), M entries, Lambda].
  For a constraint row f' y <= b on y = x_k (state box, k = 1..T-1; terminal set
  at k = T) or y = u_k (input box, k = 0..T-1) the robust counterpart is
      f' y_nominal + sum_{j<k} sum_s |e_{j,s}| wbar_s <= b,
  with e_j = f' Phi_kj (states: Phi_kj = A^(k-1-j) + sum_{i=j+1}^{k-1} A^(k-1-i) B M_ij)
  or e_j = f' M_kj (inputs). Each entry e_{j,s} is affine in M:
      - identically zero linear part (structural, e.g. j = k-1 for states, or
        every entry in fixed-feedback mode): |e| is a constant and is folded into
        the bound (no auxiliary variable);
      - otherwise one auxiliary variable lambda >= +/- e_{j,s} (two rows).
  Entries with wbar_s = 0 are dropped. The rows f and -f of a box (and of any
  exactly opposite pair of terminal facets) share their auxiliary variables,
  since |f' Phi| = |-f' Phi|.
* `feedback = "fixed"` (NOT IN THE PAPER; an option of docs/FORMULATION.md §4): M fixed offline
  from K_q, M_kj = K (A + B K)^(k-1-j); only v (and the nominal states) are
  decision variables -- pure constraint tightening, no auxiliary variables.

* `bound = "centred"` (NOT IN THE PAPER; the option of docs/FORMULATION.md §4 that keeps
  N_t > 1 alive at high omega): predict with the centred input matrix
  B_c = B (1 - omega_q / 2), re-centre Pi_B around it (dB + B - B_c), and bound
  the model mismatch only over R x U, R = the bounding box of X_N^q, while the
  predicted states k = 0..N_t-1 are constrained to R (x0 by a zero-coefficient
  row whose bounds depend on x0): wbar_c = max |dA x + dB_c u| + delta over
  R x U and the vertices (`centred_model`). `bound = "paper"` is the default.

Determinism: problems are built in a fixed loop order from the sets only, sparse
matrices are canonical CSC (sorted indices, duplicates summed, explicit zeros
removed), so the same sets give bit-identical matrices.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .model import box_abs_max

__all__ = ["StandardQP", "VertexClip", "ClipResult", "vertex_qp", "df_qp", "build_problems",
           "vertex_clip", "clip_solve", "bounds", "objective", "extract", "FEEDBACK_MODES", "BOUND_MODES",
           "centred_model"]

FEEDBACK_MODES = ("full", "fixed")
BOUND_MODES = ("paper", "centred")
_ZERO_REL = 1e-13      # |coefficient| <= _ZERO_REL * scale is treated as structurally zero


def readonly(a) -> np.ndarray:
    """Read-only copy, so a frozen problem cannot be changed through its arrays."""
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class StandardQP:
    """One online problem in standard form (see the module docstring).

    Index maps (decision-vector positions, -1 = not a decision variable):
      idx_v (n_t, m): nominal inputs v_k;  idx_x (n_t, n): nominal states x_1..x_{n_t};
      idx_M (n_t, n_t, m, n): entries of M_kj (full feedback; -1 elsewhere);
      idx_lambda (n_lambda,): auxiliary variables (in creation order).
    M_const (n_t, n_t, m, n) is the fixed part of M (fixed feedback: K (A+BK)^(k-1-j); else 0);
    the feedback actually applied is M = M_const + (decision entries at idx_M).
    row_groups: (name, start, stop) row ranges: 'dynamics' (equalities), 'input_box',
    'state_box', 'terminal' (or 'vertex' for N_t = 1), 'lambda'.
    """
    n_t: int
    kind: str                 # "vertex" | "df" | "fixed" (+ "_centred" for bound="centred")
    q_index: int              # grid point q this problem belongs to
    n: int
    m: int
    P: sp.csc_matrix          # (n_var, n_var) symmetric, both triangles stored
    q: np.ndarray             # (n_var,)
    A: sp.csc_matrix          # (n_row, n_var)
    l0: np.ndarray            # (n_row,)  -inf for rows without lower bound
    Lx: sp.csc_matrix         # (n_row, n)
    u0: np.ndarray            # (n_row,)  +inf for rows without upper bound
    Ux: sp.csc_matrix         # (n_row, n)
    n_eq: int                 # rows [0, n_eq) are equalities
    c0: float                 # constant cost term
    Qx0: np.ndarray           # (n, n) cost term x0' Qx0 x0 (= Q: the k = 0 stage)
    idx_v: np.ndarray
    idx_x: np.ndarray
    idx_M: np.ndarray
    idx_lambda: np.ndarray
    M_const: np.ndarray
    row_groups: tuple

    @property
    def n_var(self) -> int:
        return self.A.shape[1]

    @property
    def n_row(self) -> int:
        return self.A.shape[0]

    @property
    def n_lambda(self) -> int:
        return int(self.idx_lambda.size)

    def group(self, name: str) -> slice:
        for g, a, b in self.row_groups:
            if g == name:
                return slice(a, b)
        raise KeyError(name)


def bounds(qp: StandardQP, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(l, u) of the standard form at state x0 (l = l0 + Lx x0, u = u0 + Ux x0)."""
    x0 = np.asarray(x0, float).reshape(qp.n)
    return qp.l0 + qp.Lx @ x0, qp.u0 + qp.Ux @ x0


def objective(qp: StandardQP, z: np.ndarray, x0: np.ndarray) -> float:
    """docs/FORMULATION.md §4 cost of decision vector z at x0 (1/2 z'Pz + q'z + c0 + x0'Qx0 x0)."""
    z = np.asarray(z, float)
    x0 = np.asarray(x0, float).reshape(qp.n)
    return float(0.5 * z @ (qp.P @ z) + qp.q @ z + qp.c0 + x0 @ qp.Qx0 @ x0)


def extract(qp: StandardQP, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v (n_t, m), M (n_t, n_t, m, n)) from a decision vector (M includes M_const)."""
    z = np.asarray(z, float)
    v = z[qp.idx_v]
    M = np.array(qp.M_const, float)
    sel = qp.idx_M >= 0
    M[sel] = z[qp.idx_M[sel]]
    return v, M


# ----------------------------------------------------------------------------- builder


class _Builder:
    """Accumulates variables and rows (COO) in a fixed order."""

    def __init__(self, n: int):
        self.n = n
        self.n_var = 0
        self.rows: list[tuple[np.ndarray, np.ndarray]] = []     # (cols, vals)
        self.l0: list[float] = []
        self.u0: list[float] = []
        self.Lx: list[np.ndarray | None] = []
        self.Ux: list[np.ndarray | None] = []
        self.groups: list[tuple[str, int, int]] = []

    def var(self, k: int) -> np.ndarray:
        idx = np.arange(self.n_var, self.n_var + k)
        self.n_var += k
        return idx

    def row(self, cols, vals, lo=-np.inf, hi=np.inf, Lx=None, Ux=None) -> None:
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        vals = np.asarray(vals, dtype=float).reshape(-1)
        self.rows.append((cols, vals))
        self.l0.append(float(lo))
        self.u0.append(float(hi))
        self.Lx.append(Lx)
        self.Ux.append(Ux)

    def begin(self, name: str) -> None:
        self.groups.append((name, len(self.rows), -1))

    def end(self) -> None:
        name, a, _ = self.groups[-1]
        self.groups[-1] = (name, a, len(self.rows))

    def matrices(self):
        nr = len(self.rows)
        ri = np.concatenate([np.full(len(c), i, dtype=np.int64) for i, (c, _) in enumerate(self.rows)]) \
            if nr else np.zeros(0, np.int64)
        ci = np.concatenate([c for c, _ in self.rows]) if nr else np.zeros(0, np.int64)
        vv = np.concatenate([v for _, v in self.rows]) if nr else np.zeros(0)
        A = _canon(sp.coo_matrix((vv, (ri, ci)), shape=(nr, self.n_var)))
        return A, np.array(self.l0), _xmat(self.Lx, self.n), np.array(self.u0), _xmat(self.Ux, self.n)


def _canon(M) -> sp.csc_matrix:
    M = sp.csc_matrix(M)
    M.sum_duplicates()
    M.eliminate_zeros()
    M.sort_indices()
    return M


def _xmat(rows: list, n: int) -> sp.csc_matrix:
    D = np.zeros((len(rows), n))
    for i, r in enumerate(rows):
        if r is not None:
            D[i] = r
    return _canon(D)


def _cost_P(n_var: int, blocks: list[tuple[np.ndarray, np.ndarray]]) -> sp.csc_matrix:
    """P = 2 * blockdiag of the given (indices, weight) blocks (so 1/2 z'Pz = sum z'Wz)."""
    ri, ci, vv = [], [], []
    for idx, W in blocks:
        W = np.asarray(W, float)
        for a in range(len(idx)):
            for b in range(len(idx)):
                if W[a, b] != 0.0:
                    ri.append(idx[a]); ci.append(idx[b]); vv.append(2.0 * W[a, b])
    return _canon(sp.coo_matrix((vv, (ri, ci)), shape=(n_var, n_var)))


def _check_point(point) -> None:
    if not point.certified:
        raise ValueError(f"grid point q={point.q} is not certified ({point.reason}); "
                         "online problems exist only for certified points")


# ----------------------------------------------------------------------------- N_t = 1


def vertex_qp(sets, point) -> StandardQP:
    """Exact N_t = 1 vertex problem of docs/FORMULATION.md §4 in standard form (any m)."""
    _check_point(point)
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    n, m = B.shape
    H, h = np.asarray(point.H, float), np.asarray(point.h, float)
    hw = h - np.abs(H) @ np.asarray(point.delta, float)
    b = _Builder(n)
    iv, ix = b.var(m), b.var(n)
    b.begin("dynamics")
    for s in range(n):                         # x_1 - B v_0 = A x0
        b.row(np.concatenate([[ix[s]], iv]), np.concatenate([[1.0], -B[s]]), 0.0, 0.0, A[s], A[s])
    b.end()
    b.begin("input_box")
    for a in range(m):
        b.row([iv[a]], [1.0], sets.u_min[a], sets.u_max[a])
    b.end()
    b.begin("vertex")
    for dA in point.dA:
        HA = H @ (A + dA)
        for dB in point.dB:
            G = H @ (B + dB)
            for r in range(len(h)):
                b.row(iv, G[r], -np.inf, hw[r], None, -HA[r])
    b.end()
    Amat, l0, Lx, u0, Ux = b.matrices()
    P = _cost_P(b.n_var, [(iv, sets.R), (ix, point.QN)])
    return StandardQP(1, "vertex", int(point.q), n, m, P, readonly(np.zeros(b.n_var)), Amat, readonly(l0), Lx,
                      readonly(u0), Ux, n, 0.0, readonly(np.asarray(sets.Q, float)), readonly(iv.reshape(1, m)),
                      readonly(ix.reshape(1, n)), readonly(-np.ones((1, 1, m, n), dtype=np.int64)),
                      readonly(np.zeros(0, np.int64)), readonly(np.zeros((1, 1, m, n))), tuple(b.groups))


@dataclass(frozen=True, eq=False)
class VertexClip:
    """Tables of the exact single-input N_t = 1 problem as an interval clip.

    c_ir(x0) = c0_r - HA[i, r] x0 (facet r, dA vertex i); the reduced rows are
    g[j, r] v <= c_r(x0) = min_i c_ir(x0). Unconstrained minimiser v* = kv x0.
    """
    q_index: int
    A: np.ndarray
    B: np.ndarray             # (n, 1)
    R: float
    Q: np.ndarray
    QN: np.ndarray
    g: np.ndarray             # (nB, r)
    HA: np.ndarray            # (nA, r, n)
    c0: np.ndarray            # (r,)  h - |H| delta
    u_min: float
    u_max: float
    kv: np.ndarray            # (n,)


@dataclass(frozen=True, eq=False)
class ClipResult:
    feasible: bool
    v: float                  # nan when infeasible
    cost: float               # formulation cost (nan when infeasible)
    lo: float                 # feasible interval [lo, hi] (lo > hi: empty)
    hi: float
    zero_rows_ok: bool        # every row with g_jr = 0 has c_r >= 0


def vertex_clip(sets, point) -> VertexClip:
    """Precompute the clip tables (single input only)."""
    _check_point(point)
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    if B.shape[1] != 1:
        raise ValueError(f"vertex_clip needs a single input (m = 1), this model has m = {B.shape[1]};"
                         " use vertex_qp")
    H, h = np.asarray(point.H, float), np.asarray(point.h, float)
    g = np.array([(H @ (B + dB))[:, 0] for dB in point.dB])
    HA = np.array([H @ (A + dA) for dA in point.dA])
    c0 = h - np.abs(H) @ np.asarray(point.delta, float)
    R = float(np.asarray(sets.R, float).reshape(()))
    QN = np.asarray(point.QN, float)
    kv = -(B[:, 0] @ QN @ A) / (R + float(B[:, 0] @ QN @ B[:, 0]))
    return VertexClip(int(point.q), readonly(A), readonly(B), R, readonly(np.asarray(sets.Q, float)), readonly(QN),
                      readonly(g), readonly(HA), readonly(c0), float(sets.u_min[0]), float(sets.u_max[0]), readonly(kv))


def clip_solve(vc: VertexClip, x0: np.ndarray) -> ClipResult:
    """Exact solution of the single-input N_t = 1 vertex problem at x0.

    The cost v'Rv + (Ax0+Bv)'QN(Ax0+Bv) is a strictly convex parabola in v, so its
    minimiser over the interval [lo, hi] is clip(v*, lo, hi). Rows with g_jr = 0
    (exactly) do not bound v; they are feasible iff c_r(x0) >= 0.
    """
    x0 = np.asarray(x0, float).reshape(-1)
    c = vc.c0 - (vc.HA @ x0).max(axis=0)            # (r,) reduced by the max over dA vertices
    g = vc.g
    C = np.broadcast_to(c, g.shape)
    pos, neg, zero = g > 0, g < 0, g == 0
    hi = min(vc.u_max, float(np.min(C[pos] / g[pos]))) if np.any(pos) else vc.u_max
    lo = max(vc.u_min, float(np.max(C[neg] / g[neg]))) if np.any(neg) else vc.u_min
    zero_ok = bool(np.all(C[zero] >= 0.0))
    if not (zero_ok and lo <= hi):
        return ClipResult(False, float("nan"), float("nan"), lo, hi, zero_ok)
    v = float(min(max(float(vc.kv @ x0), lo), hi))
    x1 = vc.A @ x0 + vc.B[:, 0] * v
    cost = float(vc.R * v * v + x1 @ vc.QN @ x1 + x0 @ vc.Q @ x0)
    return ClipResult(True, v, cost, lo, hi, zero_ok)


# ----------------------------------------------------------------------------- N_t > 1


def _pair_rows(F: np.ndarray, b: np.ndarray) -> list[tuple[np.ndarray, list[tuple[float, float]]]]:
    """Group rows f'y <= b into (f, [(sign, bound), ...]) with exactly opposite rows paired.

    Rows are compared after scaling to unit infinity norm, with a 1e-12 tolerance. Group
    order = first occurrence; the representative is the first row of the group (sign +1).
    """
    groups: list[tuple[np.ndarray, list[tuple[float, float]]]] = []
    keys: dict[tuple, int] = {}
    for r in range(len(b)):
        f = F[r]
        s = float(np.max(np.abs(f)))
        key_pos = tuple(np.round(f / s, 12)) if s > 0 else None
        key_neg = tuple(np.round(-f / s, 12)) if s > 0 else None
        if key_neg is not None and key_neg in keys and len(groups[keys[key_neg]][1]) == 1:
            gi = keys[key_neg]
            rep = groups[gi][0]
            # scale of this row relative to the representative (rows may be scaled differently)
            ratio = s / float(np.max(np.abs(rep)))
            groups[gi][1].append((-ratio, float(b[r])))
            keys.pop(key_neg)
            continue
        keys[key_pos] = len(groups)
        groups.append((f, [(1.0, float(b[r]))]))
    return groups


def centred_model(sets, point) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """NOT IN THE PAPER (docs/FORMULATION.md §4 option): (B_c, R_lo, R_hi, wbar_c) of the centred-input bound.

    B_c = B (1 - omega_q/2); R = bounding box of X_N^q (one LP per side, HiGHS);
    wbar_c = max over R x U and the vertices (dA_i, dB_j + B - B_c) of |dA x + dB u| + delta.
    """
    from scipy.optimize import linprog

    B = np.asarray(sets.B, float)
    n = B.shape[0]
    Bc = B * (1.0 - float(point.omega) / 2.0)
    H, h = np.asarray(point.H, float), np.asarray(point.h, float)
    lo, hi = np.empty(n), np.empty(n)
    for s in range(n):
        for sign, store in ((1.0, hi), (-1.0, lo)):
            c = np.zeros(n)
            c[s] = -sign
            r = linprog(c, A_ub=H, b_ub=h, bounds=[(None, None)] * n, method="highs")
            if r.status != 0:
                raise ValueError(f"grid point q={point.q}: cannot bound its terminal set ({r.message})")
            store[s] = sign * -r.fun
    lo, hi = np.maximum(lo, sets.x_min), np.minimum(hi, sets.x_max)
    zlo = np.concatenate([lo, sets.u_min])
    zhi = np.concatenate([hi, sets.u_max])
    worst = np.zeros(n)
    for a in point.dA:
        for b in point.dB:
            worst = np.maximum(worst, box_abs_max(np.hstack([a, b + B - Bc]), zlo, zhi))
    return Bc, lo, hi, worst + np.asarray(point.delta, float)


def fixed_feedback_m(A, B, K, T: int) -> np.ndarray:
    """M_kj = K (A + B K)^(k-1-j) for 0 <= j < k < T, zero elsewhere, shape (T, T, m, n): the disturbance
    feedback that the state feedback u = K x applies."""
    m, n = K.shape
    Acl = A + B @ K
    Kp = [K]
    for _ in range(T):
        Kp.append(Kp[-1] @ Acl)
    Mc = np.zeros((T, T, m, n))
    for k in range(1, T):
        for j in range(k):
            Mc[k, j] = Kp[k - 1 - j]
    return Mc


def df_qp(sets, point, n_t: int, feedback: str = "full", bound: str = "paper") -> StandardQP:
    """Disturbance-feedback problem for horizon n_t >= 2 (docs/FORMULATION.md §4), standard form.

    feedback: "full" (M a decision variable, Goulart et al. 2006) or "fixed"
    (NOT IN THE PAPER: M_kj = K_q (A + B K_q)^(k-1-j) fixed offline, only v free).
    bound: "paper" (wbar_q over X x U) or "centred" (NOT IN THE PAPER, see module doc).
    """
    _check_point(point)
    if feedback not in FEEDBACK_MODES:
        raise ValueError(f"feedback must be one of {FEEDBACK_MODES}, got {feedback!r}")
    if bound not in BOUND_MODES:
        raise ValueError(f"bound must be one of {BOUND_MODES}, got {bound!r}")
    T = int(n_t)
    if T < 2:
        raise ValueError(f"df_qp needs n_t >= 2 (N_t = 1 is the exact vertex problem), got {n_t}")
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    n, m = B.shape
    wbar = np.asarray(point.wbar, float)
    x_lo, x_hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    if bound == "centred":
        B, x_lo, x_hi, wbar = centred_model(sets, point)
    full = feedback == "full"
    Ap = [np.eye(n)]
    for _ in range(T):
        Ap.append(Ap[-1] @ A)
    ApB = [P @ B for P in Ap]
    Mc = np.zeros((T, T, m, n)) if full else fixed_feedback_m(A, B, np.asarray(point.K, float), T)

    b = _Builder(n)
    iv = b.var(T * m).reshape(T, m)
    ix = b.var(T * n).reshape(T, n)              # ix[k-1] = nominal x_k
    iM = -np.ones((T, T, m, n), dtype=np.int64)
    if full:
        for k in range(1, T):
            for j in range(k):
                iM[k, j] = b.var(m * n).reshape(m, n)

    b.begin("dynamics")
    for s in range(n):                            # x_1 - B v_0 = A x0
        b.row(np.concatenate([[ix[0, s]], iv[0]]), np.concatenate([[1.0], -B[s]]), 0.0, 0.0, A[s], A[s])
    for k in range(1, T):                         # x_{k+1} - A x_k - B v_k = 0
        for s in range(n):
            b.row(np.concatenate([[ix[k, s]], ix[k - 1], iv[k]]),
                  np.concatenate([[1.0], -A[s], -B[s]]), 0.0, 0.0)
    b.end()
    n_eq = len(b.rows)

    lam_rows: list[tuple] = []
    lam_idx: list[int] = []

    def entries(kind: str, k: int, f: np.ndarray):
        """Per j < k: (constant part C_j (n,), [(i, coefficient (m,))] linear in M_{i j}[:, s])."""
        out = []
        for j in range(k):
            if kind == "u":
                C = f @ Mc[k, j]
                lin = [(k, f)] if full else []
            else:
                C = f @ Ap[k - 1 - j] + sum((f @ ApB[k - 1 - i]) @ Mc[i, j] for i in range(j + 1, k))
                lin = [(i, f @ ApB[k - 1 - i]) for i in range(j + 1, k)] if full else []
            scale = float(np.max(np.abs(f))) * max(1.0, max((float(np.max(np.abs(ApB[p]))) for p in range(k)),
                                                          default=1.0))
            lin = [(i, np.where(np.abs(g) <= _ZERO_REL * scale, 0.0, g)) for i, g in lin]
            lin = [(i, g) for i, g in lin if np.any(g != 0.0)]
            out.append((j, np.asarray(C, float), lin))
        return out

    def robust(kind: str, k: int, F: np.ndarray, bnd: np.ndarray, ycols: np.ndarray) -> None:
        for f, members in _pair_rows(F, bnd):
            tight = 0.0
            lam_cols, lam_w = [], []
            for j, C, lin in entries(kind, k, f):
                for s in range(n):
                    if wbar[s] == 0.0:
                        continue
                    if not lin:
                        tight += abs(float(C[s])) * wbar[s]
                        continue
                    lam = int(b.var(1)[0])
                    lam_idx.append(lam)
                    lam_cols.append(lam)
                    lam_w.append(wbar[s])
                    mcols = [iM[i, j, a, s] for i, g in lin for a in range(m) if g[a] != 0.0]
                    mval = [g[a] for i, g in lin for a in range(m) if g[a] != 0.0]
                    lam_rows.append((lam, mcols, mval, float(C[s])))
            if not lam_cols and len(members) == 2:
                (_, b1), (s2, b2) = members   # f'y <= b1 - t,  s2 f'y <= b2 - |s2| t  (s2 < 0)
                b.row(ycols, f, (b2 - abs(s2) * tight) / s2, b1 - tight)
                continue
            for sg, bb in members:                # |sg f' Phi| = |sg| |f' Phi|
                b.row(np.concatenate([ycols, lam_cols]), np.concatenate([sg * f, abs(sg) * np.asarray(lam_w)]),
                      -np.inf, bb - abs(sg) * tight)

    Im, In = np.eye(m), np.eye(n)
    b.begin("input_box")
    for k in range(T):
        robust("u", k, np.vstack([Im, -Im]), np.concatenate([sets.u_max, -np.asarray(sets.u_min)]), iv[k])
    b.end()
    b.begin("state_box")
    for k in range(1, T):
        robust("x", k, np.vstack([In, -In]), np.concatenate([x_hi, -x_lo]), ix[k - 1])
    b.end()
    if bound == "centred":
        b.begin("initial_region")                 # R_lo - x0 <= 0 <= R_hi - x0
        for s_ in range(n):
            b.row([int(iv[0, 0])], [0.0], float(x_lo[s_]), float(x_hi[s_]), -In[s_], -In[s_])
        b.end()
    b.begin("terminal")
    robust("x", T, np.asarray(point.H, float), np.asarray(point.h, float), ix[T - 1])
    b.end()
    b.begin("lambda")
    for lam, mcols, mval, C in lam_rows:          # lambda - e >= C... i.e. lambda >= +/-(C + lin)
        b.row(np.concatenate([[lam], mcols]), np.concatenate([[1.0], -np.asarray(mval)]), C, np.inf)
        b.row(np.concatenate([[lam], mcols]), np.concatenate([[1.0], np.asarray(mval)]), -C, np.inf)
    b.end()

    Amat, l0, Lx, u0, Ux = b.matrices()
    blocks = [(iv[k], sets.R) for k in range(T)] + [(ix[k], sets.Q) for k in range(T - 1)] \
        + [(ix[T - 1], point.QN)]
    P = _cost_P(b.n_var, blocks)
    kind = ("df" if full else "fixed") + ("" if bound == "paper" else "_centred")
    return StandardQP(T, kind, int(point.q), n, m, P, readonly(np.zeros(b.n_var)), Amat,
                      readonly(l0), Lx, readonly(u0), Ux, n_eq, 0.0, readonly(np.asarray(sets.Q, float)), readonly(iv), readonly(ix),
                      readonly(iM), readonly(np.array(lam_idx, dtype=np.int64)), readonly(Mc), tuple(b.groups))


def build_problems(sets, point, *, feedback: str = "full", horizons=None,
                   bound: str = "paper") -> dict[int, StandardQP]:
    """Standard-form problems of grid point `point` for N_t in horizons (default 1..N)."""
    hs = list(range(1, int(sets.N) + 1)) if horizons is None else [int(h) for h in horizons]
    return {h: vertex_qp(sets, point) if h == 1 else df_qp(sets, point, h, feedback, bound) for h in hs}
