/* Scriptable resmpc_df_solve: status, cost, input and iterations per n_t (tests only). */
#include "resmpc.h"
#include "mock_df.h"

int mock_status[RESMPC_N + 1];
double mock_cost[RESMPC_N + 1];
double mock_u[RESMPC_N + 1];
int mock_iter[RESMPC_N + 1];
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
    }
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
