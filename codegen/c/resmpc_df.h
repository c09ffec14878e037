/* Disturbance-feedback horizons N_t >= 2 (the paper's method): exact constraint-generation solver on
 * z = (v, M) with DAQP's dual active-set core (codegen/c/resmpc_df.c; formulation: docs/DF_SOLVER.md).
 * Sizes and settings come from the generated resmpc_df_config.h (resmpc.codegen.df_tables). */
#ifndef RESMPC_DF_H
#define RESMPC_DF_H

#include "resmpc_status.h"     /* status codes + the symbol prefix map */
#include "resmpc_real.h"       /* resmpc_real, used by the generated configuration */
#include "resmpc_df_config.h"
#include "resmpc_df_warm.h"    /* resmpc_df_warm: the caller-owned cut pool */

#ifdef __cplusplus
extern "C" {
#endif

/* Solve the DF problem of grid point q, horizon n_t (2..N) at x0 (RESMPC_DF_NX entries), cold start
   (deterministic, history independent). u0 = v_0 (RESMPC_DF_NU entries), cost = docs/FORMULATION.md §4 cost (x0'Qx0
   included), iterations = DAQP iterations over all rounds; all written, 0 unless RESMPC_OK.
   Returns RESMPC_OK, RESMPC_INFEASIBLE (proved by a Farkas vector checked here), RESMPC_ERR_ITER (round
   cap), RESMPC_ERR_SOLVER, RESMPC_ERR_BAD_HORIZON, RESMPC_ERR_BAD_Q, RESMPC_ERR_NONFINITE,
   RESMPC_ERR_NULL. x0 is not checked against X (resmpc_solve does that). Not reentrant (one static
   workspace sized for the largest (q, n_t)). */
int resmpc_df_solve(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations);

/* As resmpc_df_solve, starting from (and updating) the cut pool in w. */
int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost,
                       int *iterations);

/* As resmpc_df_solve_ws (w NULL: a cold start, w not touched), stopping early with RESMPC_DOMINATED once a
   lower bound on this horizon's optimal cost (weak duality on the current relaxation, docs/DF_SOLVER.md)
   exceeds `bound`: then *cost is that lower bound, u0 is 0, and the horizon cannot be the cheapest for a
   caller whose best cost so far is below `bound`. bound = +Inf (or NaN): no early stop, as resmpc_df_solve_ws. */
int resmpc_df_solve_below(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, resmpc_real *u0,
                          resmpc_real *cost, int *iterations);

/* As resmpc_df_solve_below within a budget: at most max_rounds rounds and about max_work work (0: the solver's
   own caps only). Work counts the multiply-adds of the solver's dominant loops (DAQP's iterations over its rows,
   right-hand sides, cut rows, prediction, separation, the dual bound; docs/DF_SOLVER.md), a deterministic
   proxy of its run time: a solve stops at the first check past the budget, so it exceeds it by at most one
   round's prediction and separation and one DAQP iteration. Out of budget: RESMPC_BUDGET, u0 and cost 0, the cuts found so far kept
   in w. A negative limit: RESMPC_ERR_ARG. */
int resmpc_df_solve_limited(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, int max_rounds,
                            int max_work, resmpc_real *u0, resmpc_real *cost, int *iterations);

/* The work of the last solve (as counted for max_work, whether or not it was limited). */
int resmpc_df_last_work(int *work);

/* Empty pool. Returns RESMPC_OK or RESMPC_ERR_NULL. */
int resmpc_df_warm_reset(resmpc_df_warm *w);

/* 1 if (q, n_t) has DF data, 0 otherwise */
int resmpc_df_available(int q, int n_t);

/* Diagnostics of the last solve: robust-row rounds, cuts in the relaxation, Farkas margin (infeasible) */
int resmpc_df_last_info(int *rounds, int *cuts, resmpc_real *farkas);

#ifdef __cplusplus
}
#endif

#endif
