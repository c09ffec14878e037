"""C code for the disturbance-feedback horizons N_t >= 2 (METHOD.md §4) on OSQP.

Two steps, kept apart because OSQP's code is third-party and never committed:

* `emit` (our code, committed, byte-deterministic for the same sets.json) writes
  generated_c/resmpc_df.h, resmpc_df.c (dispatch, bounds, status mapping, active-set
  polish) and one resmpc_df_q<q>_n<h>.c per generated (q, N_t) with const tables:
  l0, Lx, u0, Ux (l, u computed online from x0), P, q, A (unscaled, for the polish,
  residual checks and the cost), c0 and Qx0 (so the reported cost is qp.objective),
  the index of v_0 in z, and the fixed-pattern polish KKT (fill-reducing ordering,
  elimination tree, column counts computed offline).
* `osqp` (build time, into build/osqp_df/) runs OSQP's own generator
  (`parameters='matrices'`: embedded mode 2, so rho adaptation works) for every
  (q, N_t) that `emit` marked as solvable.

Why our own polish: OSQP's embedded mode has no polishing, and plain ADMM at eps
1e-4..1e-7 misses the 1e-6 agreement target by up to 1e-3 on these degenerate
problems (zero-cost M and Lambda variables). The polish guesses the active set
from the ADMM (z, y), solves the equality-constrained KKT system
[P+dI, A_act'; A_act, -dI] (inactive rows decoupled as -1 on the diagonal, so the
pattern -- and the symbolic factorisation -- is fixed offline) with iterative
refinement started at the ADMM point (so the free zero-cost variables stay where
ADMM put them), then checks primal feasibility and dual signs and corrects the
active set (at most DF_ROUNDS rounds). Accepted only as a verified KKT point (stationarity residual,
every row primal feasible to 1e-9 relative incl. the equalities, multiplier signs).

Polish ladder: ADMM first stops at the loose eps 1e-2 (tens of iterations), the polish is tried from that
rough iterate; if it is not verified, ADMM continues warm-started (same rho) to eps 1e-3, 1e-4, ... 1e-7
with a polish attempt after each stage (hard cap STAGE_ITER per stage). The accepted point is an exact
optimum, so v is history independent. OSQP sees the rows of A scaled to unit infinity norm (offline)
and runs without its Ruiz scaling: measured ~4x fewer iterations on the slow pairs.

(q, N_t) pairs that are infeasible for EVERY x0 in X (certified offline by an LP
minimising the largest bound violation over (z, x0 in X): min violation > FEAS_MARGIN)
get no OSQP workspace and return RESMPC_INFEASIBLE at once.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from resmpc.offline import qp as qpmod

from .tables import c_double, pair_table, table_body

def row_scale(A) -> np.ndarray:
    """Per-row factor 1 / max|A_r| (1 for empty rows): OSQP solves with diag(s) A, diag(s) l, diag(s) u."""
    rn = np.asarray(abs(sp.csr_matrix(A)).max(axis=1).todense()).ravel()
    return np.where(rn > 0, 1.0 / np.where(rn > 0, rn, 1.0), 1.0)


__all__ = ["OSQP_SETTINGS", "row_scale", "min_violation", "POLISH", "plan", "emit", "osqp_generate", "main"]

OSQP_SETTINGS = dict(rho=0.1, sigma=1e-6, eps_abs=1e-2, eps_rel=1e-2, eps_prim_inf=1e-5, eps_dual_inf=1e-5,
                     max_iter=4000, adaptive_rho=True, adaptive_rho_interval=50, scaling=0,
                     polishing=False, warm_starting=False, check_termination=10, verbose=False)
# Polish ladder: ADMM stops at eps = EPS_LADDER[0] (OSQP's own termination), the active-set polish is
# tried; if it is not a verified KKT point, ADMM continues (warm start, same rho) to the next eps, up to
# STAGE_ITER iterations per stage (hard cap: len(EPS_LADDER) * STAGE_ITER iterations in total).
# OSQP sees the rows of A scaled to unit infinity norm (ROW_SCALE, offline, exact: the bounds are scaled
# online with the same factors) and no Ruiz scaling: measured 5x fewer ADMM iterations on (q10, N_t=5).
POLISH = dict(delta=1e-7, refine=10, rounds=12, prim_tol=1e-9, dual_tol=1e-9, kkt_tol=1e-9,
              eps_ladder=[1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7], stage_iter=4000)
FEAS_MARGIN = 1e-4          # LP min violation above this: infeasible for every x0 in X
INF = 1e30                   # OSQP_INFTY: |bound| >= INF means no bound


def _g(x: float) -> str:
    """A double as a C literal (codegen/tables.c_double), with OSQP's infinite bounds as a macro."""
    x = float(x)
    if x >= INF:
        return "RESMPC_DF_INF"
    if x <= -INF:
        return "(-RESMPC_DF_INF)"
    return c_double(x)


def _arr(ctype: str, name: str, vals, fmt=None, per_line=8) -> str:
    vals = list(vals)
    if not vals:
        vals = [0]
    f = fmt or (_g if "double" in ctype else (lambda v: str(int(v))))
    return f"static const {ctype} {name}[{len(vals)}] = {{\n" + table_body([f(v) for v in vals], per_line, "  ") \
        + "\n};\n"


