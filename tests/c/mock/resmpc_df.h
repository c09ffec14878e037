/* Test double of codegen/c/resmpc_df.h (tests/c/mock_df.c), for resmpc_ctest_mockdf. */
#ifndef RESMPC_DF_H
#define RESMPC_DF_H
#include "resmpc.h"      /* resmpc_df_warm */
int resmpc_df_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations);
int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const double *x0, double *u0, double *cost,
                       int *iterations);
int resmpc_df_solve_below(resmpc_df_warm *w, int q, int n_t, const double *x0, double bound, double *u0,
                          double *cost, int *iterations);
int resmpc_df_solve_limited(resmpc_df_warm *w, int q, int n_t, const double *x0, double bound, int max_rounds,
                            int max_work, double *u0, double *cost, int *iterations);
int resmpc_df_last_info(int *rounds, int *cuts, double *farkas);
int resmpc_df_last_work(int *work);
#endif
