"""Fixed C sources of the generated controller (everything but the data tables).

Kept as text here (not as package data files) so an installed `resmpc` always has
them. `@HEADER@` is replaced by the generated-file banner. The code follows
docs/C_API.md: C99, no malloc/free, no recursion, no VLAs, no stdio, bounded
loops, const tables, every function returns a status and always writes its outputs.
"""
from __future__ import annotations

__all__ = ["API_HEADER", "DATA_HEADER", "CLIP_C", "STEP_C"]

# resmpc.h: @DIMS@ = the dimension macros
API_HEADER = r"""@HEADER@
#ifndef RESMPC_H
#define RESMPC_H

#ifdef __cplusplus
extern "C" {
#endif

/* Dimensions of this controller (state, input, grid points, longest horizon). */
@DIMS@

/* Status codes (docs/C_API.md). */
#define RESMPC_OK              0   /* solved */
#define RESMPC_INFEASIBLE      1   /* the problem has no solution at x0 */
#define RESMPC_FALLBACK        2   /* resmpc_step: no N_t feasible, fallback K_q x0 saturated to U */
#define RESMPC_ERR_NONFINITE   3   /* NaN/Inf in an input */
#define RESMPC_ERR_OUTSIDE_X   4   /* x0 outside the state box X */
#define RESMPC_ERR_BAD_Q       5   /* q out of range or not certified */
#define RESMPC_ERR_BAD_HORIZON 6   /* n_t outside 1..N or not generated */
#define RESMPC_ERR_ITER        7   /* iteration cap reached */
#define RESMPC_ERR_SOLVER      8   /* solver failure (setup, numerical) */
#define RESMPC_ERR_NULL        9   /* NULL pointer argument */

/* Result of one horizon. cost: METHOD.md section 4 cost (0 when not solved). */
typedef struct {
    double u[RESMPC_NU];   /* first input; on any non-OK status the fallback (see below) */
    double cost;
    int status;
    int iterations;        /* solver iterations (0 for the N_t = 1 clip) */
} resmpc_solution;

/* Result of the adaptive step (all horizons 1..RESMPC_N). */
typedef struct {
    double u[RESMPC_NU];   /* input to apply: the least-cost feasible horizon, else the fallback */
    int n_t;               /* chosen horizon, 0 = fallback / error */
    int status;
    int q;
    double cost;           /* cost of the chosen horizon, 0 for the fallback */
    int status_h[RESMPC_N];    /* status of horizon k + 1 */
    double cost_h[RESMPC_N];   /* cost of horizon k + 1 (0 when not solved) */
} resmpc_step_result;

/* One horizon n_t (1..RESMPC_N) at grid point q. Returns out->status.
 * Non-OK: u = K_q x0 saturated to U when q and x0 are usable, else 0 clipped into U.
 * out == NULL: returns RESMPC_ERR_NULL and writes nothing. */
int resmpc_solve(int q, int n_t, const double *x0, resmpc_solution *out);

/* All horizons 1..RESMPC_N, least METHOD cost (costs within 1e-9 (1 + |best|) of the
 * least one: the smaller N_t wins), RESMPC_FALLBACK with K_q x0 saturated to U when
 * none is feasible. Returns out->status. */
int resmpc_step(int q, const double *x0, resmpc_step_result *out);

/* Name of a status code ("RESMPC_OK", ...; "RESMPC_UNKNOWN" otherwise). */
const char *resmpc_status_name(int status);

/* 1 when the disturbance-feedback horizons (N_t >= 2) are compiled in (RESMPC_WITH_DF),
 * else 0: then resmpc_solve returns RESMPC_ERR_BAD_HORIZON for n_t >= 2. */
int resmpc_has_df(void);

#ifdef __cplusplus
}
#endif

#endif /* RESMPC_H */
"""

