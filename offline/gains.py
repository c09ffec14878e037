"""Terminal gain K_q and terminal weight Q^N_q (docs/FORMULATION.md §3). Convention u = K x.

LQR on the mean input matrix B_tau (1 - omega_q / 2), pole placement, or a
given K; robust stability is checked at every vertex pair (dA_i, dB_j).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.signal import place_poles


@dataclass(frozen=True, eq=False)
class Gain:
    K: np.ndarray           # (m, n), u = K x
    QN: np.ndarray          # terminal weight (discrete Lyapunov of the nominal closed loop)
    design: str             # "lqr" | "place" | "given"
    rho_max: float          # max spectral radius over vertex closed loops
    stable: bool            # rho_max < 1


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR: K = -(R + B'PB)^-1 B'PA with P from the DARE (scipy)."""
    P = sla.solve_discrete_are(A, B, Q, R)
    K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


def vertex_closed_loops(A, B, K, dA, dB) -> np.ndarray:
    """A_cl,ij = (A + dA_i) + (B + dB_j) K for all vertex pairs, shape (nA*nB, n, n)."""
    return np.array([(A + a) + (B + b) @ K for a in dA for b in dB])


def terminal_weight(A, B, K, Q, R) -> np.ndarray:
    """Q^N: P with A_cl' P A_cl - P + Q + K'RK = 0 for the nominal closed loop A + B K."""
    Acl = A + B @ K
    P = sla.solve_discrete_lyapunov(Acl.T, Q + K.T @ R @ K)
    return 0.5 * (P + P.T)


def design_gain(A, B, Q, R, dA, dB, *, design: str, omega: float,
                K_given: np.ndarray | None = None, poles: np.ndarray | None = None) -> Gain:
    """K_q for one grid point and its robust-stability verdict over the vertices."""
    if design == "lqr":
        K, _ = lqr(A, B * (1.0 - omega / 2.0), Q, R)
    elif design == "place":
        # scipy's place_poles gives A - B F; our convention is u = K x, so K = -F.
        K = -place_poles(A, B, np.asarray(poles)).gain_matrix
    else:
        K = np.asarray(K_given, dtype=float)
    rho = max(float(np.max(np.abs(np.linalg.eigvals(M)))) for M in vertex_closed_loops(A, B, K, dA, dB))
    nominal_rho = float(np.max(np.abs(np.linalg.eigvals(A + B @ K))))
    QN = terminal_weight(A, B, K, Q, R) if nominal_rho < 1 else np.full_like(A, np.nan)
    return Gain(K, QN, design, rho, rho < 1.0)
