/* Test double of codegen/c/resmpc_df.h (tests/c/mock_df.c), for resmpc_ctest_mockdf. */
#ifndef RESMPC_DF_H
#define RESMPC_DF_H
#include "resmpc.h"      /* resmpc_df_warm */
int resmpc_df_solve(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations);
int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost,
                       int *iterations);
int resmpc_df_solve_below(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, resmpc_real *u0,
                          resmpc_real *cost, int *iterations);
int resmpc_df_solve_limited(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, int max_rounds,
                            int max_work, resmpc_real *u0, resmpc_real *cost, int *iterations);
int resmpc_df_last_info(int *rounds, int *cuts, resmpc_real *farkas);
int resmpc_df_last_work(int *work);
#endif
