/* Negative control of the fuzz harness (tests/fuzz/test_fuzz.py), test code (C99): resmpc_solve /
 * resmpc_step with ONE planted defect, linked instead of generated_c/resmpc_step.c. They validate
 * like the real ones and answer every valid call with the fallback (RESMPC_INFEASIBLE /
 * RESMPC_FALLBACK), but on RESMPC_ERR_NONFINITE the input is the offending measurement itself
 * (NaN/Inf) instead of 0 clipped into U. fuzz_resmpc.c must abort on it. */
#include <math.h>
#include "resmpc_data.h"

static double sat(double v, int a)
{
    return v < resmpc_u_min[a] ? resmpc_u_min[a] : (v > resmpc_u_max[a] ? resmpc_u_max[a] : v);
}

static int validate(int q, const double *x0, double *u)
{
    int a, s;
    for (a = 0; a < RESMPC_NU; ++a) {
        u[a] = sat(0.0, a);
    }
    if (x0 == 0) {
        return RESMPC_ERR_NULL;
    }
    if (q < 0 || q >= RESMPC_NQ || !resmpc_points[q].certified) {
        return RESMPC_ERR_BAD_Q;
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        if (!isfinite(x0[s])) {
            u[0] = x0[s];                              /* the planted defect */
            return RESMPC_ERR_NONFINITE;
        }
    }
    for (a = 0; a < RESMPC_NU; ++a) {
        double acc = 0.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            acc += resmpc_points[q].K[a][s] * x0[s];
        }
        u[a] = isfinite(acc) ? sat(acc, a) : sat(0.0, a);
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        if (x0[s] < resmpc_x_min[s] - RESMPC_OUTSIDE_TOL || x0[s] > resmpc_x_max[s] + RESMPC_OUTSIDE_TOL) {
            return RESMPC_ERR_OUTSIDE_X;
        }
    }
    return RESMPC_OK;
}

int resmpc_solve(int q, int n_t, const double *x0, resmpc_solution *out)
{
    int st;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->cost = 0.0;
    out->iterations = 0;
    st = validate(q, x0, out->u);
    if (st == RESMPC_OK) {
        st = n_t == 1 ? RESMPC_INFEASIBLE : RESMPC_ERR_BAD_HORIZON;
    }
    out->status = st;
    return st;
}

int resmpc_step(int q, const double *x0, resmpc_step_result *out)
{
    int st, k;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    out->n_t = 0;
    out->q = q;
    out->cost = 0.0;
    st = validate(q, x0, out->u);
    for (k = 0; k < RESMPC_N; ++k) {
        out->status_h[k] = st == RESMPC_OK ? (k == 0 ? RESMPC_INFEASIBLE : RESMPC_ERR_BAD_HORIZON) : st;
        out->cost_h[k] = 0.0;
    }
    out->status = st == RESMPC_OK ? RESMPC_FALLBACK : st;
    return out->status;
}

int resmpc_solve_with(int feedback, int q, int n_t, const double *x0, resmpc_solution *out)
{
    int st = resmpc_solve(q, n_t, x0, out);
    if (out != 0 && (st == RESMPC_INFEASIBLE || st == RESMPC_ERR_BAD_HORIZON)
        && feedback != RESMPC_FEEDBACK_DEFAULT && feedback != RESMPC_FEEDBACK_FULL && feedback != RESMPC_FEEDBACK_FIXED) {
        st = out->status = RESMPC_ERR_ARG;
    }
    return st;
}

int resmpc_step_with(int feedback, int q, const double *x0, resmpc_step_result *out)
{
    int st = resmpc_step(q, x0, out), k;
    if (out != 0 && st == RESMPC_FALLBACK
        && feedback != RESMPC_FEEDBACK_DEFAULT && feedback != RESMPC_FEEDBACK_FULL && feedback != RESMPC_FEEDBACK_FIXED) {
        st = out->status = RESMPC_ERR_ARG;
        for (k = 0; k < RESMPC_N; ++k) {
            out->status_h[k] = RESMPC_ERR_ARG;
        }
    }
    return st;
}

const char *resmpc_status_name(int status)
{
    return status >= RESMPC_OK && status <= RESMPC_ERR_STATE ? "RESMPC_KNOWN" : "RESMPC_UNKNOWN";
}

int resmpc_has_df(void)
{
    return 0;
}

int resmpc_has_ff(void)
{
    return 0;
}

int resmpc_default_feedback(void)
{
    return 0;
}
