"""Offline infeasibility certificates of the disturbance-feedback problems: the facets of each feasible region.

For a pair (q, N_t) let F = {x0 in X : the DF problem (offline/df_rows.py) is feasible at x0}, a polytope (the
projection of the lifted robust problem). For a direction d, the LP  max d'x0  over (x0 in X, z in the box, the
robust rows lifted with one variable per absolute-value term) gives the supporting halfspace of F in direction
d, and its dual multipliers give a combination y >= 0 of sign-pattern cuts (row r, signs sigma) whose Farkas
margin

    min over the box of (sum_c y_c d_c)'z - sum_c y_c (e_c - cx_c'x0)

is affine in x0, c0 + c'x0, zero on that facet and positive beyond it.

Every facet of F, not a fixed set of directions: starting from the supports in the 2n + 2^n directions +-e_i
and the box corners, the convex hull of the support points found so far is refined (scipy's ConvexHull, i.e.
qhull) -- each hull facet's normal is an LP direction; a support beyond that facet is a new hull point, one on it
makes the facet a facet of F. This ends with the hull equal to F (a polytope has finitely many vertices), after
about (vertices + facets) LPs; `max_lps` bounds it (then the set is marked incomplete, still valid).

What the C solver stores per certificate is its cuts (indices into the pair's table of distinct cuts) and h, the
halfspace c0 + c'x0 scaled to a distance in the box-scaled state space and rounded to float: h only chooses
which cuts go into the pool (beyond a facet: that facet's cuts, and the first relaxation proves infeasibility
with a Farkas vector the solver checks; just inside it: its cuts as the warm start of a cold solve), so no
verdict rests on these numbers. The multipliers y stay offline (the tests check each certificate with them).
When F is empty (the horizon is infeasible everywhere in X), one certificate from the phase-1 LP
min t s.t. robust rows <= b + t covers all of X.

HiGHS (highspy) solves the LPs: one model per pair, re-solved warm for each direction (scipy's linprog would
rebuild and cold-start every LP, about 10x slower here). Deterministic: same sets, same certificates.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import ConvexHull, QhullError

from .df_rows import DFRows, cut
from .qp import readonly

__all__ = ["Certificate", "CertificateSet", "certificates", "directions", "sign_mask"]

SNAP = 1e-9          # sign weights within SNAP of 0 or 1 are rounded (a certificate is re-checked anyway)
HULL_TOL = 1e-7      # a support within HULL_TOL (box-scaled) of its hull facet confirms the facet
MAX_LPS = 2000       # LPs per pair before the facet set is given up as incomplete


@dataclass(frozen=True, eq=False)
class Certificate:
    """A Farkas combination of cuts: rows (robust row per cut), signs (bit t set: term t has sign -1), y (> 0);
    c0 + c'x0 is its unscaled margin (> 0: the problem is infeasible at x0; exact up to rounding)."""
    rows: np.ndarray
    signs: np.ndarray
    y: np.ndarray
    c0: float
    c: np.ndarray
    h: np.ndarray        # (c0, c) / |c * half-widths of X|, float32 values: a box-scaled distance (what C stores)

    def value(self, x0) -> float:
        return float(self.c0 + self.c @ np.asarray(x0, float))

    def distance(self, x0) -> float:
        """h0 + h'x0 summed in C's order (runtime/control/df_reference.py and resmpc_df.c choose the same facet)."""
        v = float(self.h[0])
        for hi, xi in zip(self.h[1:], np.asarray(x0, float)):
            v += float(hi) * float(xi)
        return v

    def sign_vectors(self, rows: DFRows) -> list[np.ndarray]:
        """The sign vector (+-1, int8) of each cut, from its mask."""
        return [np.where((int(m) >> np.arange(int(rows.term_ptr[r + 1] - rows.term_ptr[r]))) & 1, -1, 1)
                .astype(np.int8) for r, m in zip(self.rows, self.signs)]

    def cuts(self, rows: DFRows) -> tuple[np.ndarray, np.ndarray]:
        """(D, e) of its cuts: D z <= e - cx_r' x0 (what the C solver rebuilds from row and signs)."""
        return _cut_rows(rows, self.rows, [s.astype(float) for s in self.sign_vectors(rows)])


def _cut_rows(rows: DFRows, rr, sigmas) -> tuple[np.ndarray, np.ndarray]:
    """(D, e) of the cuts (row rr[i], signs sigmas[i]) (offline/df_rows.cut)."""
    D = np.empty((len(rr), rows.nz))
    e = np.empty(len(rr))
    for i, (r, sg) in enumerate(zip(rr, sigmas)):
        D[i], e[i] = cut(rows, int(r), sg)
    return D, e