def never_feasible(qp, x_min, x_max) -> tuple[bool, float]:
    """LP: min t s.t. l0 + Lx x0 - t <= A z <= u0 + Ux x0 + t, x0 in X. (infeasible for all x0, t*)."""
    from scipy.optimize import linprog
    n, nv = qp.n, qp.n_var
    A = qp.A.tocsr()
    fl, fu = np.isfinite(qp.l0), np.isfinite(qp.u0)
    r1 = sp.hstack([-A[fl], qp.Lx.tocsr()[fl], -np.ones((int(fl.sum()), 1))])
    r2 = sp.hstack([A[fu], -qp.Ux.tocsr()[fu], -np.ones((int(fu.sum()), 1))])
    G = sp.vstack([r1, r2]).tocsc()
    h = np.concatenate([-qp.l0[fl], qp.u0[fu]])
    c = np.zeros(nv + n + 1)
    c[-1] = 1.0
    bnds = [(None, None)] * nv + list(zip(map(float, x_min), map(float, x_max))) + [(0, None)]
    r = linprog(c, A_ub=G, b_ub=h, bounds=bnds, method="highs")
    if r.status != 0:
        raise RuntimeError(f"feasibility LP failed: {r.message}")
    return bool(r.fun > FEAS_MARGIN), float(r.fun)


def min_violation(qp, x0) -> float:
    """LP margin of the problem at x0: min t s.t. l - t s <= A z <= u + t s on the inequality rows,
    equalities exact, s = 1 + max(|l|, |u|) (the reference's relative acceptance scale). t* > 0: infeasible
    by t*; t* < 0: strictly feasible; |t*| tiny: x0 on the boundary of the feasible region."""
    from scipy.optimize import linprog
    l, u = qpmod.bounds(qp, x0)
    A = qp.A.tocsr()
    ne = qp.n_eq
    sc = 1 + np.maximum(np.abs(np.where(np.isfinite(l), l, 0)), np.abs(np.where(np.isfinite(u), u, 0)))
    fl, fu = np.isfinite(l), np.isfinite(u)
    fl[:ne] = False
    fu[:ne] = False
    G = sp.vstack([sp.hstack([-A[fl], -sp.csr_matrix(sc[fl]).T]),
                   sp.hstack([A[fu], -sp.csr_matrix(sc[fu]).T])]).tocsc()
    h = np.r_[-l[fl], u[fu]]
    Aeq = sp.hstack([A[:ne], sp.csr_matrix((ne, 1))]).tocsc()
    c = np.zeros(qp.n_var + 1)
    c[-1] = 1.0
    r = linprog(c, A_ub=G, b_ub=h, A_eq=Aeq, b_eq=l[:ne], bounds=[(None, None)] * (qp.n_var + 1), method="highs")
    return float(r.fun) if r.status == 0 else float("nan")


def plan(sets, only=None) -> list[dict]:
    """All (q, N_t >= 2) of the certified grid points: problem + never-feasible verdict."""
    out = []
    for p in sets.points:
        if not p.certified:
            continue
        for h in range(2, int(sets.N) + 1):
            if only is not None and (p.q, h) not in only:
                continue
            qp = qpmod.df_qp(sets, p, h, "full")
            nf, tmin = never_feasible(qp, sets.x_min, sets.x_max)
            out.append(dict(q=int(p.q), n_t=h, qp=qp, never=nf, tmin=tmin))
    return out


# ----------------------------------------------------------------------------- polish KKT


def _kkt_pattern(qp):
    """Upper-triangular pattern of K = [P+dI, A'; A, -D] with a source code per entry.

    kind 0: constant (P entry, +delta on the diagonal) -> src indexes the constant list;
    kind 1: A entry (value A.x[src] times the activity of its row);
    kind 2: constraint diagonal of row src (-delta if active, -1 if not).
    """
    nv, nr = qp.n_var, qp.n_row
    nk = nv + nr
    Pu = sp.triu(qp.P).tocoo()
    consts, rows, cols, kind, src = [], [], [], [], []
    pd = {}
    for i, j, v in zip(Pu.row, Pu.col, Pu.data):
        pd[(int(i), int(j))] = float(v)
    for j in range(nv):
        pd[(j, j)] = pd.get((j, j), 0.0) + POLISH["delta"]
    for (i, j) in sorted(pd, key=lambda t: (t[1], t[0])):
        rows.append(i); cols.append(j); kind.append(0); src.append(len(consts)); consts.append(pd[(i, j)])
    A = qp.A.tocsc()
    A.sort_indices()
    for j in range(nv):
        for e in range(A.indptr[j], A.indptr[j + 1]):
            rows.append(j); cols.append(nv + int(A.indices[e])); kind.append(1); src.append(e)
    for r in range(nr):
        rows.append(nv + r); cols.append(nv + r); kind.append(2); src.append(r)
    return nk, np.array(rows), np.array(cols), np.array(kind), np.array(src), np.array(consts), A


