"""C code for the fixed-feedback horizons N_t >= 2 on DAQP (NOT IN THE PAPER: METHOD.md §4 option).

`feedback = "fixed"` (resmpc.offline.qp.df_qp): M_kj = K_q (A + B K_q)^(k-1-j) is fixed offline, only
the nominal inputs v are free -- pure constraint tightening. Per (q, N_t) the problem is condensed
offline to a small dense QP in v (n_v = N_t m variables):

    minimise   1/2 v' H v + (F x0 + f0)' v + x0' Y x0 + y1' x0 + c
    subject to lo + Lx x0 <= G v <= up + Ux x0          (one row per two-sided pair)

whose value is exactly the METHOD §4 cost (qp.objective: x0' Q x0 included, as in
runtime/reference.py), and the rows are reduced offline:

* (q, N_t) that are infeasible for EVERY x0 in X (LP: min over (v, x0 in X) of the largest bound
  violation > FEAS_MARGIN) get no tables and return RESMPC_INFEASIBLE at once;
* structurally redundant row sides (never active for any x0 in X) are removed: cdd's LP-based
  redundancy test (`cdd.redundant_rows`, in C) on the lifted polytope {(v, x0): every side, x0 in X}
  proposes a maximal set whose removal leaves that polytope -- hence the feasible set at every x0 in X
  and the optimum -- unchanged; then every proposed side is proved by its own HiGHS LP over the kept
  sides and X (max of its left-hand side minus its bound <= REDUNDANCY_TOL (1 + |bound|), tolerances
  1e-10) and kept if the proof fails. ACC: 59-207 rows -> 16-45 (tests/test_c_ff.py re-checks removed
  sides with an independent interior-point LP).

The dense QP is then turned offline into DAQP's LDP (what DAQP's own setup would compute, done here
so that the C side has no setup, no malloc and no factorisation): H = R'R (R upper), Rinv = R^-1,
M = G Rinv with rows normalised (scaling_i = 1 / ||(G Rinv)_i||), v = Rinv' f(x0) and
d = scaling * bound(x0) + M v -- all affine in x0, so online d = d0 + D x0 (n_x flops per row),
v = V x0 + v0, DAQP's dual active-set core `daqp_ldp` on a workspace whose every array is a
static buffer of ours or one of our const tables, then x = Rinv (u - v) (`ldp2qp_solution`).
Every product is summed with math.fsum (correctly rounded), so the tables do not depend on the BLAS.

Two steps, kept apart because DAQP is third-party and never committed:
* `emit` (our code, committed, byte-deterministic for the same sets) writes generated_c/resmpc_ff.h,
  resmpc_ff.c (tables + glue) and resmpc_ff_manifest.json;
* DAQP's C sources come from its PyPI source distribution (`make daqp`: pip download into
  build/daqp_sdist) and are compiled by cmake/daqp_ff.cmake as a separate static library.
"""
from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from resmpc.offline import qp as qpmod

from .tables import c_double, pair_table, table_body

__all__ = ["DAQP_VERSION", "DAQP_SETTINGS", "FEAS_MARGIN", "REDUNDANCY_TOL", "CondensedQP", "condense",
           "never_feasible", "reduce_rows", "ldp_tables", "plan", "emit", "main", "lifted_sides"]

DAQP_VERSION = "0.11.0"
# DAQP settings written into the generated C (DAQPSettings fields of the same name). max_iter: hard cap
# on DAQP iterations per solve (RESMPC_FF_MAX_ITER, overridable with -DRESMPC_FF_MAX_ITER=k);
# check_tol: our own acceptance test of DAQP's point (every row, relative like runtime/reference.py).
DAQP_SETTINGS = dict(primal_tol=1e-9, dual_tol=1e-12, zero_tol=1e-11, pivot_tol=1e-8, progress_tol=1e-14,
                     cycle_tol=10, max_iter=100, fval_bound=1e30, rho_soft=1e-6, sing_tol=3.7e-11,
                     refactor_tol=1e-9, check_tol=1e-7)
FEAS_MARGIN = 1e-4          # LP min violation above this: infeasible for every x0 in X
REDUNDANCY_TOL = 1e-9       # a side is redundant when max(lhs - bound) <= REDUNDANCY_TOL (1 + |bound|)
INF = 1e30                  # DAQP_INF: |bound| >= INF means no bound
_HIGHS = dict(primal_feasibility_tolerance=1e-10, dual_feasibility_tolerance=1e-10)


# ----------------------------------------------------------------------------- exact-rounded helpers


def _dot(a, b) -> float:
    """Correctly rounded dot product (math.fsum of the exactly rounded products): no BLAS dependence."""
    return math.fsum(float(x) * float(y) for x, y in zip(a, b))


def _mm(A, B) -> np.ndarray:
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    out = np.zeros((A.shape[0], B.shape[1]))
    Bt = B.T.tolist()
    for i, row in enumerate(A.tolist()):
        nz = [(k, a) for k, a in enumerate(row) if a != 0.0]
        for j, col in enumerate(Bt):
            out[i, j] = math.fsum(a * col[k] for k, a in nz)
    return out


