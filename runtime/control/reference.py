"""Python reference solver for the online problems (docs/FORMULATION.md §4, Algorithm 2).

Every standard-form problem of `resmpc.offline.qp` is solved with Clarabel at high
accuracy (gap and feasibility tolerances 1e-10): equality rows -> ZeroConeT,
inequality sides -> NonnegativeConeT (a two-sided row gives two cone rows). The
single-input N_t = 1 problem is solved by the exact interval clip instead (the
general QP path is still available with `exact_clip=False`, for checking and m > 1).

Adaptive horizon: all N_t in the horizon set are solved; the feasible one with the
least formulation cost wins (ties -> the smaller N_t). If none is feasible the fallback
is K_q x0 saturated to U with status 'fallback'.

Errors (API decision): `check_state` raises ValueError for a wrong shape or
non-finite entries, and `StateOutsideX` (a ValueError) naming the violated
components for x0 outside X (tolerance OUTSIDE_TOL). `ReferenceSolver.solve`
raises them; the ResilientController (runtime/control/resilient.py) catches them and
turns them into a 'fallback' step for the simulator.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import clarabel
import numpy as np
import scipy.sparse as sp

from resmpc.offline import qp as qpmod
from resmpc.offline.qp import StandardQP, VertexClip

__all__ = ["QPSolution", "AdaptiveResult", "StateOutsideX", "check_state", "ClarabelQP",
           "solve_clip", "ReferenceSolver", "fallback_input", "tie_choice", "OUTSIDE_TOL", "CLARABEL_SETTINGS"]

OUTSIDE_TOL = 1e-9
COST_TIE_REL = 1e-9
# Rarely (about 1 in 500 ACC vertex problems) Clarabel stops with InsufficientProgress at these
# tolerances; such a solve is retried once per entry of CLARABEL_RETRIES (fresh solver, the
# settings changed as given) before 'solver_error' is reported.
CLARABEL_RETRIES = (dict(equilibrate_enable=False), dict(static_regularization_constant=1e-7))
CLARABEL_SETTINGS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, tol_infeas_abs=1e-10,
                         tol_infeas_rel=1e-10, tol_ktratio=1e-8, max_iter=200, verbose=False)


_DONE = ("Solved", "AlmostSolved", "PrimalInfeasible", "AlmostPrimalInfeasible")


class StateOutsideX(ValueError):
    """x0 is outside the state box X (the online problems need x0 in X)."""

    def __init__(self, x0, bad: list[tuple[int, float, float, float]]):
        self.x0 = np.asarray(x0, float)
        self.components = [i for i, *_ in bad]
        parts = [f"x0[{i}] = {v:.6g} not in [{lo:.6g}, {hi:.6g}]" for i, v, lo, hi in bad]
        super().__init__("state outside X: " + "; ".join(parts))


def check_state(sets, x0, tol: float = OUTSIDE_TOL) -> np.ndarray:
    """Validated copy of x0 (shape (n,), finite, inside X up to tol), else ValueError/StateOutsideX."""
    n = int(sets.n)
    try:
        x = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"x0 must be a numeric vector of length {n}, got {x0!r}") from None
    if x.size != n or x.ndim > 2 or (x.ndim == 2 and 1 not in x.shape):
        raise ValueError(f"x0 must have shape ({n},), got shape {x.shape}")
    x = x.reshape(n)
    if not np.all(np.isfinite(x)):
        bad = [i for i in range(n) if not np.isfinite(x[i])]
        raise ValueError(f"x0 has non-finite entries at components {bad}: {x.tolist()}")
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    out = [(i, float(x[i]), float(lo[i]), float(hi[i])) for i in range(n)
           if x[i] < lo[i] - tol or x[i] > hi[i] + tol]
    if out:
        raise StateOutsideX(x, out)
    return x


@dataclass(frozen=True, eq=False)
class QPSolution:
    """Result of one (q, N_t) problem. v (n_t, m), M (n_t, n_t, m, n); None unless status 'ok'."""
    n_t: int
    status: str                # 'ok' | 'infeasible' | 'solver_error'
    cost: float                # docs/FORMULATION.md §4 cost (nan unless ok)
    v: np.ndarray | None
    M: np.ndarray | None
    z: np.ndarray | None = None
    seconds: float = 0.0
    detail: str = ""           # solver's own status text


@dataclass(frozen=True, eq=False)
class AdaptiveResult:
    u: np.ndarray              # (m,) first input to apply
    status: str                # 'ok' | 'fallback'
    n_t: int                   # chosen horizon (0 for fallback)
    cost: float                # cost of the chosen problem (nan for fallback)
    q: int
    solutions: dict = field(default_factory=dict)     # n_t -> QPSolution
    seconds: float = 0.0

    @property
    def statuses(self) -> dict:
        return {h: s.status for h, s in self.solutions.items()}

    @property
    def costs(self) -> dict:
        return {h: s.cost for h, s in self.solutions.items()}


class ClarabelQP:
    """A StandardQP prepared for Clarabel once (cone rows fixed; only b changes with x0)."""

    def __init__(self, qp: StandardQP, settings: dict | None = None):
        self.qp = qp
        opts = dict(CLARABEL_SETTINGS)
        opts.update(settings or {})
        self.settings = self._make_settings(opts)
        self._retry_settings = [self._make_settings({**opts, **r}) for r in CLARABEL_RETRIES]
        ne = qp.n_eq
        ineq = np.arange(ne, qp.n_row)
        self.up = ineq[np.isfinite(qp.u0[ne:])]          # A z <= u
        self.lo = ineq[np.isfinite(qp.l0[ne:])]          # -A z <= -l
        Ar = qp.A.tocsr()
        self.Ac = sp.vstack([Ar[:ne], Ar[self.up], -Ar[self.lo]]).tocsc()
        self.cones = [clarabel.ZeroConeT(ne), clarabel.NonnegativeConeT(len(self.up) + len(self.lo))]
        self.P = sp.triu(qp.P).tocsc()
        self.q = np.asarray(qp.q, float)
        self._solver = None      # kept after the first solve; later solves only update b

    @staticmethod
    def _make_settings(opts: dict):
        st = clarabel.DefaultSettings()
        for k, v in opts.items():
            setattr(st, k, v)
        return st

    def _run(self, b: np.ndarray):
        if self._solver is not None and self._solver.is_data_update_allowed():
            self._solver.update(b=b)
        else:
            self._solver = clarabel.DefaultSolver(self.P, self.q, self.Ac, b, self.cones, self.settings)
        return self._solver.solve()

    def solve(self, x0: np.ndarray) -> QPSolution:
        qp = self.qp
        t0 = time.perf_counter()
        l, u = qpmod.bounds(qp, x0)
        b = np.concatenate([l[:qp.n_eq], u[self.up], -l[self.lo]])
        try:
            sol = self._run(b)
            st = str(sol.status)
            for opts in self._retry_settings:
                if st in _DONE:
                    break
                sol = clarabel.DefaultSolver(self.P, self.q, self.Ac, b, self.cones, opts).solve()
                st = str(sol.status)
        except Exception as e:  # noqa: BLE001 - any solver failure is reported, never raised
            self._solver = None
            return QPSolution(qp.n_t, "solver_error", float("nan"), None, None, None,
                              time.perf_counter() - t0, f"exception: {e}")
        dt = time.perf_counter() - t0
        if st in ("Solved", "AlmostSolved"):
            z = np.array(sol.x, float)
            # accept only a point that really satisfies the constraints
            Az = qp.A @ z
            scale = 1.0 + np.maximum(np.abs(np.where(np.isfinite(l), l, 0)), np.abs(np.where(np.isfinite(u), u, 0)))
            viol = np.max(np.concatenate([[0.0], (l - Az) / scale, (Az - u) / scale]))
            if np.all(np.isfinite(z)) and viol <= 1e-7:
                v, M = qpmod.extract(qp, z)
                return QPSolution(qp.n_t, "ok", qpmod.objective(qp, z, x0), v, M, z, dt, st)
            return QPSolution(qp.n_t, "solver_error", float("nan"), None, None, None, dt,
                              f"{st} but constraint violation {viol:.3g}")
        if st in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            return QPSolution(qp.n_t, "infeasible", float("nan"), None, None, None, dt, st)
        return QPSolution(qp.n_t, "solver_error", float("nan"), None, None, None, dt, st)


def solve_clip(vc: VertexClip, x0: np.ndarray) -> QPSolution:
    """N_t = 1, single input: exact interval clip (resmpc.offline.qp.clip_solve)."""
    t0 = time.perf_counter()
    r = qpmod.clip_solve(vc, x0)
    dt = time.perf_counter() - t0
    n = vc.A.shape[0]
    if not r.feasible:
        return QPSolution(1, "infeasible", float("nan"), None, None, None, dt,
                          f"interval [{r.lo:.6g}, {r.hi:.6g}], zero rows ok: {r.zero_rows_ok}")
    return QPSolution(1, "ok", r.cost, np.array([[r.v]]), np.zeros((1, 1, 1, n)), None, dt, "clip")


def tie_choice(costs: dict[int, float]) -> int:
    """The step's choice among the feasible horizons {N_t: cost}: the smallest N_t whose cost is within
    COST_TIE_REL (1 + |least|) of the least cost (costs must not be empty)."""
    best = min(costs.values())
    return min(h for h, c in costs.items() if c <= best + COST_TIE_REL * (1.0 + abs(best)))


def fallback_input(sets, point, x0: np.ndarray) -> np.ndarray:
    """K_q x0 saturated to U (docs/FORMULATION.md §4 fallback)."""
    return np.clip(np.asarray(point.K, float) @ np.asarray(x0, float), sets.u_min, sets.u_max)


class ReferenceSolver:
    """All online problems of the certified grid points, built lazily and cached.

    feedback: "full" (disturbance feedback) or "fixed" (NOT IN THE PAPER, M from K_q).
    bound: "paper" (wbar_q over X x U) or "centred" (NOT IN THE PAPER, offline/qp.py).
    horizons: the N_t set to solve (default 1..N). exact_clip: solve the single-input
    N_t = 1 problem by the clip (True) or by Clarabel on its standard form (False).
    """

    def __init__(self, sets, *, feedback: str = "full", horizons=None, exact_clip: bool = True,
                 bound: str = "paper",
                 settings: dict | None = None):
        if feedback not in qpmod.FEEDBACK_MODES:
            raise ValueError(f"feedback must be one of {qpmod.FEEDBACK_MODES}, got {feedback!r}")
        self.sets = sets
        self.feedback = feedback
        if bound not in qpmod.BOUND_MODES:
            raise ValueError(f"bound must be one of {qpmod.BOUND_MODES}, got {bound!r}")
        self.bound = bound
        hs = list(range(1, int(sets.N) + 1)) if horizons is None else sorted({int(h) for h in horizons})
        if not hs or hs[0] < 1:
            raise ValueError(f"horizons must be positive integers, got {horizons!r}")
        self.horizons = hs
        self.exact_clip = bool(exact_clip) and sets.m == 1
        self.settings = settings
        self._qp: dict[tuple[int, int], ClarabelQP] = {}
        self._clip: dict[int, VertexClip] = {}

    def point(self, q: int):
        p = self.sets.points[q]
        if p.q != q:
            raise ValueError(f"sets.points is not in q order (index {q} holds q={p.q})")
        if not p.certified:
            raise ValueError(f"grid point q={q} is not certified ({p.reason})")
        return p

    def problem(self, q: int, n_t: int) -> StandardQP:
        return self._clarabel(q, n_t).qp

    def _clarabel(self, q: int, n_t: int) -> ClarabelQP:
        key = (q, n_t)
        if key not in self._qp:
            p = self.point(q)
            prob = qpmod.vertex_qp(self.sets, p) if n_t == 1 else qpmod.df_qp(self.sets, p, n_t, self.feedback,
                                                                                       self.bound)
            self._qp[key] = ClarabelQP(prob, self.settings)
        return self._qp[key]

    def clip(self, q: int) -> VertexClip:
        if q not in self._clip:
            self._clip[q] = qpmod.vertex_clip(self.sets, self.point(q))
        return self._clip[q]

    def solve_one(self, q: int, n_t: int, x0, *, checked: bool = False) -> QPSolution:
        """One (q, N_t) problem at x0 (x0 validated unless checked=True)."""
        x = x0 if checked else check_state(self.sets, x0)
        if n_t == 1 and self.exact_clip:
            return solve_clip(self.clip(q), x)
        return self._clarabel(q, n_t).solve(x)

    def solve(self, q: int, x0) -> AdaptiveResult:
        """Adaptive horizon at grid point q: least-cost feasible N_t, else the saturated fallback."""
        t0 = time.perf_counter()
        x = check_state(self.sets, x0)
        p = self.point(q)
        sols = {h: self.solve_one(q, h, x, checked=True) for h in self.horizons}
        ok = [(s.cost, h) for h, s in sols.items() if s.status == "ok"]
        dt = time.perf_counter() - t0
        if not ok:
            return AdaptiveResult(fallback_input(self.sets, p, x), "fallback", 0, float("nan"), q, sols, dt)
        h = tie_choice({h: c for c, h in ok})
        cost = sols[h].cost
        return AdaptiveResult(np.array(sols[h].v[0], float), "ok", h, cost, q, sols, dt)

    def feasible(self, q: int, x0) -> bool:
        """Some N_t feasible at x0 for grid point q (False for x0 outside X)."""
        try:
            x = check_state(self.sets, x0)
        except ValueError:
            return False
        return any(self.solve_one(q, h, x, checked=True).status == "ok" for h in self.horizons)