def _etree(nk, Kp, Ki):
    """QDLDL-style elimination tree and column counts of an upper CSC pattern."""
    work = np.zeros(nk, dtype=np.int64)
    Lnz = np.zeros(nk, dtype=np.int64)
    etree = -np.ones(nk, dtype=np.int64)
    Kp_l, Ki_l = Kp.tolist(), Ki.tolist()
    et, lz, wk = etree.tolist(), Lnz.tolist(), work.tolist()
    for j in range(nk):
        wk[j] = j
        for p in range(Kp_l[j], Kp_l[j + 1]):
            i = Ki_l[p]
            while i != j and wk[i] != j:
                if et[i] == -1:
                    et[i] = j
                lz[i] += 1
                wk[i] = j
                i = et[i]
    return np.array(et), np.array(lz)


def _ordering(nk, rows, cols):
    """Fill-reducing symmetric ordering (SuperLU's MMD on K+K'), the better of perm / inverse."""
    import scipy.sparse.linalg as sla
    S = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nk, nk)).tocsc()
    S = (S + S.T).tocsc()
    S = S + sp.eye(nk) * (nk + 1.0)                 # diagonally dominant: no pivoting effects
    lu = sla.splu(S.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options=dict(SymmetricMode=True))
    pc = np.asarray(lu.perm_c)
    cands = [pc, np.argsort(pc)]
    best = None
    for perm in cands:           # perm[new] = old
        res = _permuted(nk, rows, cols, perm)
        lnz = int(res[3].sum())
        if best is None or lnz < best[0]:
            best = (lnz, perm, res)
    return best[1], best[2]


def _permuted(nk, rows, cols, perm):
    inv = np.empty(nk, dtype=np.int64)
    inv[perm] = np.arange(nk)
    r2, c2 = inv[rows], inv[cols]
    lo, hi = np.minimum(r2, c2), np.maximum(r2, c2)
    order = np.lexsort((lo, hi))                   # column-major, rows sorted
    Kp = np.zeros(nk + 1, dtype=np.int64)
    np.add.at(Kp, hi + 1, 1)
    Kp = np.cumsum(Kp)
    Ki = lo[order]
    et, lz = _etree(nk, Kp, Ki)
    return order, Kp, Ki, lz, et


# ----------------------------------------------------------------------------- emit


def _problem_c(item) -> tuple[str, dict]:
    qp = item["qp"]
    q, h = item["q"], item["n_t"]
    nm = f"df_q{q}_n{h}"
    nv, nr = qp.n_var, qp.n_row
    nk, rows, cols, kind, src, consts, A = _kkt_pattern(qp)
    perm, (order, Kp, Ki, Lnz, etree) = _ordering(nk, rows, cols)
    Lp = np.concatenate([[0], np.cumsum(Lnz)])
    Pu = sp.triu(qp.P).tocsc()
    Pu.sort_indices()
    Lx = qp.Lx.tocsc(); Lx.sort_indices()
    Ux = qp.Ux.tocsc(); Ux.sort_indices()
    l0 = np.where(np.isfinite(qp.l0), qp.l0, -INF)
    u0 = np.where(np.isfinite(qp.u0), qp.u0, INF)
    parts = [f"/* (q = {q}, N_t = {h}): {nv} variables, {nr} rows ({qp.n_eq} equalities), "
             f"polish KKT {nk}, nnz(L) {int(Lp[-1])}. Generated by resmpc.codegen.df_osqp. */\n"]
    a = parts.append
    a(_arr("double", f"{nm}_l0", l0))
    a(_arr("double", f"{nm}_u0", u0))
    for M, tag in ((Lx, "Lx"), (Ux, "Ux")):
        a(_arr("int", f"{nm}_{tag}_p", M.indptr)); a(_arr("int", f"{nm}_{tag}_i", M.indices))
        a(_arr("double", f"{nm}_{tag}_x", M.data))
    a(_arr("int", f"{nm}_P_p", Pu.indptr)); a(_arr("int", f"{nm}_P_i", Pu.indices))
    a(_arr("double", f"{nm}_P_x", Pu.data))
    a(_arr("double", f"{nm}_q", qp.q))
    a(_arr("int", f"{nm}_A_p", A.indptr)); a(_arr("int", f"{nm}_A_i", A.indices))
    a(_arr("double", f"{nm}_A_x", A.data))
    a(_arr("double", f"{nm}_rs", row_scale(qp.A)))
    a(_arr("double", f"{nm}_Qx0", np.asarray(qp.Qx0, float).reshape(-1)))
    a(_arr("double", f"{nm}_Kc", consts))
    a(_arr("int", f"{nm}_K_p", Kp)); a(_arr("int", f"{nm}_K_i", Ki))
    a(_arr("unsigned char", f"{nm}_K_kind", kind[order], per_line=32))
    a(_arr("int", f"{nm}_K_src", src[order]))
    a(_arr("int", f"{nm}_perm", perm))
    a(_arr("int", f"{nm}_L_p", Lp)); a(_arr("int", f"{nm}_etree", etree)); a(_arr("int", f"{nm}_Lnz", Lnz))
    a(f"""const resmpc_df_problem resmpc_{nm} = {{
  {q}, {h}, {nv}, {nr}, {qp.n_eq}, {nk}, {int(Lp[-1])}, {int(qp.idx_v[0, 0])}, {_g(qp.c0)},
  {nm}_l0, {nm}_u0, {nm}_Lx_p, {nm}_Lx_i, {nm}_Lx_x, {nm}_Ux_p, {nm}_Ux_i, {nm}_Ux_x,
  {nm}_P_p, {nm}_P_i, {nm}_P_x, {nm}_q, {nm}_A_p, {nm}_A_i, {nm}_A_x, {nm}_rs, {nm}_Qx0,
  {nm}_Kc, {nm}_K_p, {nm}_K_i, {nm}_K_kind, {nm}_K_src, {nm}_perm, {nm}_L_p, {nm}_etree, {nm}_Lnz
}};
""")
    dims = dict(nv=nv, nr=nr, nk=nk, lnz=int(Lp[-1]), knz=int(Kp[-1]))
    return '#include "resmpc_df_internal.h"\n\n' + "".join(parts), dims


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


