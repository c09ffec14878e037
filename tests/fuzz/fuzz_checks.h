/* Contract checks shared by the fuzz harnesses (test code, C99): docs/C_API.md as assertions.
 * Every violation prints what was violated and abort()s, which libFuzzer reports as a crash. */
#ifndef RESMPC_FUZZ_CHECKS_H
#define RESMPC_FUZZ_CHECKS_H

#include <stdio.h>
#include <stdlib.h>
#include "fuzz_input.h"

#if defined(__GNUC__) || defined(__clang__)
#define FZ_UNUSED __attribute__((unused))   /* each harness uses a subset of these helpers */
#else
#define FZ_UNUSED
#endif

#define FZ_FAIL(...)                                                                   \
    do {                                                                               \
        fprintf(stderr, "resmpc fuzz: contract violated at %s:%d: ", __FILE__, __LINE__); \
        fprintf(stderr, __VA_ARGS__);                                                  \
        fprintf(stderr, "\n");                                                         \
        abort();                                                                       \
    } while (0)
#define FZ_REQUIRE(cond, ...)                                                          \
    do {                                                                               \
        if (!(cond)) {                                                                 \
            fprintf(stderr, "resmpc fuzz: failed: %s\n", #cond);                       \
            FZ_FAIL(__VA_ARGS__);                                                      \
        }                                                                              \
    } while (0)

FZ_UNUSED static int solve_status_ok(int st)    /* resmpc_solve(_with): every code but FALLBACK and STATE */
{
    return st >= RESMPC_OK && st <= RESMPC_ERR_ARG && st != RESMPC_FALLBACK;
}

FZ_UNUSED static int step_status_ok(int st)              /* resmpc_step: OK, FALLBACK or a validation error */
{
    return st == RESMPC_OK || st == RESMPC_FALLBACK || st == RESMPC_ERR_NONFINITE
           || st == RESMPC_ERR_OUTSIDE_X || st == RESMPC_ERR_BAD_Q || st == RESMPC_ERR_NULL || st == RESMPC_ERR_ARG;
}

/* what a feedback kind of resmpc_*_with resolves to in this build: RESMPC_FEEDBACK_FULL / _FIXED when
 * compiled in, 0 when not (n_t >= 2: RESMPC_ERR_BAD_HORIZON), -1 for an unknown kind (RESMPC_ERR_ARG) */
FZ_UNUSED static int fz_resolve(int kind)
{
    if (kind == RESMPC_FEEDBACK_DEFAULT) {
        return resmpc_default_feedback();
    }
    if (kind == RESMPC_FEEDBACK_FULL) {
        return resmpc_has_df() ? RESMPC_FEEDBACK_FULL : 0;
    }
    if (kind == RESMPC_FEEDBACK_FIXED) {
        return resmpc_has_ff() ? RESMPC_FEEDBACK_FIXED : 0;
    }
    return -1;
}

FZ_UNUSED static double sat_ref(double v, int a)
{
    return v < resmpc_u_min[a] ? resmpc_u_min[a] : (v > resmpc_u_max[a] ? resmpc_u_max[a] : v);
}

/* the documented fallback: K_q x0 saturated to U when q and x0 are usable, else 0 clipped into U */
FZ_UNUSED static void fallback_ref(int q, const double *x0, int usable, double *u)
{
    int a, s;
    for (a = 0; a < RESMPC_NU; ++a) {
        double acc = 0.0;
        if (usable) {
            for (s = 0; s < RESMPC_NX; ++s) {
                acc += resmpc_points[q].K[a][s] * x0[s];
            }
        }
        u[a] = isfinite(acc) ? sat_ref(acc, a) : sat_ref(0.0, a);
    }
}

FZ_UNUSED static int same_double(double a, double b)    /* bitwise (distinguishes -0.0, NaN payloads) */
{
    return memcmp(&a, &b, sizeof a) == 0;
}

FZ_UNUSED static void check_input(const double *u, const char *what)
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        FZ_REQUIRE(isfinite(u[a]), "%s: u[%d] = %g is not finite", what, a, u[a]);
        FZ_REQUIRE(u[a] >= resmpc_u_min[a] && u[a] <= resmpc_u_max[a],
                   "%s: u[%d] = %.17g outside U = [%.17g, %.17g]", what, a, u[a], resmpc_u_min[a], resmpc_u_max[a]);
    }
}

FZ_UNUSED static void check_fallback(const double *u, const double *ref, int st, const char *what)
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        FZ_REQUIRE(same_double(u[a], ref[a]), "%s: status %s, u[%d] = %.17g, fallback %.17g",
                   what, resmpc_status_name(st), a, u[a], ref[a]);
    }
}

typedef struct {
    int q_ok, finite, in_x;
} fz_validity;

