"""Fixed C sources of the generated controller (everything but the data tables).

Kept as text here (not as package data files) so an installed `resmpc` always has
them. `@HEADER@` is replaced by the generated-file banner. The code follows
docs/C_API.md: C99, no malloc/free, no recursion, no VLAs, no stdio, bounded
loops, const tables, every function returns a status and always writes its outputs.
"""
from __future__ import annotations

__all__ = ["API_HEADER", "DATA_HEADER", "CLIP_C", "STEP_C", "CONTROL_C"]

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
#define RESMPC_ERR_ARG        10   /* bad argument: resmpc_control n_sub outside 0..RESMPC_SUBSTEPS (or y_sub
                                    * NULL); resmpc_*_with an unknown feedback kind */
#define RESMPC_ERR_STATE      11   /* resmpc_control: the controller state was invalid (corrupted or never
                                    * initialised); it was re-initialised at y and this step computed */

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

/* Which problem solves the horizons N_t >= 2 (METHOD.md section 4):
 * RESMPC_FEEDBACK_FULL  = disturbance feedback (the paper; OSQP, built with RESMPC_WITH_DF),
 * RESMPC_FEEDBACK_FIXED = feedback fixed from K_q (NOT IN THE PAPER; DAQP, RESMPC_WITH_FF),
 * RESMPC_FEEDBACK_DEFAULT = FULL when compiled in, else FIXED when compiled in, else N_t = 1 only
 * (what resmpc_solve, resmpc_step and resmpc_control use). A kind that is not compiled in gives
 * RESMPC_ERR_BAD_HORIZON for n_t >= 2; an unknown kind RESMPC_ERR_ARG. */
#define RESMPC_FEEDBACK_DEFAULT 0
#define RESMPC_FEEDBACK_FULL    1
#define RESMPC_FEEDBACK_FIXED   2
int resmpc_solve_with(int feedback, int q, int n_t, const double *x0, resmpc_solution *out);
int resmpc_step_with(int feedback, int q, const double *x0, resmpc_step_result *out);
/* RESMPC_FEEDBACK_FULL / _FIXED: what RESMPC_FEEDBACK_DEFAULT resolves to; 0: N_t = 1 only */
int resmpc_default_feedback(void);

/* K_q x0 saturated to U (the defined fallback input), written to u. Non-finite x0 entries count as 0.
 * Returns RESMPC_OK, RESMPC_ERR_NULL or RESMPC_ERR_BAD_Q (then u = 0 clipped into U). */
int resmpc_fallback_input(int q, const double *x0, double *u);

/* ---------------------------------------------------------------- online step (Algorithm 2)
 * Kalman-filter residual detector on the sub-step model with the commanded input (METHOD.md
 * section 5), omega_hat = moving average of its alarms, grid point selection, resmpc_step.
 * The caller owns the state (no globals): several controllers can run side by side. */

/* selection / detector flags of resmpc_control_result.flags */
#define RESMPC_SEL_OMEGA_ABOVE  1   /* omega above the largest certified omega_q of the ||y|| level */
#define RESMPC_SEL_YNORM_ABOVE  2   /* ||y|| above the largest level (or y not finite) */
#define RESMPC_SEL_NO_POINT     4   /* no certified point at the level: fallback of the most robust point */
#define RESMPC_DET_NONFINITE    8   /* a sub-step measurement was NaN/Inf or |y_i| > 1e12: update skipped, no alarm */
#define RESMPC_DET_RESET       16   /* the state was invalid: re-initialised at y (status RESMPC_ERR_STATE) */
#define RESMPC_DET_NUMERIC     32   /* S not positive definite or the estimate overflowed: re-initialised at y */
#define RESMPC_DET_FIRST       64   /* first step after init: the filter started at y, omega_hat = 0 */
#define RESMPC_DET_FROZEN     128   /* the period's sub-step measurements are bit-identical (frozen sensor) */
#define RESMPC_DET_NO_DATA    256   /* no sub-step measurements after the first step: omega_hat not updated */