def emit(sets, out_dir: Path, only=None, items=None) -> dict:
    """Write our generated C for the DF horizons into out_dir; returns the manifest."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    items = plan(sets, only) if items is None else items
    nq = len(sets.points)
    N = int(sets.N)
    maxd = dict(nv=1, nr=1, nk=1, lnz=1, knz=1)
    solvable, never, files = [], [], []
    for it in items:
        if it["never"]:
            never.append((it["q"], it["n_t"]))
            continue
        text, dims = _problem_c(it)
        fn = f"resmpc_df_q{it['q']}_n{it['n_t']}.c"
        (out_dir / fn).write_text(text)
        files.append(fn)
        solvable.append((it["q"], it["n_t"]))
        for k in maxd:
            maxd[k] = max(maxd[k], dims[k])
    for old in out_dir.glob("resmpc_df_q*_n*.c"):
        if old.name not in files:
            old.unlink()
    (out_dir / "resmpc_df.h").write_text(f"""/* Disturbance-feedback horizons N_t >= 2 (METHOD.md §4) -- generated by resmpc.codegen.df_osqp. */
#ifndef RESMPC_DF_H
#define RESMPC_DF_H
{_STATUS}
#define RESMPC_DF_NQ {nq}
#define RESMPC_DF_N {N}

/* Solve the DF problem of grid point q, horizon n_t (2..N) at x0 (length n).
   u0 = v_0 (m entries), cost = METHOD §4 cost (0 unless RESMPC_OK), iterations = ADMM
   iterations. Returns RESMPC_OK / RESMPC_INFEASIBLE / RESMPC_ERR_ITER / RESMPC_ERR_SOLVER /
   RESMPC_ERR_BAD_HORIZON / RESMPC_ERR_BAD_Q / RESMPC_ERR_NONFINITE / RESMPC_ERR_NULL.
   Not reentrant (static scratch and OSQP workspaces). */
int resmpc_df_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations);

/* 1 if (q, n_t) has a generated solver, 2 if certified infeasible for every x0 in X, 0 otherwise */
int resmpc_df_available(int q, int n_t);

#endif
""")
    tbl = pair_table(nq, N, solvable, never, lambda q, h: f"{{&resmpc_df_q{q}_n{h}, &df_q{q}_n{h}_solver, 1}}",
                     "{0, 0, 2}", "{0, 0, 0}")
    ext = "".join(f"extern const resmpc_df_problem resmpc_df_q{q}_n{h};\nextern OSQPSolver df_q{q}_n{h}_solver;\n"
                  for q, h in solvable)
    (out_dir / "resmpc_df_internal.h").write_text(f"""/* Internal types of the DF solver -- generated by resmpc.codegen.df_osqp. */
#ifndef RESMPC_DF_INTERNAL_H
#define RESMPC_DF_INTERNAL_H

#define RESMPC_DF_INF 1e30
#define RESMPC_DF_MAX_NV {maxd['nv']}
#define RESMPC_DF_MAX_NR {maxd['nr']}
#define RESMPC_DF_MAX_NK {maxd['nk']}
#define RESMPC_DF_MAX_LNZ {maxd['lnz']}
#define RESMPC_DF_MAX_KNZ {maxd['knz']}

typedef struct {{
  int q, n_t, nv, nr, n_eq, nk, lnz, iv0;
  double c0;
  const double *l0, *u0;
  const int *Lx_p, *Lx_i; const double *Lx_x;
  const int *Ux_p, *Ux_i; const double *Ux_x;
  const int *P_p, *P_i; const double *P_x;   /* upper triangle of P (CSC) */
  const double *qv;
  const int *A_p, *A_i; const double *A_x;   /* A (CSC) */
  const double *rs;                          /* row scale: OSQP's A = diag(rs) A */
  const double *Qx0;                         /* n x n, row major */
  const double *Kc;                          /* constant KKT entries */
  const int *K_p, *K_i;                      /* permuted upper KKT pattern (CSC) */
  const unsigned char *K_kind; const int *K_src;
  const int *perm;                           /* perm[new] = old */
  const int *L_p, *etree, *Lnz;
}} resmpc_df_problem;

