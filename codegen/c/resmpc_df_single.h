/* resmpc_df_single.h -- the disturbance-feedback solver in single precision (fixed source: codegen/c/; included by
 * resmpc_df.c twice when RESMPC_SINGLE_PRECISION is defined: the settings after the generated configuration, the
 * exact check at the end). docs/PRECISION.md derives the margins.
 *
 * Float arithmetic rounds every robust row by about u = 2^-24 times the magnitudes it sums, far above the double
 * build's tolerances (1e-9). Two things keep a float RESMPC_OK inside the exact feasible region (the problem of the
 * double tables at the float x0):
 *   1. every robust row is solved tightened, b -> b - RESMPC_DF_F32_MARGIN (1 + |b|) (DF_TIGHTEN), so the solver's
 *      converged point has slack;
 *   2. before RESMPC_OK, df_check_exact evaluates every robust row of the original (untightened) problem at the
 *      point with a running bound of its rounding error (table rounding, the stage recursion, the sums) and accepts
 *      only rows whose value + bound is <= 0; otherwise the solve ends RESMPC_ERR_SOLVER (tolerance level).
 * Infeasible verdicts are those of the tightened problem (conservative: a state within the margin of the boundary
 * may be called infeasible). */
#ifndef RESMPC_DF_SINGLE_SETTINGS
#define RESMPC_DF_SINGLE_SETTINGS

/* relative tightening of every robust row: b - MARGIN (1 + |b|) */
#ifndef RESMPC_DF_F32_MARGIN
#define RESMPC_DF_F32_MARGIN 1e-4
#endif
#define DF_TIGHTEN(b) ((b) -= RESMPC_DF_F32_MARGIN * (1.0 + fabs(b)))

/* tolerances of the generated configuration (set for double), at float resolution */
#undef RESMPC_DF_VIOL_TOL
#ifdef RESMPC_DF_VIOL_TOL_F32
#define RESMPC_DF_VIOL_TOL RESMPC_DF_VIOL_TOL_F32
#else
#define RESMPC_DF_VIOL_TOL 1e-6
#endif
#undef RESMPC_DF_PROX_TOL
#ifdef RESMPC_DF_PROX_TOL_F32
#define RESMPC_DF_PROX_TOL RESMPC_DF_PROX_TOL_F32
#else
#define RESMPC_DF_PROX_TOL 1e-7
#endif
#undef RESMPC_DF_FARKAS_TOL
#ifdef RESMPC_DF_FARKAS_TOL_F32
#define RESMPC_DF_FARKAS_TOL RESMPC_DF_FARKAS_TOL_F32
#else
#define RESMPC_DF_FARKAS_TOL 1e-5
#endif
#undef RESMPC_DF_PRIMAL_TOL
#ifdef RESMPC_DF_PRIMAL_TOL_F32
#define RESMPC_DF_PRIMAL_TOL RESMPC_DF_PRIMAL_TOL_F32
#else
#define RESMPC_DF_PRIMAL_TOL 1e-6
#endif
/* DAQP's settings (resmpc_df.c df_settings): dual, zero, pivot, progress, singularity, refactorisation */
#define DF_DAQP_DUAL_TOL 1e-6
#define DF_DAQP_ZERO_TOL 1e-7
#define DF_DAQP_PIVOT_TOL 1e-5
#define DF_DAQP_PROG_TOL 1e-7
#define DF_DAQP_SING_TOL 1e-6
#define DF_DAQP_REFACTOR_TOL 1e-5
/* inflation of the screening bounds for their own rounding */
#define DF_DRIFT_INFLATE 1e-5
#define DF_CHECK_EXACT(z) df_check_exact(z)
/* a converged point whose held cuts stay violated (float DAQP's accuracy) goes to the exact check when its scaled
   violation of the tightened rows is at most this */
#ifndef RESMPC_DF_F32_STALL_TOL
#define RESMPC_DF_F32_STALL_TOL 1e-3
#endif
#define DF_STALL_TRY(worst) ((worst) <= RESMPC_DF_F32_STALL_TOL)

#else /* second inclusion: the exact check (after every static of resmpc_df.c) */

/* running error bounds of the stage recursion (df_predict's s_G), and its own copy of the stages */
static resmpc_real s_chk_G[NT + 1][MTERM + 1][NX], s_chk_E[NT + 1][MTERM + 1][NX];

