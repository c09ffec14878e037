"""Independent robust-invariance checker for the terminal sets in sets.json.

Written separately from the builder on purpose: it reads the artefact as plain
JSON and does NOT import resmpc.offline.polytope, .terminal_set or .gains. The
closed loops are rebuilt here from the artefact's A, B, K, dA_vertices,
dB_vertices; vertices are enumerated with pycddlib (the builder uses Qhull);
maxima over the polytope are computed either over those vertices (exact for a
bounded polytope: a linear function attains its max at a vertex) or by an LP
(scipy linprog / HiGHS) over {x : H x <= h} itself (no vertices involved).

Property checked, for a certified grid point q with X_N^q = {x : H x <= h},
A_cl,ab = (A + dA_a) + (B + dB_b) K and |d| <= delta:

    for every facet i and every vertex pair (a, b):
        max_{x in X_N^q} H_i A_cl,ab x + sum_j |H_ij| delta_j  <=  h_i + tol

(this is x+ in X_N^q for all x in X_N^q, all (dA, dB) in the polytopes and all
admissible d, because the left side is convex in (dA, dB) and the polytopes are
the convex hulls of the vertices), plus X_N^q inside {x in X : K x in U},
0 in the interior, bounded and non-empty.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cdd
import numpy as np
from scipy.optimize import linprog

# Tolerance of the invariance / containment inequalities, in the units of x
# (rows of H are unit 2-norm in x, so a violation is a Euclidean distance).
# The builder stops when no candidate row cuts S_k deeper than
# terminal.tol = 1e-7, measured in scaled coordinates z = x / s with
# s = half-widths of X (10..100 for ACC) and candidate rows renormalized in z;
# mapped back to x this admits residuals of up to ~ tol * max(s) * ||A_cl||
# ~ 1e-7 * 100 * 1.5 ~ 2e-5 in the worst case. We use 1e-6 absolute
# (<= 1e-6 relative to the smallest h of any certified set, 0.75..6.5 for the
# shipped configs). Measured worst residuals: ACC 3.3e-8 (q = 13, at a
# near-degenerate vertex where cdd's float vertex lies 3.9e-8 outside two rows,
# i.e. the checker errs on the safe side), double integrator and Bujarbaruah
# ~1e-15; containment residuals <= 1e-12.
TOL = 1e-6


@dataclass
class PointData:
    q: int
    omega: float
    ynorm: float
    certified: bool
    K: np.ndarray
    delta: np.ndarray
    dA: np.ndarray
    dB: np.ndarray
    H: np.ndarray
    h: np.ndarray
    builder_vertices: np.ndarray | None
    builder_tol: float | None


@dataclass
class Artefact:
    A: np.ndarray
    B: np.ndarray
    x_min: np.ndarray
    x_max: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    points: list[PointData]
    doc: dict = field(repr=False)

    @property
    def certified(self) -> list[PointData]:
        return [p for p in self.points if p.certified]


def load(path: str | Path) -> Artefact:
    """Read sets.json as plain JSON (independent of resmpc.offline.artifact)."""
    doc = json.loads(Path(path).read_text())
    arr = lambda v: np.array(v, dtype=float)  # noqa: E731
    A, B = arr(doc["model"]["A"]), arr(doc["model"]["B"])
    n = A.shape[0]
    pts = []
    for p in doc["points"]:
        t = p["terminal"]
        pts.append(PointData(
            int(p["q"]), float(p["omega"]), float(p["ynorm"]), bool(p["certified"]),
            arr(p["K"]), arr(p["delta"]), arr(p["dA_vertices"]), arr(p["dB_vertices"]),
            arr(t["H"]).reshape(-1, n) if t else np.zeros((0, n)),
            arr(t["h"]) if t else np.zeros(0),
            arr(t["vertices"]).reshape(-1, n) if t and t.get("vertices") else None,
            t.get("tol") if t else None))
    c = doc["constraints"]
    return Artefact(A, B, arr(c["x_min"]), arr(c["x_max"]), arr(c["u_min"]), arr(c["u_max"]), pts, doc)


def closed_loops(A, B, K, dA, dB) -> np.ndarray:
    """All vertex closed loops, index [a * len(dB) + b] = (A + dA[a]) + (B + dB[b]) K."""
    out = np.empty((len(dA) * len(dB),) + A.shape)
    for a in range(len(dA)):
        for b in range(len(dB)):
            out[a * len(dB) + b] = (A + dA[a]) + (B + dB[b]) @ K
    return out


def cdd_vertices(H: np.ndarray, h: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Vertices by pycddlib's double description; raise if unbounded or unverified."""
    mat = cdd.matrix_from_array(np.column_stack([h, -H]).tolist(), rep_type=cdd.RepType.INEQUALITY)
    gen = np.array(cdd.copy_generators(cdd.polyhedron_from_matrix(mat)).array, dtype=float)
    if gen.size == 0:
        return np.zeros((0, H.shape[1]))
    if np.any(np.abs(gen[:, 0]) < 0.5):
        raise AssertionError("polytope is unbounded: cdd returned a ray or a line")
    V = gen[:, 1:] / gen[:, :1]
    # each generator must be a point of the polytope, tight on >= n rows
    slack = h[None, :] - V @ H.T
    scale = max(1.0, float(np.max(np.abs(h))))
    if np.min(slack) < -tol * scale:
        raise AssertionError(f"cdd vertex infeasible by {-np.min(slack):.3g}")
    if not np.all((np.abs(slack) <= tol * scale).sum(axis=1) >= H.shape[1]):
        raise AssertionError("cdd returned a point that is not a vertex")
    return V