/* Caller-owned controller state. Initialise with resmpc_controller_init; treat as opaque. */
typedef struct {
    unsigned int magic;                   /* RESMPC_CONTROLLER_MAGIC once initialised */
    int started;                          /* 0 until the first measurement */
    int n_flags;                          /* valid entries of alarm (<= RESMPC_DET_WINDOW) */
    int head;                             /* next write position in alarm */
    double x[RESMPC_NX];                  /* filter estimate x^{t|t} */
    double P[RESMPC_NX][RESMPC_NX];       /* its covariance */
    double u_prev[RESMPC_NU];             /* input commanded at the previous step */
    unsigned char alarm[RESMPC_DET_WINDOW];   /* ring buffer of the last alarms (0/1) */
} resmpc_controller;
#define RESMPC_CONTROLLER_MAGIC 0x524D5043u

/* Result of resmpc_control. */
typedef struct {
    double u[RESMPC_NU];          /* input to apply: always finite and in U */
    int status;                   /* step.status, or RESMPC_ERR_NULL / _ARG / _STATE */
    int n_t;                      /* chosen horizon, 0 = fallback / error */
    int q;                        /* grid point used */
    int flags;                    /* RESMPC_SEL_* | RESMPC_DET_* */
    double cost;                  /* cost of the chosen horizon, 0 for the fallback */
    double omega_hat;             /* moving average of the alarms after this step's sub-steps */
    double omega;                 /* omega_hat + margin: the value the selection used */
    double ynorm;                 /* ||y||_2 (infinity when y is not finite) */
    int n_sub;                    /* sub-steps processed by the detector in this call */
    double statistic[RESMPC_SUBSTEPS];      /* r' S^-1 r per processed sub-step */
    unsigned char alarm[RESMPC_SUBSTEPS];   /* statistic > threshold */
    double residual[RESMPC_SUBSTEPS][RESMPC_NX];   /* r = y - x^{t|t-1} (0 when skipped) */
    resmpc_step_result step;      /* resmpc_step at q (status_h, cost_h per horizon) */
} resmpc_control_result;

/* Reset the state: the next resmpc_control starts the filter at its measurement. */
int resmpc_controller_init(resmpc_controller *ctrl);

/* One control period: y = measurement now (x0 of the MPC), y_sub = the n_sub sub-step
 * measurements of the period that just ended (row-major n_sub x RESMPC_NX; the last row is
 * normally y), fed to the filter with the input commanded at the previous step. Then
 * q = resmpc_select(omega_hat + margin, ||y||) and resmpc_step(q, y). Returns out->status;
 * out->u is always written (finite, in U) unless out is NULL. */
int resmpc_control(resmpc_controller *ctrl, const double *y, const double *y_sub, int n_sub,
                   resmpc_control_result *out);

/* Grid point for (omega, ||y||) (METHOD.md section 5): the ||y|| level = the smallest level >= ynorm
 * (else the largest: RESMPC_SEL_YNORM_ABOVE), then the certified point of that level with the
 * smallest omega_q >= omega (else the largest: RESMPC_SEL_OMEGA_ABOVE). No certified point at the
 * level: *q = the most robust certified point (highest level, largest omega), RESMPC_SEL_NO_POINT
 * and RESMPC_FALLBACK returned; else RESMPC_OK. */
int resmpc_select(double omega, double ynorm, int *q, int *flags);

/* Name of a status code ("RESMPC_OK", ...; "RESMPC_UNKNOWN" otherwise). */
const char *resmpc_status_name(int status);

/* 1 when the disturbance-feedback horizons (N_t >= 2) are compiled in (RESMPC_WITH_DF), else 0. */
int resmpc_has_df(void);
/* 1 when the fixed-feedback horizons (N_t >= 2, DAQP) are compiled in (RESMPC_WITH_FF), else 0. */
int resmpc_has_ff(void);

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
/* for bindings: {NX, NU, NQ, N, N_OMEGA, N_Y, SUBSTEPS, DET_WINDOW}, certified flags, sha256 fingerprint of the sets
 * (codegen/emit.py sets_fingerprint) */
