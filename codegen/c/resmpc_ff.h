/* resmpc_ff.h -- fixed-feedback horizons N_t >= 2 on DAQP (fixed source: codegen/c/resmpc_ff.h).
 * NOT IN THE PAPER (docs/FORMULATION.md section 4 option): M_kj = K_q (A + B K_q)^(k-1-j) fixed
 * offline, only the nominal inputs are free. The tables are generated (resmpc_ff_data.c,
 * resmpc_ff_config.h: `resmpc codegen --feedback fixed`). */
#ifndef RESMPC_FF_H
#define RESMPC_FF_H

#include "resmpc_status.h"
#include "resmpc_real.h"
#include "resmpc_ff_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Solve the fixed-feedback problem of grid point q, horizon n_t (2..N) at x0 (length RESMPC_FF_NX).
   u0 = v_0 (RESMPC_FF_NU entries), cost = docs/FORMULATION.md section 4 cost (x0' Q x0 included; 0 unless
   RESMPC_OK), iterations = DAQP iterations (at most RESMPC_FF_MAX_ITER).
   Returns RESMPC_OK / RESMPC_INFEASIBLE / RESMPC_ERR_ITER / RESMPC_ERR_SOLVER / RESMPC_ERR_BAD_HORIZON /
   RESMPC_ERR_BAD_Q / RESMPC_ERR_NONFINITE / RESMPC_ERR_NULL; u0, cost, iterations always written
   (0 unless RESMPC_OK). x0 is not checked against X (resmpc_solve does that).
   Not reentrant (static DAQP workspace and scratch). */
int resmpc_ff_solve(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations);

/* 1 if (q, n_t) has a generated solver, 2 if certified infeasible for every x0 in X, 0 otherwise */
int resmpc_ff_available(int q, int n_t);

#ifdef __cplusplus
}
#endif

#endif /* RESMPC_FF_H */