# resmpc_data.h: @CONSTS@ = data-dependent macros
DATA_HEADER = r"""@HEADER@
#ifndef RESMPC_DATA_H
#define RESMPC_DATA_H

#include "resmpc.h"

@CONSTS@
#define RESMPC_ROW_STRIDE (RESMPC_NX + 5)  /* clip row: H_r, c0, gp_max, gp_min, gn_max, gn_min */
#define RESMPC_OUTSIDE_TOL 1e-9            /* x0 in X up to this (as runtime/reference.py) */
#define RESMPC_COST_TIE_REL 1e-9           /* tie rule of runtime/reference.py */

/* Per grid point q = i_omega * n_y + i_y. Uncertified points: certified = 0, no tables. */
typedef struct {
    int certified;
    int i_omega;
    int i_y;
    double omega;                       /* omega level (upper bound of the cell) */
    double ynorm;                       /* ||y|| level (upper cell edge) */
    double K[RESMPC_NU][RESMPC_NX];     /* fallback / terminal gain, u = K x */
    double QN[RESMPC_NX][RESMPC_NX];    /* terminal weight */
    /* N_t = 1 interval clip (codegen/clip_tables.py) */
    int n_rows;                         /* facets of the terminal set X_N^q */
    int n_a;                            /* dA vertices */
    const double *rows;                 /* n_rows x RESMPC_ROW_STRIDE */
    const unsigned char *gzero;         /* 1: some g_jr == 0 (row needs c_r >= 0); 0 pointer: none */
    const double *Av;                   /* n_a x NX x NX: A + dA_i */
    double kv[RESMPC_NX];               /* unconstrained minimiser v* = kv x0 */
} resmpc_point;

extern const resmpc_point resmpc_points[RESMPC_NQ];
extern const double resmpc_A[RESMPC_NX][RESMPC_NX];
extern const double resmpc_B[RESMPC_NX][RESMPC_NU];
extern const double resmpc_Q[RESMPC_NX][RESMPC_NX];
extern const double resmpc_R[RESMPC_NU][RESMPC_NU];
extern const double resmpc_x_min[RESMPC_NX];
extern const double resmpc_x_max[RESMPC_NX];
extern const double resmpc_u_min[RESMPC_NU];
extern const double resmpc_u_max[RESMPC_NU];
extern const double resmpc_omega_levels[RESMPC_N_OMEGA];
/* for bindings: {NX, NU, NQ, N, N_OMEGA, N_Y}, certified flags, sha256 fingerprint of the sets
 * (codegen/emit.py sets_fingerprint) */
extern const int resmpc_dimensions[6];
extern const unsigned char resmpc_certified[RESMPC_NQ];
extern const char resmpc_sets_fingerprint[65];
extern const double resmpc_ynorm_levels[RESMPC_N_Y];

/* Exact N_t = 1 problem at a certified point for a validated x0 (finite, in X).
 * RESMPC_OK: *v, *cost set; RESMPC_INFEASIBLE: *v = *cost = 0;
 * RESMPC_ERR_BAD_HORIZON when RESMPC_HAVE_CLIP is 0 (more than one input). */
int resmpc_clip_solve(const resmpc_point *p, const double *x0, double *v, double *cost);

#endif /* RESMPC_DATA_H */
"""

