"""Equivalent uncertain model per grid point (docs/FORMULATION.md §2, §4, §5).

x+ = (A_tau + dA) x + (B_tau + dB) u + d,  dA in Pi_A, dB in Pi_B(q), |d| <= delta_q.
The DoS form builds Pi_A, Pi_B(q), delta_q from (chi, eps, eta, d, omega_q, ||y||_q);
the polytopic form takes them from the user. Both give `GridPointUncertainty`.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from .config import DosUncertaintyConfig, ProblemConfig
from .model import DiscreteModel, box_abs_max


@dataclass(frozen=True, eq=False)
class GridPointUncertainty:
    q: int
    i_omega: int
    i_y: int
    omega: float
    ynorm: float
    dA: np.ndarray      # (nA, n, n) extreme vertices of Pi_A
    dB: np.ndarray      # (nB, n, m) extreme vertices of Pi_B(q)
    delta: np.ndarray   # additive bound |d| <= delta_q (eq. d_bound)
    wbar: np.ndarray    # net-additive bound for N_t > 1 (docs/FORMULATION.md §4)


def sign_vertices(n: int) -> np.ndarray:
    """All 2^n sign vectors in a fixed (lexicographic, - before +) order."""
    return np.array(list(itertools.product((-1.0, 1.0), repeat=n)))


def extreme_points(P: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Drop duplicate and non-extreme points of a finite set (rows of P).

    An LP per point (is it a convex combination of the others?) rather than
    cdd's V-redundancy, because the point sets here are low-dimensional inside
    R^(n*n) (e.g. a segment), where float cdd is unreliable.
    """
    P = np.atleast_2d(np.asarray(P, dtype=float))
    scale = max(1.0, float(np.max(np.abs(P)))) if P.size else 1.0
    uniq: list[np.ndarray] = []
    for p in P:
        if not any(np.max(np.abs(p - u)) <= tol * scale for u in uniq):
            uniq.append(p)
    U = np.array(uniq)
    keep = []
    for i in range(len(U)):
        others = np.delete(U, i, axis=0)
        if len(others) == 0:
            keep.append(i)
            continue
        # find lambda >= 0, sum lambda = 1, others^T lambda = U[i]
        A_eq = np.vstack([others.T, np.ones((1, len(others)))])
        b_eq = np.concatenate([U[i], [1.0]])
        res = linprog(np.zeros(len(others)), A_eq=A_eq / scale, b_eq=b_eq / scale,
                      bounds=(0, None), method="highs")
        if res.status != 0:      # infeasible: U[i] is extreme
            keep.append(i)
    return U[keep]


def ynorm_sup(cfg: ProblemConfig) -> float:
    """Largest 2-norm of a measurement y = (I+chi) x + eps of a state x in X."""
    c, u = cfg.constraints, cfg.uncertainty
    xabs = np.maximum(np.abs(c.x_min), np.abs(c.x_max))
    return float(np.linalg.norm((1.0 + u.chi_bar) * xabs + u.eps_bar))


def grid_levels(cfg: ProblemConfig) -> tuple[np.ndarray, np.ndarray]:
    """omega levels linspace(0, omega_max, N_omega); ||y|| levels = upper cell edges."""
    g = cfg.grid
    omegas = np.linspace(0.0, g.omega_max, g.n_omega)
    ys = ynorm_sup(cfg) * np.arange(1, g.n_y + 1) / g.n_y
    return omegas, ys


def pi_A(model: DiscreteModel, unc: DosUncertaintyConfig) -> np.ndarray:
    """Pi_A vertices chi A_tau over the vertices of the diagonal box |chi| <= chi_bar."""
    n = model.A.shape[0]
    V = np.array([np.diag(s * unc.chi_bar) @ model.A for s in sign_vertices(n)])
    return extreme_points(V.reshape(len(V), -1)).reshape(-1, n, n)


def blocked_count(omega: float, substeps: int) -> int:
    """Largest number of blocked sub-steps with fraction <= omega (ceil, robust to rounding)."""
    return int(min(substeps, math.ceil(omega * substeps - 1e-9)))