#endif
""")
    (out_dir / "resmpc_df.c").write_text(_core_c(sets, ext, tbl))
    manifest = dict(solvable=solvable, never=never, files=sorted(files + ["resmpc_df.c"]),
                    tmin={f"{it['q']},{it['n_t']}": it["tmin"] for it in items}, max=maxd,
                    osqp_settings=OSQP_SETTINGS, polish=POLISH)
    (out_dir / "resmpc_df_manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def _core_c(sets, ext: str, tbl: list[str]) -> str:
    n, m = int(sets.n), int(sets.m)
    P = POLISH
    return f"""/* DF solver core: bounds from x0, OSQP (embedded mode 2) ADMM, active-set polish, status map.
   Generated by resmpc.codegen.df_osqp (settings: see resmpc_df_manifest.json). */
#include "resmpc_df.h"
#include "resmpc_df_internal.h"
#include "osqp.h"

#define DF_NX {n}
#define DF_NU {m}
#define DF_DELTA {_g(P['delta'])}
#define DF_REFINE {P['refine']}
#define DF_ROUNDS {P['rounds']}
#define DF_PRIM_TOL {_g(P['prim_tol'])}
#define DF_DUAL_TOL {_g(P['dual_tol'])}
#define DF_KKT_TOL {_g(P['kkt_tol'])}
#define DF_NSTAGE {len(P['eps_ladder'])}
#define DF_STAGE_ITER {int(P['stage_iter'])}
#define DF_CHECK_TERM {int(OSQP_SETTINGS['check_termination'])}
static const double df_eps_ladder[DF_NSTAGE] = {{ {', '.join(_g(e) for e in P['eps_ladder'])} }};
#define DF_RHO0 {_g(OSQP_SETTINGS.get('rho', 0.1))}

{ext}
typedef struct {{ const resmpc_df_problem *p; OSQPSolver *s; int avail; }} df_entry;

static const df_entry df_table[RESMPC_DF_NQ * RESMPC_DF_N] = {{
{(","+chr(10)).join(tbl)}
}};

/* static scratch (one solve at a time) */
static double s_l[RESMPC_DF_MAX_NR], s_u[RESMPC_DF_MAX_NR], s_az[RESMPC_DF_MAX_NR], s_scale[RESMPC_DF_MAX_NR];
static double s_ls[RESMPC_DF_MAX_NR], s_us[RESMPC_DF_MAX_NR];
static unsigned char s_act[RESMPC_DF_MAX_NR];    /* 0 inactive, 1 lower, 2 upper, 3 equality */
static double s_z[RESMPC_DF_MAX_NV], s_y[RESMPC_DF_MAX_NR];
static double s_sol[RESMPC_DF_MAX_NK], s_rhs[RESMPC_DF_MAX_NK], s_res[RESMPC_DF_MAX_NK], s_tmp[RESMPC_DF_MAX_NK];
static double s_Kx[RESMPC_DF_MAX_KNZ];
static int s_Li[RESMPC_DF_MAX_LNZ];
static double s_Lx[RESMPC_DF_MAX_LNZ];
static double s_D[RESMPC_DF_MAX_NK], s_Dinv[RESMPC_DF_MAX_NK], s_yv[RESMPC_DF_MAX_NK];
static int s_yidx[RESMPC_DF_MAX_NK], s_ebuf[RESMPC_DF_MAX_NK], s_next[RESMPC_DF_MAX_NK];
static unsigned char s_mark[RESMPC_DF_MAX_NK];

static double df_abs(double a) {{ return a < 0.0 ? -a : a; }}
static double df_max(double a, double b) {{ return a > b ? a : b; }}
static int df_finite(double a) {{ return a == a && a < 1e300 && a > -1e300; }}

/* up-looking LDL' of the permuted upper KKT (pattern, etree, column counts fixed offline) */
static int df_ldl(const resmpc_df_problem *p)
{{
  int k, i, j, nk = p->nk;
  for (i = 0; i < nk; ++i) {{ s_mark[i] = 0; s_yv[i] = 0.0; s_D[i] = 0.0; s_next[i] = p->L_p[i]; }}
  for (k = 0; k < nk; ++k) {{
    int nnzy = 0;
    for (i = p->K_p[k]; i < p->K_p[k + 1]; ++i) {{
      int b = p->K_i[i];
      if (b == k) {{ s_D[k] = s_Kx[i]; continue; }}
      s_yv[b] = s_Kx[i];
      if (!s_mark[b]) {{
        int ne = 1, nx = p->etree[b];
        s_mark[b] = 1; s_ebuf[0] = b;
        while (nx != -1 && nx < k) {{
          if (s_mark[nx]) break;
          s_mark[nx] = 1; s_ebuf[ne++] = nx; nx = p->etree[nx];
        }}
        while (ne) s_yidx[nnzy++] = s_ebuf[--ne];
      }}
    }}
    for (i = nnzy - 1; i >= 0; --i) {{
      int c = s_yidx[i], t = s_next[c];
      double yc = s_yv[c];
      for (j = p->L_p[c]; j < t; ++j) s_yv[s_Li[j]] -= s_Lx[j] * yc;
      s_Li[t] = k;
      s_Lx[t] = yc * s_Dinv[c];
      s_D[k] -= yc * s_Lx[t];
      s_next[c] = t + 1;
      s_yv[c] = 0.0; s_mark[c] = 0;
    }}
    if (s_D[k] == 0.0 || !df_finite(s_D[k])) return 0;
    s_Dinv[k] = 1.0 / s_D[k];
  }}
  return 1;
}}