CLIP_C = r"""@HEADER@
/* Exact N_t = 1 problem (METHOD.md section 4) for a single input: an interval clip.
 *
 *   min_v  R v^2 + x1' QN x1 + x0' Q x0,   x1 = A x0 + B v,
 *   s.t.   v in U,  H_r ((A + dA_i) x0 + (B + dB_j) v) <= h_r - |H_r| delta  for all i, j, r.
 *
 * Per facet row r: c_r = c0_r - max_i H_r (A + dA_i) x0, then g_jr v <= c_r for every
 * dB vertex j gives v <= c_r / g_jr (g > 0) or v >= c_r / g_jr (g < 0); the extremes of
 * g_jr over j are tabulated, so a row costs nA * NX multiply-adds and at most two
 * divisions. The cost is a strictly convex parabola in v, so the minimiser over the
 * interval [lo, hi] is clip(kv x0, lo, hi). Same arithmetic as offline/qp.py clip_solve. */
#include <math.h>
#include "resmpc_data.h"

int resmpc_clip_solve(const resmpc_point *p, const double *x0, double *v, double *cost)
{
#if RESMPC_HAVE_CLIP
    double y[RESMPC_NA_MAX][RESMPC_NX];
    double x1[RESMPC_NX];
    double lo = resmpc_u_min[0];
    double hi = resmpc_u_max[0];
    double vs = 0.0;
    double acc;
    const double *row = p->rows;
    int i, r, s, t;

    *v = 0.0;
    *cost = 0.0;
    if (p->n_a < 1 || p->n_a > RESMPC_NA_MAX || p->rows == 0 || p->Av == 0) {
        return RESMPC_ERR_SOLVER;
    }
    for (i = 0; i < p->n_a; ++i) {
        const double *M = p->Av + i * (RESMPC_NX * RESMPC_NX);
        for (s = 0; s < RESMPC_NX; ++s) {
            acc = 0.0;
            for (t = 0; t < RESMPC_NX; ++t) {
                acc += M[s * RESMPC_NX + t] * x0[t];
            }
            y[i][s] = acc;
        }
    }
    for (r = 0; r < p->n_rows; ++r, row += RESMPC_ROW_STRIDE) {
        double mx = -HUGE_VAL;
        double c, b;
        const double gp_max = row[RESMPC_NX + 1];
        const double gp_min = row[RESMPC_NX + 2];
        const double gn_max = row[RESMPC_NX + 3];
        const double gn_min = row[RESMPC_NX + 4];
        for (i = 0; i < p->n_a; ++i) {
            acc = 0.0;
            for (s = 0; s < RESMPC_NX; ++s) {
                acc += row[s] * y[i][s];
            }
            if (acc > mx) {
                mx = acc;
            }
        }
        c = row[RESMPC_NX] - mx;
        if (gp_max > 0.0) {                       /* v <= min_j c / g_jr over g_jr > 0 */
            b = c / (c >= 0.0 ? gp_max : gp_min);
            if (b < hi) {
                hi = b;
            }
        }
        if (gn_min < 0.0) {                       /* v >= max_j c / g_jr over g_jr < 0 */
            b = c / (c >= 0.0 ? gn_min : gn_max);
            if (b > lo) {
                lo = b;
            }
        }
        if (p->gzero != 0 && p->gzero[r] != 0 && !(c >= 0.0)) {
            return RESMPC_INFEASIBLE;
        }
        if (!(lo <= hi)) {                        /* lo only grows, hi only shrinks */
            return RESMPC_INFEASIBLE;
        }
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        vs += p->kv[s] * x0[s];
    }
    if (vs < lo) {
        vs = lo;
    }
    if (vs > hi) {
        vs = hi;
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        acc = 0.0;
        for (t = 0; t < RESMPC_NX; ++t) {
            acc += resmpc_A[s][t] * x0[t];
        }
        x1[s] = acc + resmpc_B[s][0] * vs;
    }
    acc = resmpc_R[0][0] * vs * vs;
    for (t = 0; t < RESMPC_NX; ++t) {
        double w1 = 0.0, w0 = 0.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            w1 += x1[s] * p->QN[s][t];
            w0 += x0[s] * resmpc_Q[s][t];
        }
        acc += w1 * x1[t] + w0 * x0[t];
    }
    *v = vs;
    *cost = acc;
    return RESMPC_OK;
#else
    /* more than one input: the N_t = 1 vertex QP is not an interval clip; not generated */
    (void)p;
    (void)x0;
    *v = 0.0;
    *cost = 0.0;
    return RESMPC_ERR_BAD_HORIZON;
#endif
}
"""