def pi_B(model: DiscreteModel, unc: DosUncertaintyConfig, omega: float) -> np.ndarray:
    """Pi_B(q) vertices for attack level omega (docs/FORMULATION.md §2 averaged, §5 exact)."""
    n, m = model.B.shape
    signs = sign_vertices(n)
    if unc.attack_model == "averaged":
        V = [(np.diag(s * unc.chi_bar) - np.diag(1 + s * unc.chi_bar) * w) @ model.B
             for s in signs for w in (0.0, omega)]
        V = np.array(V)
    else:
        # B_eff = B_true - sum_{blocked j} c_j with c_j = As^(S-1-j) Bs; extremes per entry.
        S, k = model.substeps, blocked_count(omega, model.substeps)
        c = np.array([np.linalg.matrix_power(model.As, S - 1 - j) @ model.Bs for j in range(S)])
        srt = np.sort(c, axis=0)                       # per entry ascending
        neg = np.minimum(srt[:k], 0.0).sum(axis=0)     # most negative removable sum
        pos = np.maximum(srt[::-1][:k], 0.0).sum(axis=0) if k else np.zeros((n, m))
        beff_lo, beff_hi = model.B_true - pos, model.B_true - neg
        chi = unc.chi_bar[:, None]
        cand = np.stack([(1 - chi) * beff_lo, (1 - chi) * beff_hi,
                         (1 + chi) * beff_lo, (1 + chi) * beff_hi])
        lo, hi = cand.min(axis=0) - model.B, cand.max(axis=0) - model.B
        corners = list(itertools.product((0, 1), repeat=n * m))
        V = np.array([np.where(np.reshape(cn, (n, m)) == 0, lo, hi) for cn in corners])
    return extreme_points(V.reshape(len(V), -1)).reshape(-1, n, m)


def delta_q(unc: DosUncertaintyConfig, tau: float, ynorm: float, d_bar: np.ndarray) -> np.ndarray:
    """Eq. d_bound: |(I+chi)tau| ||(I-chi)^-1|| (||y||_q + ||eps||) eta + (I+chi) d + eps."""
    inv_norm = 1.0 / (1.0 - float(np.max(unc.chi_bar)))
    return ((1 + unc.chi_bar) * tau * inv_norm * (ynorm + np.linalg.norm(unc.eps_bar)) * unc.eta
            + (1 + unc.chi_bar) * d_bar + unc.eps_bar)


def wbar_q(cfg: ProblemConfig, dA: np.ndarray, dB: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Net-additive bound max_{X x U, vertices} |dA x + dB u| + delta (docs/FORMULATION.md §4)."""
    c = cfg.constraints
    lo = np.concatenate([c.x_min, c.u_min])
    hi = np.concatenate([c.x_max, c.u_max])
    worst = np.zeros(cfg.n)
    for a in dA:
        for b in dB:
            worst = np.maximum(worst, box_abs_max(np.hstack([a, b]), lo, hi))
    return worst + delta


def d_bar(cfg: ProblemConfig, model: DiscreteModel) -> np.ndarray:
    """d_bar = d_ext + discretization mismatch bound over X x U (docs/FORMULATION.md §1).

    `model.mismatch = "ignore"` drops the mismatch (paper-faithful Euler runs);
    the guarantee then does not cover the simulated truth.
    """
    if cfg.model.mismatch == "ignore":
        return cfg.uncertainty.d_ext.copy()
    return cfg.uncertainty.d_ext + model.mismatch


def grid_uncertainties(cfg: ProblemConfig, model: DiscreteModel) -> list[GridPointUncertainty]:
    """All grid points q in order q = i_omega * n_y + i_y (omega-major)."""
    u = cfg.uncertainty
    if u.form == "polytopic":
        dA = extreme_points(u.dA_vertices.reshape(len(u.dA_vertices), -1)).reshape(-1, cfg.n, cfg.n)
        dB = extreme_points(u.dB_vertices.reshape(len(u.dB_vertices), -1)).reshape(-1, cfg.n, cfg.m)
        wbar = u.wbar if u.wbar is not None else wbar_q(cfg, dA, dB, u.w_max)
        return [GridPointUncertainty(0, 0, 0, 0.0, 0.0, dA, dB, u.w_max.copy(), wbar)]
    omegas, ys = grid_levels(cfg)
    dA = pi_A(model, u)
    db = d_bar(cfg, model)
    out = []
    for i, w in enumerate(omegas):
        dB = pi_B(model, u, float(w))
        for j, y in enumerate(ys):
            dl = delta_q(u, model.tau, float(y), db)
            out.append(GridPointUncertainty(i * len(ys) + j, i, j, float(w), float(y), dA, dB, dl,
                                            wbar_q(cfg, dA, dB, dl)))
    return out