extern const int resmpc_dimensions[8];
extern const unsigned char resmpc_certified[RESMPC_NQ];
extern const char resmpc_sets_fingerprint[65];
extern const double resmpc_ynorm_levels[RESMPC_N_Y];
/* detector (METHOD.md section 5): sub-step model, filter covariances, threshold, omega margin */
extern const double resmpc_det_As[RESMPC_NX][RESMPC_NX];
extern const double resmpc_det_Bs[RESMPC_NX][RESMPC_NU];
extern const double resmpc_det_Qf[RESMPC_NX][RESMPC_NX];
extern const double resmpc_det_Rf[RESMPC_NX][RESMPC_NX];
extern const double resmpc_det_P0[RESMPC_NX][RESMPC_NX];
extern const double resmpc_det_threshold;
extern const double resmpc_det_margin;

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
 * (generated_c/resmpc_df.c, OSQP, disturbance feedback) when compiled with RESMPC_WITH_DF=1,
 * resmpc_ff_solve (generated_c/resmpc_ff.c, DAQP, fixed feedback) with RESMPC_WITH_FF=1; a kind
 * that is not compiled in returns RESMPC_ERR_BAD_HORIZON for those horizons, and resmpc_step then
 * chooses among what is there (N_t = 1 only when neither is built). */
#include <math.h>
#include "resmpc_data.h"

#ifndef RESMPC_WITH_DF
#define RESMPC_WITH_DF 0
#endif
#if RESMPC_WITH_DF
#include "resmpc_df.h"
#endif
#ifndef RESMPC_WITH_FF
#define RESMPC_WITH_FF 0
#endif
#if RESMPC_WITH_FF
#include "resmpc_ff.h"
#endif

/* RESMPC_FEEDBACK_DEFAULT resolved at build time */
#if RESMPC_WITH_DF
#define DEFAULT_FEEDBACK RESMPC_FEEDBACK_FULL
#elif RESMPC_WITH_FF
#define DEFAULT_FEEDBACK RESMPC_FEEDBACK_FIXED
#else
#define DEFAULT_FEEDBACK 0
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
static int solve_checked(const resmpc_point *p, int q, int n_t, int feedback, const double *x0,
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
        double u0[RESMPC_NU];
        double c = 0.0;
        int it = 0, a, ok = 1;
        for (a = 0; a < RESMPC_NU; ++a) {
            u0[a] = 0.0;
        }
        st = RESMPC_ERR_BAD_HORIZON;          /* the requested kind is not compiled in */
#if RESMPC_WITH_DF
        if (feedback == RESMPC_FEEDBACK_FULL) {
            st = resmpc_df_solve(q, n_t, x0, u0, &c, &it);
        }
#endif
#if RESMPC_WITH_FF
        if (feedback == RESMPC_FEEDBACK_FIXED) {
            st = resmpc_ff_solve(q, n_t, x0, u0, &c, &it);
        }
#endif
        (void)q;
        (void)feedback;
        *iterations = it > 0 ? it : 0;
        if (st == RESMPC_OK) {
            for (a = 0; a < RESMPC_NU; ++a) {
                ok = ok && isfinite(u0[a]);
            }
            if (ok && isfinite(c)) {
                for (a = 0; a < RESMPC_NU; ++a) {
                    u[a] = sat(u0[a], a);     /* clip a solver's tolerance-size excess */
                }
                *cost = c;
                return RESMPC_OK;
            }
            st = RESMPC_ERR_SOLVER;           /* "solved" with non-finite outputs */
        } else if (st != RESMPC_INFEASIBLE && st != RESMPC_ERR_ITER && st != RESMPC_ERR_SOLVER
                   && st != RESMPC_ERR_BAD_HORIZON) {
            st = RESMPC_ERR_SOLVER;           /* unexpected status */
        }
    }
    fallback(p, x0, u);
    return st;
}

static int resolve_feedback(int feedback)   /* -1: unknown kind */
{
    if (feedback == RESMPC_FEEDBACK_DEFAULT) {
        return DEFAULT_FEEDBACK;
    }
    return (feedback == RESMPC_FEEDBACK_FULL || feedback == RESMPC_FEEDBACK_FIXED) ? feedback : -1;
}

