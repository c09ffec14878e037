/* resmpc_detector.h -- internal header of the residual detector (fixed source: codegen/c/resmpc_detector.c): the
 * Kalman-filter sub-step and its chi2 / GLR / lag tests on the filter fields of resmpc_controller (x, P, lag),
 * for resmpc_control.c. Not installed: a caller owns and initialises the state through resmpc.h only. */
#ifndef RESMPC_DETECTOR_H
#define RESMPC_DETECTOR_H

#include "resmpc.h"

/* Link names. The prefix map (resmpc_prefix.h, rendered from resmpc.capi.symbols) renames the exported API
 * only, so these internal names are pasted onto the mapped name resmpc_control: resmpc_control_det_* by default,
 * NAME_control_det_* under `resmpc codegen --prefix NAME` (every global symbol keeps the prefix, and two
 * controllers still link into one image). */
#define RESMPC_DET_PASTE_(a, b) a##b
#define RESMPC_DET_PASTE(a, b) RESMPC_DET_PASTE_(a, b)
#define resmpc_det_finite RESMPC_DET_PASTE(resmpc_control, _det_finite)
#define resmpc_det_start RESMPC_DET_PASTE(resmpc_control, _det_start)
#define resmpc_det_valid RESMPC_DET_PASTE(resmpc_control, _det_valid)
#define resmpc_det_substep RESMPC_DET_PASTE(resmpc_control, _det_substep)

/* 1 when the k entries of v are finite, else 0. */
int resmpc_det_finite(const resmpc_real *v, int k);

/* Start the filter at y: x = y (non-finite entries as 0; y NULL: x = 0), P = P0, no pending lag sub-step.
 * Returns RESMPC_OK. */
int resmpc_det_start(resmpc_controller *c, const resmpc_real *y);

/* 1 when the filter fields are in their domain (finite x, P symmetric positive definite, lag slots valid),
 * else 0 (a corrupted or uninitialised state: the caller re-initialises). */
int resmpc_det_valid(const resmpc_controller *c);

/* One sub-step of the filter and its test at the measurement y (RESMPC_NX entries) with the input c->u_prev:
 * *stat, *alarm (0 unless decided), res = the residual (0 when skipped), *decided = 1 when an alarm was decided
 * (kind "lag": 0 in its first RESMPC_DET_LAG sub-steps). Returns 0, RESMPC_DET_NONFINITE (y not usable: predict
 * only, no alarm) or RESMPC_DET_NUMERIC (S or the updated P not positive definite, or an overflow: the caller
 * resets). */
int resmpc_det_substep(resmpc_controller *c, const resmpc_real *y, resmpc_real *stat, unsigned char *alarm, resmpc_real *res,
                       int *decided);

#endif /* RESMPC_DETECTOR_H */
