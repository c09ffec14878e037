"""Tables of the exact N_t = 1 problem for more than one input (m > 1): a small dense QP on DAQP.

The problem (docs/FORMULATION.md §4, offline/qp.py vertex_qp) in v (m variables):

    minimise   v' R v + (A x0 + B v)' QN (A x0 + B v)      (+ x0' Q x0)
    subject to u_min <= v <= u_max,
               G_jr v <= c_r(x0) = c0_r - max_i H_r (A + dA_i) x0   for every dB vertex j, facet r,

with G_jr = H_r (B + dB_j) and c0 = h - |H| delta: the rows (i, j, r) of vertex_qp reduced by the max
over the dA vertices, exactly as the single-input clip does (offline/clip_tables.py). Identical G rows
of one facet are kept once; a facet with some G_jr == 0 (exactly) is flagged: it is feasible iff
c_r(x0) >= 0. The c_r are piecewise linear in x0 (the max), so they are formed online (y_i = Av[i] x0,
as the clip), and only the x0-independent parts of DAQP's LDP are tabulated, as DAQP's own setup would
compute them (the fixed-feedback module does the same, offline/ldp.py):

    Hessian 2 (R + B'QN B) = Rc'Rc (Rc upper), Rinv = Rc^-1 (packed upper, DAQP's layout),
    LDP rows M_k = scaling_k a_k' Rinv (normalised), a_k = e_a for the U box (rows 0..m-1), G_jr after,
    v_ldp = V x0 with V = Rinv' 2 B'QN A,  d_k = scaling_k bound_k(x0) + M_k v_ldp.

Every product is correctly rounded (math.fsum, the helpers of offline/ldp.py), so the tables do not depend on
the BLAS. m = 1 keeps the interval clip (bit-identical, faster); these tables exist only for m > 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from resmpc.offline.daqp_settings import DAQP_SETTINGS
from resmpc.offline.ldp import chol_upper, inv_upper, mm

__all__ = ["VQPTables", "vqp_tables", "VQP_SETTINGS"]

# DAQP settings of the N_t = 1 QP (DAQPSettings fields of the same name; max_iter: hard cap per solve).
# primal_tol is tighter than the fixed-feedback one: the problem is tiny and well scaled (normalised rows),
# and the N_t = 1 input is checked against the reference to 1e-8 (1 + |u|).
# farkas_tol: an infeasibility exit is reported only with a checked Farkas margin above it (resmpc_vqp.c);
# 1e-12 is far above the rounding error of the margin (a sum of a few products, relative 1e-15).
VQP_SETTINGS = {**DAQP_SETTINGS, "primal_tol": 1e-11, "max_iter": 200, "farkas_tol": 1e-12}


@dataclass(frozen=True, eq=False)
class VQPTables:
    """One certified grid point's N_t = 1 QP data (module docstring)."""
    q: int
    hc: np.ndarray            # (r, n + 1): H_r, c0_r
    gzero: np.ndarray         # (r,) uint8: 1 where some G_jr == 0 exactly
    Av: np.ndarray            # (nA, n, n): A + dA_i
    grow: np.ndarray          # (k,) int: facet r of LDP row m + k
    G: np.ndarray             # (k, m): the reduced rows G_jr (QP units, for checks)
    M: np.ndarray             # (m + k, m): normalised LDP rows (box rows first)
    scaling: np.ndarray       # (m + k,)
    Rinv: np.ndarray          # (m, m) upper
    V: np.ndarray             # (m, n): v_ldp = V x0

    @property
    def n_rows(self) -> int:
        return int(self.hc.shape[0])

    @property
    def n_a(self) -> int:
        return int(self.Av.shape[0])

    @property
    def n_g(self) -> int:
        return int(self.grow.shape[0])

    @property
    def Rinv_packed(self) -> np.ndarray:
        return self.Rinv[np.triu_indices(self.Rinv.shape[0])]


def vqp_tables(sets, point) -> VQPTables:
    """Tables for certified grid point `point` of a model with m > 1 inputs."""
    if not point.certified:
        raise ValueError(f"grid point q={point.q} is not certified ({point.reason})")
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    n, m = B.shape
    if m < 2:
        raise ValueError("vqp_tables is for m > 1; a single input uses the interval clip (clip_tables)")
    H, h = np.asarray(point.H, float), np.asarray(point.h, float)
    c0 = h - np.abs(H) @ np.asarray(point.delta, float)   # as offline/qp.py vertex_qp
    r = H.shape[0]
    hc = np.hstack([H, c0[:, None]])
    Av = np.array([A + dA for dA in point.dA])
    gzero = np.zeros(r, np.uint8)
    grow, G = [], []
    for k in range(r):
        seen = set()
        for dB in point.dB:
            g = mm(H[k:k + 1], B + dB)[0]
            if not np.any(g):
                gzero[k] = 1
                continue
            key = g.tobytes()
            if key in seen:
                continue
            seen.add(key)
            grow.append(k)
            G.append(g)
    G = np.array(G).reshape(-1, m)
    R, QN = np.asarray(sets.R, float), np.asarray(point.QN, float)
    Hq = 2.0 * (R + mm(mm(B.T, QN), B))
    Hq = 0.5 * (Hq + Hq.T)
    F = 2.0 * mm(mm(B.T, QN), A)
    Rc = chol_upper(Hq)
    Rinv = inv_upper(Rc)
    rows = np.vstack([np.eye(m), G])
    Mraw = mm(rows, Rinv)
    scaling = np.array([1.0 / math.sqrt(math.fsum(float(x) * float(x) for x in row)) for row in Mraw])
    M = Mraw * scaling[:, None]
    V = mm(Rinv.T, F)
    return VQPTables(int(point.q), hc, gzero, Av, np.array(grow, np.int64), G, M, scaling, Rinv, V)
