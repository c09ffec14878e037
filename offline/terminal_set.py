"""Maximal robust positively invariant terminal set X_N^q (docs/FORMULATION.md §3).

S_0 = {x in X : K x in U};  S_{k+1} = S_k  intersect_{i,j} {x : H_k A_cl,ij x <= h_k - |H_k| delta}.
Stops when S_k is contained in S_{k+1} (S_{k+1} in S_k holds by construction):
no candidate row cuts S_k deeper than `tol`, checked on S_k's vertices.
Works in scaled coordinates z = x / s (s = half-widths of X) because float
vertex enumeration is unreliable on thin, badly scaled ACC sets.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import polytope as pt


@dataclass(frozen=True, eq=False)
class TerminalSet:
    H: np.ndarray               # X_N = {x : H x <= h}, rows unit-normalized in x
    h: np.ndarray
    vertices: np.ndarray        # in x coordinates
    converged: bool
    iterations: int
    reason: str                 # "" when certified
    volume: float
    chebyshev_radius: float
    seconds: float

    @property
    def certified(self) -> bool:
        return self.reason == ""


def constraint_set(x_min, x_max, u_min, u_max, K) -> tuple[np.ndarray, np.ndarray]:
    """S_0 = {x : x_min <= x <= x_max, u_min <= K x <= u_max}."""
    Hx, hx = pt.box(x_min, x_max)
    m = K.shape[0]
    Hu = np.vstack([K, -K])
    hu = np.concatenate([u_max, -np.asarray(u_min)])
    assert Hu.shape[0] == 2 * m
    return np.vstack([Hx, Hu]), np.concatenate([hx, hu])


def mrpi(A_cls: np.ndarray, delta: np.ndarray, H0: np.ndarray, h0: np.ndarray, scale: np.ndarray,
         *, max_iter: int, tol: float) -> TerminalSet:
    """MRPI set of x+ = A_cl x + d, A_cl in conv(A_cls), |d| <= delta, inside {H0 x <= h0}."""
    t0 = time.perf_counter()
    n = H0.shape[1]
    D = np.diag(scale)
    Dinv = np.diag(1.0 / scale)
    Az = np.array([Dinv @ M @ D for M in A_cls])        # z+ = Az z + d / s
    dz = delta / scale
    H, h = pt.unique_rows(*pt.normalize(H0 @ D, h0))
    V, idx = pt.vertices_and_facets(H, h)
    H, h = H[idx], h[idx]
    converged, reason, it = False, "", 0
    for it in range(1, max_iter + 1):
        cand_H = np.concatenate([H @ M for M in Az])
        cand_h = np.tile(h - np.abs(H) @ dz, len(Az))
        cand_H, cand_h = pt.normalize(cand_H, cand_h)
        if len(cand_h) == 1 and cand_h[0] < 0 and not np.any(cand_H):   # normalize's empty marker
            reason = "empty set"
            V = np.zeros((0, n))
            break
        depth = (V @ cand_H.T).max(axis=0) - cand_h     # how far each row cuts S_k
        cut = depth > tol
        if not np.any(cut):
            converged = True
            break
        H_new, h_new = pt.unique_rows(np.vstack([H, cand_H[cut]]), np.concatenate([h, cand_h[cut]]))
        centre, r = pt.chebyshev(H_new, h_new)
        if centre is None or r <= tol:
            reason = "empty set"
            V = np.zeros((0, n))
            break
        V, idx = pt.vertices_and_facets(H_new, h_new, cheb=(centre, r))
        if len(V) == 0:
            reason = "empty set"
            break
        H, h = H_new[idx], h_new[idx]
    if not converged and not reason:
        reason = f"no convergence in {max_iter} iterations"
    if converged and np.min(h) <= tol:
        reason = "origin not in the interior"
    # back to x coordinates: H z <= h with z = x / s  ->  (H D^-1) x <= h, renormalized
    Hx, hx = pt.normalize(H @ Dinv, h)
    Vx = V * scale if len(V) else V
    _, r = pt.chebyshev(Hx, hx) if len(V) else (None, -1.0)
    return TerminalSet(Hx, hx, Vx, converged, it, reason, pt.volume(Vx) if len(V) else 0.0, r,
                       time.perf_counter() - t0)
