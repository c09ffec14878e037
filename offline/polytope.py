"""H-polytopes {x : H x <= h}: vertex enumeration, redundancy removal, LPs.

Which operation uses what, and why:
- vertices: scipy's Qhull HalfspaceIntersection from the Chebyshev centre,
  with pycddlib (double description, float) as the fallback. Both are float
  and can return wrong vertices on thin, badly scaled sets, so callers work
  in scaled coordinates and every result is verified (each vertex feasible
  and tight on >= n rows) before it is used.
- redundancy removal: from the verified vertices (a row is kept iff the
  vertices tight on it span an (n-1)-dimensional face), which is exact given
  the vertices; `remove_redundant_lp` (one HiGHS LP per row) is the
  vertex-free path used for checks.
- Chebyshev ball, support function, emptiness: scipy `linprog` (HiGHS).
- volume: Qhull (scipy ConvexHull) on the vertices.
"""
from __future__ import annotations

import cdd
import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError


def normalize(H: np.ndarray, h: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Scale rows to unit 2-norm; drop zero rows (raise if a zero row is infeasible)."""
    H = np.atleast_2d(np.asarray(H, dtype=float))
    h = np.asarray(h, dtype=float).reshape(-1)
    nrm = np.linalg.norm(H, axis=1)
    zero = nrm <= tol
    if np.any(h[zero] < -tol):
        return np.zeros((1, H.shape[1])), np.array([-1.0])   # empty marker
    keep = ~zero
    return H[keep] / nrm[keep, None], h[keep] / nrm[keep]


def unique_rows(H: np.ndarray, h: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Among rows with the same unit normal (to `tol`) keep the tightest one (normalized input).

    Merging normals that differ by `tol` moves a support value by at most
    tol * (set radius), far below the MRPI containment tolerance.
    """
    if len(H) == 0:
        return H, h
    key = np.round(H / tol, 0)
    order = np.lexsort(np.vstack([h, key.T]))   # primary: the normal, then h ascending
    keep, last = [], None
    for i in order:
        k = tuple(key[i])
        if k != last:
            keep.append(i)
            last = k
    keep = np.sort(np.array(keep))
    return H[keep], h[keep]


def box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box lo <= x <= hi as (H, h)."""
    n = len(lo)
    return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -np.asarray(lo)])


def chebyshev(H: np.ndarray, h: np.ndarray) -> tuple[np.ndarray | None, float]:
    """Centre and radius of the largest inscribed ball (radius < 0: empty)."""
    n = H.shape[1]
    nrm = np.linalg.norm(H, axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.column_stack([H, nrm]), b_ub=h,
                  bounds=[(None, None)] * n + [(None, 1e6)], method="highs")
    if res.status != 0:
        return None, -1.0
    return res.x[:n], float(res.x[-1])


def support(H: np.ndarray, h: np.ndarray, a: np.ndarray) -> float:
    """max a'x over {H x <= h} by LP (inf if unbounded, -inf if empty)."""
    res = linprog(-np.asarray(a, float), A_ub=H, b_ub=h, bounds=[(None, None)] * H.shape[1],
                  method="highs")
    if res.status == 2:
        return -np.inf
    if res.status == 3:
        return np.inf
    return float(-res.fun)


def _vertices_cdd(H: np.ndarray, h: np.ndarray) -> np.ndarray:
    mat = cdd.matrix_from_array(np.column_stack([h, -H]).tolist(), rep_type=cdd.RepType.INEQUALITY)
    poly = cdd.polyhedron_from_matrix(mat)
    gen = np.array(cdd.copy_generators(poly).array, dtype=float)
    if gen.size == 0:
        return np.zeros((0, H.shape[1]))
    if np.any(np.abs(gen[:, 0]) < 0.5):
        raise ValueError("polytope is unbounded (cdd returned a ray)")
    return gen[:, 1:] / gen[:, :1]


def _vertices_qhull(H: np.ndarray, h: np.ndarray) -> np.ndarray:
    centre, r = chebyshev(H, h)
    if centre is None or r <= 0:
        return np.zeros((0, H.shape[1]))
    hs = HalfspaceIntersection(np.column_stack([H, -h]), centre)
    return _dedupe_points(hs.intersections)


def vertices_and_facets(H: np.ndarray, h: np.ndarray, tol: float = 1e-7,
                        cheb: tuple[np.ndarray | None, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Verified vertices and the indices of facet-defining rows, in one Qhull pass.

    `cheb`: the caller's `chebyshev(H, h)` result, so the LP is not solved twice.
    Falls back to `vertices` + `facet_rows` (cdd) when Qhull's answer does not verify.
    """
    vtol = tol * max(1.0, float(np.max(np.abs(h))))
    centre, r = chebyshev(H, h) if cheb is None else cheb
    if centre is None or r <= 0:
        return np.zeros((0, H.shape[1])), np.zeros(0, dtype=int)
    try:
        hs = HalfspaceIntersection(np.column_stack([H, -h]), centre)
        V = _dedupe_points(hs.intersections)
        idx = np.unique(np.concatenate([np.asarray(f, dtype=int) for f in hs.dual_facets]))
        if np.max(V @ H.T - h[None, :]) <= vtol and _verified(H[idx], h[idx], V, vtol):
            return V, idx[facet_rows(H[idx], h[idx], V, tol)]
    except QhullError:
        pass
    V = vertices(H, h, tol)
    return V, facet_rows(H, h, V, tol)


def _dedupe_points(V: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    if len(V) == 0:
        return V
    key = np.round(V / tol, 0)
    _, idx = np.unique(key, axis=0, return_index=True)
    return V[np.sort(idx)]


def _verified(H, h, V, tol) -> bool:
    if len(V) == 0:
        return True
    slack = h[None, :] - V @ H.T
    if np.min(slack) < -tol:
        return False
    return bool(np.all((np.abs(slack) <= tol).sum(axis=1) >= H.shape[1]))


def vertices(H: np.ndarray, h: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Vertices of a bounded polytope (empty array if empty), verified; see module doc.

    Qhull first: the MRPI iteration hands over thousands of candidate rows, on
    which cdd's double description took ~2 s per call against ~10 ms for Qhull
    (ACC, q = 17). cdd is the fallback when Qhull fails or its result does not
    verify.
    """
    vtol = tol * max(1.0, float(np.max(np.abs(h))))
    try:
        V = _vertices_qhull(H, h)
        if _verified(H, h, V, vtol):
            return V
    except QhullError:
        pass
    try:
        V = _dedupe_points(_vertices_cdd(H, h))
    except (RuntimeError, ValueError) as e:
        raise RuntimeError(f"vertex enumeration failed in Qhull and cdd: {e}") from None
    if not _verified(H, h, V, vtol):
        raise RuntimeError("vertex enumeration failed: neither Qhull nor cdd gave verified vertices")
    return V


def facet_rows(H: np.ndarray, h: np.ndarray, V: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Indices of rows that support a facet: tight vertices span an (n-1)-dim face."""
    n = H.shape[1]
    slack = h[None, :] - V @ H.T
    floor = 1e-12 * max(1.0, float(np.max(np.abs(V)))) if len(V) else 0.0
    keep = []
    for i in range(len(h)):
        T = V[np.abs(slack[:, i]) <= tol]
        if len(T) < n:
            continue
        if n == 1:
            keep.append(i)
            continue
        # rank relative to the face's own extent, so thin but real facets are kept
        sv = np.linalg.svd(T[1:] - T[0], compute_uv=False)
        if np.sum(sv > max(1e-8 * sv[0], floor)) >= n - 1:
            keep.append(i)
    return np.array(keep, dtype=int)


def remove_redundant(H: np.ndarray, h: np.ndarray, V: np.ndarray | None = None,
                     tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Minimal H-representation (normalized rows) from the vertices."""
    H, h = unique_rows(*normalize(H, h))
    if V is None:
        V = vertices(H, h)
    idx = facet_rows(H, h, V, tol)
    return H[idx], h[idx]


def remove_redundant_lp(H: np.ndarray, h: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Minimal H-representation by one LP per row (no vertices needed)."""
    H, h = unique_rows(*normalize(H, h))
    keep = np.ones(len(h), dtype=bool)
    for i in range(len(h)):
        keep[i] = False
        Hs, hs = H[keep], h[keep]
        # the row is redundant if maximizing it over the others (with it relaxed) stays below h_i
        res = linprog(-H[i], A_ub=np.vstack([Hs, H[i]]), b_ub=np.concatenate([hs, [h[i] + 1.0]]),
                      bounds=[(None, None)] * H.shape[1], method="highs")
        if res.status != 0 or -res.fun > h[i] + tol:
            keep[i] = True
    return H[keep], h[keep]


def volume(V: np.ndarray) -> float:
    """Volume of conv(V) (0 for degenerate sets)."""
    if len(V) <= V.shape[1]:
        return 0.0
    try:
        return float(ConvexHull(V).volume)
    except QhullError:
        return 0.0
