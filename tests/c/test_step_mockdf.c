/* resmpc_step / resmpc_solve dispatch with a scripted disturbance-feedback solver
 * (mock_df.c): horizon choice, tie rule, iteration cap, solver errors, fallback.
 * Built from the generated sources with RESMPC_WITH_DF=1 (resmpc_ctest_mockdf). */
#include <math.h>
#include <stdio.h>
#include "resmpc.h"
#include "resmpc_data.h"
#include "check.h"
#include "mock_df.h"

#if RESMPC_HAVE_CLIP && RESMPC_N >= 4   /* the scripted checks are written for one input */
static int find_state(int q, int want_feasible, double *x)
{
    unsigned long st = 777UL;
    int i, s;
    for (i = 0; i < 20000; ++i) {
        resmpc_solution so;
        double scale = want_feasible ? 0.1 : 1.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            st = (st * 1103515245UL + 12345UL) & 0x7fffffffUL;
            x[s] = scale * (resmpc_x_min[s] + (resmpc_x_max[s] - resmpc_x_min[s]) * ((double)st / 2147483648.0));
        }
        resmpc_solve(q, 1, x, &so);
        if (want_feasible ? (so.status == RESMPC_OK && so.cost > 1.0) : so.status == RESMPC_INFEASIBLE) {
            return 1;
        }
    }
    return 0;
}
#endif

