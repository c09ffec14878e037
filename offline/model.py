"""Discretization: controller model (A_tau, B_tau) and the sub-step truth model.

docs/FORMULATION.md §1: `zoh` is the exact zero-order hold at tau, `euler` the paper's
A_tau = I + A tau. The plant is simulated in `substeps` held-input sub-steps
(A_s, B_s); `mismatch` bounds |(A_true - A_tau) x + (B_true - B_tau) u| over
X x U componentwise and is added to d_bar (zero up to rounding for `zoh`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .config import ConfigError, ProblemConfig


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    A: np.ndarray           # controller model A_tau
    B: np.ndarray           # controller model B_tau
    As: np.ndarray          # truth sub-step ZOH matrices (period tau / substeps)
    Bs: np.ndarray
    A_true: np.ndarray      # As ** substeps
    B_true: np.ndarray      # sum_j As^(S-1-j) Bs
    tau: float
    substeps: int
    mismatch: np.ndarray    # componentwise bound of the model/truth mismatch over X x U


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization via the augmented matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:]


def box_abs_max(M: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Componentwise max over z in the box [lo, hi] of |M z| (exact, per row)."""
    M = np.atleast_2d(M)
    up = np.maximum(M * lo, M * hi).sum(axis=1)
    down = np.minimum(M * lo, M * hi).sum(axis=1)
    return np.maximum(up, -down)


def discretize(cfg: ProblemConfig) -> DiscreteModel:
    """Controller model and sub-step truth for the configured system."""
    mc, S = cfg.model, cfg.model.substeps
    ts = mc.tau / S
    if mc.form == "continuous":
        As, Bs = zoh(mc.A, mc.B, ts)
        if mc.discretization == "zoh":
            A, B = zoh(mc.A, mc.B, mc.tau)
        else:
            A, B = np.eye(cfg.n) + mc.A * mc.tau, mc.B * mc.tau
    else:
        A, B = mc.A.copy(), mc.B.copy()
        if S == 1:
            As, Bs = A.copy(), B.copy()
        else:
            # principal S-th root: A_s = expm(logm(A)/S), B_s from the same generator
            L = sla.logm(A)
            if np.max(np.abs(np.imag(L))) > 1e-9:
                raise ConfigError(cfg.source, "model.substeps",
                                  "1 for this discrete A (it has no real matrix logarithm)", S)
            L = np.real(L)
            As = sla.expm(L / S)
            G = sum(np.linalg.matrix_power(As, S - 1 - j) for j in range(S))
            Bs = np.linalg.solve(G, B)
    A_true = np.linalg.matrix_power(As, S)
    B_true = sum(np.linalg.matrix_power(As, S - 1 - j) @ Bs for j in range(S))
    c = cfg.constraints
    lo = np.concatenate([c.x_min, c.u_min])
    hi = np.concatenate([c.x_max, c.u_max])
    mismatch = box_abs_max(np.hstack([A_true - A, B_true - B]), lo, hi)
    return DiscreteModel(A, B, As, Bs, A_true, B_true, mc.tau, S, mismatch)
