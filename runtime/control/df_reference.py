"""Exact disturbance-feedback solver by constraint generation on z = (v, M) (Python; mirrors the C).

The robust rows of `resmpc.offline.df_rows` define a polytope in z given implicitly (one linear cut
per sign pattern). The solver keeps a relaxation: the implied simple bounds plus a pool of cuts
(row r, signs sigma), and repeats

  1. solve the relaxation with DAQP (dense dual active set) -- M has no cost, so each solve is a
     proximal-point step: min 1/2 z'Hz + f'z + EPS_PROX/2 |z_M - c_M|^2 with the centre c_M the
     previous M (one Cholesky per call, only f changes between steps); the first centre is 0, or with a
     warm pool the M of the fixed-feedback policy u = K x (DFRows.m_centre);
  2. separate exactly: evaluate every robust row at z, add the cuts of the (at most CUTS_PER_ROUND)
     most violated rows (signs of their terms at z);

until the largest scaled violation max_r (lhs_r - b_r) / (1 + |b_r - cx_r' x0|) <= VIOL_TOL and the
proximal step has converged (EPS_PROX |z_M - c_M|_inf <= PROX_TOL (1 + |f|_inf): the point is then a
KKT point of the relaxation without the proximal term, so v -- unique, the cost is strictly convex
in v -- is the DF optimum). Caps (MAX_ROUNDS, MAX_CUTS) bound the work; hitting one is 'solver_error'.

Infeasibility: the relaxation's rows are implied by the robust problem, so an infeasible relaxation
proves the problem infeasible. The proof is a Farkas vector y >= 0 of the cuts with
min over the box of (D'y)'z > y' rhs (checked with the exact box minimum), taken from the
multipliers of the phase-1 problem min 1/2 t^2 + EPS_PHASE1/2 |z - c|^2 (proximal steps) s.t. D z - s t <= rhs, z in the box
(s_r = 1 + |rhs_r|), which always has a solution.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import daqp
import numpy as np

from resmpc.offline.df_rows import DFRows, evaluate
from resmpc.offline.df_settings import DF_SETTINGS, DFSettings

__all__ = ["CGSettings", "CGResult", "CutPool", "solve", "farkas_margin", "stored_margin", "DEFAULTS"]


# one source of the settings for the C solver and this reference (offline/df_settings.py)
CGSettings = DFSettings
DEFAULTS = DF_SETTINGS


@dataclass
class CutPool:
    """Cuts (row, signs) with their coefficient rows d and constants e (rhs = e - cx_r' x0);
    independent of x0, so a pool is reused across periods (warm start). Caller-owned."""
    rows: DFRows
    keys: list = field(default_factory=list)
    D: list = field(default_factory=list)
    e: list = field(default_factory=list)
    r: list = field(default_factory=list)
    index: dict = field(default_factory=dict)

    def add(self, r: int, sigma: np.ndarray) -> bool:
        key = (int(r), bytes(np.asarray(sigma, np.int8)))
        if key in self.index:
            return False
        rows = self.rows
        t0, t1 = int(rows.term_ptr[r]), int(rows.term_ptr[r + 1])
        ws = rows.term_w[t0:t1] * sigma
        self.index[key] = len(self.keys)
        self.keys.append(key)
        self.D.append(rows.a[r] + ws @ rows.term_alpha[t0:t1])
        self.e.append(float(rows.b[r] - ws @ rows.term_beta[t0:t1]))
        self.r.append(int(r))
        return True

    def __len__(self) -> int:
        return len(self.keys)

    def clear(self) -> None:
        for part in (self.keys, self.D, self.e, self.r):
            part.clear()
        self.index.clear()


@dataclass(frozen=True, eq=False)
class CGResult:
    status: str                  # 'ok' | 'infeasible' | 'solver_error'
    v: np.ndarray | None         # (n_t, m)
    z: np.ndarray | None
    cost: float
    rounds: int
    cuts: int
    viol: float                  # final largest scaled violation (ok)
    farkas: float = float("nan")  # certificate margin (infeasible)
    seconds: float = 0.0
    detail: str = ""


def _scale(rows: DFRows, x0) -> tuple[np.ndarray, np.ndarray]:
    rhs = rows.b - rows.cx @ x0
    return rhs, 1.0 + np.abs(rhs)


def farkas_margin(D: np.ndarray, rhs: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """min over lo <= z <= hi of (D'y)'z - y'rhs (> 0: D z <= rhs is empty), relative to the magnitude of what it
    sums, sum_c y_c (1 + |rhs_c| + |d_c|'max(|lo|, |hi|)): independent of the scale of y (a Farkas vector is one
    up to a factor) and a bound on the rounding of the sum (docs/DF_SOLVER.md, step 4)."""
    y = np.maximum(np.asarray(y, float), 0.0)
    g = D.T @ y
    bm = float(np.sum(np.minimum(g * lo, g * hi)))
    yr = float(y @ rhs)
    mag = float(y @ (1.0 + np.abs(rhs) + np.abs(D) @ np.maximum(np.abs(lo), np.abs(hi))))
    return (bm - yr) / mag if mag > 0.0 else 0.0


def _daqp(H, f, D, rhs, lo, hi, st: CGSettings):
    nz = lo.size
    A = np.vstack([np.eye(nz), D]) if len(D) else np.eye(nz)
    bu = np.concatenate([hi, rhs])
    bl = np.concatenate([lo, np.full(len(rhs), -1e30)])
    x, _, flag, info = daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(A),
                                  np.ascontiguousarray(bu), np.ascontiguousarray(bl),
                                  np.zeros(len(bu), dtype=np.intc), primal_tol=st.primal_tol, eps_prox=0.0,
                                  iter_limit=2000)
    return np.asarray(x, float), int(flag), np.asarray(info["lam"], float)


def _certificate(rows: DFRows, D: np.ndarray, rhs: np.ndarray, st: CGSettings) -> tuple[bool, float, int]:
    """Phase-1 by proximal steps (module docstring) and the checked Farkas margin of its multipliers:
    (certified, margin, steps)."""
    nz = rows.nz
    s = 1.0 + np.abs(rhs)
    Dt = np.hstack([D, -s[:, None]])
    H = np.diag(np.concatenate([np.full(nz, st.eps_phase1), [1.0]]))
    lo = np.concatenate([rows.lo, [0.0]])
    hi = np.concatenate([rows.hi, [1e30]])
    c = np.zeros(nz)
    mg = float("nan")
    for it in range(1, st.phase1_steps + 1):
        x, flag, lam = _daqp(H, np.concatenate([-st.eps_phase1 * c, [0.0]]), Dt, rhs, lo, hi, st)
        if flag < 1:
            return False, float("nan"), it
        mg = farkas_margin(D, rhs, lam[nz + 1:], rows.lo, rows.hi)
        if mg > st.farkas_tol:
            return True, mg, it
        c = x[:nz]
    return False, mg, st.phase1_steps


def stored_margin(rows: DFRows, cert, x0) -> float:
    """Exact scaled Farkas margin of an offline certificate (offline/df_certificates.Certificate) at x0,
    recomputed from its cuts (as the C solver's df_margin_of)."""
    D, e = cert.cuts(rows)
    return farkas_margin(D, e - rows.cx[cert.rows] @ x0, cert.y, rows.lo, rows.hi)


def solve(rows: DFRows, x0, pool: CutPool | None = None, settings: CGSettings = DEFAULTS,
          certificates=()) -> CGResult:
    """DF problem `rows` at x0 by constraint generation (module docstring). `pool`: caller-owned cut
    pool (warm start; new cuts are added to it), None: a fresh one. certificates: the pair's offline
    certificates (offline/df_certificates.py), used as in C: beyond the farthest facet (distance > 0) its
    cuts replace the pool; within seed_dist inside it, they seed an empty pool."""
    t0 = time.perf_counter()
    st = settings
    x0 = np.asarray(x0, float).reshape(rows.n)
    pool = CutPool(rows) if pool is None else pool
    warm = len(pool) > 0                         # a warm pool: the fixed-feedback proximal centre (as in C)
    if certificates:
        dist = [c.distance(x0) for c in certificates]
        k = int(np.argmax(dist))                 # the first of equal maxima, as in C
        if dist[k] > 0.0 or (len(pool) == 0 and dist[k] > -st.seed_dist):
            pool.clear()
            for r, sigma in zip(certificates[k].rows, certificates[k].sign_vectors(rows)):
                pool.add(int(r), sigma)
            res = _solve(rows, x0, pool, st, t0, warm)
            if dist[k] > st.seed_dist and res.status == "solver_error" and res.detail != "round cap":
                pool.clear()                     # as in C (resmpc_df.c, df_run): once more, from an empty pool
                res = _solve(rows, x0, pool, st, t0, False)
            return res
    return _solve(rows, x0, pool, st, t0, warm)


def _solve(rows: DFRows, x0: np.ndarray, pool: CutPool, st: CGSettings, t0: float, warm: bool) -> CGResult:
    """The constraint generation from `pool` (solve's loop); warm: the proximal centre of M starts at the
    fixed-feedback policy (rows.m_centre), else at 0."""
    rhs_row, scale = _scale(rows, x0)
    nv, nz = rows.nv, rows.nz
    H = rows.hessian()
    eps = st.eps_prox      # the weight that damps the zigzag between sign patterns while cuts are found ...
    H[nv:, nv:] += eps * np.eye(nz - nv)
    f0 = np.zeros(nz)
    f0[:nv] = rows.F @ x0
    centre = rows.m_centre.copy() if warm else np.zeros(nz - nv)
    fscale = 1.0 + float(np.max(np.abs(f0)))
    rounds = 0
    while True:
        rounds += 1
        if rounds > st.max_rounds:
            return CGResult("solver_error", None, None, float("nan"), rounds - 1, len(pool), float("nan"),
                            seconds=time.perf_counter() - t0, detail="round cap")
        D = np.array(pool.D).reshape(-1, nz)
        rhs = np.array(pool.e) - rows.cx[np.array(pool.r, dtype=np.int64)] @ x0 if len(pool) else np.zeros(0)
        f = f0.copy()
        f[nv:] = -eps * centre
        z, flag, _ = _daqp(H, f, D, rhs, rows.lo, rows.hi, st)
        if flag == -1:
            ok, mg, steps = _certificate(rows, D, rhs, st)
            if ok:
                return CGResult("infeasible", None, None, float("nan"), rounds, len(pool), float("nan"), mg,
                                time.perf_counter() - t0, f"farkas ({steps} phase-1 steps)")
            return CGResult("solver_error", None, None, float("nan"), rounds, len(pool), float("nan"), mg,
                            time.perf_counter() - t0, "infeasible relaxation without certificate")
        if flag < 1:
            return CGResult("solver_error", None, None, float("nan"), rounds, len(pool), float("nan"),
                            seconds=time.perf_counter() - t0, detail=f"daqp exit {flag}")
        g, e = evaluate(rows, z, x0)
        sv = g / scale
        worst = float(np.max(sv)) if sv.size else 0.0
        dM = float(np.max(np.abs(z[nv:] - centre))) if nz > nv else 0.0
        centre = z[nv:].copy()
        if worst <= st.viol_tol:
            if eps * dM <= st.prox_tol * fscale:
                v = z[:nv].reshape(rows.n_t, rows.m)
                cost = float(0.5 * z[:nv] @ rows.Hv @ z[:nv] + f0[:nv] @ z[:nv] + x0 @ rows.Y @ x0)
                return CGResult("ok", v, z, cost, rounds, len(pool), worst, seconds=time.perf_counter() - t0)
            if eps > st.eps_prox_final:  # ... and a small one once z is feasible: the proximal steps converge fast
                H[nv:, nv:] += (st.eps_prox_final - eps) * np.eye(nz - nv)
                eps = st.eps_prox_final
            continue
        order = np.argsort(-sv, kind="stable")
        added = 0
        for r in order[:st.cuts_per_round]:
            if sv[r] <= st.viol_tol:
                break
            t0r, t1r = int(rows.term_ptr[r]), int(rows.term_ptr[r + 1])
            sigma = np.where(e[t0r:t1r] >= 0.0, 1, -1).astype(np.int8)
            added += pool.add(int(r), sigma)
        if added == 0 and eps * dM <= st.prox_tol * fscale:
            return CGResult("solver_error", None, None, float("nan"), rounds, len(pool), worst,
                            seconds=time.perf_counter() - t0, detail="violated cut already in the pool")
        if len(pool) > st.max_cuts:
            return CGResult("solver_error", None, None, float("nan"), rounds, len(pool), worst,
                            seconds=time.perf_counter() - t0, detail="cut cap")
