/* resmpc_ff_tables.h -- types of the generated fixed-feedback tables (fixed source: codegen/c/).
 * Shared by the glue (resmpc_ff.c) and the generated data (resmpc_ff_data.c). */
#ifndef RESMPC_FF_TABLES_H
#define RESMPC_FF_TABLES_H

#include "resmpc_ff.h"

/* One solvable (q, N_t): the LDP that DAQP's setup would compute, condensed offline
 * (resmpc.codegen.ff_tables, maths in resmpc.offline.ldp). */
typedef struct {
  int nv, nr;                        /* variables (N_t m), constraint rows */
  resmpc_real c;                          /* constant cost term */
  const resmpc_real *M, *scaling;         /* LDP rows (nr x nv, normalised) and their scaling */
  const resmpc_real *du0, *dl0, *Du, *Dl; /* d_upper = du0 + Du x0, d_lower = dl0 + Dl x0 (nr x nx) */
  const resmpc_real *Rinv;                /* inverse Cholesky factor of H, packed upper (DAQP layout) */
  const resmpc_real *V, *v0;              /* v = V x0 + v0 (nv x nx; v0 0 = zero) */
  const resmpc_real *H, *F, *f0, *Y, *y1; /* cost 1/2 x'Hx + (F x0 + f0)'x + x0'Y x0 + y1'x0 + c */
} resmpc_ff_problem;

/* avail: 1 = solver p, 2 = certified infeasible for every x0 in X, 0 = none */
typedef struct { const resmpc_ff_problem *p; int avail; } resmpc_ff_entry;

/* q-major, N_t = 1..RESMPC_FF_N */
extern const resmpc_ff_entry resmpc_ff_table[RESMPC_FF_NQ * RESMPC_FF_N];
extern const unsigned char resmpc_ff_certified[RESMPC_FF_NQ];

#endif /* RESMPC_FF_TABLES_H */