def _mv(A, x) -> np.ndarray:
    return _mm(A, np.asarray(x, float).reshape(-1, 1))[:, 0]


# ----------------------------------------------------------------------------- condensing


@dataclass(frozen=True, eq=False)
class CondensedQP:
    """Dense QP in v of one fixed-feedback (q, N_t) problem (module docstring); rows are inequalities.

    Exactly qp.objective: cost(v, x0) = 1/2 v'Hv + (F x0 + f0)'v + x0'Y x0 + y1'x0 + c, and the
    standard-form decision vector is z = Z v + Zx x0 + z0 (nominal states from the equalities).
    """
    q: int
    n_t: int
    n: int
    m: int
    G: np.ndarray        # (r, nv)
    lo: np.ndarray       # (r,) -inf: none
    Lx: np.ndarray       # (r, n)
    up: np.ndarray       # (r,) +inf: none
    Ux: np.ndarray       # (r, n)
    H: np.ndarray        # (nv, nv)
    F: np.ndarray        # (nv, n)
    f0: np.ndarray       # (nv,)
    Y: np.ndarray        # (n, n)
    y1: np.ndarray       # (n,)
    c: float
    Z: np.ndarray        # (n_var, nv)
    Zx: np.ndarray       # (n_var, n)
    z0: np.ndarray       # (n_var,)

    @property
    def nv(self) -> int:
        return int(self.G.shape[1])

    @property
    def nr(self) -> int:
        return int(self.G.shape[0])

    def cost(self, v, x0) -> float:
        v, x0 = np.asarray(v, float), np.asarray(x0, float)
        return float(0.5 * v @ self.H @ v + (self.F @ x0 + self.f0) @ v + x0 @ self.Y @ x0 + self.y1 @ x0 + self.c)


def condense(qp) -> CondensedQP:
    """Eliminate the nominal states of a fixed-feedback StandardQP (its equalities, forward order)."""
    if qp.kind != "fixed":
        raise ValueError(f"condense needs a fixed-feedback problem (df_qp(..., feedback='fixed')), got {qp.kind!r}")
    n, m, ne = qp.n, qp.m, qp.n_eq
    A = qp.A.toarray()
    nvar = A.shape[1]
    iv = np.asarray(qp.idx_v, np.int64).reshape(-1)
    ix = np.setdiff1d(np.arange(nvar), iv)
    if len(ix) != ne:
        raise ValueError(f"(q={qp.q_index}, N_t={qp.n_t}): {ne} equalities for {len(ix)} state variables")
    E = A[:ne]
    Ev, Ex = E[:, iv], E[:, ix]
    if np.any(np.triu(Ex, 1) != 0.0) or np.any(np.diag(Ex) == 0.0):
        raise ValueError(f"(q={qp.q_index}, N_t={qp.n_t}): the dynamics equalities are not lower triangular "
                         "in the state variables (expected x_{k+1} - A x_k - B v_k = 0 in forward order)")
    if np.any(qp.l0[:ne] != qp.u0[:ne]) or (qp.Lx.tocsr()[:ne] != qp.Ux.tocsr()[:ne]).nnz:
        raise ValueError("equality rows with l != u")
    Lx_all, Ux_all = qp.Lx.toarray(), qp.Ux.toarray()
    rhs = np.hstack([-Ev, Lx_all[:ne], qp.l0[:ne].reshape(-1, 1)])     # Ex [Zv; Zxx; z0x] = rhs
    sol = np.zeros_like(rhs)
    for i in range(ne):                                                # forward substitution (fsum)
        nzj = [j for j in range(i) if Ex[i, j] != 0.0]
        for c in range(rhs.shape[1]):
            s = math.fsum([float(rhs[i, c])] + [-float(Ex[i, j]) * float(sol[j, c]) for j in nzj])
            sol[i, c] = s / Ex[i, i]
    nv = len(iv)
    Z = np.zeros((nvar, nv))
    Zx = np.zeros((nvar, n))
    z0 = np.zeros(nvar)
    Z[iv, np.arange(nv)] = 1.0
    Z[ix] = sol[:, :nv]
    Zx[ix] = sol[:, nv:nv + n]
    z0[ix] = sol[:, -1]
    Ai = A[ne:]
    G = _mm(Ai, Z)
    Az0 = _mv(Ai, z0)
    AZx = _mm(Ai, Zx)
    lo = np.asarray(qp.l0[ne:], float) - Az0
    up = np.asarray(qp.u0[ne:], float) - Az0
    Lx = Lx_all[ne:] - AZx
    Ux = Ux_all[ne:] - AZx
    lo[~np.isfinite(qp.l0[ne:])] = -np.inf
    up[~np.isfinite(qp.u0[ne:])] = np.inf
    P = qp.P.toarray()
    qv = np.asarray(qp.q, float)
    PZ = _mm(P, Z)
    H = _mm(Z.T, PZ)
    H = 0.5 * (H + H.T)
    PZx = _mm(P, Zx)
    Pz0q = _mv(P, z0) + qv
    F = _mm(Z.T, PZx)
    f0 = _mv(Z.T, Pz0q)
    Y = 0.5 * _mm(Zx.T, PZx) + np.asarray(qp.Qx0, float)
    Y = 0.5 * (Y + Y.T)
    y1 = _mv(Zx.T, Pz0q)
    c = 0.5 * _dot(z0, _mv(P, z0)) + _dot(qv, z0) + float(qp.c0)
    return CondensedQP(int(qp.q_index), int(qp.n_t), n, m, G, lo, Lx, up, Ux, H, F, f0, Y, y1, float(c),
                       Z, Zx, z0)


