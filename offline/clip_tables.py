"""Tables of the exact N_t = 1 problem (single input) for the generated interval clip.

Same mathematics and the same intermediate values as resmpc.offline.qp.vertex_clip /
clip_solve, arranged for a small, fast online loop:

* ``Av[i] = A + dA_i`` (one n x n matrix per dA vertex). Online the C code forms
  ``y_i = Av[i] x0`` once and reduces every facet row by ``max_i H_r y_i`` -- the
  same quantity as ``max_i (H (A + dA_i))_r x0`` in clip_solve without storing the
  nA x r x n products (3.8k rows x 24 doubles for ACC would be ~740 KB of flash).
* per facet row r: ``H_r`` (n), ``c0_r = h_r - |H_r| delta`` and the extremes of
  ``g_jr = (H (B + dB_j))_r`` over the dB vertices: largest and smallest positive
  value, largest and smallest negative value (0.0 = no such j). Because correctly
  rounded division is monotone, ``min_j c/g_j`` over g_j > 0 equals ``c/gp_max``
  when c >= 0 and ``c/gp_min`` when c < 0 (likewise for g_j < 0 and the lower
  bound), so each row costs at most two divisions and gives bit-for-bit the bound
  clip_solve computes from the same c. Rows with some g_jr == 0 exactly are flagged:
  they are feasible iff c_r >= 0 (as in clip_solve).
* ``kv``: the unconstrained minimiser v* = kv x0 (as vertex_clip computes it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from resmpc.offline import qp as qpmod

__all__ = ["ClipTables", "clip_tables", "ROW_FIELDS"]

# per-row record after H_r (n entries): c0, gp_max, gp_min, gn_max, gn_min
ROW_FIELDS = ("c0", "gp_max", "gp_min", "gn_max", "gn_min")


@dataclass(frozen=True)
class ClipTables:
    q: int
    rows: np.ndarray          # (r, n + 5): H_r, c0_r, gp_max, gp_min, gn_max, gn_min
    gzero: np.ndarray | None  # (r,) uint8, 1 where some g_jr == 0; None when no row has one
    Av: np.ndarray            # (nA, n, n)
    kv: np.ndarray            # (n,)

    @property
    def n_rows(self) -> int:
        return int(self.rows.shape[0])

    @property
    def n_a(self) -> int:
        return int(self.Av.shape[0])


def clip_tables(sets, point) -> ClipTables:
    """Tables for grid point `point` (certified, m = 1)."""
    vc = qpmod.vertex_clip(sets, point)          # the reference tables (checks certified, m = 1)
    A = np.asarray(sets.A, float)
    H = np.asarray(point.H, float)
    Av = np.array([A + dA for dA in point.dA])   # the very matrices vertex_clip multiplies H with
    g = np.asarray(vc.g, float)                  # (nB, r)
    r = H.shape[0]
    rows = np.zeros((r, H.shape[1] + len(ROW_FIELDS)))
    rows[:, :H.shape[1]] = H
    rows[:, H.shape[1]] = vc.c0
    zero = np.zeros(r, dtype=np.uint8)
    for k in range(r):
        col = g[:, k]
        pos, neg = col[col > 0], col[col < 0]
        rows[k, H.shape[1] + 1:] = (pos.max() if pos.size else 0.0, pos.min() if pos.size else 0.0,
                                    neg.max() if neg.size else 0.0, neg.min() if neg.size else 0.0)
        zero[k] = 1 if np.any(col == 0.0) else 0
    return ClipTables(int(point.q), rows, zero if zero.any() else None, Av, np.asarray(vc.kv, float))