int resmpc_solve(int q, int n_t, const double *x0, resmpc_solution *out)
{
    return resmpc_solve_with(RESMPC_FEEDBACK_DEFAULT, q, n_t, x0, out);
}

int resmpc_step(int q, const double *x0, resmpc_step_result *out)
{
    return resmpc_step_with(RESMPC_FEEDBACK_DEFAULT, q, x0, out);
}

int resmpc_solve_with(int feedback, int q, int n_t, const double *x0, resmpc_solution *out)
{
    const resmpc_point *p;
    int st, fb = resolve_feedback(feedback);
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->cost = 0.0;
    out->iterations = 0;
    st = check(q, x0, out->u, &p);
    if (st == RESMPC_OK && fb < 0) {
        fallback(p, x0, out->u);
        st = RESMPC_ERR_ARG;
    }
    if (st == RESMPC_OK) {
        st = solve_checked(p, q, n_t, fb, x0, out->u, &out->cost, &out->iterations);
    }
    out->status = st;
    return st;
}

int resmpc_step_with(int feedback, int q, const double *x0, resmpc_step_result *out)
{
    const resmpc_point *p;
    double uh[RESMPC_N][RESMPC_NU];
    double best = 0.0;
    int st, k, a, it, found = 0, fb = resolve_feedback(feedback);
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->n_t = 0;
    out->q = q;
    out->cost = 0.0;
    st = check(q, x0, out->u, &p);
    if (st == RESMPC_OK && fb < 0) {
        fallback(p, x0, out->u);
        st = RESMPC_ERR_ARG;
    }
    for (k = 0; k < RESMPC_N; ++k) {
        out->status_h[k] = st;
        out->cost_h[k] = 0.0;
    }
    if (st != RESMPC_OK) {
        out->status = st;
        return st;
    }
    for (k = 0; k < RESMPC_N; ++k) {
        out->status_h[k] = solve_checked(p, q, k + 1, fb, x0, uh[k], &out->cost_h[k], &it);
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
    case RESMPC_ERR_ARG: return "RESMPC_ERR_ARG";
    case RESMPC_ERR_STATE: return "RESMPC_ERR_STATE";
    default: return "RESMPC_UNKNOWN";
    }
}

int resmpc_has_df(void)
{
    return RESMPC_WITH_DF ? 1 : 0;
}

int resmpc_has_ff(void)
{
    return RESMPC_WITH_FF ? 1 : 0;
}

int resmpc_default_feedback(void)
{
    return DEFAULT_FEEDBACK;
}

int resmpc_fallback_input(int q, const double *x0, double *u)
{
    const resmpc_point *p = point_of(q);
    double x[RESMPC_NX];
    int s;
    if (u == 0) {
        return RESMPC_ERR_NULL;
    }
    if (x0 == 0 || p == 0) {
        zero_input(u);
        return x0 == 0 ? RESMPC_ERR_NULL : RESMPC_ERR_BAD_Q;
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        x[s] = isfinite(x0[s]) ? x0[s] : 0.0;
    }
    fallback(p, x, u);
    return RESMPC_OK;
}
"""

CONTROL_C = r"""@HEADER@
/* resmpc_control: the whole online step of Algorithm 2 (METHOD.md section 5) on caller-owned state.
 *
 * Per call: validate the state (re-initialise at y when invalid); on the first call start the
 * Kalman filter at y (omega_hat = 0); later calls run the filter over the period's sub-step
 * measurements with the input commanded at the previous step and push one alarm per sub-step
 * (r' S^-1 r > T) into a moving window; omega = mean(alarms) + margin; q = resmpc_select(omega, ||y||);
 * resmpc_step(q, y). The filter is filterpy's KalmanFilter with H = I (runtime/detector.py):
 *   predict  x = As x + Bs u,  P = As P As' + Qf
 *   update   r = y - x,  S = P + Rf,  K = P S^-1,  x = x + K r,
 *            P = (I - K) P (I - K)' + K Rf K'   (Joseph form, as filterpy)
 * S^-1 comes from a Cholesky factorisation (S is symmetric positive definite when the state is valid;
 * otherwise the filter is re-initialised and RESMPC_DET_NUMERIC reported). */
