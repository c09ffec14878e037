/* resmpc_data.h -- the generated tables' types and declarations (fixed source: codegen/c/resmpc_data.h).
 * The definitions are generated into resmpc_data.c by `resmpc codegen`. */
#ifndef RESMPC_DATA_H
#define RESMPC_DATA_H

#include "resmpc.h"

#define RESMPC_ROW_STRIDE (RESMPC_NX + 5)  /* clip row: H_r, c0, gp_max, gp_min, gn_max, gn_min */
#define RESMPC_OUTSIDE_TOL 1e-9            /* x0 in X up to this (as runtime/control/reference.py) */
#ifndef RESMPC_SINGLE_PRECISION
#define RESMPC_COST_TIE_REL 1e-9           /* tie rule of runtime/control/reference.py */
#define RESMPC_BOUND_TOL 1e-7              /* resmpc_step: a horizon shorter than the chosen one stops once its cost
                                              bound exceeds the best cost by the tie margin + this (1 + |best|) */
#else                                      /* float: costs equal in exact arithmetic differ by ~1e-6 relative */
#define RESMPC_COST_TIE_REL 1e-5
#define RESMPC_BOUND_TOL 1e-4
#endif

/* Per grid point q = i_omega * n_y + i_y. Uncertified points: certified = 0, no tables. */
typedef struct {
    int certified;
    int i_omega;
    int i_y;
    resmpc_real omega;                       /* omega level (upper bound of the cell) */
    resmpc_real ynorm;                       /* ||y|| level (upper cell edge) */
    resmpc_real K[RESMPC_NU][RESMPC_NX];     /* fallback / terminal gain, u = K x */
    resmpc_real QN[RESMPC_NX][RESMPC_NX];    /* terminal weight */
    /* N_t = 1 interval clip (offline/clip_tables.py) */
    int n_rows;                         /* facets of the terminal set X_N^q */
    int n_a;                            /* dA vertices */
    const resmpc_real *rows;                 /* n_rows x RESMPC_ROW_STRIDE */
    const unsigned char *gzero;         /* 1: some g_jr == 0 (row needs c_r >= 0); 0 pointer: none */
    const resmpc_real *Av;                   /* n_a x NX x NX: A + dA_i */
    resmpc_real kv[RESMPC_NX];               /* unconstrained minimiser v* = kv x0 */
} resmpc_point;

extern const resmpc_point resmpc_points[RESMPC_NQ];
extern const resmpc_real resmpc_A[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_B[RESMPC_NX][RESMPC_NU];
extern const resmpc_real resmpc_Q[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_R[RESMPC_NU][RESMPC_NU];
extern const resmpc_real resmpc_x_min[RESMPC_NX];
extern const resmpc_real resmpc_x_max[RESMPC_NX];
extern const resmpc_real resmpc_u_min[RESMPC_NU];
extern const resmpc_real resmpc_u_max[RESMPC_NU];
extern const resmpc_real resmpc_omega_levels[RESMPC_N_OMEGA];
/* for bindings: {NX, NU, NQ, N, N_OMEGA, N_Y, SUBSTEPS, DET_WINDOW}, certified flags, sha256 fingerprint of the sets
 * (codegen/emit.py sets_fingerprint) */
extern const int resmpc_dimensions[8];
extern const unsigned char resmpc_certified[RESMPC_NQ];
extern const char resmpc_sets_fingerprint[65];
extern const resmpc_real resmpc_ynorm_levels[RESMPC_N_Y];
/* detector (docs/FORMULATION.md section 5): sub-step model, filter covariances, threshold, omega margin */
extern const resmpc_real resmpc_det_As[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_det_Bs[RESMPC_NX][RESMPC_NU];
extern const resmpc_real resmpc_det_Qf[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_det_Rf[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_det_P0[RESMPC_NX][RESMPC_NX];
extern const resmpc_real resmpc_det_threshold;
extern const resmpc_real resmpc_det_margin;
extern const int resmpc_det_lag;           /* kind "lag": L (RESMPC_DET_LAG); 0 otherwise */
/* the grid-point selection resmpc_controller_init puts in the state ([detector] selection, hold_boost, hold_decay) */
extern const int resmpc_det_selection;     /* RESMPC_SELECT_PAPER or RESMPC_SELECT_HOLD (resmpc.h) */
extern const resmpc_real resmpc_det_hold_boost;
extern const resmpc_real resmpc_det_hold_decay;
extern const resmpc_real resmpc_det_hold_start;  /* omega_held at init */

/* Exact N_t = 1 problem at a certified point for a validated x0 (finite, in X), single input.
 * RESMPC_OK: *v, *cost set; RESMPC_INFEASIBLE: *v = *cost = 0;
 * RESMPC_ERR_BAD_HORIZON when RESMPC_HAVE_CLIP is 0 (more than one input: resmpc_vqp_solve). */
int resmpc_clip_solve(const resmpc_point *p, const resmpc_real *x0, resmpc_real *v, resmpc_real *cost);

#if !RESMPC_HAVE_CLIP
/* More than one input: the exact N_t = 1 problem as a small dense QP on DAQP (resmpc_vqp.c; tables of
 * resmpc.offline.vqp_tables, docs/CODEGEN.md). Per certified q (uncertified: all zero). */
typedef struct {
    int n_rows;                         /* facets of X_N^q */
    int n_a;                            /* dA vertices */
    int n_g;                            /* reduced rows G_k v <= c_grow[k] (duplicates dropped) */
    const resmpc_real *hc;                   /* n_rows x (NX + 1): H_r, c0_r = h_r - |H_r| delta */
    const unsigned char *gzero;         /* 1: some G_jr == 0 (facet needs c_r >= 0); 0 pointer: none */
    const resmpc_real *Av;                   /* n_a x NX x NX: A + dA_i */
    const int *grow;                    /* n_g: facet of row k */
    const resmpc_real *G;                    /* n_g x NU: H_r (B + dB_j) (acceptance check) */
    const resmpc_real *M;                    /* (NU + n_g) x NU: normalised LDP rows, the U box first */
    const resmpc_real *scaling;              /* NU + n_g */
    resmpc_real Rinv[RESMPC_NU * (RESMPC_NU + 1) / 2];  /* inverse Cholesky factor of the Hessian, packed upper */
    resmpc_real V[RESMPC_NU][RESMPC_NX];     /* LDP v = V x0 */
} resmpc_vqp;

extern const resmpc_vqp resmpc_vqp_points[RESMPC_NQ];

/* Exact N_t = 1 problem (m > 1) at grid point q for a validated x0 (finite, in X). RESMPC_OK: v (NU),
 * *cost, *iterations (DAQP's) set; else v = 0, *cost = 0 and RESMPC_INFEASIBLE, RESMPC_ERR_ITER
 * (iteration cap), RESMPC_ERR_SOLVER (acceptance check failed) or RESMPC_ERR_BAD_Q. */
int resmpc_vqp_solve(int q, const resmpc_real *x0, resmpc_real *v, resmpc_real *cost, int *iterations);
#endif

#endif /* RESMPC_DATA_H */
