"""Worst-case adversary inside the certified budget, and the closed loop it plays in (issue 14, item 2).

The random attacks of runtime/sim/attack.py are fixed before the run. This adversary instead acts
after it has seen the true state x_k, the commanded input u_k and the grid point q_k the
controller used, and picks, for the coming control period, everything the model of the
guarantee lets it pick:

- the blocking pattern: any set of at most kmax sub-steps of the period (not only the first
  ones), kmax = blocked_count(omega_k, S) with omega_k = min(omega_budget, omega_{q_k}) when the
  controller reports a certified q_k and ``cap_by_omega_q`` is set (the guarantee's premise
  omega <= omega_q), else omega_budget (controllers without a grid point: the MPC);
- the unmodelled term Delta_k with |Delta_k,i| <= eta_i ||x_k|| (the bound the offline
  delta_q uses; a per-period vector, a relaxation of the plant's Lipschitz function) and the
  external disturbance d_k at a vertex of its box |d| <= d_ext;
- the sensor error of the sample the controller uses next, y_{k+1} = (I + chi) x_{k+1} + eps,
  chi and eps at vertices of their boxes, shifted so that the measurement looks *safer* than
  the truth along the constraint it attacks (the sub-step samples the detector sees in between
  keep uniform noise from the plant's rng).

Choice (exact for this objective): the next state is affine in the pattern,
x_{k+1} = A_true x_k + sum_{unblocked j} As^(S-1-j) Bs u_k + tau Delta_k + d_k, so for each
constraint row sigma x_i <= b (normalised by the half-width of X) and each lookahead l the
best pattern blocks the kmax sub-steps whose removal raises sigma (A_true^(l-1) x_{k+1})_i the
most (only those that raise it), and Delta, d take the sign sigma on that row's direction; the
row (and l) with the largest resulting value is played. ``lookahead`` = 1 is the one-step
worst case; larger values aim at the open-loop drift (unstable plants).

Timing policies (same per-period budget): "always" (every period from ``start``), "large_u"
(only the periods whose |u_k| >= u_threshold: the blocks that remove the most input).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from resmpc.offline.uncertainty import blocked_count

from resmpc.runtime.sim.plant import TruthPlant, measure
from resmpc.runtime.sim.simulator import StepResult, Trace, count_violations

__all__ = ["Adversary", "AdversaryChoice", "choose", "adversarial_period", "simulate_adversarial",
           "excess", "TIMINGS"]

TIMINGS = ("always", "large_u")


@dataclass(frozen=True)
class Adversary:
    """The adversary's budget and policy (see the module docstring)."""
    name: str
    omega_budget: float
    timing: str = "always"
    u_threshold: float = 0.0
    lookahead: int = 1
    cap_by_omega_q: bool = True
    start: float = 0.0            # [s] no blocking before this time (uncertainty is worst-case throughout)
    deceive_sensor: bool = True

    def __post_init__(self):
        if not 0.0 <= float(self.omega_budget) <= 1.0:
            raise ValueError(f"Adversary {self.name}: omega_budget must be in [0, 1], got {self.omega_budget!r}")
        if self.timing not in TIMINGS:
            raise ValueError(f"Adversary {self.name}: timing must be one of {TIMINGS}, got {self.timing!r}")
        if int(self.lookahead) < 1:
            raise ValueError(f"Adversary {self.name}: lookahead must be >= 1, got {self.lookahead!r}")
        if not (self.start >= 0 and np.isfinite(self.start)):
            raise ValueError(f"Adversary {self.name}: start must be a non-negative time, got {self.start!r}")


@dataclass(frozen=True, eq=False)
class AdversaryChoice:
    """What the adversary plays in one period."""
    mask: np.ndarray       # (S,) bool, blocked sub-steps
    delta: np.ndarray      # (n,) tau-free unmodelled term Delta_k
    d: np.ndarray          # (n,) external disturbance d_k
    omega_cap: float       # the per-period bound it respected
    row: int               # attacked state component
    sign: int              # +1: x_i <= x_max_i attacked, -1: x_i >= x_min_i
    value: float           # predicted normalised constraint value of the attacked row (> 0: violated)