#include <math.h>
#include "resmpc_data.h"

#define NX RESMPC_NX
#define NU RESMPC_NU

static int finite_vec(const double *v, int k)
{
    int i;
    for (i = 0; i < k; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* A usable sub-step measurement: finite and not absurdly large (|y_i| <= RESMPC_DET_MAX_ABS, far outside
 * any state box: such a value is a sensor fault, and feeding it would overflow the filter). */
#define RESMPC_DET_MAX_ABS 1e12
static int plausible(const double *y)
{
    int i;
    for (i = 0; i < NX; ++i) {
        if (!isfinite(y[i]) || fabs(y[i]) > RESMPC_DET_MAX_ABS) {
            return 0;
        }
    }
    return 1;
}

static double zero_in_U(int a)                 /* the input 0 clipped into U */
{
    return resmpc_u_min[a] > 0.0 ? resmpc_u_min[a] : (resmpc_u_max[a] < 0.0 ? resmpc_u_max[a] : 0.0);
}

/* Reset the filter: x = y (non-finite entries as 0; y NULL: x = 0), P = P0, no alarms, previous input
 * 0 clipped into U; started = 1 when y is given (the filter runs from it), else 0 (init). */
static void start_filter(resmpc_controller *c, const double *y)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        c->x[i] = (y != 0 && isfinite(y[i])) ? y[i] : 0.0;
        for (j = 0; j < NX; ++j) {
            c->P[i][j] = resmpc_det_P0[i][j];
        }
    }
    for (i = 0; i < NU; ++i) {
        c->u_prev[i] = zero_in_U(i);
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        c->alarm[i] = 0;
    }
    c->n_flags = 0;
    c->head = 0;
    c->started = y != 0 ? 1 : 0;
    c->magic = RESMPC_CONTROLLER_MAGIC;
}

static int cholesky(double S[NX][NX], double L[NX][NX]);

static int pd_check(const double *P)      /* P: NX x NX row-major */
{
    double S[NX][NX], L[NX][NX];
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            S[i][j] = (i == j) ? P[i * NX + i] : 0.5 * P[i * NX + j] + 0.5 * P[j * NX + i];   /* no overflow */
        }
    }
    return cholesky(S, L);
}

/* 1 when every field is in its domain (a corrupted or uninitialised struct gives 0):
 * magic, counters, alarm bytes, finite x, P symmetric positive definite, u_prev in U. */
static int state_valid(const resmpc_controller *c)
{
    int i;
    if (c->magic != RESMPC_CONTROLLER_MAGIC || (c->started != 0 && c->started != 1)
        || c->n_flags < 0 || c->n_flags > RESMPC_DET_WINDOW || c->head < 0 || c->head >= RESMPC_DET_WINDOW) {
        return 0;
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        if (c->alarm[i] > 1) {
            return 0;
        }
    }
    if (!finite_vec(c->x, NX) || !finite_vec(&c->P[0][0], NX * NX) || !finite_vec(c->u_prev, NU)) {
        return 0;
    }
    for (i = 0; i < NX; ++i) {
        int j;
        if (!(c->P[i][i] > 0.0)) {
            return 0;
        }
        for (j = 0; j < i; ++j) {           /* symmetric up to rounding */
            double d = c->P[i][j] - c->P[j][i];
            if (fabs(d) > 1e-9 * sqrt(c->P[i][i] * c->P[j][j]) + 1e-300) {
                return 0;
            }
        }
    }
    if (!pd_check(&c->P[0][0])) {           /* positive definite (Cholesky succeeds) */
        return 0;
    }
    for (i = 0; i < NU; ++i) {
        if (c->u_prev[i] < resmpc_u_min[i] || c->u_prev[i] > resmpc_u_max[i]) {
            return 0;
        }
    }
    return 1;
}