# ----------------------------------------------------------------------------- row reduction (LPs)


def lifted_sides(cq: CondensedQP, rows=None, keep_lo=None, keep_up=None):
    """Half-spaces a'y <= b over y = (v, x0): upper sides G v - Ux x0 <= up, lower -G v + Lx x0 <= -lo.

    Returns (Aub (k, nv + n), bub (k,), tags [(row, +1 upper | -1 lower)])."""
    rows = range(cq.nr) if rows is None else rows
    out, b, tags = [], [], []
    for i in rows:
        if np.isfinite(cq.up[i]) and (keep_up is None or keep_up[i]):
            out.append(np.r_[cq.G[i], -cq.Ux[i]]); b.append(cq.up[i]); tags.append((int(i), 1))
        if np.isfinite(cq.lo[i]) and (keep_lo is None or keep_lo[i]):
            out.append(np.r_[-cq.G[i], cq.Lx[i]]); b.append(-cq.lo[i]); tags.append((int(i), -1))
    width = cq.nv + cq.n
    return (np.array(out).reshape(-1, width), np.array(b, float), tags)


def never_feasible(cq: CondensedQP, x_min, x_max) -> tuple[bool, float]:
    """LP: min t s.t. every side violated by at most t, over (v, x0 in X). (infeasible for all x0, t*)."""
    Aub, bub, _ = lifted_sides(cq)
    k = len(bub)
    Aub = np.hstack([Aub, -np.ones((k, 1))])
    c = np.zeros(cq.nv + cq.n + 1)
    c[-1] = 1.0
    bnds = [(None, None)] * cq.nv + list(zip(map(float, x_min), map(float, x_max))) + [(0, None)]
    r = linprog(c, A_ub=Aub, b_ub=bub, bounds=bnds, method="highs")
    if r.status != 0:
        raise RuntimeError(f"(q={cq.q}, N_t={cq.n_t}) feasibility LP failed: {r.message}")
    return bool(r.fun > FEAS_MARGIN), float(r.fun)