STEP_C = r"""@HEADER@
/* Entry points resmpc_solve / resmpc_step (docs/C_API.md).
 *
 * n_t = 1: the exact interval clip (resmpc_clip.c). n_t >= 2: resmpc_df_solve
 * (generated_c/resmpc_df.c, OSQP) when compiled with RESMPC_WITH_DF=1; without it
 * (build option RESMPC_WITH_DF=OFF) those horizons return RESMPC_ERR_BAD_HORIZON and
 * resmpc_step chooses among the N_t = 1 problem only. */
#include <math.h>
#include "resmpc_data.h"

#ifndef RESMPC_WITH_DF
#define RESMPC_WITH_DF 0
#endif
#if RESMPC_WITH_DF
#include "resmpc_df.h"
#endif

static double sat(double v, int a)
{
    if (v < resmpc_u_min[a]) {
        return resmpc_u_min[a];
    }
    if (v > resmpc_u_max[a]) {
        return resmpc_u_max[a];
    }
    return v;
}

static void zero_input(double *u)          /* 0 clipped into U */
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        u[a] = sat(0.0, a);
    }
}

static void fallback(const resmpc_point *p, const double *x0, double *u)   /* K_q x0 saturated to U */
{
    int a, s;
    for (a = 0; a < RESMPC_NU; ++a) {
        double acc = 0.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            acc += p->K[a][s] * x0[s];
        }
        u[a] = isfinite(acc) ? sat(acc, a) : sat(0.0, a);
    }
}

static const resmpc_point *point_of(int q)
{
    if (q < 0 || q >= RESMPC_NQ || !resmpc_points[q].certified) {
        return 0;
    }
    return &resmpc_points[q];
}

/* Validation shared by both entry points; on failure u holds the defined fallback. */
static int check(int q, const double *x0, double *u, const resmpc_point **pp)
{
    const resmpc_point *p = point_of(q);
    int s;
    *pp = p;
    if (x0 == 0) {
        zero_input(u);
        return RESMPC_ERR_NULL;
    }
    if (p == 0) {
        zero_input(u);
        return RESMPC_ERR_BAD_Q;
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        if (!isfinite(x0[s])) {
            zero_input(u);
            return RESMPC_ERR_NONFINITE;
        }
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        if (x0[s] < resmpc_x_min[s] - RESMPC_OUTSIDE_TOL || x0[s] > resmpc_x_max[s] + RESMPC_OUTSIDE_TOL) {
            fallback(p, x0, u);
            return RESMPC_ERR_OUTSIDE_X;
        }
    }
    return RESMPC_OK;
}

/* One horizon at a certified point for a validated x0; u, cost, iterations always written. */
static int solve_checked(const resmpc_point *p, int q, int n_t, const double *x0,
                         double *u, double *cost, int *iterations)
{
    int st;
    *cost = 0.0;
    *iterations = 0;
    if (n_t < 1 || n_t > RESMPC_N) {
        st = RESMPC_ERR_BAD_HORIZON;
    } else if (n_t == 1) {
        double v = 0.0, c = 0.0;
        st = resmpc_clip_solve(p, x0, &v, &c);
#if RESMPC_HAVE_CLIP
        if (st == RESMPC_OK) {
            u[0] = sat(v, 0);                 /* v is in U already; sat() is a no-op */
            *cost = c;
            return RESMPC_OK;
        }
#endif
    } else {
#if RESMPC_WITH_DF
        double u0[RESMPC_NU];
        double c = 0.0;
        int it = 0, a, ok = 1;
        for (a = 0; a < RESMPC_NU; ++a) {
            u0[a] = 0.0;
        }
        st = resmpc_df_solve(q, n_t, x0, u0, &c, &it);
        *iterations = it > 0 ? it : 0;
        if (st == RESMPC_OK) {
            for (a = 0; a < RESMPC_NU; ++a) {
                ok = ok && isfinite(u0[a]);
            }
            if (ok && isfinite(c)) {
                for (a = 0; a < RESMPC_NU; ++a) {
                    u[a] = sat(u0[a], a);     /* first-order solver: clip its tolerance-size excess */
                }
                *cost = c;
                return RESMPC_OK;
            }
            st = RESMPC_ERR_SOLVER;           /* "solved" with non-finite outputs */
        } else if (st != RESMPC_INFEASIBLE && st != RESMPC_ERR_ITER && st != RESMPC_ERR_SOLVER
                   && st != RESMPC_ERR_BAD_HORIZON) {
            st = RESMPC_ERR_SOLVER;           /* unexpected status */
        }
#else
        (void)q;
        st = RESMPC_ERR_BAD_HORIZON;          /* built without the disturbance-feedback solvers */
#endif
    }
    fallback(p, x0, u);
    return st;
}

int resmpc_solve(int q, int n_t, const double *x0, resmpc_solution *out)
{
    const resmpc_point *p;
    int st;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->cost = 0.0;
    out->iterations = 0;
    st = check(q, x0, out->u, &p);
    if (st == RESMPC_OK) {
        st = solve_checked(p, q, n_t, x0, out->u, &out->cost, &out->iterations);
    }
    out->status = st;
    return st;
}

int resmpc_step(int q, const double *x0, resmpc_step_result *out)
{
    const resmpc_point *p;
    double uh[RESMPC_N][RESMPC_NU];
    double best = 0.0;
    int st, k, a, it, found = 0;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->n_t = 0;
    out->q = q;
    out->cost = 0.0;
    st = check(q, x0, out->u, &p);
    for (k = 0; k < RESMPC_N; ++k) {
        out->status_h[k] = st;
        out->cost_h[k] = 0.0;
    }
    if (st != RESMPC_OK) {
        out->status = st;
        return st;
    }
    for (k = 0; k < RESMPC_N; ++k) {
        out->status_h[k] = solve_checked(p, q, k + 1, x0, uh[k], &out->cost_h[k], &it);
        if (out->status_h[k] == RESMPC_OK && (!found || out->cost_h[k] < best)) {
            best = out->cost_h[k];
            found = 1;
        }
    }
    if (!found) {
        fallback(p, x0, out->u);
        out->status = RESMPC_FALLBACK;
        return RESMPC_FALLBACK;
    }
    for (k = 0; k < RESMPC_N; ++k) {          /* ties (within 1e-9 relative) -> the smaller N_t */
        if (out->status_h[k] == RESMPC_OK
            && out->cost_h[k] <= best + RESMPC_COST_TIE_REL * (1.0 + (best < 0.0 ? -best : best))) {
            break;
        }
    }
    for (a = 0; a < RESMPC_NU; ++a) {
        out->u[a] = uh[k][a];
    }
    out->n_t = k + 1;
    out->cost = out->cost_h[k];
    out->status = RESMPC_OK;
    return RESMPC_OK;
}

const char *resmpc_status_name(int status)
{
    switch (status) {
    case RESMPC_OK: return "RESMPC_OK";
    case RESMPC_INFEASIBLE: return "RESMPC_INFEASIBLE";
    case RESMPC_FALLBACK: return "RESMPC_FALLBACK";
    case RESMPC_ERR_NONFINITE: return "RESMPC_ERR_NONFINITE";
    case RESMPC_ERR_OUTSIDE_X: return "RESMPC_ERR_OUTSIDE_X";
    case RESMPC_ERR_BAD_Q: return "RESMPC_ERR_BAD_Q";
    case RESMPC_ERR_BAD_HORIZON: return "RESMPC_ERR_BAD_HORIZON";
    case RESMPC_ERR_ITER: return "RESMPC_ERR_ITER";
    case RESMPC_ERR_SOLVER: return "RESMPC_ERR_SOLVER";
    case RESMPC_ERR_NULL: return "RESMPC_ERR_NULL";
    default: return "RESMPC_UNKNOWN";
    }
}

int resmpc_has_df(void)
{
    return RESMPC_WITH_DF ? 1 : 0;
}
"""
