/* resmpc_clip.c -- fixed source (codegen/c/), compiled against the generated resmpc_config.h. */
/* Exact N_t = 1 problem (docs/FORMULATION.md section 4) for a single input: an interval clip.
 *
 *   min_v  R v^2 + x1' QN x1 + x0' Q x0,   x1 = A x0 + B v,
 *   s.t.   v in U,  H_r ((A + dA_i) x0 + (B + dB_j) v) <= h_r - |H_r| delta  for all i, j, r.
 *
 * Per facet row r: c_r = c0_r - max_i H_r (A + dA_i) x0, then g_jr v <= c_r for every
 * dB vertex j gives v <= c_r / g_jr (g > 0) or v >= c_r / g_jr (g < 0); the extremes of
 * g_jr over j are tabulated, so a row costs nA * NX multiply-adds and at most two
 * divisions. The cost is a strictly convex parabola in v, so the minimiser over the
 * interval [lo, hi] is clip(kv x0, lo, hi). Same arithmetic as offline/qp.py clip_solve. */
#include <tgmath.h>   /* type-generic: sqrt, fabs in resmpc_real (no promotion in the float build) */
#include <stddef.h>
#include "resmpc_data.h"

#if RESMPC_HAVE_CLIP
/* The interval [*lo, *hi] of the feasible v at x0 (starting from U): y_i = (A + dA_i) x0 per vertex, then per facet
 * row c_r = c0_r - max_i H_r y_i and the bounds c_r / g_jr. Returns RESMPC_OK, or RESMPC_INFEASIBLE as soon as a
 * row with some g_jr == 0 needs c_r >= 0 or the interval is empty. */
static int clip_interval(const resmpc_point *p, const resmpc_real *x0, resmpc_real *lo, resmpc_real *hi)
{
    resmpc_real y[RESMPC_NA_MAX][RESMPC_NX];
#ifdef RESMPC_SINGLE_PRECISION
    resmpc_real ya[RESMPC_NA_MAX][RESMPC_NX];   /* |M| |x0|: magnitude of y's products (its rounding bound) */
#endif
    resmpc_real acc;
    const resmpc_real *row = p->rows;
    int i, r, s, t;
    for (i = 0; i < p->n_a; ++i) {
        const resmpc_real *M = p->Av + (i * (RESMPC_NX * RESMPC_NX));
        for (s = 0; s < RESMPC_NX; ++s) {
            acc = 0.0;
            for (t = 0; t < RESMPC_NX; ++t) {
                acc += M[(s * RESMPC_NX) + t] * x0[t];
            }
            y[i][s] = acc;
#ifdef RESMPC_SINGLE_PRECISION
            acc = 0.0;
            for (t = 0; t < RESMPC_NX; ++t) {
                acc += fabs(M[s * RESMPC_NX + t]) * fabs(x0[t]);
            }
            ya[i][s] = acc;
#endif
        }
    }
    for (r = 0; r < p->n_rows; ++r) {
        resmpc_real mx = -HUGE_VAL;
        resmpc_real c, b;
        const resmpc_real gp_max = row[RESMPC_NX + 1];
        const resmpc_real gp_min = row[RESMPC_NX + 2];
        const resmpc_real gn_max = row[RESMPC_NX + 3];
        const resmpc_real gn_min = row[RESMPC_NX + 4];
        for (i = 0; i < p->n_a; ++i) {
            acc = 0.0;
            for (s = 0; s < RESMPC_NX; ++s) {
                acc += row[s] * y[i][s];
            }
#ifdef RESMPC_SINGLE_PRECISION
            {   /* the computed H_r y_i plus a bound of its rounding error (docs/PRECISION.md): the interval is that
                   of the exact row, or narrower */
                resmpc_real mag = fabs(row[RESMPC_NX]);
                for (s = 0; s < RESMPC_NX; ++s) {
                    mag += fabs(row[s]) * (fabs(y[i][s]) + ya[i][s]);
                }
                acc += 2.0 * (2 * RESMPC_NX + 6) * RESMPC_REAL_UNIT_ROUNDOFF * mag;
            }
#endif
            if (acc > mx) {
                mx = acc;
            }
        }
        c = row[RESMPC_NX] - mx;
        if (gp_max > 0.0) {                       /* v <= min_j c / g_jr over g_jr > 0 */
            b = c / (c >= 0.0 ? gp_max : gp_min);
            if (b < *hi) {
                *hi = b;
            }
        }
        if (gn_min < 0.0) {                       /* v >= max_j c / g_jr over g_jr < 0 */
            b = c / (c >= 0.0 ? gn_min : gn_max);
            if (b > *lo) {
                *lo = b;
            }
        }
        if (p->gzero != NULL && p->gzero[r] != 0u && !(c >= 0.0)) {
            return RESMPC_INFEASIBLE;
        }
        if (!(*lo <= *hi)) {                      /* lo only grows, hi only shrinks */
            return RESMPC_INFEASIBLE;
        }
        row = &row[RESMPC_ROW_STRIDE];
    }
    return RESMPC_OK;
}

/* The cost R v^2 + x1' QN x1 + x0' Q x0 at v, x1 = A x0 + B v. */
static resmpc_real clip_cost(const resmpc_point *p, const resmpc_real *x0, resmpc_real v)
{
    resmpc_real x1[RESMPC_NX];
    resmpc_real acc;
    int s, t;
    for (s = 0; s < RESMPC_NX; ++s) {
        acc = 0.0;
        for (t = 0; t < RESMPC_NX; ++t) {
            acc += resmpc_A[s][t] * x0[t];
        }
        x1[s] = acc + (resmpc_B[s][0] * v);
    }
    acc = resmpc_R[0][0] * v * v;
    for (t = 0; t < RESMPC_NX; ++t) {
        resmpc_real w1 = 0.0, w0 = 0.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            w1 += x1[s] * p->QN[s][t];
            w0 += x0[s] * resmpc_Q[s][t];
        }
        acc += (w1 * x1[t]) + (w0 * x0[t]);
    }
    return acc;
}
#endif

int resmpc_clip_solve(const resmpc_point *p, const resmpc_real *x0, resmpc_real *v, resmpc_real *cost)
{
#if RESMPC_HAVE_CLIP
    resmpc_real lo = resmpc_u_min[0];
    resmpc_real hi = resmpc_u_max[0];
    resmpc_real vs = 0.0;
    int s, st;

    *v = 0.0;
    *cost = 0.0;
    if (p->n_a < 1 || p->n_a > RESMPC_NA_MAX || p->rows == NULL || p->Av == NULL) {
        return RESMPC_ERR_SOLVER;
    }
    st = clip_interval(p, x0, &lo, &hi);
    if (st != RESMPC_OK) {
        return st;
    }
    for (s = 0; s < RESMPC_NX; ++s) {             /* the minimiser kv x0, clipped into [lo, hi] */
        vs += p->kv[s] * x0[s];
    }
    if (vs < lo) {
        vs = lo;
    }
    if (vs > hi) {
        vs = hi;
    }
    *v = vs;
    *cost = clip_cost(p, x0, vs);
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