def reduce_rows(cq: CondensedQP, x_min, x_max, verify: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """Redundant row sides (see the module docstring). Returns (keep_lo, keep_up, stats).

    cdd's redundancy test (one LP per side, in C: `cdd.redundant_rows`, a maximal set whose removal
    leaves the lifted polytope {(v, x0): sides, x0 in X} unchanged) proposes the removed sides; with
    verify, every removed side is then re-proved by a HiGHS LP (tight tolerances) over the kept sides and
    X -- max of its left-hand side minus its bound <= REDUNDANCY_TOL (1 + |bound|) -- and put back if not.
    """
    import cdd
    nv, n = cq.nv, cq.n
    x_min, x_max = np.asarray(x_min, float), np.asarray(x_max, float)
    Aall, ball, tags = lifted_sides(cq)
    Abox = np.hstack([np.zeros((2 * n, nv)), np.vstack([np.eye(n), -np.eye(n)])])
    bbox = np.r_[x_max, -x_min]
    rows = np.hstack([np.r_[ball, bbox][:, None], -np.vstack([Aall, Abox])])      # b - A y >= 0
    mat = cdd.matrix_from_array(rows.tolist(), rep_type=cdd.RepType.INEQUALITY)
    red = {int(k) for k in cdd.redundant_rows(mat) if k < len(ball)}
    alive = np.array([k not in red for k in range(len(ball))])
    n_lp = n_back = 0
    if verify:
        bnds = [(None, None)] * nv + list(zip(map(float, x_min), map(float, x_max)))
        Ak, bk = Aall[alive], ball[alive]
        for k in sorted(red):
            a, b = Aall[k], float(ball[k])
            r = linprog(-a, A_ub=np.vstack([Ak, a]), b_ub=np.r_[bk, b + 1.0], bounds=bnds, method="highs",
                        options=_HIGHS)                    # relaxed copy of itself keeps the LP bounded
            n_lp += 1
            if r.status != 0 or -r.fun > b + REDUNDANCY_TOL * (1.0 + abs(b)):
                alive[k] = True                            # not proved: keep it (adding a side is always safe)
                n_back += 1
    keep_lo = np.zeros(cq.nr, bool)
    keep_up = np.zeros(cq.nr, bool)
    for k, (i, sgn) in enumerate(tags):
        (keep_up if sgn > 0 else keep_lo)[i] = bool(alive[k])
    stats = dict(sides=len(tags), kept=int(alive.sum()), lp=n_lp, restored=n_back)
    return keep_lo, keep_up, stats


# ----------------------------------------------------------------------------- LDP tables


def _chol_upper(H) -> np.ndarray:
    """Upper R with H = R'R (fsum, math.sqrt: platform independent)."""
    H = np.asarray(H, float)
    k = H.shape[0]
    R = np.zeros((k, k))
    for i in range(k):
        d = math.fsum([float(H[i, i])] + [-float(R[p, i]) ** 2 for p in range(i)])
        if not d > 0.0:
            raise ValueError("condensed Hessian is not positive definite")
        R[i, i] = math.sqrt(d)
        for j in range(i + 1, k):
            R[i, j] = math.fsum([float(H[i, j])] + [-float(R[p, i]) * float(R[p, j]) for p in range(i)]) / R[i, i]
    return R


def _inv_upper(R) -> np.ndarray:
    k = R.shape[0]
    X = np.zeros((k, k))
    for j in range(k):                                   # R X[:, j] = e_j, back substitution
        for i in range(j, -1, -1):
            s = math.fsum([1.0 if i == j else 0.0] + [-float(R[i, p]) * float(X[p, j]) for p in range(i + 1, j + 1)])
            X[i, j] = s / R[i, i]
    return X


def ldp_tables(cq: CondensedQP, rows, keep_lo, keep_up) -> dict:
    """DAQP LDP data of the kept rows (module docstring). rows: indices with some side kept."""
    R = _chol_upper(cq.H)
    Rinv = _inv_upper(R)
    G = cq.G[rows]
    Mraw = _mm(G, Rinv)
    M = np.zeros_like(Mraw)
    scaling = np.zeros(len(rows))
    for k in range(len(rows)):
        s2 = math.fsum(float(x) * float(x) for x in Mraw[k])
        if not s2 > 0.0:
            raise ValueError(f"(q={cq.q}, N_t={cq.n_t}) row {rows[k]} has no v dependence after condensing")
        scaling[k] = 1.0 / math.sqrt(s2)
        M[k] = Mraw[k] * scaling[k]
    RinvT = Rinv.T
    V = _mm(RinvT, cq.F)
    v0 = _mv(RinvT, cq.f0)
    MV = _mm(M, V)
    Mv0 = _mv(M, v0)
    lo = np.where(keep_lo[rows], cq.lo[rows], -np.inf)
    up = np.where(keep_up[rows], cq.up[rows], np.inf)
    Du = scaling[:, None] * cq.Ux[rows] + MV
    Dl = scaling[:, None] * cq.Lx[rows] + MV
    du0 = np.where(np.isfinite(up), scaling * np.where(np.isfinite(up), up, 0.0) + Mv0, INF)
    dl0 = np.where(np.isfinite(lo), scaling * np.where(np.isfinite(lo), lo, 0.0) + Mv0, -INF)
    # an infinite side keeps the row's x0 map (|D x0| << 1e30 leaves +-1e30 unchanged): D can be shared
    Dl = np.where(np.isfinite(lo)[:, None], Dl, Du)
    Du = np.where(np.isfinite(up)[:, None], Du, Dl)
    iu = np.triu_indices(cq.nv)
    return dict(M=M, scaling=scaling, Du=Du, Dl=Dl, du0=du0, dl0=dl0, Rinv=Rinv, Rinv_packed=Rinv[iu],
                V=V, v0=v0, H=cq.H, F=cq.F, f0=cq.f0, Y=cq.Y, y1=cq.y1, c=cq.c, shared_D=bool(np.array_equal(Du, Dl)))


# ----------------------------------------------------------------------------- plan


def plan(sets, only=None, verify: bool = True) -> list[dict]:
    """Every (q, N_t >= 2) of the certified grid points: condensed problem, verdict, reduced rows, LDP."""
    out = []
    for p in sets.points:
        if not p.certified:
            continue
        for h in range(2, int(sets.N) + 1):
            if only is not None and (p.q, h) not in only:
                continue
            cq = condense(qpmod.df_qp(sets, p, h, "fixed"))
            nf, tmin = never_feasible(cq, sets.x_min, sets.x_max)
            it = dict(q=int(p.q), n_t=h, cq=cq, never=nf, tmin=tmin, rows0=cq.nr)
            if not nf:
                zero = [i for i in range(cq.nr) if not np.any(cq.G[i])]
                if zero:
                    raise ValueError(f"(q={p.q}, N_t={h}): rows {zero} do not depend on v (x0-only rows are "
                                     "not supported by the generated fixed-feedback solver)")
                keep_lo, keep_up, st = reduce_rows(cq, sets.x_min, sets.x_max, verify)
                rows = [i for i in range(cq.nr) if keep_lo[i] or keep_up[i]]
                it.update(keep_lo=keep_lo, keep_up=keep_up, rows=rows, stats=st,
                          ldp=ldp_tables(cq, rows, keep_lo, keep_up))
            out.append(it)
    return out


# ----------------------------------------------------------------------------- emit

_STATUS = """#ifndef RESMPC_OK
#define RESMPC_OK              0
#define RESMPC_INFEASIBLE      1
#define RESMPC_FALLBACK        2
#define RESMPC_ERR_NONFINITE   3
#define RESMPC_ERR_OUTSIDE_X   4
#define RESMPC_ERR_BAD_Q       5
#define RESMPC_ERR_BAD_HORIZON 6
#define RESMPC_ERR_ITER        7
#define RESMPC_ERR_SOLVER      8
#define RESMPC_ERR_NULL        9
#endif
"""


def _arr(name: str, vals, per_line: int = 4) -> tuple[str, int]:
    vals = [float(v) for v in np.asarray(vals, float).reshape(-1)]
    body = table_body([c_double(v) for v in vals], per_line, "  ")
    return f"static const double {name}[{len(vals)}] = {{\n{body}\n}};\n", 8 * len(vals)


def _problem_c(it) -> tuple[str, str, dict]:
    """Tables and the ff_problem initializer of one solvable (q, N_t); (text, struct name, sizes)."""
    q, h, cq, L = it["q"], it["n_t"], it["cq"], it["ldp"]
    nm = f"ff_q{q}_n{h}"
    nv, nr, n = cq.nv, len(it["rows"]), cq.n
    parts = [f"/* (q = {q}, N_t = {h}): {nv} variables, {nr} rows kept of {cq.nr} "
             f"({it['stats']['kept']} of {it['stats']['sides']} row sides) */\n"]
    nbytes = 0
    fields = {}

    def table(tag, vals, per_line=4):
        nonlocal nbytes
        text, b = _arr(f"{nm}_{tag}", vals, per_line)
        parts.append(text)
        nbytes += b
        fields[tag] = f"{nm}_{tag}"

    table("M", L["M"], nv)
    table("scaling", L["scaling"])
    table("du0", L["du0"])
    table("dl0", L["dl0"])
    table("Du", L["Du"], n)
    if L["shared_D"]:
        fields["Dl"] = fields["Du"]
    else:
        table("Dl", L["Dl"], n)
    table("Rinv", L["Rinv_packed"])
    table("V", L["V"], n)
    table("H", L["H"], nv)
    table("F", L["F"], n)
    table("Y", L["Y"], n)
    for tag in ("v0", "f0", "y1"):
        if np.any(np.asarray(L[tag]) != 0.0):
            table(tag, L[tag])
        else:
            fields[tag] = "0"
    init = (f"static const ff_problem {nm} = {{\n  {nv}, {nr}, {c_double(L['c'])},\n"
            f"  {fields['M']}, {fields['scaling']},\n  {fields['du0']}, {fields['dl0']}, {fields['Du']}, {fields['Dl']},\n"
            f"  {fields['Rinv']}, {fields['V']}, {fields['v0']},\n"
            f"  {fields['H']}, {fields['F']}, {fields['f0']}, {fields['Y']}, {fields['y1']}\n}};\n")
    parts.append(init)
    return "".join(parts), nm, dict(nv=nv, nr=nr, table_bytes=nbytes)


def _header(sets) -> str:
    nq, N = len(sets.points), int(sets.N)
    return f"""/* Fixed-feedback horizons N_t >= 2 on DAQP -- generated by resmpc.codegen.ff_daqp from sets '{sets.name}'.
 * NOT IN THE PAPER (METHOD.md section 4 option): M_kj = K_q (A + B K_q)^(k-1-j) fixed offline, only the
 * nominal inputs are free. Do not edit: `python -m resmpc.codegen.ff_daqp emit --sets SETS --out DIR`. */
#ifndef RESMPC_FF_H
#define RESMPC_FF_H

#ifdef __cplusplus
extern "C" {{
#endif

{_STATUS}
#define RESMPC_FF_NQ {nq}
#define RESMPC_FF_N {N}

/* Solve the fixed-feedback problem of grid point q, horizon n_t (2..N) at x0 (length RESMPC_NX).
   u0 = v_0 (RESMPC_NU entries), cost = METHOD section 4 cost (x0' Q x0 included; 0 unless RESMPC_OK),
   iterations = DAQP iterations (at most RESMPC_FF_MAX_ITER, see resmpc_ff.c).
   Returns RESMPC_OK / RESMPC_INFEASIBLE / RESMPC_ERR_ITER / RESMPC_ERR_SOLVER / RESMPC_ERR_BAD_HORIZON /
   RESMPC_ERR_BAD_Q / RESMPC_ERR_NONFINITE / RESMPC_ERR_NULL; u0, cost, iterations always written
   (0 unless RESMPC_OK). x0 is not checked against X (resmpc_solve does that).
   Not reentrant (static DAQP workspace and scratch). */
int resmpc_ff_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations);

/* 1 if (q, n_t) has a generated solver, 2 if certified infeasible for every x0 in X, 0 otherwise */
int resmpc_ff_available(int q, int n_t);

#ifdef __cplusplus
}}
#endif

#endif
"""


def _core_c(sets, probs: str, tbl: list[str], cert: list[int], maxd: dict) -> str:
    n, m = int(sets.n), int(sets.m)
    S = DAQP_SETTINGS
    g = c_double
    return f"""/* Fixed-feedback horizons N_t >= 2 (NOT IN THE PAPER) on DAQP {DAQP_VERSION}'s dual active-set core.
 * Generated by resmpc.codegen.ff_daqp from sets '{sets.name}' (offline: condensing, row reduction,
 * LDP transform; see that module). Online: d = d0 + D x0, v = V x0 + v0, daqp_ldp on a static
 * workspace (cold start: deterministic, history independent), acceptance check of every row,
 * x = Rinv (u - v), METHOD cost. No malloc, no recursion, no VLAs, no stdio. */
#include "resmpc_ff.h"
#include "daqp.h"

#define FF_NX {n}
#define FF_NU {m}
#define FF_MAX_NV {maxd['nv']}
#define FF_MAX_NR {maxd['nr']}
#ifndef RESMPC_FF_MAX_ITER
#define RESMPC_FF_MAX_ITER {int(S['max_iter'])}   /* hard cap on DAQP iterations per solve */
#endif
#define FF_INF {g(INF)}
#define FF_CHECK_TOL {g(S['check_tol'])}

/* DAQP must be built in double precision (c_float == double): the const tables are passed as-is */
typedef char ff_c_float_is_double[sizeof(c_float) == sizeof(double) ? 1 : -1];

typedef struct {{
  int nv, nr;                        /* variables (N_t m), constraint rows */
  double c;                          /* constant cost term */
  const double *M, *scaling;         /* LDP rows (nr x nv, normalised) and their scaling */
  const double *du0, *dl0, *Du, *Dl; /* d_upper = du0 + Du x0, d_lower = dl0 + Dl x0 (nr x nx) */
  const double *Rinv;                /* inverse Cholesky factor of H, packed upper (DAQP layout) */
  const double *V, *v0;              /* v = V x0 + v0 (nv x nx; v0 0 = zero) */
  const double *H, *F, *f0, *Y, *y1; /* cost 1/2 x'Hx + (F x0 + f0)'x + x0'Y x0 + y1'x0 + c */
}} ff_problem;

{probs}
typedef struct {{ const ff_problem *p; int avail; }} ff_entry;

static const ff_entry ff_table[RESMPC_FF_NQ * RESMPC_FF_N] = {{
{(","+chr(10)).join(tbl)}
}};

static const unsigned char ff_certified[RESMPC_FF_NQ] = {{ {', '.join(str(c) for c in cert)} }};

/* static DAQP workspace and scratch (one solve at a time) */
static double s_du[FF_MAX_NR], s_dl[FF_MAX_NR], s_Mu[FF_MAX_NR];
static int s_sense[FF_MAX_NR];
static double s_u[FF_MAX_NV + 1], s_xold[FF_MAX_NV + 1], s_v[FF_MAX_NV + 1];
static double s_lam[FF_MAX_NV + 1], s_lam_star[FF_MAX_NV + 1], s_D[FF_MAX_NV + 1];
static double s_xldl[FF_MAX_NV + 1], s_zldl[FF_MAX_NV + 1];
static double s_L[(FF_MAX_NV + 1) * (FF_MAX_NV + 2) / 2];
static int s_WS[FF_MAX_NV + 1], s_prox[FF_MAX_NV + 1];
static DAQPSettings s_settings;
static DAQPWorkspace s_work;

static double ff_abs(double a) {{ return a < 0.0 ? -a : a; }}
static int ff_finite(double a) {{ return a == a && a < 1e300 && a > -1e300; }}

static void ff_settings(DAQPSettings *s)
{{
  s->primal_tol = {g(S['primal_tol'])};
  s->dual_tol = {g(S['dual_tol'])};
  s->zero_tol = {g(S['zero_tol'])};
  s->pivot_tol = {g(S['pivot_tol'])};
  s->progress_tol = {g(S['progress_tol'])};
  s->cycle_tol = {int(S['cycle_tol'])};
  s->iter_limit = RESMPC_FF_MAX_ITER + 1;  /* daqp_ldp runs iterations 1 .. iter_limit - 1 */
  s->fval_bound = {g(S['fval_bound'])};
  s->eps_prox = 0.0;
  s->eta_prox = 0.0;
  s->rho_soft = {g(S['rho_soft'])};
  s->rel_subopt = 0.0;
  s->abs_subopt = 0.0;
  s->sing_tol = {g(S['sing_tol'])};
  s->refactor_tol = {g(S['refactor_tol'])};
  s->time_limit = 0.0;
  s->w_soft = 0.0;
  s->eq_reduction = DAQP_EQ_REDUCTION_OFF;
  s->presolve = 0;
}}

/* the workspace DAQP's setup would build, from our tables and static buffers (no allocation);
   DAQP only reads M, scaling and Rinv (the casts drop const, nothing writes through them) */
static void ff_workspace(DAQPWorkspace *w, const ff_problem *p)
{{
  w->qp = 0;
  w->n = p->nv; w->m = p->nr; w->ms = 0;
  w->M = (c_float *)p->M; w->dupper = s_du; w->dlower = s_dl;
  w->Rinv = (c_float *)p->Rinv; w->v = s_v; w->sense = s_sense;
  w->scaling = (c_float *)p->scaling; w->RinvD = 0;
  w->x = s_u; w->xold = s_xold;                /* x aliases u, as in DAQP's own workspace */
  w->lam = s_lam; w->lam_star = s_lam_star; w->u = s_u; w->fval = 0.0;
  w->L = s_L; w->D = s_D; w->xldl = s_xldl; w->zldl = s_zldl; w->reuse_ind = 0;
  w->WS = s_WS; w->n_active = 0;
  w->iterations = 0; w->sing_ind = DAQP_EMPTY_IND;
  w->prox_mask = s_prox; w->n_prox = 0;
  w->soft_slack = 0.0;
  w->settings = &s_settings;
  w->bnb = 0; w->outer_iter = 1; w->hierarchy = 0; w->avi = 0; w->eq = 0; w->timer = 0;
  w->Mu = s_Mu;
  w->rho_ls = 0; w->rho_us = 0; w->w_ls = 0; w->w_us = 0;
  w->state = 0;
}}

int resmpc_ff_available(int q, int n_t)
{{
  if (q < 0 || q >= RESMPC_FF_NQ || n_t < 1 || n_t > RESMPC_FF_N) return 0;
  return ff_table[q * RESMPC_FF_N + (n_t - 1)].avail;
}}

int resmpc_ff_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{{
  const ff_problem *p;
  DAQPWorkspace *w = &s_work;
  int i, j, nv, nr, flag, has_eq = 0;
  double c;
  if (u0) for (i = 0; i < FF_NU; ++i) u0[i] = 0.0;
  if (cost) *cost = 0.0;
  if (iterations) *iterations = 0;
  if (!x0 || !u0 || !cost || !iterations) return RESMPC_ERR_NULL;
  if (q < 0 || q >= RESMPC_FF_NQ || !ff_certified[q]) return RESMPC_ERR_BAD_Q;
  if (n_t < 2 || n_t > RESMPC_FF_N) return RESMPC_ERR_BAD_HORIZON;
  for (i = 0; i < FF_NX; ++i) if (!ff_finite(x0[i])) return RESMPC_ERR_NONFINITE;
  {{
    const ff_entry *t = &ff_table[q * RESMPC_FF_N + (n_t - 1)];
    if (t->avail == 2) return RESMPC_INFEASIBLE;       /* certified offline: infeasible for every x0 in X */
    if (t->avail != 1) return RESMPC_ERR_BAD_HORIZON;
    p = t->p;
  }}
  nv = p->nv; nr = p->nr;
  ff_settings(&s_settings);
  ff_workspace(w, p);
  /* LDP right-hand sides and v at this x0; crossed bounds are infeasible, equal ones become
     equalities (what DAQP's daqp_check_bounds does on an update) */
  for (i = 0; i < nr; ++i) {{
    const double *du = p->Du + i * FF_NX, *dl = p->Dl + i * FF_NX;
    double a = p->du0[i], b = p->dl0[i];
    for (j = 0; j < FF_NX; ++j) {{ a += du[j] * x0[j]; b += dl[j] * x0[j]; }}
    s_du[i] = a; s_dl[i] = b; s_sense[i] = 0;
    if (a - b < -s_settings.primal_tol * p->scaling[i]) return RESMPC_INFEASIBLE;
    if (a - b < s_settings.zero_tol) {{ s_sense[i] = DAQP_ACTIVE | DAQP_IMMUTABLE | DAQP_AUTO_EQUALITY; has_eq = 1; }}
  }}
  for (i = 0; i < nv; ++i) {{
    double a = p->v0 ? p->v0[i] : 0.0;
    for (j = 0; j < FF_NX; ++j) a += p->V[i * FF_NX + j] * x0[j];
    s_v[i] = a; s_u[i] = 0.0;
  }}
  if (has_eq && daqp_reactivate_constraints(w) < 0) return RESMPC_INFEASIBLE;   /* inconsistent equalities */
  flag = daqp_ldp(w);
  *iterations = w->iterations > RESMPC_FF_MAX_ITER ? RESMPC_FF_MAX_ITER : w->iterations;
  if (flag == DAQP_EXIT_INFEASIBLE) return RESMPC_INFEASIBLE;
  if (flag == DAQP_EXIT_ITERLIMIT) return RESMPC_ERR_ITER;
  if (flag != DAQP_EXIT_OPTIMAL) return RESMPC_ERR_SOLVER;
  /* acceptance: every row within FF_CHECK_TOL (1 + |bound|) in the units of the QP (row i of the LDP is
     scaling_i times row i of the QP), u finite */
  for (i = 0; i < nv; ++i) if (!ff_finite(s_u[i])) return RESMPC_ERR_SOLVER;
  for (i = 0; i < nr; ++i) {{
    const double *mi = p->M + i * nv;
    double a = 0.0;
    for (j = 0; j < nv; ++j) a += mi[j] * s_u[j];
    if (s_du[i] < FF_INF && a - s_du[i] > FF_CHECK_TOL * (p->scaling[i] + ff_abs(s_du[i]))) return RESMPC_ERR_SOLVER;
    if (s_dl[i] > -FF_INF && s_dl[i] - a > FF_CHECK_TOL * (p->scaling[i] + ff_abs(s_dl[i]))) return RESMPC_ERR_SOLVER;
  }}
  ldp2qp_solution(w);                                  /* s_u <- x = Rinv (u - v) */
  c = p->c;
  for (i = 0; i < nv; ++i) {{
    double hx = 0.0, f = p->f0 ? p->f0[i] : 0.0;
    for (j = 0; j < nv; ++j) hx += p->H[i * nv + j] * s_u[j];
    for (j = 0; j < FF_NX; ++j) f += p->F[i * FF_NX + j] * x0[j];
    c += s_u[i] * (0.5 * hx + f);
  }}
  for (i = 0; i < FF_NX; ++i) {{
    double yx = p->y1 ? p->y1[i] : 0.0;
    for (j = 0; j < FF_NX; ++j) yx += p->Y[i * FF_NX + j] * x0[j];
    c += x0[i] * yx;
  }}
  if (!ff_finite(c)) return RESMPC_ERR_SOLVER;
  for (i = 0; i < FF_NU; ++i) if (!ff_finite(s_u[i])) return RESMPC_ERR_SOLVER;
  for (i = 0; i < FF_NU; ++i) u0[i] = s_u[i];
  *cost = c;
  return RESMPC_OK;
}}
"""


def _write(path: Path, text: str) -> None:
    """Write only when the bytes change (unchanged files keep their mtime: no needless rebuild)."""
    data = text.encode("ascii")
    if path.is_file() and path.read_bytes() == data:
        return
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def emit(sets, out_dir, only=None, items=None) -> dict:
    """Write resmpc_ff.h, resmpc_ff.c and resmpc_ff_manifest.json into out_dir; returns the manifest."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    items = plan(sets, only) if items is None else items
    nq, N = len(sets.points), int(sets.N)
    solvable, never, probs, sizes = [], [], [], {}
    maxd = dict(nv=1, nr=1)
    for it in items:
        key = (it["q"], it["n_t"])
        if it["never"]:
            never.append(key)
            continue
        text, _, d = _problem_c(it)
        probs.append(text)
        solvable.append(key)
        maxd["nv"], maxd["nr"] = max(maxd["nv"], d["nv"]), max(maxd["nr"], d["nr"])
        sizes[f"{key[0]},{key[1]}"] = dict(nv=d["nv"], rows=d["nr"], rows_before=it["rows0"],
                                           sides=it["stats"]["sides"], sides_kept=it["stats"]["kept"],
                                           lp=it["stats"]["lp"], restored=it["stats"]["restored"],
                                           table_bytes=d["table_bytes"])
    tbl = pair_table(nq, N, solvable, never, lambda q, h: f"{{&ff_q{q}_n{h}, 1}}", "{0, 2}", "{0, 0}")
    cert = [1 if p.certified else 0 for p in sets.points]
    _write(out_dir / "resmpc_ff.h", _header(sets))
    _write(out_dir / "resmpc_ff.c", _core_c(sets, "\n".join(probs), tbl, cert, maxd))
    total = sum(s["table_bytes"] for s in sizes.values())
    manifest = dict(daqp_version=DAQP_VERSION, settings=DAQP_SETTINGS, feas_margin=FEAS_MARGIN,
                    redundancy_tol=REDUNDANCY_TOL, solvable=solvable, never=never,
                    tmin={f"{it['q']},{it['n_t']}": it["tmin"] for it in items}, problems=sizes,
                    max=maxd, table_bytes_total=total)
    _write(out_dir / "resmpc_ff_manifest.json", json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m resmpc.codegen.ff_daqp")
    ap.add_argument("command", choices=["emit"])
    ap.add_argument("--sets", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    from resmpc.offline.artifact import load_sets
    p = Path(a.sets)
    sets = load_sets(p / "sets.json" if p.is_dir() else p)
    man = emit(sets, Path(a.out))
    print(f"FF (DAQP {DAQP_VERSION}): {len(man['solvable'])} solvable, {len(man['never'])} never feasible, "
          f"tables {man['table_bytes_total']} bytes -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
