/* Scriptable resmpc_df_solve: status, cost, input and iterations per n_t (tests only). */
#include "resmpc.h"
#include "mock_df.h"

int mock_status[RESMPC_N + 1];
double mock_cost[RESMPC_N + 1];
double mock_u[RESMPC_N + 1];
int mock_iter[RESMPC_N + 1];
int mock_rounds[RESMPC_N + 1];       /* rounds a solve takes (resmpc_df_last_info) */
int mock_limits[RESMPC_N + 1][2];    /* the limits resmpc_df_solve_limited was given, -1 when not called */
static int s_last_rounds, s_last_work;
int mock_calls = 0;
int mock_ws_calls = 0;

void mock_reset(int status)
{
    int k;
    for (k = 0; k <= RESMPC_N; ++k) {
        mock_status[k] = status;
        mock_cost[k] = 0.0;
        mock_u[k] = 0.0;
        mock_iter[k] = 0;
        mock_rounds[k] = 1;
        mock_limits[k][0] = -1;
        mock_limits[k][1] = -1;
    }
    s_last_rounds = 0;
    mock_calls = 0;
    mock_ws_calls = 0;
}

int resmpc_df_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{
    int a;
    (void)q;
    (void)x0;
    ++mock_calls;
    if (n_t < 2 || n_t > RESMPC_N) {
        *cost = 0.0;
        *iterations = 0;
        for (a = 0; a < RESMPC_NU; ++a) {
            u0[a] = 0.0;
        }
        return RESMPC_ERR_BAD_HORIZON;
    }
    for (a = 0; a < RESMPC_NU; ++a) {
        u0[a] = mock_u[n_t];
    }
    *cost = mock_cost[n_t];
    *iterations = mock_iter[n_t];
    return mock_status[n_t];
}

/* the warm variant: the same script; counts its calls and marks the pool it was given */

int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const double *x0, double *u0, double *cost,
                       int *iterations)
{
    ++mock_ws_calls;
    w->q = q;
    w->n_t = n_t;
    return resmpc_df_solve(q, n_t, x0, u0, cost, iterations);
}

/* the bounded variant: the same script (never stops early); w may be NULL (cold) */
int resmpc_df_solve_below(resmpc_df_warm *w, int q, int n_t, const double *x0, double bound, double *u0,
                          double *cost, int *iterations)
{
    (void)bound;
    return w ? resmpc_df_solve_ws(w, q, n_t, x0, u0, cost, iterations) : resmpc_df_solve(q, n_t, x0, u0, cost, iterations);
}

/* the budgeted variant: the script, or RESMPC_BUDGET (u0, cost 0) when its rounds or its work (the mock: its
   iterations) exceed a limit; it then reports the limit as used */
int resmpc_df_solve_limited(resmpc_df_warm *w, int q, int n_t, const double *x0, double bound, int max_rounds,
                            int max_work, double *u0, double *cost, int *iterations)
{
    int st = resmpc_df_solve_below(w, q, n_t, x0, bound, u0, cost, iterations), a;
    if (n_t < 2 || n_t > RESMPC_N) {
        return st;
    }
    mock_limits[n_t][0] = max_rounds;
    mock_limits[n_t][1] = max_work;
    s_last_rounds = mock_rounds[n_t];
    s_last_work = *iterations;           /* the mock's work: its iterations */
    if ((max_rounds > 0 && mock_rounds[n_t] > max_rounds) || (max_work > 0 && *iterations > max_work)) {
        s_last_rounds = max_rounds > 0 && mock_rounds[n_t] > max_rounds ? max_rounds : mock_rounds[n_t];
        if (max_work > 0 && *iterations > max_work) {
            s_last_work = max_work;
        }
        *cost = 0.0;
        for (a = 0; a < RESMPC_NU; ++a) {
            u0[a] = 0.0;
        }
        return RESMPC_BUDGET;
    }
    return st;
}

int resmpc_df_last_work(int *work)
{
    *work = s_last_work;
    return RESMPC_OK;
}

int resmpc_df_last_info(int *rounds, int *cuts, double *farkas)
{
    *rounds = s_last_rounds;
    *cuts = 0;
    *farkas = 0.0;
    return RESMPC_OK;
}