int main(void)
{
#if RESMPC_HAVE_CLIP && RESMPC_N >= 4
    int q = -1, k;
    double x[RESMPC_NX], xi[RESMPC_NX], c1, u1;
    resmpc_step_result r;
    resmpc_solution so;
    for (k = 0; k < RESMPC_NQ && q < 0; ++k) {
        if (resmpc_points[k].certified) {
            q = k;
        }
    }
    CHECK(resmpc_has_df() == 1, "built with DF");
    CHECK(find_state(q, 1, x), "no clip-feasible state");
    CHECK(find_state(q, 0, xi), "no clip-infeasible state");
    resmpc_solve(q, 1, x, &so);
    c1 = so.cost;
    u1 = so.u[0];

    /* every DF horizon infeasible -> N_t = 1 */
    mock_reset(RESMPC_INFEASIBLE);
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 1 && r.u[0] == u1 && r.cost == c1, "n_t %d", r.n_t);
    CHECK(mock_calls == RESMPC_N - 1, "df called %d times", mock_calls);
    for (k = 1; k < RESMPC_N; ++k) {
        CHECK(r.status_h[k] == RESMPC_INFEASIBLE && r.cost_h[k] == 0.0, "status_h[%d]", k);
    }

    /* a cheaper DF horizon wins; its input is applied (saturated to U) */
    mock_reset(RESMPC_INFEASIBLE);
    mock_status[3] = RESMPC_OK;
    mock_cost[3] = 0.5 * c1;
    mock_u[3] = resmpc_u_max[0] + 100.0;
    mock_iter[3] = 42;
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 3 && r.cost == 0.5 * c1, "n_t %d", r.n_t);
    CHECK(r.u[0] == resmpc_u_max[0], "DF input saturated to U: %g", r.u[0]);
    CHECK(resmpc_solve(q, 3, x, &so) == RESMPC_OK && so.iterations == 42 && so.cost == 0.5 * c1, "solve 3");

    /* tie rule: costs within 1e-9 (1 + |best|) -> the smaller N_t, even if a larger one is lower */
    mock_reset(RESMPC_INFEASIBLE);
    mock_status[2] = RESMPC_OK;
    mock_cost[2] = 0.5 * c1;
    mock_status[4] = RESMPC_OK;
    mock_cost[4] = 0.5 * c1 * (1.0 - 1e-12);
    mock_u[2] = 0.25;
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 2 && r.u[0] == 0.25, "tie -> n_t %d", r.n_t);
    mock_cost[4] = 0.5 * c1 * (1.0 - 1e-6);      /* clearly cheaper: N_t = 4 */
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 4, "no tie -> n_t %d", r.n_t);
    mock_cost[2] = c1 * (1.0 + 1e-12);           /* tie with N_t = 1 */
    mock_cost[4] = c1;
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 1, "tie with clip -> n_t %d", r.n_t);

    /* iteration cap and solver errors are not feasible; statuses are reported per horizon */
    mock_reset(RESMPC_INFEASIBLE);
    mock_status[2] = RESMPC_ERR_ITER;
    mock_cost[2] = -1e9;
    mock_iter[2] = 4000;
    mock_status[3] = RESMPC_OK;
    mock_cost[3] = NAN;                          /* "solved" with a NaN cost */
    mock_status[4] = RESMPC_OK;
    mock_cost[4] = 0.0;
    mock_u[4] = NAN;                             /* "solved" with a NaN input */
    mock_status[RESMPC_N] = 42;                  /* unknown status */
    CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t == 1 && r.u[0] == u1, "errors ignored, n_t %d", r.n_t);
    CHECK(r.status_h[1] == RESMPC_ERR_ITER && r.status_h[2] == RESMPC_ERR_SOLVER
          && r.status_h[3] == RESMPC_ERR_SOLVER && r.status_h[RESMPC_N - 1] == RESMPC_ERR_SOLVER, "status_h");
    CHECK(r.cost_h[1] == 0.0 && r.cost_h[2] == 0.0 && r.cost_h[3] == 0.0, "cost_h of failures = 0");
    CHECK(resmpc_solve(q, 2, x, &so) == RESMPC_ERR_ITER && so.iterations == 4000 && so.cost == 0.0, "iter");
    CHECK(isfinite(so.u[0]) && so.u[0] >= resmpc_u_min[0] && so.u[0] <= resmpc_u_max[0], "iter u in U");

    /* nothing feasible -> fallback; a feasible DF horizon rescues an infeasible clip */
    mock_reset(RESMPC_ERR_ITER);
    CHECK(resmpc_step(q, xi, &r) == RESMPC_FALLBACK && r.n_t == 0 && r.cost == 0.0, "fallback");
    CHECK(r.status_h[0] == RESMPC_INFEASIBLE && r.status_h[1] == RESMPC_ERR_ITER, "fallback statuses");
    mock_status[RESMPC_N] = RESMPC_OK;
    mock_cost[RESMPC_N] = 123.0;
    mock_u[RESMPC_N] = -0.5;
    CHECK(resmpc_step(q, xi, &r) == RESMPC_OK && r.n_t == RESMPC_N && r.u[0] == -0.5 && r.cost == 123.0, "rescue");

    /* a work budget: the DF horizons run N, N - 1, ... with what the earlier ones left; a horizon over it is
       RESMPC_BUDGET, the later ones are not started, and the choice is among the solved horizons */
    {
        resmpc_budget b;
        mock_reset(RESMPC_OK);
        for (k = 2; k <= RESMPC_N; ++k) {
            mock_cost[k] = c1 * (1.0 - 0.01 * k);     /* N_t = N the cheapest */
            mock_rounds[k] = 3;
            mock_iter[k] = 10;
            mock_u[k] = 0.01 * k;
        }
        b.rounds = 0;
        b.work = 0;
        CHECK(resmpc_step_budget(0, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_OK && r.n_t == RESMPC_N,
              "no limit -> n_t %d", r.n_t);
        CHECK(mock_limits[2][0] == 0 && mock_limits[2][1] == 0, "no limit passed on");
        for (k = 0; k <= RESMPC_N; ++k) {
            mock_limits[k][0] = -1;                  /* -1: not called */
        }
        mock_rounds[RESMPC_N] = 5;                   /* 5 > 4: stopped; N - 1 gets nothing, N - 2 ... neither */
        b.rounds = 4;
        CHECK(resmpc_step_budget(0, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_OK && r.n_t == 1 && r.u[0] == u1,
              "budget -> n_t %d", r.n_t);
        for (k = 1; k < RESMPC_N; ++k) {
            CHECK(r.status_h[k] == RESMPC_BUDGET && r.cost_h[k] == 0.0, "status_h[%d] = %d", k, r.status_h[k]);
        }
        CHECK(mock_limits[RESMPC_N][0] == 4 && mock_limits[RESMPC_N - 1][0] == -1, "limits %d %d",
              mock_limits[RESMPC_N][0], mock_limits[RESMPC_N - 1][0]);
        mock_rounds[RESMPC_N] = 3;                   /* N takes 3 of 7, N - 1 gets 4 and takes 3, N - 2 gets 1 */
        mock_limits[RESMPC_N - 2][0] = -1;
        b.rounds = 7;
        b.work = 25;                                 /* 10 + 10 (the mock's work: its iterations), then 5 left */
        CHECK(resmpc_step_budget(0, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_OK && r.n_t == RESMPC_N,
              "budget, N solved -> n_t %d", r.n_t);
        CHECK(mock_limits[RESMPC_N - 1][0] == 4 && mock_limits[RESMPC_N - 1][1] == 15, "N - 1 limits %d %d",
              mock_limits[RESMPC_N - 1][0], mock_limits[RESMPC_N - 1][1]);
        CHECK(mock_limits[RESMPC_N - 2][0] == 1 && mock_limits[RESMPC_N - 2][1] == 5, "N - 2 limits %d %d",
              mock_limits[RESMPC_N - 2][0], mock_limits[RESMPC_N - 2][1]);
        CHECK(r.status_h[RESMPC_N - 1] == RESMPC_OK && r.status_h[RESMPC_N - 2] == RESMPC_OK
              && r.status_h[RESMPC_N - 3] == RESMPC_BUDGET, "statuses %d %d %d", r.status_h[RESMPC_N - 1],
              r.status_h[RESMPC_N - 2], r.status_h[RESMPC_N - 3]);
        /* N_t = 1 infeasible: 2, 3, ..., N (2 takes 3 of 7, 3 gets 4 and takes 3, 4 gets 1, N is not started) */
        for (k = 0; k <= RESMPC_N; ++k) {
            mock_limits[k][0] = -1;
        }
        b.rounds = 7;
        b.work = 0;
        CHECK(resmpc_step_budget(0, RESMPC_FEEDBACK_FULL, q, xi, &b, &r) == RESMPC_OK && r.n_t == 3,
              "clip infeasible, budget -> n_t %d", r.n_t);
        CHECK(mock_limits[2][0] == 7 && mock_limits[3][0] == 4 && mock_limits[4][0] == 1
              && (RESMPC_N == 4 || mock_limits[RESMPC_N][0] == -1), "ascending limits %d %d %d %d",
              mock_limits[2][0], mock_limits[3][0], mock_limits[4][0], mock_limits[RESMPC_N][0]);
        /* the horizon the last step chose comes first (after N_t = 1), then N, N - 1, ...; the step records its
           choice in the warm state */
        {
            static resmpc_warm w;
            CHECK(resmpc_warm_reset(&w) == RESMPC_OK && w.n_t_last == 0, "reset n_t_last");
            w.n_t_last = 2;
            for (k = 0; k <= RESMPC_N; ++k) {
                mock_limits[k][0] = -1;
            }
            CHECK(resmpc_step_budget(&w, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_OK && r.n_t == RESMPC_N,
                  "hint, budget -> n_t %d", r.n_t);
            CHECK(mock_limits[2][0] == 7 && mock_limits[RESMPC_N][0] == 4 && mock_limits[RESMPC_N - 1][0] == 1
                  && (RESMPC_N == 4 || mock_limits[RESMPC_N - 2][0] == -1), "hint limits %d %d %d %d",
                  mock_limits[2][0], mock_limits[RESMPC_N][0], mock_limits[RESMPC_N - 1][0],
                  mock_limits[RESMPC_N - 2][0]);
            CHECK(w.n_t_last == RESMPC_N, "n_t_last %d", w.n_t_last);
            w.n_t_last = 1000;                       /* out of range: no hint, the same choice */
            CHECK(resmpc_step_budget(&w, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_OK && r.n_t == RESMPC_N
                  && w.n_t_last == RESMPC_N, "bad hint -> n_t %d", r.n_t);
            mock_reset(RESMPC_INFEASIBLE);
            CHECK(resmpc_step_ws(&w, RESMPC_FEEDBACK_FULL, q, xi, &r) == RESMPC_FALLBACK && w.n_t_last == 0,
                  "fallback -> n_t_last %d", w.n_t_last);
        }
        b.rounds = -1;
        CHECK(resmpc_step_budget(0, RESMPC_FEEDBACK_FULL, q, x, &b, &r) == RESMPC_ERR_ARG && r.n_t == 0,
              "negative budget");
        CHECK(isfinite(r.u[0]) && r.u[0] >= resmpc_u_min[0] && r.u[0] <= resmpc_u_max[0], "negative budget: u in U");
    }

    /* the DF solver is never called for invalid arguments */
    mock_reset(RESMPC_OK);
    resmpc_solve(q, RESMPC_N + 1, x, &so);
    resmpc_solve(q, 0, x, &so);
    resmpc_solve(-1, 2, x, &so);
    x[0] = NAN;
    resmpc_step(q, x, &r);
    CHECK(mock_calls == 0, "df called %d times for invalid arguments", mock_calls);
#endif
    printf("resmpc_ctest_mockdf: %d checks, %d failures\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