/* In-place Cholesky S = L L' (lower triangle of L); 0 when S is not positive definite. */
static int cholesky(double S[NX][NX], double L[NX][NX])
{
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            L[i][j] = 0.0;
        }
    }
    for (j = 0; j < NX; ++j) {
        double d = S[j][j];
        for (k = 0; k < j; ++k) {
            d -= L[j][k] * L[j][k];
        }
        if (!(d > 0.0) || !isfinite(d)) {
            return 0;
        }
        L[j][j] = sqrt(d);
        for (i = j + 1; i < NX; ++i) {
            double v = S[i][j];
            for (k = 0; k < j; ++k) {
                v -= L[i][k] * L[j][k];
            }
            L[i][j] = v / L[j][j];
        }
    }
    return 1;
}

/* inv(S) from its Cholesky factor: column by column, L z = e_c, L' w = z. */
static void chol_inverse(double L[NX][NX], double Si[NX][NX])
{
    int c, i, k;
    for (c = 0; c < NX; ++c) {
        double z[NX];
        for (i = 0; i < NX; ++i) {
            double v = (i == c) ? 1.0 : 0.0;
            for (k = 0; k < i; ++k) {
                v -= L[i][k] * z[k];
            }
            z[i] = v / L[i][i];
        }
        for (i = NX - 1; i >= 0; --i) {
            double v = z[i];
            for (k = i + 1; k < NX; ++k) {
                v -= L[k][i] * Si[k][c];
            }
            Si[i][c] = v / L[i][i];
        }
    }
}

/* After an update: P := (P + P')/2 (rounding), then 1 when x is finite and P positive definite;
 * 0 (overflow, or definiteness lost to rounding on an ill-conditioned P): the caller re-initialises. */
static int settle(resmpc_controller *c)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < i; ++j) {
            double v = 0.5 * c->P[i][j] + 0.5 * c->P[j][i];
            c->P[i][j] = v;
            c->P[j][i] = v;
        }
    }
    return finite_vec(c->x, NX) && finite_vec(&c->P[0][0], NX * NX) && pd_check(&c->P[0][0]);
}

/* One sub-step. Returns 0, RESMPC_DET_NONFINITE (y not finite: predict only, no alarm) or
 * RESMPC_DET_NUMERIC (S or the updated P not positive definite, or an overflow; the caller resets). */
static int filter_substep(resmpc_controller *c, const double *y, double *stat, unsigned char *alarm,
                          double *res)
{
    double xp[NX], Pp[NX][NX], T1[NX][NX], S[NX][NX], L[NX][NX], Si[NX][NX], K[NX][NX], IK[NX][NX];
    double r[NX];
    int i, j, k;
    *stat = 0.0;
    *alarm = 0;
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += resmpc_det_As[i][k] * c->x[k];
        }
        for (k = 0; k < NU; ++k) {
            v += resmpc_det_Bs[i][k] * c->u_prev[k];
        }
        xp[i] = v;
    }
    for (i = 0; i < NX; ++i) {                 /* T1 = As P */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += resmpc_det_As[i][k] * c->P[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* Pp = T1 As' + Qf */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * resmpc_det_As[j][k];
            }
            Pp[i][j] = v + resmpc_det_Qf[i][j];
        }
    }
    for (i = 0; i < NX; ++i) {
        res[i] = 0.0;
    }
    if (!plausible(y)) {
        for (i = 0; i < NX; ++i) {
            c->x[i] = xp[i];
            for (j = 0; j < NX; ++j) {
                c->P[i][j] = Pp[i][j];
            }
        }
        return settle(c) ? RESMPC_DET_NONFINITE : RESMPC_DET_NUMERIC;
    }
    for (i = 0; i < NX; ++i) {
        r[i] = y[i] - xp[i];
        for (j = 0; j < NX; ++j) {
            S[i][j] = Pp[i][j] + resmpc_det_Rf[i][j];
        }
    }
    if (!cholesky(S, L)) {
        return RESMPC_DET_NUMERIC;
    }
    chol_inverse(L, Si);
    for (i = 0; i < NX; ++i) {                 /* K = Pp Si, statistic r' Si r */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += Pp[i][k] * Si[k][j];
            }
            K[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += Si[i][k] * r[k];
        }
        *stat += r[i] * v;
    }
    if (!isfinite(*stat)) {
        return RESMPC_DET_NUMERIC;
    }
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
    for (i = 0; i < NX; ++i) {
        double v = xp[i];
        for (k = 0; k < NX; ++k) {
            v += K[i][k] * r[k];
        }
        c->x[i] = v;
        res[i] = r[i];
        for (j = 0; j < NX; ++j) {
            IK[i][j] = (i == j ? 1.0 : 0.0) - K[i][j];
        }
    }
    for (i = 0; i < NX; ++i) {                 /* T1 = IK Pp */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += IK[i][k] * Pp[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* S := K Rf (reuse) */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += K[i][k] * resmpc_det_Rf[k][j];
            }
            S[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* P = T1 IK' + (K Rf) K' */
        for (j = 0; j < NX; ++j) {
            double v = 0.0, w = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * IK[j][k];
                w += S[i][k] * K[j][k];
            }
            c->P[i][j] = v + w;
        }
    }
    return settle(c) ? 0 : RESMPC_DET_NUMERIC;
}

