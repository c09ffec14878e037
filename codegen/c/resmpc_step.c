/* resmpc_step.c -- fixed source (codegen/c/), compiled against the generated resmpc_config.h. */
/* Entry points resmpc_solve / resmpc_step (docs/C_API.md).
 *
 * n_t = 1: the exact interval clip (resmpc_clip.c; m > 1: the vertex QP of resmpc_vqp.c). n_t >= 2: resmpc_df_solve
 * (resmpc_df.h, disturbance feedback) when compiled with RESMPC_WITH_DF=1,
 * resmpc_ff_solve (resmpc_ff.c, DAQP, fixed feedback) with RESMPC_WITH_FF=1; a kind
 * that is not compiled in returns RESMPC_ERR_BAD_HORIZON for those horizons, and resmpc_step then
 * chooses among what is there (N_t = 1 only when neither is built). */
#include <tgmath.h>   /* type-generic: sqrt, fabs in resmpc_real (no promotion in the float build) */
#include <stddef.h>
#include "resmpc_data.h"

#ifndef RESMPC_WITH_DF
#define RESMPC_WITH_DF 0
#endif
#if RESMPC_WITH_DF
#include <resmpc_df.h>   /* <>: found on the include path, so a test double (tests/c/mock) can stand in */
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

static resmpc_real sat(resmpc_real v, int a)
{
    if (v < resmpc_u_min[a]) {
        return resmpc_u_min[a];
    }
    if (v > resmpc_u_max[a]) {
        return resmpc_u_max[a];
    }
    return v;
}

static void zero_input(resmpc_real *u)          /* 0 clipped into U */
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        u[a] = sat(0.0, a);
    }
}