/* x <- K^-1 x (x permuted) */
static void df_ldl_solve(const resmpc_df_problem *p, double *x)
{{
  int i, j, nk = p->nk;
  for (i = 0; i < nk; ++i) for (j = p->L_p[i]; j < p->L_p[i + 1]; ++j) x[s_Li[j]] -= s_Lx[j] * x[i];
  for (i = 0; i < nk; ++i) x[i] *= s_Dinv[i];
  for (i = nk - 1; i >= 0; --i) for (j = p->L_p[i]; j < p->L_p[i + 1]; ++j) x[i] -= s_Lx[j] * x[s_Li[j]];
}}

/* out = A z */
static void df_Az(const resmpc_df_problem *p, const double *z, double *out)
{{
  int j, e;
  for (j = 0; j < p->nr; ++j) out[j] = 0.0;
  for (j = 0; j < p->nv; ++j) for (e = p->A_p[j]; e < p->A_p[j + 1]; ++e) out[p->A_i[e]] += p->A_x[e] * z[j];
}}

/* res = rhs - K0 sol, K0 = [P, A_act'; A_act, -I_inactive] */
static void df_residual(const resmpc_df_problem *p)
{{
  int j, e, nv = p->nv;
  const double *z = s_sol, *y = s_sol + nv;
  for (j = 0; j < p->nk; ++j) s_res[j] = s_rhs[j];
  for (j = 0; j < nv; ++j)
    for (e = p->P_p[j]; e < p->P_p[j + 1]; ++e) {{
      int i = p->P_i[e];
      s_res[i] -= p->P_x[e] * z[j];
      if (i != j) s_res[j] -= p->P_x[e] * z[i];
    }}
  for (j = 0; j < nv; ++j)
    for (e = p->A_p[j]; e < p->A_p[j + 1]; ++e) {{
      int r = p->A_i[e];
      if (s_act[r]) {{ s_res[j] -= p->A_x[e] * y[r]; s_res[nv + r] -= p->A_x[e] * z[j]; }}
    }}
  for (j = 0; j < p->nr; ++j) if (!s_act[j]) s_res[nv + j] += y[j];
}}

/* one polish attempt with the current active set; 1 = verified KKT point in s_sol */
static int df_polish_round(const resmpc_df_problem *p, int *changed)
{{
  int e, j, it, nv = p->nv, nr = p->nr;
  double ymax = 0.0, ytol;
  for (e = 0; e < p->K_p[p->nk]; ++e) {{
    int s = p->K_src[e];
    switch (p->K_kind[e]) {{
      case 0: s_Kx[e] = p->Kc[s]; break;
      case 1: s_Kx[e] = s_act[p->A_i[s]] ? p->A_x[s] : 0.0; break;
      default: s_Kx[e] = s_act[s] ? -DF_DELTA : -1.0; break;
    }}
  }}
  if (!df_ldl(p)) return -1;
  for (j = 0; j < nv; ++j) {{ s_rhs[j] = -p->qv[j]; s_sol[j] = s_z[j]; }}
  for (j = 0; j < nr; ++j) {{
    s_rhs[nv + j] = s_act[j] == 1 || s_act[j] == 3 ? s_l[j] : (s_act[j] == 2 ? s_u[j] : 0.0);
    s_sol[nv + j] = s_act[j] ? s_y[j] : 0.0;
  }}
  for (it = 0; it < DF_REFINE; ++it) {{
    df_residual(p);
    for (j = 0; j < p->nk; ++j) s_tmp[j] = s_res[p->perm[j]];
    df_ldl_solve(p, s_tmp);
    for (j = 0; j < p->nk; ++j) s_sol[p->perm[j]] += s_tmp[j];
  }}
  for (j = 0; j < p->nk; ++j) if (!df_finite(s_sol[j])) return -1;
  {{
    /* the refined point must solve the unregularised KKT system K0 sol = rhs (stationarity and
       active rows), relative to the size of the data and of the multipliers */
    double rmax = 0.0, smax = 1.0;
    df_residual(p);
    for (j = 0; j < nv; ++j) {{ rmax = df_max(rmax, df_abs(s_res[j])); smax = df_max(smax, df_abs(s_rhs[j])); }}
    for (j = 0; j < nr; ++j) smax = df_max(smax, df_abs(s_sol[nv + j]));
    if (!(rmax <= DF_KKT_TOL * smax)) {{ *changed = 0; return -2; }}
  }}
  df_Az(p, s_sol, s_az);
  for (j = 0; j < p->n_eq; ++j)          /* equalities: primal feasible like every other row */
    if (df_abs(s_az[j] - s_l[j]) / s_scale[j] > DF_PRIM_TOL) {{ *changed = 0; return -2; }}
  for (j = 0; j < nr; ++j) ymax = df_max(ymax, df_abs(s_sol[nv + j]));
  ytol = DF_DUAL_TOL * (1.0 + ymax);
  *changed = 0;
  for (j = p->n_eq; j < nr; ++j) {{
    double y = s_sol[nv + j];
    int a = s_act[j];
    if (a == 1 && y > ytol) a = 0;                       /* wrong-sign multiplier: release */
    else if (a == 2 && y < -ytol) a = 0;
    if (s_l[j] > -RESMPC_DF_INF && (s_l[j] - s_az[j]) / s_scale[j] > DF_PRIM_TOL) a = 1;   /* violated */
    else if (s_u[j] < RESMPC_DF_INF && (s_az[j] - s_u[j]) / s_scale[j] > DF_PRIM_TOL) a = 2;
    if (a != s_act[j]) {{ s_act[j] = (unsigned char)a; *changed = 1; }}
  }}
  return *changed ? 0 : 1;
}}

