"""Closed-loop simulation: controller at tau, truth plant in sub-steps, DoS schedule (docs/FORMULATION.md §5, §6).

Timing convention of one control period k (t_k = k tau):
- the controller receives y_k, the measurement of the true state x_k (for k = 0 a
  fresh sample of x_0; for k >= 1 the last sub-step sample of period k-1), the
  sub-step measurements of period k-1 (None at k = 0, for the detector), the
  input it commanded at k-1 (zeros at k = 0) and, in oracle mode, the true omega
  of the coming period k (else None);
- its command u_k is held over the period; the actuator link drops it on the
  sub-steps the attack blocks (applied input 0 there);
- the plant advances x_k -> x_{k+1} in `substeps` sub-steps (runtime.plant).

Closed-loop cost (docs/FORMULATION.md §6): sum_{k=0}^{K-1} (y_k' Q y_k + u_k' R u_k), u_k the
commanded input and y_k the measurement the controller used. Violations count
the control instants k = 1..K whose true state is outside X (tolerance 1e-9)
plus the commanded inputs outside U (same tolerance); sub-step excursions
between control instants are not counted (the MPC constrains control instants).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Callable

import numpy as np

from resmpc.runtime.control.results import Controller, StepResult
from resmpc.runtime.sim.attack import AttackSchedule
from resmpc.runtime.sim.baseline_mpc import BaselineMPC
from resmpc.runtime.sim.plant import TruthPlant, measure, plant_period

__all__ = ["StepResult", "Controller", "BaselineController", "Trace", "simulate",
           "count_violations", "save_trace_npz", "load_trace_npz", "summarize_runs",
           "initial_conditions", "VIOLATION_TOL"]

VIOLATION_TOL = 1e-9


class BaselineController:
    """Adapter giving BaselineMPC the controller interface: state estimate = measurement y (§6).

    Accepts either a BaselineMPC instance or (cfg, model) to build one. The baseline
    ignores y_sub, u_prev and omega_next (it does not know the attack); n_t = N.
    """

    def __init__(self, mpc_or_cfg, model=None):
        self.mpc = mpc_or_cfg if model is None else BaselineMPC(mpc_or_cfg, model)
        if not isinstance(self.mpc, BaselineMPC):
            raise TypeError("BaselineController needs a BaselineMPC or (cfg, model)")

    def reset(self) -> None:
        """Start a new run: drop the warm start."""
        self.mpc.reset()

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        """Solve the nominal MPC at the measured state and return its first input."""
        u, status, cost = self.mpc.solve(np.asarray(y, float))
        return StepResult(u=u, status=status, n_t=self.mpc.N, q=-1, cost=cost)


@dataclass(frozen=True, eq=False)
class Trace:
    """One closed-loop run (K control periods, S sub-steps each)."""
    t: np.ndarray               # (K+1,) control instants
    x: np.ndarray               # (K+1, n) true states at control instants
    y: np.ndarray               # (K, n) measurements the controller used
    u_commanded: np.ndarray     # (K, m)
    u_applied_mean: np.ndarray  # (K, m) mean applied input over each period
    x_sub: np.ndarray           # (K*S+1, n)
    y_sub: np.ndarray           # (K*S, n) measurements at sub-steps 1..K*S
    u_applied_sub: np.ndarray   # (K*S, m)
    blocked: np.ndarray         # (K*S,) bool
    omega: np.ndarray           # (K,) true blocked fraction
    omega_hat: np.ndarray       # (K,) controller's estimate (nan if none)
    q: np.ndarray               # (K,) int
    n_t: np.ndarray             # (K,) int
    status: np.ndarray          # (K,) str
    cost: float
    cost_per_step: np.ndarray   # (K,)
    violations: int
    infeasible_steps: int
    fallback_steps: int


def count_violations(cfg, x: np.ndarray, u: np.ndarray, tol: float = VIOLATION_TOL) -> int:
    """States x[1:] outside X plus inputs u outside U, each counted once per instant (§6)."""
    c = cfg.constraints
    xs = np.asarray(x, float)[1:]
    us = np.asarray(u, float)
    bad_x = np.any((xs < c.x_min - tol) | (xs > c.x_max + tol), axis=1)
    bad_u = np.any((us < c.u_min - tol) | (us > c.u_max + tol), axis=1)
    return int(bad_x.sum() + bad_u.sum())


def simulate(cfg, model, plant: TruthPlant, controller: Controller, attack: AttackSchedule,
             x0: np.ndarray, rng: np.random.Generator, oracle: bool = True) -> Trace:
    """Run the closed loop for attack.n_periods control periods from x0 (docs/FORMULATION.md §5, §6).

    The controller is reset first. oracle=True passes the true omega of the coming period
    (for controllers that would otherwise estimate it); oracle=False passes None.
    """
    S, n, m = plant.substeps, plant.n, plant.m
    if attack.substeps != S:
        raise ValueError(f"simulate: attack has {attack.substeps} sub-steps per period, plant {S}")
    K = attack.n_periods
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    x = np.asarray(x0, float).reshape(n).copy()

    X = np.empty((K + 1, n)); X[0] = x
    Y = np.empty((K, n)); U = np.empty((K, m))
    Xs = np.empty((K * S + 1, n)); Xs[0] = x
    Ys = np.empty((K * S, n)); Us = np.empty((K * S, m))
    omega_hat = np.full(K, np.nan); qs = np.full(K, -1, dtype=int); nts = np.zeros(K, dtype=int)
    status: list[str] = []

    controller.reset()
    y = measure(plant, x, rng)
    y_sub_prev = None
    u_prev = np.zeros(m)
    for k in range(K):
        omega_next = float(attack.omega[k]) if oracle else None
        res = controller.step(y, y_sub_prev, u_prev, omega_next)
        u = np.asarray(res.u, float).reshape(-1)
        if u.shape != (m,) or not np.all(np.isfinite(u)):
            raise ValueError(f"simulate: controller returned an invalid input {res.u!r} at step {k}")
        x_sub, y_sub, u_app = plant_period(plant, x, u, attack.period_mask(k), rng)
        Y[k], U[k] = y, u
        sl = slice(k * S, (k + 1) * S)
        Xs[k * S + 1:(k + 1) * S + 1], Ys[sl], Us[sl] = x_sub[1:], y_sub, u_app
        omega_hat[k], qs[k], nts[k] = res.omega_hat, res.q, res.n_t
        status.append(str(res.status))
        x = x_sub[-1]
        X[k + 1] = x
        y, y_sub_prev, u_prev = y_sub[-1], y_sub, u

    cost_per_step = np.einsum("ki,ij,kj->k", Y, Q, Y) + np.einsum("ki,ij,kj->k", U, R, U)
    status_arr = np.array(status, dtype=str) if status else np.array([], dtype="<U1")
    n_fb = int(np.sum(status_arr == "fallback"))
    n_bad = int(np.sum(status_arr != "ok"))
    return Trace(t=np.arange(K + 1) * plant.tau, x=X, y=Y, u_commanded=U,
                 u_applied_mean=Us.reshape(K, S, m).mean(axis=1) if K else np.empty((0, m)),
                 x_sub=Xs, y_sub=Ys, u_applied_sub=Us, blocked=np.array(attack.blocked, bool),
                 omega=np.array(attack.omega, float), omega_hat=omega_hat, q=qs, n_t=nts,
                 status=status_arr, cost=float(cost_per_step.sum()), cost_per_step=cost_per_step,
                 violations=count_violations(cfg, X, U), infeasible_steps=n_bad,
                 fallback_steps=n_fb)


def save_trace_npz(trace: Trace, path: str | Path) -> None:
    """Write every Trace field to a compressed .npz (no pickling; strings as unicode arrays).

    Also the per-step names of the `resmpc simulate` contract: `u_applied` (mean applied
    input over each control period, = u_applied_mean) and `N_t` (= n_t).
    """
    data = {f.name: np.asarray(getattr(trace, f.name)) for f in fields(Trace)}
    data["u_applied"] = data["u_applied_mean"]
    data["N_t"] = data["n_t"]
    np.savez_compressed(Path(path), **data)


def load_trace_npz(path: str | Path) -> Trace:
    """Read a Trace written by save_trace_npz."""
    with np.load(Path(path), allow_pickle=False) as z:
        kw = {f.name: z[f.name] for f in fields(Trace)}
    kw["cost"] = float(kw["cost"])
    for key in ("violations", "infeasible_steps", "fallback_steps"):
        kw[key] = int(kw[key])
    return Trace(**kw)


def summarize_runs(runs: list[tuple[np.ndarray, Trace]]) -> dict:
    """JSON-able summary over initial conditions (summary.json, docs/FORMULATION.md §6 table inputs)."""
    items = [{"x0": np.asarray(x0, float).tolist(), "cost": float(tr.cost),
              "violations": int(tr.violations), "infeasible_steps": int(tr.infeasible_steps),
              "fallback_steps": int(tr.fallback_steps)} for x0, tr in runs]
    out = {"mean_cost": float(np.mean([r["cost"] for r in items])) if items else float("nan"),
           "runs": items,
           "violations": sum(r["violations"] for r in items),
           "infeasible_steps": sum(r["infeasible_steps"] for r in items),
           "fallback_steps": sum(r["fallback_steps"] for r in items)}
    json.dumps(out)  # fail here, not in the writer, if something is not JSON-able
    return out


def initial_conditions(cfg, n: int, rng: np.random.Generator,
                       feasible: Callable[[np.ndarray], bool] | None = None,
                       scale: float | np.ndarray = 0.5, max_tries: int | None = None) -> np.ndarray:
    """Seeded initial states for the MPC-vs-resilient comparison (docs/FORMULATION.md §6), shape (n, nx).

    Candidates are drawn independently and uniformly in the box [scale*x_min, scale*x_max]
    (the state box scaled about the origin, then clipped to X), in order; a candidate is kept
    when `feasible(x0)` is True (or always if feasible is None). At most max_tries candidates
    (default 200 n + 1000) are drawn; fewer than n kept raises RuntimeError.
    """
    c = cfg.constraints
    scale = np.broadcast_to(np.asarray(scale, float), c.x_min.shape)
    if np.any(scale <= 0) or not np.all(np.isfinite(scale)):
        raise ValueError(f"initial_conditions: scale must be positive, got {scale!r}")
    lo = np.clip(scale * c.x_min, c.x_min, c.x_max)
    hi = np.clip(scale * c.x_max, c.x_min, c.x_max)
    tries = int(max_tries) if max_tries is not None else 200 * int(n) + 1000
    kept: list[np.ndarray] = []
    drawn = 0
    while len(kept) < n and drawn < tries:
        x0 = rng.uniform(lo, hi)
        drawn += 1
        if feasible is None or bool(feasible(x0)):
            kept.append(x0)
    if len(kept) < n:
        raise RuntimeError(f"initial_conditions: only {len(kept)} of {n} feasible initial states "
                           f"in {tries} draws from the box [{lo.tolist()}, {hi.tolist()}]; "
                           "use a smaller scale or a larger max_tries")
    return np.array(kept).reshape(int(n), c.x_min.size)