def _bounds(cfg) -> tuple[np.ndarray, np.ndarray]:
    c = cfg.constraints
    return np.asarray(c.x_min, float), np.asarray(c.x_max, float)


def excess(cfg, x: np.ndarray) -> np.ndarray:
    """Distance outside the state box per row of x (0 inside), in the units of x."""
    lo, hi = _bounds(cfg)
    x = np.atleast_2d(np.asarray(x, float))
    return np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0), axis=1)


def choose(adv: Adversary, cfg, plant: TruthPlant, x: np.ndarray, u: np.ndarray, omega_cap: float,
           block: bool) -> AdversaryChoice:
    """The pattern, Delta and d maximising the attacked row's normalised value (exact, see module doc)."""
    x, u = np.asarray(x, float).reshape(-1), np.asarray(u, float).reshape(-1)
    n, S = plant.n, plant.substeps
    lo, hi = _bounds(cfg)
    half = 0.5 * (hi - lo)
    kmax = blocked_count(omega_cap, S) if block else 0
    contrib = np.einsum("jab,b->ja", np.einsum("jab,bm->jam", plant.powers, plant.Bs), u)   # (S, n)
    base = plant.A_true @ x + contrib.sum(axis=0)
    xn = float(np.linalg.norm(x))
    eta_b = plant.eta * xn * plant.tau                  # |tau Delta_i| <= tau eta_i ||x||
    Ap = [np.eye(n)]
    for _ in range(int(adv.lookahead) - 1):
        Ap.append(plant.A_true @ Ap[-1])
    best = None
    for L, M in enumerate(Ap):
        for i in range(n):
            for sg in (1, -1):
                a = sg * M[i] / half[i]                       # objective a' x_{k+1}
                b = (hi[i] if sg > 0 else -lo[i]) / half[i]
                gain = -(contrib @ a)                          # raise of a'x_{k+1} if sub-step j is blocked
                order = np.argsort(-gain)
                pick = order[:kmax][gain[order[:kmax]] > 0]
                mask = np.zeros(S, bool)
                mask[pick] = True
                sgn = np.sign(a)
                e_d, e_D = sgn * plant.d_max, sgn * eta_b
                val = float(a @ base + gain[pick].sum() + a @ (e_d + e_D) - b)
                if best is None or val > best[0]:
                    best = (val, mask, e_D / plant.tau if plant.tau else e_D, e_d, i, sg)
    val, mask, delta, d, i, sg = best
    return AdversaryChoice(mask, delta, d, float(omega_cap) if block else 0.0, int(i), int(sg), val)


def adversarial_period(plant: TruthPlant, x: np.ndarray, u: np.ndarray, ch: AdversaryChoice,
                       rng: np.random.Generator, deceive: bool = True):
    """One period under the adversary's choice: (x_sub (S+1, n), y_sub (S, n), u_applied (S, m)).

    Same sub-step integration as runtime.plant.plant_period (e = G^-1 (tau Delta + d) per
    sub-step); the sub-step samples get uniform noise from rng, the last one (the controller's
    next measurement) the adversary's deceiving vertex when `deceive`.
    """
    n, S = plant.n, plant.substeps
    e = plant.G_inv @ (plant.tau * ch.delta + ch.d)
    u = np.asarray(u, float).reshape(-1)
    u_app = np.where(ch.mask[:, None], 0.0, u[None, :])
    xs = np.empty((S + 1, n))
    xs[0] = x
    for j in range(S):
        xs[j + 1] = plant.As @ xs[j] + plant.Bs @ u_app[j] + e
    chi = rng.uniform(-plant.chi_bar, plant.chi_bar, size=(S, n))
    eps = rng.uniform(-plant.eps_bar, plant.eps_bar, size=(S, n))
    ys = (1.0 + chi) * xs[1:] + eps
    if deceive:
        xe = xs[-1]
        # the attacked row looks further from its bound; the other components closer to 0
        s = -np.sign(xe)
        s[ch.row] = -float(ch.sign)
        ys[-1] = xe + s * (plant.chi_bar * np.abs(xe) + plant.eps_bar)
    return xs, ys, u_app