static void push_alarm(resmpc_controller *c, unsigned char a)
{
    c->alarm[c->head] = a;
    c->head = (c->head + 1) % RESMPC_DET_WINDOW;
    if (c->n_flags < RESMPC_DET_WINDOW) {
        ++c->n_flags;
    }
}

static double omega_hat(const resmpc_controller *c)
{
    int i, s = 0;
    if (c->n_flags == 0) {
        return 0.0;
    }
    for (i = 0; i < c->n_flags; ++i) {       /* the n_flags most recent entries */
        int j = (c->head - 1 - i + 2 * RESMPC_DET_WINDOW) % RESMPC_DET_WINDOW;
        s += c->alarm[j];
    }
    return (double)s / (double)c->n_flags;
}

int resmpc_select(double omega, double ynorm, int *q, int *flags)
{
    int iy = RESMPC_N_Y - 1, io, f = 0, found = -1, last = -1, k;
    if (q == 0 || flags == 0) {
        return RESMPC_ERR_NULL;
    }
    if (isnan(omega)) {
        omega = INFINITY;                        /* unknown intensity: the most robust point */
    }
    for (k = 0; k < RESMPC_N_Y; ++k) {
        if (resmpc_ynorm_levels[k] >= ynorm) {
            iy = k;
            break;
        }
    }
    if (k == RESMPC_N_Y) {
        f |= RESMPC_SEL_YNORM_ABOVE;
    }
    for (io = 0; io < RESMPC_N_OMEGA; ++io) {
        const resmpc_point *p = &resmpc_points[io * RESMPC_N_Y + iy];
        if (!p->certified) {
            continue;
        }
        last = io * RESMPC_N_Y + iy;
        if (found < 0 && p->omega >= omega) {
            found = last;
        }
    }
    if (last < 0) {                            /* no certified point at this level */
        int best = -1;
        for (k = 0; k < RESMPC_NQ; ++k) {
            const resmpc_point *p = &resmpc_points[k];
            if (p->certified && (best < 0 || p->i_y > resmpc_points[best].i_y
                                 || (p->i_y == resmpc_points[best].i_y && p->omega > resmpc_points[best].omega))) {
                best = k;
            }
        }
        *q = best;
        *flags = f | RESMPC_SEL_NO_POINT;
        return RESMPC_FALLBACK;
    }
    if (found < 0) {
        found = last;
        f |= RESMPC_SEL_OMEGA_ABOVE;
    }
    *q = found;
    *flags = f;
    return RESMPC_OK;
}

int resmpc_controller_init(resmpc_controller *ctrl)
{
    if (ctrl == 0) {
        return RESMPC_ERR_NULL;
    }
    start_filter(ctrl, 0);
    return RESMPC_OK;
}

