/* resmpc_real.h -- the floating type of the controller (fixed source: codegen/c/resmpc_real.h).
 * resmpc_real is double unless RESMPC_SINGLE_PRECISION is defined (then float, and DAQP is built with
 * DAQP_SINGLE_PRECISION so that its c_float is the same type). Every fixed C source and every generated
 * table uses it; docs/PRECISION.md. */
#ifndef RESMPC_REAL_H
#define RESMPC_REAL_H

#ifdef RESMPC_SINGLE_PRECISION
typedef float resmpc_real;
#define RESMPC_REAL_BYTES 4
#ifndef DAQP_SINGLE_PRECISION
#define DAQP_SINGLE_PRECISION
#endif
#else
typedef double resmpc_real;
#define RESMPC_REAL_BYTES 8
#endif

#endif /* RESMPC_REAL_H */
