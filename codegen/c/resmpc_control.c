/* resmpc_control.c -- fixed source (codegen/c/), compiled against the generated resmpc_config.h. */
/* resmpc_control: the whole online step of Algorithm 2 (docs/FORMULATION.md section 5) on caller-owned state.
 *
 * Per call: validate the state (re-initialise at y when invalid); on the first call start the
 * Kalman filter at y (omega_hat = 0); later calls run the residual detector (resmpc_detector.c: the filter and
 * its chi2 / GLR / lag test) over the period's sub-step measurements with the input commanded at the previous
 * step and push one alarm per decided sub-step into a moving window; omega = mean(alarms) + margin (selection
 * RESMPC_SELECT_HOLD, NOT IN THE PAPER: held after an alarm, see selection_omega);
 * q = resmpc_select(omega, ||y||); resmpc_step_ws(q, y) with the DF cut pools of the state (warm start). */
#include <tgmath.h>   /* type-generic: sqrt, fabs in resmpc_real (no promotion in the float build) */
#include <stddef.h>
#include "resmpc_data.h"
#include "resmpc_detector.h"

#define NX RESMPC_NX
#define NU RESMPC_NU

static resmpc_real zero_in_U(int a)                 /* the input 0 clipped into U */
{
    return resmpc_u_min[a] > 0.0 ? resmpc_u_min[a] : (resmpc_u_max[a] < 0.0 ? resmpc_u_max[a] : 0.0);
}

/* Reset the state: the filter at y (resmpc_det_start), no alarms, previous input 0 clipped into U, empty cut
 * pools; started = 1 when y is given (the filter runs from it), else 0 (init). */
static void start_filter(resmpc_controller *c, const resmpc_real *y)
{
    int i;
    (void)resmpc_det_start(c, y);
    for (i = 0; i < NU; ++i) {
        c->u_prev[i] = zero_in_U(i);
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        c->alarm[i] = 0;
    }
    c->n_flags = 0;
    c->head = 0;
    if (y != NULL) {
        c->started = 1;
    } else {
        c->started = 0;
    }
    (void)resmpc_warm_reset(&c->warm);
    c->magic = RESMPC_CONTROLLER_MAGIC;
}

static void default_budget(resmpc_controller *c)   /* at init and after a reset */
{
    c->budget.rounds = RESMPC_BUDGET_ROUNDS;
    c->budget.work = RESMPC_BUDGET_WORK;
}

static void default_selection(resmpc_controller *c)   /* at init and after a reset: the compiled selection */
{
    c->selection = resmpc_det_selection;
    c->hold_boost = resmpc_det_hold_boost;
    c->hold_decay = resmpc_det_hold_decay;
    c->omega_held = resmpc_det_hold_start;
}

static int in_unit(resmpc_real v)                   /* 1 when v is in [0, 1] (so not NaN) */
{
    return v >= 0.0 && v <= 1.0;
}

/* 1 when every field is in its domain (a corrupted or uninitialised struct gives 0):
 * magic, counters, alarm bytes, budget >= 0, the selection (0 / 1, boost and decay in [0, 1], omega_held finite
 * and >= 0), u_prev finite and in U, the filter's fields (resmpc_det_valid). */
static int state_valid(const resmpc_controller *c)
{
    int i;
    if (c->magic != RESMPC_CONTROLLER_MAGIC || (c->started != 0 && c->started != 1)
        || c->n_flags < 0 || c->n_flags > RESMPC_DET_WINDOW || c->head < 0 || c->head >= RESMPC_DET_WINDOW
        || c->budget.rounds < 0 || c->budget.work < 0) {
        return 0;
    }
    if ((c->selection != RESMPC_SELECT_PAPER && c->selection != RESMPC_SELECT_HOLD) || !in_unit(c->hold_boost)
        || !in_unit(c->hold_decay) || !(c->omega_held >= 0.0) || !isfinite(c->omega_held)) {
        return 0;
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        if (c->alarm[i] > 1u) {
            return 0;
        }
    }
    if (!resmpc_det_finite(c->u_prev, NU)) {
        return 0;
    }
    for (i = 0; i < NU; ++i) {
        if (c->u_prev[i] < resmpc_u_min[i] || c->u_prev[i] > resmpc_u_max[i]) {
            return 0;
        }
    }
    return resmpc_det_valid(c);
}