/* gamma_k = k u / (1 - k u) (Higham), doubled for the rounding of the bound's own arithmetic */
static resmpc_real df_gamma(int k)
{
  const resmpc_real ku = (resmpc_real)k * RESMPC_REAL_UNIT_ROUNDOFF;
  return 2.0 * ku / (1.0 - ku);
}

/* 1 when every robust row of the untightened problem provably holds at z (value + rounding bound <= 0) */
static int df_check_exact(const resmpc_real *z)
{
  const resmpc_real u = RESMPC_REAL_UNIT_ROUNDOFF, gs = df_gamma(NX + NU + 2);
  int k, i, l, a, t, r, j, s, nterm[NT + 1];
  for (i = 0; i < NX; ++i) { s_chk_G[0][0][i] = s_x0[i]; s_chk_E[0][0][i] = 0.0; }   /* x0 is exact */
  nterm[0] = 0;
  for (k = 0; k < s_T; ++k) {
    for (t = 0; t <= nterm[k]; ++t) {             /* t = 0: xbar; t >= 1: term t - 1 */
      const resmpc_real *g = s_chk_G[k][t], *e = s_chk_E[k][t];
      for (i = 0; i < NX; ++i) {
        resmpc_real acc = 0.0, mag = 0.0, prop = 0.0;
        for (l = 0; l < NX; ++l) {
          const resmpc_real A = resmpc_df_A[i * NX + l];
          acc += A * g[l]; mag += fabs(A) * fabs(g[l]); prop += fabs(A) * e[l];
        }
        for (a = 0; a < NU; ++a) {
          const resmpc_real B = resmpc_df_B[i * NU + a];
          const resmpc_real zz = t == 0 ? z[k * NU + a] : z[s_idx[k][s_tj[t - 1]][a][s_ts[t - 1]]];
          acc += B * zz; mag += fabs(B) * fabs(zz);
        }
        s_chk_G[k + 1][t][i] = acc;
        s_chk_E[k + 1][t][i] = prop * (1.0 + 2.0 * u) + gs * mag;
      }
    }
    for (t = nterm[k]; t < nterm[k] + s_nw; ++t)   /* new terms: w_k's own response e_s, exact */
      for (i = 0; i < NX; ++i) { s_chk_G[k + 1][1 + t][i] = i == s_ts[t] ? 1.0 : 0.0; s_chk_E[k + 1][1 + t][i] = 0.0; }
    nterm[k + 1] = nterm[k] + s_nw;
  }
  for (r = 0; r < s_nr; ++r) {
    int kk = 0, ia = 0, kind;
    resmpc_real sg = 0.0, f[NX], b, val, mag, prop = 0.0;
    kind = df_row_def(r, &kk, &ia, &sg, f, &b);    /* the original b (not DF_TIGHTEN) */
    if (kind == 0) {
      int nt = 0;
      val = sg * z[kk * NU + ia] - b;
      mag = fabs(z[kk * NU + ia]) + fabs(b);
      for (j = 0; j < kk; ++j) for (s = 0; s < NX; ++s) {
        resmpc_real m;
        if (!(s_w[s] > 0.0)) continue;
        m = fabs(z[s_idx[kk][j][ia][s]]);
        val += s_w[s] * m; mag += s_w[s] * m; ++nt;
      }
      if (val + df_gamma(nt + 4) * mag > 0.0) return 0;
    } else {
      const resmpc_real *G = s_chk_G[kk][0], *E = s_chk_E[kk][0];
      resmpc_real e0 = 0.0, m0 = 0.0;
      for (i = 0; i < NX; ++i) { e0 += f[i] * G[i]; m0 += fabs(f[i]) * fabs(G[i]); prop += fabs(f[i]) * E[i]; }
      val = e0 - b;
      mag = m0 + fabs(b);
      for (t = 0; t < nterm[kk]; ++t) {
        resmpc_real et = 0.0, mt = 0.0, pt = 0.0;
        G = s_chk_G[kk][1 + t]; E = s_chk_E[kk][1 + t];
        for (i = 0; i < NX; ++i) { et += f[i] * G[i]; mt += fabs(f[i]) * fabs(G[i]); pt += fabs(f[i]) * E[i]; }
        val += s_gw[t] * fabs(et); mag += s_gw[t] * mt; prop += s_gw[t] * pt;
      }
      if (val + df_gamma(NX + nterm[kk] + 4) * mag + prop * (1.0 + df_gamma(NX + nterm[kk] + 4)) > 0.0) return 0;
    }
  }
  return 1;
}

#endif