int resmpc_df_available(int q, int n_t)
{{
  if (q < 0 || q >= RESMPC_DF_NQ || n_t < 1 || n_t > RESMPC_DF_N) return 0;
  return df_table[q * RESMPC_DF_N + (n_t - 1)].avail;
}}

int resmpc_df_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{{
  const resmpc_df_problem *p;
  OSQPSolver *s;
  OSQPInt st;
  int i, j, e, round;
  if (u0) for (i = 0; i < DF_NU; ++i) u0[i] = 0.0;
  if (cost) *cost = 0.0;
  if (iterations) *iterations = 0;
  if (!x0 || !u0 || !cost || !iterations) return RESMPC_ERR_NULL;
  if (q < 0 || q >= RESMPC_DF_NQ) return RESMPC_ERR_BAD_Q;
  if (n_t < 2 || n_t > RESMPC_DF_N) return RESMPC_ERR_BAD_HORIZON;
  for (i = 0; i < DF_NX; ++i) if (!df_finite(x0[i])) return RESMPC_ERR_NONFINITE;
  {{
    const df_entry *t = &df_table[q * RESMPC_DF_N + (n_t - 1)];
    if (t->avail == 2) return RESMPC_INFEASIBLE;      /* certified offline: infeasible for every x0 in X */
    if (t->avail != 1) return RESMPC_ERR_BAD_HORIZON;
    p = t->p; s = t->s;
  }}
  {{
    OSQPInt mm = 0, nn = 0;
    osqp_get_dimensions(s, &mm, &nn);
    if (nn != p->nv || mm != p->nr) return RESMPC_ERR_SOLVER;
  }}
  /* bounds l = l0 + Lx x0, u = u0 + Ux x0 */
  for (j = 0; j < p->nr; ++j) {{ s_l[j] = p->l0[j]; s_u[j] = p->u0[j]; }}
  for (i = 0; i < DF_NX; ++i) {{
    for (e = p->Lx_p[i]; e < p->Lx_p[i + 1]; ++e) s_l[p->Lx_i[e]] += p->Lx_x[e] * x0[i];
    for (e = p->Ux_p[i]; e < p->Ux_p[i + 1]; ++e) s_u[p->Ux_i[e]] += p->Ux_x[e] * x0[i];
  }}
  for (j = 0; j < p->nr; ++j) {{
    double a = s_l[j] > -RESMPC_DF_INF ? df_abs(s_l[j]) : 0.0, b = s_u[j] < RESMPC_DF_INF ? df_abs(s_u[j]) : 0.0;
    s_scale[j] = 1.0 + df_max(a, b);
  }}
  /* deterministic cold start: initial rho, x = y = 0; then the eps ladder (see POLISH in df_osqp.py):
     ADMM to eps_k (warm start from the previous stage for k > 0), polish, next stage if not verified */
  if (s->settings->rho != DF_RHO0 && osqp_update_rho(s, DF_RHO0) != 0) return RESMPC_ERR_SOLVER;
  for (j = 0; j < p->nr; ++j) {{
    s_ls[j] = s_l[j] > -RESMPC_DF_INF ? s_l[j] * p->rs[j] : -RESMPC_DF_INF;
    s_us[j] = s_u[j] < RESMPC_DF_INF ? s_u[j] * p->rs[j] : RESMPC_DF_INF;
  }}
  if (osqp_update_data_vec(s, 0, s_ls, s_us) != 0) return RESMPC_ERR_SOLVER;
  {{
    int stage;
    OSQPSettings st2;
    for (stage = 0; stage < DF_NSTAGE; ++stage) {{
      st2 = *s->settings;
      st2.eps_abs = df_eps_ladder[stage]; st2.eps_rel = df_eps_ladder[stage];
      st2.warm_starting = stage > 0; st2.max_iter = DF_STAGE_ITER; st2.check_termination = DF_CHECK_TERM;
      if (osqp_update_settings(s, &st2) != 0) return RESMPC_ERR_SOLVER;
      if (osqp_solve(s) != 0 && s->info->status_val != OSQP_MAX_ITER_REACHED) return RESMPC_ERR_SOLVER;
      *iterations += (int)s->info->iter;
      st = s->info->status_val;
      if (st == OSQP_PRIMAL_INFEASIBLE || st == OSQP_PRIMAL_INFEASIBLE_INACCURATE) return RESMPC_INFEASIBLE;
      if (st == OSQP_MAX_ITER_REACHED) return RESMPC_ERR_ITER;
      if (st != OSQP_SOLVED && st != OSQP_SOLVED_INACCURATE) return RESMPC_ERR_SOLVER;
      for (j = 0; j < p->nv; ++j) s_z[j] = s->solution->x[j];
      for (j = 0; j < p->nr; ++j) s_y[j] = s->solution->y[j];      /* multipliers of the scaled rows */
      for (j = 0; j < p->nv; ++j) if (!df_finite(s_z[j])) return RESMPC_ERR_SOLVER;
      for (j = 0; j < p->nr; ++j) if (!df_finite(s_y[j])) return RESMPC_ERR_SOLVER;
      df_Az(p, s_z, s_az);
      for (j = 0; j < p->nr; ++j) {{                              /* OSQP's guess, in the scaled rows */
        double r = p->rs[j];
        if (j < p->n_eq) s_act[j] = 3;
        else if (s_l[j] > -RESMPC_DF_INF && r * (s_az[j] - s_l[j]) < -s_y[j]) s_act[j] = 1;
        else if (s_u[j] < RESMPC_DF_INF && r * (s_u[j] - s_az[j]) < s_y[j]) s_act[j] = 2;
        else s_act[j] = 0;
        s_y[j] *= r;                                             /* multiplier of the unscaled row */
      }}
      for (round = 0; round < DF_ROUNDS; ++round) {{
        int changed = 0, r = df_polish_round(p, &changed);
        if (r < 0) break;
        if (r == 1) {{
          double c = p->c0;
          const double *z = s_sol;
          for (j = 0; j < p->nv; ++j) {{
            double pz = 0.0;
            for (e = p->P_p[j]; e < p->P_p[j + 1]; ++e) {{
              int k = p->P_i[e];
              pz += (k == j ? 0.5 : 1.0) * p->P_x[e] * z[k];
            }}
            c += z[j] * (pz + p->qv[j]);
          }}
          for (i = 0; i < DF_NX; ++i) for (j = 0; j < DF_NX; ++j) c += x0[i] * p->Qx0[i * DF_NX + j] * x0[j];
          for (i = 0; i < DF_NU; ++i) u0[i] = z[p->iv0 + i];
          *cost = c;
          return RESMPC_OK;
        }}
      }}
    }}
  }}
  return RESMPC_ERR_SOLVER;
}}
"""


# ----------------------------------------------------------------------------- OSQP (build time)


def osqp_generate(sets, out_dir: Path, solvable, settings=None) -> list[str]:
    """OSQP's generator for every solvable (q, N_t) into out_dir (build tree, never committed).

    out_dir/src + inc: OSQP's sources (once); out_dir/df_q<q>_n<h>_workspace.c/.h.
    Returns the list of workspace .c files."""
    import osqp
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    st = dict(OSQP_SETTINGS)
    st.update(settings or {})
    files = []
    first = True
    pts = {p.q: p for p in sets.points}
    for q, h in solvable:
        qp = qpmod.df_qp(sets, pts[q], h, "full")
        l, u = qpmod.bounds(qp, np.zeros(qp.n))
        l = np.maximum(l, -INF); u = np.minimum(u, INF)
        solver = osqp.OSQP()
        rs = row_scale(qp.A)
        As = (sp.diags(rs) @ qp.A).tocsc()
        solver.setup(sp.triu(qp.P).tocsc(), qp.q, As, np.maximum(l * rs, -INF), np.minimum(u * rs, INF), **st)
        pre = f"df_q{q}_n{h}_"
        tmp = out_dir / f"_gen_{q}_{h}"
        if first:
            solver.codegen(str(tmp), prefix=pre, parameters="matrices", include_codegen_src=True,
                           compile=False, force_rewrite=True)
        else:
            solver.codegen(str(tmp), prefix=pre, parameters="matrices", include_codegen_src=False,
                           extension_name=None, compile=False, force_rewrite=True)
        import shutil
        if first:
            for d in ("src", "inc"):
                if (out_dir / d).exists():
                    shutil.rmtree(out_dir / d)
                shutil.move(str(tmp / d), str(out_dir / d))
            shutil.copy(tmp / "osqp_configure.h", out_dir / "inc" / "public" / "osqp_configure.h")
            first = False
        for ext in ("c", "h"):
            shutil.copy(tmp / f"{pre}workspace.{ext}", out_dir / f"{pre}workspace.{ext}")
        shutil.rmtree(tmp)
        files.append(str(out_dir / f"{pre}workspace.c"))
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m resmpc.codegen.df_osqp")
    ap.add_argument("command", choices=["emit", "osqp"])
    ap.add_argument("--sets", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--manifest", help="osqp: manifest written by emit (default: generated_c's)")
    a = ap.parse_args(argv)
    from resmpc.offline.artifact import load_sets
    sets = load_sets(a.sets)
    if a.command == "emit":
        m = emit(sets, Path(a.out))
        print(f"DF: {len(m['solvable'])} solvable, {len(m['never'])} never feasible -> {a.out}")
    else:
        man = json.loads(Path(a.manifest).read_text())
        files = osqp_generate(sets, Path(a.out), [tuple(x) for x in man["solvable"]])
        (Path(a.out) / "workspaces.txt").write_text("".join(f + "\n" for f in files))
        print(f"OSQP: {len(files)} workspaces -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