static void push_alarm(resmpc_controller *c, unsigned char a)
{
    c->alarm[c->head] = a;
    c->head = (c->head + 1) % RESMPC_DET_WINDOW;
    if (c->n_flags < RESMPC_DET_WINDOW) {
        ++c->n_flags;
    }
}

static resmpc_real omega_hat(const resmpc_controller *c)
{
    int i, s = 0;
    if (c->n_flags == 0) {
        return 0.0;
    }
    for (i = 0; i < c->n_flags; ++i) {       /* the n_flags most recent entries */
        int j = (c->head - 1 - i + (2 * RESMPC_DET_WINDOW)) % RESMPC_DET_WINDOW;
        s += (int)c->alarm[j];
    }
    return (resmpc_real)s / (resmpc_real)c->n_flags;
}

int resmpc_select(resmpc_real omega, resmpc_real ynorm, int *q, int *flags)
{
    int iy = RESMPC_N_Y - 1, io, f = 0, found = -1, last = -1, k;
    if (q == NULL || flags == NULL) {
        return RESMPC_ERR_NULL;
    }
    if (isnan(omega) != 0) {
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
        const resmpc_point *p = &resmpc_points[(io * RESMPC_N_Y) + iy];
        if (!p->certified) {
            continue;
        }
        last = (io * RESMPC_N_Y) + iy;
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
    if (ctrl == NULL) {
        return RESMPC_ERR_NULL;
    }
    start_filter(ctrl, 0);
    default_budget(ctrl);
    default_selection(ctrl);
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

/* 1 when the n_sub >= 2 sub-step measurements are all equal (a frozen sensor: RESMPC_DET_FROZEN), else 0. */
static int frozen(const resmpc_real *y_sub, int n_sub)
{
    int same = 1, i, k;
    if (n_sub < 2) {
        return 0;
    }
    for (k = 1; k < n_sub && same != 0; ++k) {
        for (i = 0; i < NX; ++i) {
            if (y_sub[(k * NX) + i] != y_sub[i]) {
                same = 0;
            }
        }
    }
    return same;
}

/* The detector over the period's n_sub sub-step measurements (resmpc_det_substep with the input of the
 * previous step): statistic, alarm and residual per sub-step, one alarm per decided sub-step into the window.
 * A numeric failure re-initialises the filter at y and ends the period there (that row stays 0).
 * Returns the RESMPC_DET_* flags. */
static int detect_period(resmpc_controller *ctrl, const resmpc_real *y, const resmpc_real *y_sub, int n_sub,
                         resmpc_control_result *out)
{
    int flags = 0, i, k;
    if (n_sub == 0) {
        flags |= RESMPC_DET_NO_DATA;
    } else if (frozen(y_sub, n_sub) != 0) {
        flags |= RESMPC_DET_FROZEN;
    } else {
        /* sub-step data that is not frozen: no flag */
    }
    for (k = 0; k < n_sub; ++k) {
        int decided = 1;
        int f = resmpc_det_substep(ctrl, &y_sub[k * NX], &out->statistic[k], &out->alarm[k], out->residual[k],
                                   &decided);
        if (f == RESMPC_DET_NUMERIC) {
            flags |= RESMPC_DET_NUMERIC;
            out->statistic[k] = 0.0;
            out->alarm[k] = 0;
            for (i = 0; i < NX; ++i) {
                out->residual[k][i] = 0.0;       /* not processed: as the other unused rows */
            }
            start_filter(ctrl, y);
            break;
        }
        flags |= f;
        if (decided != 0) {                           /* kind "lag": none in the first RESMPC_DET_LAG sub-steps */
            push_alarm(ctrl, out->alarm[k]);
        }
        out->n_sub = k + 1;
    }
    return flags;
}

/* The omega of the grid-point selection: omega_hat + margin (RESMPC_SELECT_PAPER), or the hold (NOT IN THE
 * PAPER; offline/detection.py hold_omega, the same operations in the same order): w = omega_hat + margin
 * (+ hold_boost when omega_hat > 0), omega_held = max(w, omega_held - hold_decay). */
static resmpc_real selection_omega(resmpc_controller *ctrl, resmpc_real w_hat)
{
    resmpc_real w = w_hat + resmpc_det_margin, d;
    if (ctrl->selection != RESMPC_SELECT_HOLD) {
        return w;
    }
    if (w_hat > 0.0) {
        w = w + ctrl->hold_boost;
    }
    d = ctrl->omega_held - ctrl->hold_decay;
    ctrl->omega_held = (w >= d) ? w : d;
    return ctrl->omega_held;
}

static resmpc_real norm_of(const resmpc_real *y)         /* ||y||_2, infinity when y is not finite */
{
    resmpc_real ss = 0.0;
    int i;
    if (!resmpc_det_finite(y, NX)) {
        return INFINITY;
    }
    for (i = 0; i < NX; ++i) {
        ss += y[i] * y[i];
    }
    return sqrt(ss);
}

/* Grid point for (out->omega, out->ynorm) and the step there with the state's cut pools and budget (the
 * fallback input when the ||y|| level has no certified point): out->q, u, n_t, cost, step, selection flags.
 * Returns the step's status (RESMPC_FALLBACK for the fallback). */
static int select_and_step(resmpc_controller *ctrl, const resmpc_real *y, resmpc_control_result *out)
{
    int st, i, k, sel_flags = 0, q = -1;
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
        return st;
    }
    st = resmpc_step_budget(&ctrl->warm, RESMPC_FEEDBACK_DEFAULT, q, y, &ctrl->budget, &out->step);
    for (k = 0; k < RESMPC_N; ++k) {
        if (out->step.status_h[k] == RESMPC_BUDGET) {
            out->flags |= RESMPC_SEL_BUDGET;
        }
    }
    for (i = 0; i < NU; ++i) {
        out->u[i] = out->step.u[i];
    }
    out->n_t = out->step.n_t;
    out->cost = out->step.cost;
    return st;
}

int resmpc_control(resmpc_controller *ctrl, const resmpc_real *y, const resmpc_real *y_sub, int n_sub,
                   resmpc_control_result *out)
{
    int reset = 0, st, i;
    if (out == NULL) {
        return RESMPC_ERR_NULL;
    }
    clear_result(out);
    if (ctrl == NULL || y == NULL) {
        out->status = RESMPC_ERR_NULL;
        return RESMPC_ERR_NULL;
    }
    if (n_sub < 0 || n_sub > RESMPC_SUBSTEPS || (n_sub > 0 && y_sub == NULL)) {
        out->status = RESMPC_ERR_ARG;            /* state untouched; u = 0 clipped into U */
        return RESMPC_ERR_ARG;
    }
    if (!state_valid(ctrl)) {
        reset = 1;
        out->flags |= RESMPC_DET_RESET;
        ctrl->started = 0;
        default_budget(ctrl);
        default_selection(ctrl);
    }
    if (!ctrl->started) {
        start_filter(ctrl, y);
        out->flags |= RESMPC_DET_FIRST;
    } else {
        out->flags |= detect_period(ctrl, y, y_sub, n_sub, out);
    }
    out->omega_hat = omega_hat(ctrl);
    out->omega = selection_omega(ctrl, out->omega_hat);
    out->ynorm = norm_of(y);
    st = select_and_step(ctrl, y, out);
    for (i = 0; i < NU; ++i) {
        ctrl->u_prev[i] = out->u[i];
    }
    out->status = reset ? RESMPC_ERR_STATE : st;
    return out->status;
}