static void clear_result(resmpc_control_result *out)
{
    int i, k;
    for (i = 0; i < NU; ++i) {
        out->u[i] = zero_in_U(i);
        out->step.u[i] = out->u[i];
    }
    out->status = RESMPC_OK;
    out->n_t = 0;
    out->q = -1;
    out->flags = 0;
    out->cost = 0.0;
    out->omega_hat = 0.0;
    out->omega = 0.0;
    out->ynorm = 0.0;
    out->n_sub = 0;
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {
        out->statistic[k] = 0.0;
        out->alarm[k] = 0;
        for (i = 0; i < NX; ++i) {
            out->residual[k][i] = 0.0;
        }
    }
    out->step.n_t = 0;
    out->step.status = RESMPC_OK;
    out->step.q = -1;
    out->step.cost = 0.0;
    for (k = 0; k < RESMPC_N; ++k) {
        out->step.status_h[k] = RESMPC_OK;
        out->step.cost_h[k] = 0.0;
    }
}

int resmpc_control(resmpc_controller *ctrl, const double *y, const double *y_sub, int n_sub,
                   resmpc_control_result *out)
{
    int reset = 0, st, i, k, sel_flags = 0, q = -1;
    double ss = 0.0;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    clear_result(out);
    if (ctrl == 0 || y == 0) {
        out->status = RESMPC_ERR_NULL;
        return RESMPC_ERR_NULL;
    }
    if (n_sub < 0 || n_sub > RESMPC_SUBSTEPS || (n_sub > 0 && y_sub == 0)) {
        out->status = RESMPC_ERR_ARG;            /* state untouched; u = 0 clipped into U */
        return RESMPC_ERR_ARG;
    }
    if (!state_valid(ctrl)) {
        reset = 1;
        out->flags |= RESMPC_DET_RESET;
        ctrl->started = 0;
    }
    if (!ctrl->started) {
        start_filter(ctrl, y);
        out->flags |= RESMPC_DET_FIRST;
    } else {
        if (n_sub == 0) {
            out->flags |= RESMPC_DET_NO_DATA;
        } else if (n_sub >= 2) {
            int same = 1;
            for (k = 1; k < n_sub && same; ++k) {
                for (i = 0; i < NX; ++i) {
                    same = same && (y_sub[k * NX + i] == y_sub[i]);
                }
            }
            if (same) {
                out->flags |= RESMPC_DET_FROZEN;
            }
        }
        for (k = 0; k < n_sub; ++k) {
            int f = filter_substep(ctrl, &y_sub[k * NX], &out->statistic[k], &out->alarm[k], out->residual[k]);
            if (f == RESMPC_DET_NUMERIC) {
                out->flags |= RESMPC_DET_NUMERIC;
                out->statistic[k] = 0.0;
                out->alarm[k] = 0;
                for (i = 0; i < NX; ++i) {
                    out->residual[k][i] = 0.0;       /* not processed: as the other unused rows */
                }
                start_filter(ctrl, y);
                break;
            }
            out->flags |= f;
            push_alarm(ctrl, out->alarm[k]);
            out->n_sub = k + 1;
        }
    }
    out->omega_hat = omega_hat(ctrl);
    out->omega = out->omega_hat + resmpc_det_margin;
    if (finite_vec(y, NX)) {
        for (i = 0; i < NX; ++i) {
            ss += y[i] * y[i];
        }
        out->ynorm = sqrt(ss);
    } else {
        out->ynorm = INFINITY;
    }
    st = resmpc_select(out->omega, out->ynorm, &q, &sel_flags);
    out->flags |= sel_flags;
    out->q = q;
    if (st == RESMPC_FALLBACK) {                 /* no certified point at this ||y|| level */
        (void)resmpc_fallback_input(q, y, out->u);
        out->step.q = q;
        out->step.status = RESMPC_FALLBACK;
        for (i = 0; i < NU; ++i) {
            out->step.u[i] = out->u[i];
        }
    } else {
        st = resmpc_step(q, y, &out->step);
        for (i = 0; i < NU; ++i) {
            out->u[i] = out->step.u[i];
        }
        out->n_t = out->step.n_t;
        out->cost = out->step.cost;
    }
    for (i = 0; i < NU; ++i) {
        ctrl->u_prev[i] = out->u[i];
    }
    out->status = reset ? RESMPC_ERR_STATE : st;
    return out->status;
}
"""
