/* resmpc_real.h -- the floating type of the controller (fixed source: codegen/c/resmpc_real.h).
 * resmpc_real is double unless RESMPC_SINGLE_PRECISION is defined (then float, and DAQP is built with
 * DAQP_SINGLE_PRECISION so that its c_float is the same type). Every fixed C source, every generated table and
 * every real of the public API uses it; docs/PRECISION.md. The single-precision build compiles our sources with
 * -fsingle-precision-constant (unsuffixed literals are float constants) and <tgmath.h> (sqrt, fabs of a float
 * are sqrtf, fabsf), so no operation is carried out in double (-Wdouble-promotion -Wfloat-conversion). */
#ifndef RESMPC_REAL_H
#define RESMPC_REAL_H

#ifdef RESMPC_SINGLE_PRECISION
typedef float resmpc_real;
#define RESMPC_REAL_BYTES 4
#define RESMPC_REAL_UNIT_ROUNDOFF 5.9604644775390625e-8   /* u = 2^-24 */
#define RESMPC_REAL_BIG 1e30      /* "no value" sentinels and finiteness guards, within the type's range */
#define RESMPC_REAL_TINY 1e-30    /* a positive floor far below any meaningful magnitude */
#ifndef DAQP_SINGLE_PRECISION
#define DAQP_SINGLE_PRECISION
#endif
#else
typedef double resmpc_real;
#define RESMPC_REAL_BYTES 8
#define RESMPC_REAL_UNIT_ROUNDOFF 1.1102230246251565e-16  /* u = 2^-53 */
#define RESMPC_REAL_BIG 1e300
#define RESMPC_REAL_TINY 1e-300
#endif

#endif /* RESMPC_REAL_H */