def simulate_adversarial(cfg, model, plant: TruthPlant, controller, adv: Adversary, x0: np.ndarray,
                         n_periods: int, rng: np.random.Generator, oracle: bool = True,
                         omega_of_q=None) -> tuple[Trace, list[AdversaryChoice]]:
    """Closed loop against the adversary (same conventions as runtime.simulator.simulate).

    oracle=True tells the controller the adversary's per-period bound omega_budget for every
    period from adv.start (an upper bound of what is blocked; 0 before). omega_of_q(q) gives
    omega_q of a grid point (for the cap); None disables the cap.
    """
    S, n, m = plant.substeps, plant.n, plant.m
    K = int(n_periods)
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    x = np.asarray(x0, float).reshape(n).copy()
    X = np.empty((K + 1, n)); X[0] = x
    Y = np.empty((K, n)); U = np.empty((K, m))
    Xs = np.empty((K * S + 1, n)); Xs[0] = x
    Ys = np.empty((K * S, n)); Us = np.empty((K * S, m)); B = np.zeros(K * S, bool)
    om = np.zeros(K); omega_hat = np.full(K, np.nan); qs = np.full(K, -1, int); nts = np.zeros(K, int)
    status, choices = [], []
    controller.reset()
    y = measure(plant, x, rng)
    y_prev_sub, u_prev = None, np.zeros(m)
    k_start = int(np.ceil(adv.start / plant.tau - 1e-9))
    for k in range(K):
        active = k >= k_start
        res: StepResult = controller.step(y, y_prev_sub, u_prev, (adv.omega_budget if active else 0.0)
                                          if oracle else None)
        u = np.asarray(res.u, float).reshape(-1)
        if u.shape != (m,) or not np.all(np.isfinite(u)):
            raise ValueError(f"simulate_adversarial: controller returned an invalid input {res.u!r} at step {k}")
        cap = float(adv.omega_budget)
        if adv.cap_by_omega_q and omega_of_q is not None and int(res.q) >= 0:
            cap = min(cap, float(omega_of_q(int(res.q))))
        block = active and (adv.timing == "always" or float(np.max(np.abs(u))) >= adv.u_threshold)
        ch = choose(adv, cfg, plant, x, u, cap, block)
        xs, ys, ua = adversarial_period(plant, x, u, ch, rng, adv.deceive_sensor)
        sl = slice(k * S, (k + 1) * S)
        Y[k], U[k] = y, u
        Xs[k * S + 1:(k + 1) * S + 1], Ys[sl], Us[sl], B[sl] = xs[1:], ys, ua, ch.mask
        om[k] = ch.mask.mean()
        omega_hat[k], qs[k], nts[k] = res.omega_hat, res.q, res.n_t
        status.append(str(res.status))
        choices.append(ch)
        x = xs[-1]
        X[k + 1] = x
        y, y_prev_sub, u_prev = ys[-1], ys, u
    cost_k = np.einsum("ki,ij,kj->k", Y, Q, Y) + np.einsum("ki,ij,kj->k", U, R, U)
    st = np.array(status, dtype=str)
    tr = Trace(t=np.arange(K + 1) * plant.tau, x=X, y=Y, u_commanded=U, u_applied_mean=Us.reshape(K, S, m).mean(1),
               x_sub=Xs, y_sub=Ys, u_applied_sub=Us, blocked=B, omega=om, omega_hat=omega_hat, q=qs, n_t=nts,
               status=st, cost=float(cost_k.sum()), cost_per_step=cost_k, violations=count_violations(cfg, X, U),
               infeasible_steps=int(np.sum(st != "ok")), fallback_steps=int(np.sum(st == "fallback")))
    return tr, choices
