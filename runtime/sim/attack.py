"""Seeded DoS attack schedules on the plant's sub-step grid (docs/FORMULATION.md §5, §6).

An attack blocks the actuator link on some plant sub-steps (applied input 0
there). Time is discretised into control periods of length tau, each split into
`substeps` sub-steps of length t_s = tau / substeps; sub-step index
s = k * substeps + j is the interval [s t_s, (s + 1) t_s) and j = 0..substeps-1
is its position inside control period k.

Conventions (stated once, used by every generator here):
- an attack period starts at a sub-step boundary: start times and period
  lengths are rounded to the nearest whole number of sub-steps;
- inside each attack period the blocked sub-steps are the *first* ones
  (the attack is active from the period's start for its active length);
- the active length is a whole number of sub-steps, drawn uniformly and then
  rounded to the nearest integer and clipped so that the realised fraction
  stays inside the requested [min, max] range;
- `omega[k]` is the realised fraction of blocked sub-steps in control period k
  (docs/FORMULATION.md §5: "omega for a control period is the fraction of its sub-steps
  that were blocked"), computed from `blocked`, never from the drawn number.

All generators are pure functions of their arguments and a
`numpy.random.Generator`; the same seed gives the same schedule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["AttackSchedule", "nominal_attack", "stress_attack", "no_attack", "n_periods_for"]


@dataclass(frozen=True, eq=False)
class AttackSchedule:
    """Which sub-steps are blocked, and the per-control-period blocked fraction omega."""
    blocked: np.ndarray   # bool (n_periods * substeps,)
    omega: np.ndarray     # float (n_periods,), fraction of blocked sub-steps per period
    substeps: int

    def __post_init__(self):
        blocked = np.asarray(self.blocked, dtype=bool).copy()
        omega = np.asarray(self.omega, dtype=float).copy()
        S = int(self.substeps)
        if S < 1 or blocked.ndim != 1 or blocked.size % S != 0 or omega.shape != (blocked.size // S,):
            raise ValueError(f"AttackSchedule: inconsistent shapes blocked {blocked.shape}, "
                             f"omega {omega.shape}, substeps {self.substeps}")
        blocked.setflags(write=False)
        omega.setflags(write=False)
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "substeps", S)

    @property
    def n_periods(self) -> int:
        """Number of control periods covered by the schedule."""
        return self.omega.size

    def period_mask(self, k: int) -> np.ndarray:
        """Blocked mask (substeps,) of control period k (what the plant needs, docs/FORMULATION.md §5)."""
        S = self.substeps
        return self.blocked[k * S:(k + 1) * S]


def n_periods_for(t_final: float, tau: float) -> int:
    """Number of control periods of a run of length t_final (rounded, at least 1)."""
    return max(1, int(round(t_final / tau)))


def _schedule(blocked: np.ndarray, substeps: int) -> AttackSchedule:
    """Wrap a blocked mask into a schedule with omega = blocked fraction per period (§5)."""
    omega = blocked.reshape(-1, substeps).mean(axis=1)
    return AttackSchedule(blocked, omega, substeps)


def _check_common(n_periods: int, substeps: int, tau: float, start: float) -> None:
    """Reject shapes and times that cannot describe a schedule."""
    if int(n_periods) != n_periods or n_periods < 0:
        raise ValueError(f"n_periods must be a non-negative integer, got {n_periods!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    if not (tau > 0 and math.isfinite(tau)):
        raise ValueError(f"tau must be a positive number, got {tau!r}")
    if not (start >= 0 and math.isfinite(start)):
        raise ValueError(f"start must be a non-negative time, got {start!r}")


def _length_range(lo: float, hi: float, length: int, what: str) -> tuple[int, int]:
    """Integer active lengths k with lo <= k / length <= hi (inclusive, 1e-9 slack)."""
    if not (0.0 <= lo <= hi <= 1.0):
        raise ValueError(f"{what}: need 0 <= min <= max <= 1, got [{lo}, {hi}]")
    k_lo = int(math.ceil(lo * length - 1e-9))
    k_hi = int(math.floor(hi * length + 1e-9))
    if k_lo > k_hi:
        raise ValueError(f"{what}: the range [{lo}, {hi}] contains no multiple of 1/{length} "
                         f"(the resolution of one sub-step)")
    return k_lo, k_hi


def _periodic(n_total: int, s0: int, P: int, k_lo: int, k_hi: int, lo: float, hi: float,
              rng: np.random.Generator) -> np.ndarray:
    """Blocked mask: periods of P sub-steps from s0, first round(f*P) blocked, f ~ U[lo, hi]."""
    blocked = np.zeros(n_total, dtype=bool)
    n_att = max(0, -(-(n_total - s0) // P))  # attack periods that start before the end
    fracs = rng.uniform(lo, hi, size=n_att)
    for i, f in enumerate(fracs):
        k = int(np.clip(np.rint(f * P), k_lo, k_hi))
        a = s0 + i * P
        blocked[a:min(a + k, n_total)] = True
    return blocked


def nominal_attack(n_periods: int, substeps: int, tau: float, start: float,
                   omega_min: float, omega_max: float, rng: np.random.Generator) -> AttackSchedule:
    """docs/FORMULATION.md §6 nominal scenario: periodic DoS from t=start with period tau, varying active length.

    In each attack period [start + i tau, start + (i+1) tau) omega_i ~ U[omega_min, omega_max]
    is drawn, the active length is k_i = round(omega_i * substeps) sub-steps (clipped so that
    k_i / substeps stays in [omega_min, omega_max]) and the FIRST k_i sub-steps of the period
    are blocked. Nothing is blocked before `start`. When `start` is a multiple of tau (the
    default 2 s / 0.2 s) attack periods coincide with control periods and omega[k] = k_i/substeps;
    otherwise a control period's omega is whatever fraction of it the attack covers.
    """
    _check_common(n_periods, substeps, tau, start)
    S = int(substeps)
    k_lo, k_hi = _length_range(omega_min, omega_max, S, "nominal_attack omega range")
    s0 = int(round(start / (tau / S)))
    blocked = _periodic(int(n_periods) * S, s0, S, k_lo, k_hi, omega_min, omega_max, rng)
    return _schedule(blocked, S)


def stress_attack(n_periods: int, substeps: int, tau: float, start: float, period: float,
                  frac_min: float, frac_max: float, rng: np.random.Generator) -> AttackSchedule:
    """docs/FORMULATION.md §6 stress scenario (outside the model's assumptions): long attack periods.

    Attack periods of `period` seconds (rounded to whole sub-steps, default 1 s = 5 control
    periods for ACC) start at t=start; in each, frac ~ U[frac_min, frac_max] is drawn and the
    first round(frac * period / t_s) sub-steps are blocked (clipped to the fraction range).
    Control periods fully inside an active stretch get omega = 1, the one where it ends a
    partial omega.
    """
    _check_common(n_periods, substeps, tau, start)
    S = int(substeps)
    ts = tau / S
    P = int(round(period / ts))
    if P < 1:
        raise ValueError(f"stress_attack: period {period} s is shorter than one sub-step ({ts} s)")
    k_lo, k_hi = _length_range(frac_min, frac_max, P, "stress_attack fraction range")
    s0 = int(round(start / ts))
    blocked = _periodic(int(n_periods) * S, s0, P, k_lo, k_hi, frac_min, frac_max, rng)
    return _schedule(blocked, S)


def no_attack(n_periods: int, substeps: int) -> AttackSchedule:
    """No sub-step blocked (omega = 0 throughout): the attack-free reference run."""
    _check_common(n_periods, substeps, 1.0, 0.0)
    return _schedule(np.zeros(int(n_periods) * int(substeps), dtype=bool), int(substeps))