def sign_mask(sigma) -> int:
    """The C solver's sign mask of a sign vector (bit t set: sigma_t < 0)."""
    return int(sum(1 << t for t, s in enumerate(np.asarray(sigma)) if s < 0))


def directions(n: int, x_min, x_max) -> np.ndarray:
    """Unit directions in the box-scaled state space: +-e_i and the 2^n corners (2n + 2^n directions)."""
    half = (np.asarray(x_max, float) - np.asarray(x_min, float)) / 2.0
    cand = [np.eye(n)[i] * s for i in range(n) for s in (1.0, -1.0)]
    cand += [np.array(c, float) for c in itertools.product((1.0, -1.0), repeat=n)]
    out = [d / half for d in cand]
    return np.array([d / np.linalg.norm(d) for d in out])


def _lifted(rows: DFRows, x_min, x_max, with_t: bool):
    """Columns (x0, z, tau[, t]) and rows (robust rows, +terms, -terms) of the lifted robust problem."""
    n, nz, nr = rows.n, rows.nz, rows.nr
    nt = rows.term_w.size
    rid = np.repeat(np.arange(nr), np.diff(rows.term_ptr))
    al = sp.csr_matrix(rows.term_alpha)
    top = [sp.csr_matrix(rows.cx), sp.csr_matrix(rows.a), sp.csr_matrix((rows.term_w, (rid, np.arange(nt))),
                                                                        shape=(nr, nt))]
    plus = [sp.csr_matrix((nt, n)), al, -sp.identity(nt, format="csr")]
    minus = [sp.csr_matrix((nt, n)), -al, -sp.identity(nt, format="csr")]
    if with_t:
        top.append(sp.csr_matrix(-np.ones((nr, 1))))
        plus.append(sp.csr_matrix((nt, 1)))
        minus.append(sp.csr_matrix((nt, 1)))
    A = sp.vstack([sp.hstack(top), sp.hstack(plus), sp.hstack(minus)]).tocsc()
    ub = np.r_[rows.b, -rows.term_beta, rows.term_beta]
    lo = np.r_[np.asarray(x_min, float), rows.lo, np.full(nt, -np.inf)]
    hi = np.r_[np.asarray(x_max, float), rows.hi, np.full(nt, np.inf)]
    if with_t:
        lo, hi = np.r_[lo, -np.inf], np.r_[hi, np.inf]
    return A, ub, lo, hi