FZ_UNUSED static fz_validity validity(int q, const double *x0)
{
    fz_validity v;
    int s;
    v.q_ok = q >= 0 && q < RESMPC_NQ && resmpc_points[q].certified && resmpc_certified[q];
    FZ_REQUIRE(q < 0 || q >= RESMPC_NQ || (resmpc_points[q].certified != 0) == (resmpc_certified[q] != 0),
               "resmpc_points[%d].certified disagrees with resmpc_certified", q);
    v.finite = 1;
    v.in_x = 1;
    for (s = 0; s < RESMPC_NX; ++s) {
        v.finite = v.finite && isfinite(x0[s]);
    }
    for (s = 0; s < RESMPC_NX && v.finite; ++s) {
        if (x0[s] < resmpc_x_min[s] - RESMPC_OUTSIDE_TOL || x0[s] > resmpc_x_max[s] + RESMPC_OUTSIDE_TOL) {
            v.in_x = 0;
        }
    }
    return v;
}

/* status a validation failure must produce (RESMPC_OK: arguments valid, the solver decides) */
FZ_UNUSED static int expected_validation(fz_validity v)
{
    if (!v.q_ok) {
        return RESMPC_ERR_BAD_Q;
    }
    if (!v.finite) {
        return RESMPC_ERR_NONFINITE;
    }
    if (!v.in_x) {
        return RESMPC_ERR_OUTSIDE_X;
    }
    return RESMPC_OK;
}

FZ_UNUSED static void check_solution(int kind, int q, int n_t, const double *x0, int ret, const resmpc_solution *so)
{
    fz_validity v = validity(q, x0);
    int want = expected_validation(v), fb = fz_resolve(kind);
    double ref[RESMPC_NU];
    FZ_REQUIRE(solve_status_ok(ret), "resmpc_solve(q=%d, n_t=%d) returned %d", q, n_t, ret);
    FZ_REQUIRE(ret == so->status, "resmpc_solve returned %d, out->status %d", ret, so->status);
    FZ_REQUIRE(strcmp(resmpc_status_name(ret), "RESMPC_UNKNOWN") != 0, "status %d has no name", ret);
    check_input(so->u, "resmpc_solve");
    FZ_REQUIRE(isfinite(so->cost), "resmpc_solve: cost %g", so->cost);
    FZ_REQUIRE(ret == RESMPC_OK || so->cost == 0.0, "resmpc_solve: status %d with cost %g", ret, so->cost);
    FZ_REQUIRE(so->iterations >= 0, "resmpc_solve: iterations %d", so->iterations);
    if (want == RESMPC_OK && fb < 0) {
        want = RESMPC_ERR_ARG;
    } else if (want == RESMPC_OK && (n_t < 1 || n_t > RESMPC_N || (n_t >= 2 && fb == 0))) {
        want = RESMPC_ERR_BAD_HORIZON;
    }
    if (want != RESMPC_OK) {
        FZ_REQUIRE(ret == want, "resmpc_solve(feedback %d, q=%d, n_t=%d, x0=[%.17g, ...]) returned %s, expected %s",
                   kind, q, n_t, x0[0], resmpc_status_name(ret), resmpc_status_name(want));
    } else if (n_t == 1) {
        FZ_REQUIRE(ret == RESMPC_OK || ret == RESMPC_INFEASIBLE, "clip horizon returned %s", resmpc_status_name(ret));
        FZ_REQUIRE(so->iterations == 0, "clip horizon reports %d iterations", so->iterations);
    } else {
        FZ_REQUIRE(ret == RESMPC_OK || ret == RESMPC_INFEASIBLE || ret == RESMPC_ERR_ITER
                   || ret == RESMPC_ERR_SOLVER || ret == RESMPC_ERR_BAD_HORIZON,
                   "%s horizon returned %s", fb == RESMPC_FEEDBACK_FULL ? "DF" : "FF", resmpc_status_name(ret));
    }
    if (ret != RESMPC_OK) {
        fallback_ref(q, x0, v.q_ok && v.finite, ref);
        check_fallback(so->u, ref, ret, "resmpc_solve");
    }
}