def lp_max(H: np.ndarray, h: np.ndarray, c: np.ndarray) -> float:
    """max c'x over {H x <= h} by HiGHS; +inf if unbounded, -inf if infeasible."""
    # presolve off: ~35 % faster on these small dense LPs, same simplex answer
    res = linprog(-np.asarray(c, float), A_ub=H, b_ub=h, bounds=[(None, None)] * H.shape[1],
                  method="highs", options={"presolve": False})
    if res.status == 2:
        return -np.inf
    if res.status == 3:
        return np.inf
    if res.status != 0:
        raise RuntimeError(f"LP failed: {res.message}")
    return float(-res.fun)


@dataclass
class Report:
    """Residuals are lhs - rhs (> TOL means violated)."""
    q: int
    invariance: np.ndarray            # (facets, pairs) residuals
    containment: np.ndarray           # residuals of the state/input box rows
    min_h: float
    n_vertices: int

    @property
    def worst_invariance(self) -> float:
        return float(np.max(self.invariance)) if self.invariance.size else -np.inf

    @property
    def worst_containment(self) -> float:
        return float(np.max(self.containment))

    def violations(self, tol: float = TOL) -> list[str]:
        out = []
        if self.n_vertices < 1:
            out.append(f"q={self.q}: empty set")
        if self.worst_invariance > tol:
            i, p = np.unravel_index(np.argmax(self.invariance), self.invariance.shape)
            out.append(f"q={self.q}: not robustly invariant, facet {i} vertex pair {p} "
                       f"exceeds h_i by {self.worst_invariance:.3g}")
        if self.worst_containment > tol:
            out.append(f"q={self.q}: leaves {{x in X : Kx in U}} by {self.worst_containment:.3g}")
        if not self.min_h > tol:
            out.append(f"q={self.q}: origin not in the interior (min h = {self.min_h:.3g})")
        return out


def box_rows(art: Artefact, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """{x in X : K x in U} as G x <= g (not normalized: one row per bound)."""
    n = art.A.shape[0]
    G = np.vstack([np.eye(n), -np.eye(n), K, -K])
    g = np.concatenate([art.x_max, -art.x_min, art.u_max, -art.u_min])
    return G, g


def check_vertices(art: Artefact, p: PointData, H=None, h=None, delta=None) -> Report:
    """Exact check from cdd vertices of every facet x every vertex pair (H, h, delta overridable)."""
    H = p.H if H is None else H
    h = p.h if h is None else h
    delta = p.delta if delta is None else delta
    V = cdd_vertices(H, h)
    Acl = closed_loops(art.A, art.B, p.K, p.dA, p.dB)
    hW = np.abs(H) @ delta
    if len(V) == 0:
        return Report(p.q, np.full((len(h), len(Acl)), np.inf), np.array([np.inf]), float(np.min(h)), 0)
    # lhs[i, k] = max_v H_i Acl_k v
    img = np.einsum("kab,vb->kva", Acl, V)               # (pairs, vertices, n)
    lhs = np.einsum("ia,kva->ikv", H, img).max(axis=2)     # (facets, pairs)
    inv = lhs + hW[:, None] - h[:, None]
    G, g = box_rows(art, p.K)
    cont = (V @ G.T).max(axis=0) - g
    return Report(p.q, inv, cont, float(np.min(h)), len(V))


def check_lp(art: Artefact, p: PointData, facets=None, H=None, h=None, delta=None) -> Report:
    """Same property with one LP per (facet, vertex pair): no vertex enumeration."""
    H = p.H if H is None else H
    h = p.h if h is None else h
    delta = p.delta if delta is None else delta
    facets = np.arange(len(h)) if facets is None else np.asarray(facets)
    Acl = closed_loops(art.A, art.B, p.K, p.dA, p.dB)
    hW = np.abs(H) @ delta
    inv = np.empty((len(facets), len(Acl)))
    for r, i in enumerate(facets):
        for k, M in enumerate(Acl):
            inv[r, k] = lp_max(H, h, H[i] @ M) + hW[i] - h[i]
    G, g = box_rows(art, p.K)
    cont = np.array([lp_max(H, h, G[j]) - g[j] for j in range(len(g))])
    nonempty = lp_max(H, h, np.zeros(H.shape[1])) > -np.inf
    return Report(p.q, inv, cont, float(np.min(h)), 1 if nonempty else 0)


def chebyshev_radius(H: np.ndarray, h: np.ndarray) -> float:
    """Radius of the largest inscribed ball (LP); < 0 if empty."""
    n = H.shape[1]
    nrm = np.linalg.norm(H, axis=1)
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.column_stack([H, nrm]), b_ub=h,
                  bounds=[(None, None)] * n + [(None, None)], method="highs")
    if res.status == 2:
        return -1.0
    if res.status == 3:
        return np.inf
    return float(res.x[-1])