def _highs(A, ub, lo, hi, cost):
    import highspy
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = A.shape[1], A.shape[0]
    inf = highspy.kHighsInf
    lp.col_cost_ = np.asarray(cost, float)
    lp.col_lower_ = np.where(np.isfinite(lo), lo, -inf)
    lp.col_upper_ = np.where(np.isfinite(hi), hi, inf)
    lp.row_lower_ = np.full(A.shape[0], -inf)
    lp.row_upper_ = np.asarray(ub, float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(float)
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = A.shape[1], A.shape[0]
    h.passModel(lp)
    return h


def _solve(h) -> np.ndarray | None:
    """Row multipliers y >= 0 of the <= rows at the optimum, None if not optimal."""
    import highspy
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.maximum(-np.asarray(h.getSolution().row_dual, float), 0.0)


def _to_cuts(rows: DFRows, yrow: np.ndarray, half: np.ndarray) -> Certificate | None:
    """Multipliers of the lifted rows -> a combination of sign-pattern cuts. A row with multiplier lam and term
    multipliers mu+-_t has sign weights s_t = (mu+ - mu-)/(w_t lam) in [-1, 1]; s is written as a convex
    combination of sign vectors by thresholds on p = (1 + s)/2 (one cut per distinct p)."""
    nr, nt = rows.nr, rows.term_w.size
    lam, mup, mum = yrow[:nr], yrow[nr:nr + nt], yrow[nr + nt:]
    if not lam.size or lam.max() <= 0.0:
        return None
    keep = np.flatnonzero(lam > 1e-12 * lam.max())
    rr, ss, yy = [], [], []
    for r in keep:
        t0, t1 = int(rows.term_ptr[r]), int(rows.term_ptr[r + 1])
        s = (mup[t0:t1] - mum[t0:t1]) / (rows.term_w[t0:t1] * lam[r])
        p = np.clip(0.5 * (1.0 + s), 0.0, 1.0)
        p[p < SNAP] = 0.0
        p[p > 1.0 - SNAP] = 1.0
        prev = 0.0
        for u in np.unique(np.r_[p[(p > 0.0) & (p < 1.0)], 1.0]):
            rr.append(int(r)); ss.append(np.where(p >= u, 1.0, -1.0)); yy.append(float(lam[r] * (u - prev)))
            prev = u
    y = np.array(yy) / max(yy)
    D, e = _cut_rows(rows, rr, ss)
    g = D.T @ y
    bm = float(np.sum(np.minimum(g * rows.lo, g * rows.hi)))
    c = rows.cx[rr].T @ y
    masks = np.array([sign_mask(s) for s in ss], dtype=np.uint64)
    order = np.lexsort((masks, np.array(rr)))
    c0 = bm - float(y @ e)
    s = float(np.linalg.norm(c * half))
    h = np.r_[c0, c] / (s if s > 0.0 else 1.0)
    return Certificate(readonly(np.array(rr, np.int64)[order]), readonly(masks[order]),
                       readonly(y[order]), c0, readonly(c), readonly(h.astype(np.float32).astype(float)))


@dataclass(frozen=True, eq=False)
class CertificateSet:
    """The certificates of one pair: complete = every facet of F found (or F empty); lps = LPs solved."""
    certificates: tuple
    complete: bool
    lps: int


def certificates(rows: DFRows, x_min, x_max, max_cuts: int, max_lps: int = MAX_LPS) -> CertificateSet:
    """Certificates of the pair of `rows` (module docstring): one per facet of F that is not a facet of the box
    X, or a single one valid on all of X when F is empty. max_cuts: certificates with more cuts are left out
    (they must fit a caller's warm pool; the set is then incomplete)."""
    n = rows.n
    x_min, x_max = np.asarray(x_min, float), np.asarray(x_max, float)
    half, mid = (x_max - x_min) / 2.0, (x_max + x_min) / 2.0
    N = n + rows.nz + rows.term_w.size
    A, ub, lo, hi = _lifted(rows, x_min, x_max, with_t=True)
    cost = np.zeros(N + 1)
    cost[-1] = 1.0
    h = _highs(A, ub, lo, hi, cost)
    y = _solve(h)
    if y is None:
        raise RuntimeError(f"phase-1 LP of (q={rows.q_index}, N_t={rows.n_t}) not solved")
    if h.getInfo().objective_function_value > 1e-9:
        cert = _to_cuts(rows, y, half)
        ok = cert is not None and cert.rows.size <= max_cuts
        return CertificateSet((cert,) if ok else (), ok, 1)
    A, ub, lo, hi = _lifted(rows, x_min, x_max, with_t=False)
    h = _highs(A, ub, lo, hi, np.zeros(N))
    lps = 0

    def support(a):
        """(support point in box-scaled coordinates, row multipliers) of max a'xs, xs = (x0 - mid) / half."""
        nonlocal lps
        lps += 1
        h.changeColsCost(n, np.arange(n, dtype=np.int32), -np.asarray(a, float) / half)
        yy = _solve(h)
        if yy is None:
            raise RuntimeError(f"support LP of (q={rows.q_index}, N_t={rows.n_t}) not solved")
        return (np.asarray(h.getSolution().col_value[:n], float) - mid) / half, yy

    found = {}                                   # facet normal (rounded) -> its multipliers
    points = []
    for d in directions(n, -np.ones(n), np.ones(n)):
        p, yy = support(d)
        points.append(p)
        found[tuple(np.round(d, 7))] = yy
    complete = n == 1                            # in 1-D the two directions are the facets
    while not complete and lps < max_lps:
        try:
            hull = ConvexHull(np.unique(np.round(np.array(points), 12), axis=0))
        except QhullError:                       # F flat in some direction: keep the direction facets
            break
        new = skipped = False
        for eq in np.unique(np.round(hull.equations, 9), axis=0):
            a, b = eq[:n], -eq[n]
            key = tuple(np.round(a, 7))
            if key in found:
                continue
            if lps >= max_lps:                   # LP cap: this hull facet stays unconfirmed
                skipped = True
                continue
            p, yy = support(a)
            if a @ p > b + HULL_TOL:
                points.append(p)
                new = True
            else:
                found[key] = yy
        complete = not new and not skipped
    out, seen = [], set()
    for key in sorted(found):
        cert = _to_cuts(rows, found[key], half)
        if cert is None:
            continue                             # a facet of the box X (no cut involved)
        if cert.rows.size > max_cuts:
            complete = False
            continue
        k = (cert.rows.tobytes(), cert.signs.tobytes())
        if k not in seen:
            seen.add(k)
            out.append(cert)
    return CertificateSet(tuple(out), complete, lps)