FZ_UNUSED static void check_step(int kind, int q, const double *x0, int ret, const resmpc_step_result *r)
{
    fz_validity v = validity(q, x0);
    int want = expected_validation(v), fb = fz_resolve(kind);
    int k, found = 0, first = -1;
    double best = 0.0, ref[RESMPC_NU];
    FZ_REQUIRE(step_status_ok(ret), "resmpc_step(q=%d) returned %d", q, ret);
    FZ_REQUIRE(ret == r->status, "resmpc_step returned %d, out->status %d", ret, r->status);
    FZ_REQUIRE(r->q == q, "resmpc_step: out->q %d for q %d", r->q, q);
    FZ_REQUIRE(r->n_t >= 0 && r->n_t <= RESMPC_N, "resmpc_step: n_t %d", r->n_t);
    FZ_REQUIRE((ret == RESMPC_OK) == (r->n_t >= 1), "resmpc_step: status %d with n_t %d", ret, r->n_t);
    check_input(r->u, "resmpc_step");
    FZ_REQUIRE(isfinite(r->cost), "resmpc_step: cost %g", r->cost);
    FZ_REQUIRE(ret == RESMPC_OK || r->cost == 0.0, "resmpc_step: status %d with cost %g", ret, r->cost);
    for (k = 0; k < RESMPC_N; ++k) {
        FZ_REQUIRE(solve_status_ok(r->status_h[k])
                   || (k > 0 && (r->status_h[k] == RESMPC_DOMINATED || r->status_h[k] == RESMPC_BUDGET)),
                   "resmpc_step: status_h[%d] = %d", k, r->status_h[k]);
        FZ_REQUIRE(isfinite(r->cost_h[k]), "resmpc_step: cost_h[%d] = %g", k, r->cost_h[k]);
        FZ_REQUIRE(r->status_h[k] == RESMPC_OK || r->status_h[k] == RESMPC_DOMINATED || r->cost_h[k] == 0.0,
                   "resmpc_step: status_h[%d] %d, cost %g", k, r->status_h[k], r->cost_h[k]);
        if (r->status_h[k] == RESMPC_OK && (!found || r->cost_h[k] < best)) {
            best = r->cost_h[k];
            found = 1;
        }
    }
    if (want == RESMPC_OK && fb < 0) {
        want = RESMPC_ERR_ARG;
    }
    if (want != RESMPC_OK) {
        FZ_REQUIRE(ret == want, "resmpc_step(feedback %d, q=%d, x0=[%.17g, ...]) returned %s, expected %s",
                   kind, q, x0[0], resmpc_status_name(ret), resmpc_status_name(want));
        for (k = 0; k < RESMPC_N; ++k) {
            FZ_REQUIRE(r->status_h[k] == want, "resmpc_step: status_h[%d] = %d on a validation error", k,
                       r->status_h[k]);
        }
    } else {
        FZ_REQUIRE(ret == RESMPC_OK || ret == RESMPC_FALLBACK, "resmpc_step on valid arguments: %s",
                   resmpc_status_name(ret));
        FZ_REQUIRE((ret == RESMPC_OK) == found, "resmpc_step: status %d, a feasible horizon: %d", ret, found);
        for (k = 0; k < RESMPC_N; ++k) {
            FZ_REQUIRE(r->status_h[k] != RESMPC_ERR_NONFINITE && r->status_h[k] != RESMPC_ERR_OUTSIDE_X
                       && r->status_h[k] != RESMPC_ERR_BAD_Q && r->status_h[k] != RESMPC_ERR_NULL
                       && r->status_h[k] != RESMPC_ERR_ARG,
                       "resmpc_step: status_h[%d] = %s on valid arguments", k, resmpc_status_name(r->status_h[k]));
            FZ_REQUIRE(k == 0 || fb != 0 || r->status_h[k] == RESMPC_ERR_BAD_HORIZON,
                       "feedback %d not compiled in: status_h[%d] = %s", kind, k, resmpc_status_name(r->status_h[k]));
            if (first < 0 && r->status_h[k] == RESMPC_OK
                && r->cost_h[k] <= best + RESMPC_COST_TIE_REL * (1.0 + fabs(best))) {
                first = k;
            }
        }
        if (found) {
            FZ_REQUIRE(r->n_t == first + 1, "resmpc_step chose n_t %d, the least-cost rule gives %d", r->n_t,
                       first + 1);
            FZ_REQUIRE(same_double(r->cost, r->cost_h[first]), "resmpc_step: cost %.17g, cost_h %.17g", r->cost,
                       r->cost_h[first]);
        }
    }
    if (ret != RESMPC_OK) {
        fallback_ref(q, x0, v.q_ok && v.finite, ref);
        check_fallback(r->u, ref, ret, "resmpc_step");
    }
}

/* the tie rule of resmpc_step over its per-horizon results, horizon k replaced by (st, cost): the chosen n_t,
   0 if none is RESMPC_OK */
FZ_UNUSED static int tie_choice_with(const resmpc_step_result *r, int k, int st, double cost)
{
    double best = 0.0, c;
    int j, found = 0;
    for (j = 0; j < RESMPC_N; ++j) {
        c = j == k ? cost : r->cost_h[j];
        if ((j == k ? st : r->status_h[j]) == RESMPC_OK && (!found || c < best)) {
            best = c;
            found = 1;
        }
    }
    for (j = 0; found && j < RESMPC_N; ++j) {
        c = j == k ? cost : r->cost_h[j];
        if ((j == k ? st : r->status_h[j]) == RESMPC_OK && c <= best + RESMPC_COST_TIE_REL * (1.0 + fabs(best))) {
            return j + 1;
        }
    }
    return 0;
}

FZ_UNUSED static void prefill(void *p, size_t n, unsigned pattern)
{
    static const unsigned char bytes[4] = {0xff, 0x00, 0xa5, 0x7f};
    memset(p, bytes[pattern & 3u], n);
}

#endif /* RESMPC_FUZZ_CHECKS_H */
