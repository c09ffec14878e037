/* resmpc_df_warm.h -- the caller-owned warm start of the disturbance-feedback solver (fixed source:
 * codegen/c/). One type for the DF module (resmpc_df.h) and the controller state (resmpc.h), sized by
 * RESMPC_DF_WARM_CUTS: the generated configuration included before it defines it (resmpc_df_config.h, or
 * resmpc_config.h, which carries the same value whether or not the DF horizons are generated); without it
 * the array sizes below do not compile. */
#ifndef RESMPC_DF_WARM_H
#define RESMPC_DF_WARM_H

#include "resmpc_real.h"

/* Up to RESMPC_DF_WARM_CUTS cuts of the last (q, n_t) solved with it (the final working set first, then
   the latest other cuts). Cuts do not depend on x0 (only their right-hand sides do), so the cuts of the
   previous period are valid at the next one, and so is an infeasibility certificate once its margin is
   re-checked with the new right-hand sides (then no QP is solved at all). Initialise with resmpc_df_warm_reset; any content is
   validated before use (another q or n_t, a count out of range or a row that does not exist: not used). */
typedef struct {
  int q, n_t, n_cuts;
  int row[RESMPC_DF_WARM_CUTS];
  unsigned long long signs[RESMPC_DF_WARM_CUTS];   /* bit t set: sign of term t is -1 */
  resmpc_real y[RESMPC_DF_WARM_CUTS];    /* Farkas multipliers of the cuts if the last verdict was infeasible, else 0 */
} resmpc_df_warm;

#endif /* RESMPC_DF_WARM_H */