static void fallback(const resmpc_point *p, const resmpc_real *x0, resmpc_real *u)   /* K_q x0 saturated to U */
{
    int a, s;
    for (a = 0; a < RESMPC_NU; ++a) {
        resmpc_real acc = 0.0;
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
static int check(int q, const resmpc_real *x0, resmpc_real *u, const resmpc_point **pp)
{
    const resmpc_point *p = point_of(q);
    int s;
    *pp = p;
    if (x0 == NULL) {
        zero_input(u);
        return RESMPC_ERR_NULL;
    }
    if (p == NULL) {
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

/* One horizon at a certified point for a validated x0; u, cost, iterations always written.
   warm: the cut pool of this horizon (DF only), NULL for a cold start. bound: a DF horizon stops with
   RESMPC_DOMINATED (cost = its lower bound) once its cost is proved above it; HUGE_VAL for none.
   limit: {rounds, work} left of the step's budget (DF only; 0 = no limit). */
/* N_t = 1 at a certified point for a validated x0: the interval clip (m = 1) or the vertex QP on DAQP (m > 1).
   RESMPC_OK: u (in U) and *cost written; else the solver's status (u not written). */
static int solve_one(const resmpc_point *p, int q, const resmpc_real *x0, resmpc_real *u, resmpc_real *cost, int *iterations)
{
#if RESMPC_HAVE_CLIP
    resmpc_real v = 0.0, c = 0.0;
    int st = resmpc_clip_solve(p, x0, &v, &c);
    (void)q;
    (void)iterations;
    if (st == RESMPC_OK) {
        u[0] = sat(v, 0);                     /* v is in U already; sat() is a no-op */
        *cost = c;
    }
    return st;
#else
    resmpc_real v[RESMPC_NU], c = 0.0;            /* m > 1: the exact vertex QP on DAQP (resmpc_vqp.c) */
    int it = 0, st;
    (void)p;
    st = resmpc_vqp_solve(q, x0, v, &c, &it);
    *iterations = it > 0 ? it : 0;
    if (st == RESMPC_OK) {
        int a;
        for (a = 0; a < RESMPC_NU; ++a) {
            u[a] = sat(v[a], a);              /* in U up to the acceptance tolerance: clip the excess */
        }
        *cost = c;
    }
    return st;
#endif
}

#if RESMPC_WITH_DF || RESMPC_WITH_FF
/* N_t >= 2 by the solver of the requested kind (warm, bound, limit: as for solve_checked). RESMPC_OK: u (clipped
   into U) and *cost written; RESMPC_DOMINATED: *cost = the lower bound that stopped it; else the solver's status,
   RESMPC_ERR_SOLVER for non-finite outputs or an unexpected status, RESMPC_ERR_BAD_HORIZON for a kind that is not
   compiled in. */
static int solve_long(int q, int n_t, int feedback, const resmpc_real *x0, resmpc_df_warm *warm, resmpc_real bound,
                      const int *limit, resmpc_real *u, resmpc_real *cost, int *iterations)
{
    resmpc_real u0[RESMPC_NU];
    resmpc_real c = 0.0;
    int st, it = 0, a, ok = 1;
    for (a = 0; a < RESMPC_NU; ++a) {
        u0[a] = 0.0;
    }
    st = RESMPC_ERR_BAD_HORIZON;              /* the requested kind is not compiled in */
#if RESMPC_WITH_DF
    if (feedback == RESMPC_FEEDBACK_FULL) {
        st = resmpc_df_solve_limited(warm, q, n_t, x0, bound, limit[0], limit[1], u0, &c, &it);
    }
#endif
#if RESMPC_WITH_FF
    if (feedback == RESMPC_FEEDBACK_FIXED) {
        st = resmpc_ff_solve(q, n_t, x0, u0, &c, &it);
    }
#endif
    (void)q;
    (void)feedback;
    (void)warm;
    (void)bound;
    (void)limit;
    *iterations = it > 0 ? it : 0;
    if (st == RESMPC_OK) {
        for (a = 0; a < RESMPC_NU; ++a) {
            ok = ok && isfinite(u0[a]);
        }
        if (!ok || !isfinite(c)) {
            return RESMPC_ERR_SOLVER;         /* "solved" with non-finite outputs */
        }
        for (a = 0; a < RESMPC_NU; ++a) {
            u[a] = sat(u0[a], a);             /* clip a solver's tolerance-size excess */
        }
        *cost = c;
        return RESMPC_OK;
    }
    if (st == RESMPC_DOMINATED) {
        *cost = c;                            /* the lower bound that stopped it */
    } else if (st != RESMPC_INFEASIBLE && st != RESMPC_ERR_ITER && st != RESMPC_ERR_SOLVER
               && st != RESMPC_ERR_BAD_HORIZON && st != RESMPC_BUDGET) {
        st = RESMPC_ERR_SOLVER;               /* unexpected status */
    }
    return st;
}
#endif

/* One horizon at a certified point for a validated x0; u, cost, iterations always written (u: the fallback
   unless RESMPC_OK). warm: the cut pool of this horizon (DF only), NULL for a cold start. bound: a DF horizon
   stops with RESMPC_DOMINATED (cost = its lower bound) once its cost is proved above it; HUGE_VAL for none.
   limit: {rounds, work} left of the step's budget (DF only; 0 = no limit). */
static int solve_checked(const resmpc_point *p, int q, int n_t, int feedback, const resmpc_real *x0,
                         resmpc_df_warm *warm, resmpc_real bound, const int *limit, resmpc_real *u, resmpc_real *cost,
                         int *iterations)
{
    int st;
    *cost = 0.0;
    *iterations = 0;
    if (n_t < 1 || n_t > RESMPC_N) {
        st = RESMPC_ERR_BAD_HORIZON;
    } else if (n_t == 1) {
        st = solve_one(p, q, x0, u, cost, iterations);
    } else {
#if RESMPC_WITH_DF || RESMPC_WITH_FF
        st = solve_long(q, n_t, feedback, x0, warm, bound, limit, u, cost, iterations);
#else
        (void)feedback;
        (void)warm;
        (void)bound;
        (void)limit;
        st = RESMPC_ERR_BAD_HORIZON;          /* no N_t >= 2 solver compiled in */
#endif
    }
    if (st == RESMPC_OK) {
        return RESMPC_OK;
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

int resmpc_solve(int q, int n_t, const resmpc_real *x0, resmpc_solution *out)
{
    return resmpc_solve_with(RESMPC_FEEDBACK_DEFAULT, q, n_t, x0, out);
}

int resmpc_step(int q, const resmpc_real *x0, resmpc_step_result *out)
{
    return resmpc_step_with(RESMPC_FEEDBACK_DEFAULT, q, x0, out);
}

int resmpc_solve_with(int feedback, int q, int n_t, const resmpc_real *x0, resmpc_solution *out)
{
    const resmpc_point *p;
    int st, fb = resolve_feedback(feedback);
    if (out == NULL) {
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
        static const int none[2] = {0, 0};
        st = solve_checked(p, q, n_t, fb, x0, 0, HUGE_VAL, none, out->u, &out->cost, &out->iterations);
    }
    out->status = st;
    return st;
}

int resmpc_step_with(int feedback, int q, const resmpc_real *x0, resmpc_step_result *out)
{
    return resmpc_step_ws(0, feedback, q, x0, out);
}

typedef char step_horizons_fit_mask[RESMPC_N <= 32 ? 1 : -1];

/* The tie rule over the horizons solved so far: the least cost in *best and the smallest horizon index whose
   cost is within RESMPC_COST_TIE_REL (1 + |best|) of it; -1 if none is RESMPC_OK. */
static int choose(const resmpc_step_result *out, unsigned long solved, resmpc_real *best)
{
    int k, kb = -1;
    for (k = 0; k < RESMPC_N; ++k) {
        if ((((solved >> (unsigned int)k) & 1UL) != 0UL) && out->status_h[k] == RESMPC_OK && (kb < 0 || out->cost_h[k] < *best)) {
            *best = out->cost_h[k];
            kb = k;
        }
    }
    for (k = 0; k < kb; ++k) {
        if ((((solved >> (unsigned int)k) & 1UL) != 0UL) && out->status_h[k] == RESMPC_OK
            && out->cost_h[k] <= *best + (RESMPC_COST_TIE_REL * (1.0 + fabs(*best)))) {
            return k;
        }
    }
    return kb;
}

int resmpc_warm_reset(resmpc_warm *w)
{
    int k;
    if (w == NULL) {
        return RESMPC_ERR_NULL;
    }
    for (k = 0; k < RESMPC_WARM_POOLS; ++k) {
        w->h[k].q = -1;
        w->h[k].n_t = 0;
        w->h[k].n_cuts = 0;
    }
    w->n_t_last = 0;
    return RESMPC_OK;
}

int resmpc_step_ws(resmpc_warm *w, int feedback, int q, const resmpc_real *x0, resmpc_step_result *out)
{
    return resmpc_step_budget(w, feedback, q, x0, 0, out);
}

/* what is left of the step's budget (rounds, work) for the next DF horizon (0: no limit; left is {0, 0} on entry);
   0 when used up */
static int budget_left(const resmpc_budget *b, const int *used, int *left)
{
    if (b == NULL) {
        return 1;
    }
    if (b->rounds > 0) {
        left[0] = b->rounds - used[0];
    }
    if (b->work > 0) {
        left[1] = b->work - used[1];
    }
    return (b->rounds <= 0 || left[0] > 0) && (b->work <= 0 || left[1] > 0);
}

/* order[1..N-1]: the horizons N_t >= 2 (as indices N_t - 1) in the order the step solves them (see below): the
   last step's choice w->n_t_last first (ignored out of 2..N), then N, ..., 2 if N_t = 1 is feasible, else 2, ..., N */
static void df_order(const resmpc_warm *w, int clip_ok, int *order)
{
    int j = 1, k, hint = w != NULL && w->n_t_last >= 2 && w->n_t_last <= RESMPC_N ? w->n_t_last - 1 : 0;
    if (hint > 0) {
        order[j++] = hint;
    }
    for (k = 1; k < RESMPC_N; ++k) {
        int h = clip_ok ? RESMPC_N - k : k;
        if (h != hint) {
            order[j++] = h;
        }
    }
}

/* The bound a DF horizon k (index n_t - 1) gets from the choice so far (kc, least cost best; see
   resmpc_step_budget): before kc it must stay above best + the tie margin (+ RESMPC_BOUND_TOL for the solvers'
   tolerance), after kc it must not undercut cost_h[kc] by half the tie margin. HUGE_VAL: none chosen yet. */
static resmpc_real horizon_bound(const resmpc_step_result *out, int kc, int k, resmpc_real best)
{
    resmpc_real c;
    if (kc < 0) {
        return HUGE_VAL;
    }
    c = out->cost_h[kc];
    return k < kc ? best + ((RESMPC_COST_TIE_REL + RESMPC_BOUND_TOL) * (1.0 + fabs(best)))
                  : c - (0.5 * RESMPC_COST_TIE_REL * (1.0 + fabs(c)));
}

/* used += the rounds and work of the DF solve just made (the work saturates at INT_MAX). */
static void add_df_work(int *used)
{
#if RESMPC_WITH_DF
    int rounds = 0, cuts = 0, work = 0;
    resmpc_real farkas = 0.0;
    (void)resmpc_df_last_info(&rounds, &cuts, &farkas);
    (void)resmpc_df_last_work(&work);
    used[0] += rounds;
    used[1] = used[1] > 2147483647 - work ? 2147483647 : used[1] + work;
#else
    (void)used;
#endif
}

int resmpc_step_budget(resmpc_warm *w, int feedback, int q, const resmpc_real *x0, const resmpc_budget *budget,
                       resmpc_step_result *out)
{
    const resmpc_point *p;
    resmpc_real uh[RESMPC_N][RESMPC_NU];
    resmpc_real best = 0.0;
    unsigned long solved = 0UL;              /* bit k: horizon k + 1 solved */
    int st, i, k, a, it, kc = -1, fb = resolve_feedback(feedback);
    int order[RESMPC_N];                     /* the horizons (index n_t - 1) in the order solved */
    int used[2] = {0, 0};                    /* DF rounds and work of this step so far */
    if (out == NULL) {
        return RESMPC_ERR_NULL;
    }
    out->n_t = 0;
    out->q = q;
    out->cost = 0.0;
    st = check(q, x0, out->u, &p);
    if (st == RESMPC_OK && (fb < 0 || (budget != NULL && (budget->rounds < 0 || budget->work < 0)))) {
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
    /* The order: N_t = 1; then the horizon the last step chose (w->n_t_last: in closed loop usually the choice
       again, whose cost then bounds the others); then, if N_t = 1 is feasible, N, N - 1, ..., 2 (the long
       horizons are then the cheap ones more often and bound the others sooner), else 2, 3, ..., N (near the
       boundary of the feasible region the long horizons are the slow solves, and a short feasible one bounds
       them; within a budget it also finds a feasible input before the budget runs out). Measured against the
       fixed order 1, N, ..., 2 in docs/DF_SOLVER.md. A DF horizon gets a bound and stops (RESMPC_DOMINATED) once
       its cost is proved above it, where that proves it cannot change the choice of the tie rule among the
       horizons solved so far (chosen kc, least cost best): a horizon before kc must stay above best + the tie
       margin (RESMPC_BOUND_TOL covers the solvers' tolerance on the costs compared), one after kc must not
       undercut cost_h[kc] by the tie margin (half of it: it then cannot push kc out of the tie set). The
       choice is that of solving every horizon, in any order. */
    order[0] = 0;
    for (i = 0; i < RESMPC_N; ++i) {
        int left[2] = {0, 0};                /* the budget this horizon gets (0: no limit) */
        if (i == 1) {                        /* N_t = 1 solved: the order of the others */
            df_order(w, out->status_h[0] == RESMPC_OK, order);
        }
        k = order[i];
        if (k > 0 && fb == RESMPC_FEEDBACK_FULL && !budget_left(budget, used, left)) {
            out->status_h[k] = RESMPC_BUDGET;    /* the step's budget is used up: not started */
            continue;
        }
        out->status_h[k] = solve_checked(p, q, k + 1, fb, x0, (w != NULL && k > 0) ? &w->h[k - 1] : NULL,
                                         horizon_bound(out, kc, k, best), left, uh[k], &out->cost_h[k], &it);
        if (k > 0 && fb == RESMPC_FEEDBACK_FULL) {
            add_df_work(used);
        }
        solved |= 1UL << (unsigned int)k;
        kc = choose(out, solved, &best);
    }
    if (w != NULL) {
        w->n_t_last = kc + 1;                 /* 0: fell back */
    }
    if (kc < 0) {
        fallback(p, x0, out->u);
        out->status = RESMPC_FALLBACK;
        return RESMPC_FALLBACK;
    }
    k = kc;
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
    case RESMPC_DOMINATED: return "RESMPC_DOMINATED";
    case RESMPC_BUDGET: return "RESMPC_BUDGET";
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

int resmpc_fallback_input(int q, const resmpc_real *x0, resmpc_real *u)
{
    const resmpc_point *p = point_of(q);
    resmpc_real x[RESMPC_NX];
    int s;
    if (u == NULL) {
        return RESMPC_ERR_NULL;
    }
    if (x0 == NULL || p == NULL) {
        zero_input(u);
        return (x0 == NULL) ? RESMPC_ERR_NULL : RESMPC_ERR_BAD_Q;
    }
    for (s = 0; s < RESMPC_NX; ++s) {
        x[s] = isfinite(x0[s]) ? x0[s] : 0.0;
    }
    fallback(p, x, u);
    return RESMPC_OK;
}
