/* Disturbance-feedback horizons N_t >= 2: exact constraint generation on z = (v, M) with DAQP's dual
 * active-set core (the algorithm of runtime/control/df_reference.py; formulation in docs/DF_SOLVER.md).
 *
 * Per call: the relaxation (implied simple bounds + cuts) is solved as a DAQP LDP whose Hessian is Hv
 * on v and EPS_PROX on M (a proximal step, M has no cost; EPS_PROX_FINAL from the first point that satisfies
 * every robust row); the exact separation oracle evaluates every
 * robust row at z and adds the cuts of the most violated rows; stop at a scaled violation <= VIOL_TOL
 * with a converged proximal step. The robust rows are not stored: per round the nominal prediction
 * xbar_k and the closed-loop disturbance responses Phi_kj = dx_k/dw_j (n x n) are formed from z once,
 * and row r (f'x_k <= b) is f'xbar_k - b + sum_{j,s} wbar_s |f'Phi_kj e_s| (terminal f = row of H), so
 * the RAM does not grow with the number of terminal facets. The cut pool holds at most
 * RESMPC_DF_MAX_CUTS cuts (the LDP's capacity): when full, the cuts outside DAQP's working set are
 * dropped (exactness does not depend on the pool: every OK point is checked against every robust row,
 * every infeasible verdict by a Farkas vector of the cuts held). An infeasible relaxation is proved by
 * a Farkas vector (DAQP's ray or phase-1 multipliers) whose margin is checked here with the exact box
 * minimum. No malloc, no recursion, no VLAs, no stdio; bounded loops (RESMPC_DF_MAX_ROUNDS, the pool
 * capacity, DAQP iteration limit). */
#include "resmpc_df.h"
#include "resmpc_real.h"   /* before daqp.h: selects c_float */
#include "daqp.h"
#include "resmpc_daqp_ws.h"

#include <tgmath.h>   /* type-generic: sqrt, fabs in resmpc_real (no promotion in the float build) */
#include <stddef.h>

#define NX RESMPC_DF_NX
#define NU RESMPC_DF_NU
#define NT RESMPC_DF_N
#define MZ RESMPC_DF_MAX_NZ
#define MW (MZ + 1)                                   /* LDP width (phase 1 adds the slack t) */
#define MROWS (MW + RESMPC_DF_MAX_CUTS)               /* simple bounds + cuts */
#define MTERM RESMPC_DF_MAX_TERMS
#define KSEL RESMPC_DF_CUTS_PER_ROUND
#define DF_INF 1e30

#ifdef RESMPC_SINGLE_PRECISION
#include "resmpc_df_single.h"   /* float: tolerances, tightened rows, the exact check of an OK point (docs/PRECISION.md) */
static int df_check_exact(const resmpc_real *z);
#else
#define DF_TIGHTEN(b) ((void)0)                  /* the rows as they are */
#define DF_CHECK_EXACT(z) 1                      /* the point's rows were evaluated at VIOL_TOL */
#define DF_STALL_TRY(worst) 0                    /* a stalled point is not accepted */
#define DF_DAQP_DUAL_TOL 1e-12
#define DF_DAQP_ZERO_TOL 1e-11
#define DF_DAQP_PIVOT_TOL 1e-8
#define DF_DAQP_PROG_TOL 1e-14
#define DF_DAQP_SING_TOL 3.7e-11
#define DF_DAQP_REFACTOR_TOL 1e-9
#define DF_DRIFT_INFLATE 1e-12
#endif

/* DAQP must be built in the controller's precision (c_float == resmpc_real) */
typedef char df_c_float_is_real[sizeof(c_float) == sizeof(resmpc_real) ? 1 : -1];
typedef char df_terms_fit_mask[MTERM <= 64 ? 1 : -1];
/* after dropping the cuts outside the working set (at most MW rows) a whole round of cuts fits */
typedef char df_pool_fits_a_round[RESMPC_DF_MAX_CUTS >= MW + KSEL ? 1 : -1];
typedef char df_warm_fits_pool[RESMPC_DF_WARM_CUTS <= RESMPC_DF_MAX_CUTS ? 1 : -1];

/* ---------------------------------------------------------------- per-call problem data (static) */
static int s_nz, s_nv, s_nr, s_T, s_nin, s_nst;       /* sizes; rows: input, state, terminal in this order */
static int s_idx[NT][NT][NU][NX];                     /* position of M_kj[a, s] in z, -1 none */
static resmpc_real s_lo[MW], s_hi[MW], s_w[NX];
static resmpc_real s_Ap[NT + 1][NX][NX];                   /* A^p */
static resmpc_real s_xf[NT + 1][NX];                       /* A^k x0 (free response) */
static resmpc_real s_G[NT + 1][MTERM + 1][NX];             /* stage k at z: xbar_k, dx_k/dw_j e_s per term (df_predict) */
static resmpc_real s_gw[MTERM];                            /* wbar_s of term t */
static int s_tj[MTERM], s_ts[MTERM], s_nw;            /* term t = (j, s); s_nw: components with wbar_s > 0 */
static int s_nterm[NT + 1];                           /* terms of stage k */
static const resmpc_df_pair *s_pair;
static const resmpc_real *s_x0;
static int s_q;

/* cut pool of the current solve */
static int s_nc;
static int s_crow[RESMPC_DF_MAX_CUTS];
static unsigned long long s_cmask[RESMPC_DF_MAX_CUTS];
static resmpc_real s_cutrhs[RESMPC_DF_MAX_CUTS];           /* right-hand sides of the cuts at this x0 */

/* DAQP LDP workspace */
static resmpc_real s_M[RESMPC_DF_MAX_CUTS * MW], s_du[MROWS], s_dl[MROWS], s_scal[MROWS], s_Mu[MROWS];
static int s_sense[MROWS];
static resmpc_real s_Rinv[MW * (MW + 1) / 2];
static resmpc_real s_v[MW + 1], s_u[MW + 1], s_xold[MW + 1], s_lam[MW + 1], s_lam_star[MW + 1], s_D[MW + 1];
static resmpc_real s_xldl[MW + 1], s_zldl[MW + 1], s_L[(MW + 1) * (MW + 2) / 2];
static int s_WS[MW + 1], s_prox[MW + 1];
static resmpc_real s_f[MW], s_z[MW], s_c[MW], s_Rv[NT * NU][NT * NU];
static DAQPSettings s_settings;
static DAQPWorkspace s_work;
static int s_last_rounds, s_last_cuts, s_last_pruned;
static resmpc_real s_last_farkas;

/* the caller's budget of the solve in progress (resmpc_df_solve_limited): rounds and work, 0 = none. Work counts
   the multiply-adds of the loops that dominate a solve (DAQP's iterations over its rows, the right-hand sides, the
   cuts' LDP rows, prediction and separation, the dual bound); s_used_work is that of the solve so far. */
static int s_cap_rounds, s_cap_work, s_used_work;

static void df_spend(int w)                  /* saturating: an uncapped solve may count past INT_MAX */
{
  s_used_work = s_used_work > 2147483647 - w ? 2147483647 : s_used_work + w;
}

static int df_finite(resmpc_real a) { return a == a && a < RESMPC_REAL_BIG && a > -RESMPC_REAL_BIG; }

static void df_settings(DAQPSettings *s)
{
  (void)resmpc_daqp_settings(s, RESMPC_DF_PRIMAL_TOL, DF_DAQP_DUAL_TOL, DF_DAQP_ZERO_TOL, DF_DAQP_PIVOT_TOL,
                             DF_DAQP_PROG_TOL, 10, RESMPC_DF_DAQP_ITER, 1e30, 1e-6, DF_DAQP_SING_TOL,
                             DF_DAQP_REFACTOR_TOL);
}

/* the workspace DAQP's setup would build, on our static buffers (cold: empty working set) */
static void df_workspace(int n)
{
  resmpc_daqp_buffers b;
  int i;
  b.M = s_M; b.dupper = s_du; b.dlower = s_dl; b.scaling = s_scal; b.Mu = s_Mu; b.Rinv = s_Rinv;
  b.sense = s_sense; b.v = s_v; b.u = s_u; b.xold = s_xold; b.lam = s_lam; b.lam_star = s_lam_star;
  b.D = s_D; b.xldl = s_xldl; b.zldl = s_zldl; b.L = s_L; b.WS = s_WS; b.prox_mask = s_prox;
  (void)resmpc_daqp_workspace(&s_work, &b, &s_settings, n, 0);
  s_work.ms = n;                                      /* the simple bounds of every variable */
  for (i = 0; i <= MW; ++i) { s_u[i] = 0.0; s_xold[i] = 0.0; s_lam[i] = 0.0; s_lam_star[i] = 0.0; }
}

/* ---------------------------------------------------------------- robust rows (recomputed, not stored) */

static int df_build(int q, int T, const resmpc_real *x0)
{
  const resmpc_df_point *pt = &resmpc_df_points[q];
  int k, j, a, s, i, p, pos;
  s_q = q; s_T = T; s_nv = T * NU; s_x0 = x0;
  for (s = 0; s < NX; ++s) {
    s_w[s] = pt->wbar[s];
  }
  pos = s_nv;
  for (k = 0; k < NT; ++k) {
    for (j = 0; j < NT; ++j) {
      for (a = 0; a < NU; ++a) {
        for (s = 0; s < NX; ++s) {
          s_idx[k][j][a][s] = -1;
        }
      }
    }
  }
  for (k = 1; k < T; ++k) {
    for (j = 0; j < k; ++j) {
      for (a = 0; a < NU; ++a) {
        for (s = 0; s < NX; ++s) {
          if (s_w[s] > 0.0) {
            s_idx[k][j][a][s] = pos++;
          }
        }
      }
    }
  }
  s_nz = pos;
  if (s_nz > MZ) {
    return 0;
  }
  s_nw = 0;
  pos = 0;
  for (j = 0; j < T; ++j) {
    for (s = 0; s < NX; ++s) {
      if (s_w[s] > 0.0) {
        s_tj[pos] = j;
        s_ts[pos] = s;
        s_gw[pos] = s_w[s];
        ++pos;
        if (j == 0) {
          ++s_nw;
        }
      }
    }
  }
  /* rows: input box k = 0..T-1, state box k = 1..T-1, terminal k = T (offline/df_rows.robust_rows) */
  s_nin = 2 * T * NU; s_nst = 2 * NX * (T - 1);
  s_nr = s_nin + s_nst + pt->nf;
  for (i = 0; i < NX; ++i) {
    for (j = 0; j < NX; ++j) {
      s_Ap[0][i][j] = i == j ? 1.0 : 0.0;
    }
  }
  for (p = 1; p <= T; ++p) {
    for (i = 0; i < NX; ++i) {
      for (j = 0; j < NX; ++j) {
        resmpc_real acc = 0.0;
        for (k = 0; k < NX; ++k) {
          acc += s_Ap[p - 1][i][k] * resmpc_df_A[(k * NX) + j];
        }
        s_Ap[p][i][j] = acc;
      }
    }
  }
  for (p = 0; p <= T; ++p) {
    for (i = 0; i < NX; ++i) {
      resmpc_real acc = 0.0;
      for (j = 0; j < NX; ++j) {
        acc += s_Ap[p][i][j] * x0[j];
      }
      s_xf[p][i] = acc;
    }
  }
  /* implied simple bounds */
  for (k = 0; k < T; ++k) {
    for (a = 0; a < NU; ++a) {
      s_lo[(k * NU) + a] = resmpc_df_u_min[a];
      s_hi[(k * NU) + a] = resmpc_df_u_max[a];
    }
  }
  for (k = 1; k < T; ++k) {
    for (j = 0; j < k; ++j) {
      for (a = 0; a < NU; ++a) {
        for (s = 0; s < NX; ++s) {
          if (s_idx[k][j][a][s] >= 0) {
            resmpc_real bnd = (resmpc_df_u_max[a] - resmpc_df_u_min[a]) / (2.0 * s_w[s]);
            s_lo[s_idx[k][j][a][s]] = -bnd;
            s_hi[s_idx[k][j][a][s]] = bnd;
          }
        }
      }
    }
  }
  return 1;
}

/* row r: kind 0 input (stage k, component *ia, sign *sg), 1 state box / 2 terminal (stage k, f, bound *b) */
static int df_row_def(int r, int *k, int *ia, resmpc_real *sg, resmpc_real *f, resmpc_real *b)
{
  const resmpc_df_point *pt;
  int i;
  if (r < s_nin) {
    *k = r / (2 * NU); *ia = (r / 2) - (*k * NU); *sg = r % 2 == 0 ? 1.0 : -1.0;
    *b = r % 2 == 0 ? resmpc_df_u_max[*ia] : -resmpc_df_u_min[*ia];
    return 0;
  }
  for (i = 0; i < NX; ++i) {
    f[i] = 0.0;
  }
  if (r < s_nin + s_nst) {
    int rr = (r - s_nin) % (2 * NX);
    *k = 1 + ((r - s_nin) / (2 * NX));
    f[rr / 2] = rr % 2 == 0 ? 1.0 : -1.0;
    *b = rr % 2 == 0 ? resmpc_df_x_max[rr / 2] : -resmpc_df_x_min[rr / 2];
    return 1;
  }
  pt = &resmpc_df_points[s_q];
  *k = s_T;
  for (i = 0; i < NX; ++i) {
    f[i] = pt->H[((r - s_nin - s_nst) * NX) + i];
  }
  *b = pt->h[r - s_nin - s_nst];
  return 2;
}

/* nominal prediction and disturbance responses at z: x_{k+1} = A x_k + B (v_k + sum_j M_kj w_j) + w_k.
   Stage matrices s_G[k]: xbar_k, then dx_k/dw_j e_s per term t = (j, s) (j < k, wbar_s > 0, j-major: the
   terms of stage k are the first ones of stage k + 1): G_{k+1}[t] = A G_k[t] + B M_kj e_s, new terms e_s. */
static void df_predict(const resmpc_real *z)
{
  int k, i, l, a, t, w = 0;
  for (i = 0; i < NX; ++i) {
    s_G[0][0][i] = s_x0[i];
  }
  s_nterm[0] = 0;
  for (k = 0; k < s_T; ++k) {
    const resmpc_real *g = s_G[k][0];
    resmpc_real *h = s_G[k + 1][0];
    for (i = 0; i < NX; ++i) {
      resmpc_real acc = 0.0;
      for (l = 0; l < NX; ++l) {
        acc += resmpc_df_A[(i * NX) + l] * g[l];
      }
      for (a = 0; a < NU; ++a) {
        acc += resmpc_df_B[(i * NU) + a] * z[(k * NU) + a];
      }
      h[i] = acc;
    }
    for (t = 0; t < s_nterm[k]; ++t) {
      int j = s_tj[t], s = s_ts[t];
      g = s_G[k][1 + t]; h = s_G[k + 1][1 + t];
      for (i = 0; i < NX; ++i) {
        resmpc_real acc = 0.0;
        for (l = 0; l < NX; ++l) {
          acc += resmpc_df_A[(i * NX) + l] * g[l];
        }
        for (a = 0; a < NU; ++a) {
          acc += resmpc_df_B[(i * NU) + a] * z[s_idx[k][j][a][s]];
        }
        h[i] = acc;
      }
    }
    for (t = s_nterm[k]; t < s_nterm[k] + s_nw; ++t) {
      for (i = 0; i < NX; ++i) {
        s_G[k + 1][1 + t][i] = i == s_ts[t] ? 1.0 : 0.0;
      }
    }
    s_nterm[k + 1] = s_nterm[k] + s_nw;
    w += (1 + s_nterm[k]) * NX * (NX + NU);
  }
  df_spend(w);
}

/* lhs - rhs of robust row (kind, k, ia, sg, f, b) (df_row_def) at z (df_predict(z) done), scale
   1 + |b - f'A^k x0| into *scale, signs of its terms into *mask (bit t set: term t negative) */
static resmpc_real df_row(int kind, int k, int ia, resmpc_real sg, const resmpc_real *f, resmpc_real b, const resmpc_real *z,
                     resmpc_real *scale, unsigned long long *mask)
{
  int t = 0;
  resmpc_real acc = 0.0, rhs;
  unsigned long long mk = 0;
  DF_TIGHTEN(b);                                     /* float: the tightened row (resmpc_df_single.h) */
  rhs = b;                                           /* rhs = b - f'A^k x0 */
  if (kind == 0) {
    int j, s;
    acc = (sg * z[(k * NU) + ia]) - b;
    for (j = 0; j < k; ++j) {
      for (s = 0; s < NX; ++s) {
        resmpc_real e;
        if (!(s_w[s] > 0.0)) {
          continue;
        }
        e = sg * z[s_idx[k][j][ia][s]];
        if (e < 0.0) {
          mk |= 1ULL << (unsigned int)t;
          acc -= s_w[s] * e;
        } else {
          acc += s_w[s] * e;
        }
        ++t;
      }
    }
  } else {
    const resmpc_real *G = s_G[k][0];
    int i;
    for (i = 0; i < NX; ++i) { acc += f[i] * G[i]; rhs -= f[i] * s_xf[k][i]; }
    acc -= b;
    for (t = 0; t < s_nterm[k]; ++t) {
      resmpc_real e = 0.0;
      G = &G[NX];
      for (i = 0; i < NX; ++i) {
        e += f[i] * G[i];
      }
      if (e < 0.0) {
        mk |= 1ULL << (unsigned int)t;
        acc -= s_gw[t] * e;
      } else {
        acc += s_gw[t] * e;
      }
    }
  }
  *mask = mk;
  *scale = 1.0 + fabs(rhs);
  return acc;
}

/* cut of row r for the signs in mask: d'z <= e - f'A^k x0 (returned: that right-hand side at x0) */
static resmpc_real df_cut(int r, unsigned long long mask, resmpc_real *d)
{
  int k, ia, kind, i, j, a, s, p, t = 0;
  resmpc_real sg, f[NX], b, fa[NT + 1][NX], g[NT][NU];
  kind = df_row_def(r, &k, &ia, &sg, f, &b);
  DF_TIGHTEN(b);
  for (i = 0; i < s_nz; ++i) {
    d[i] = 0.0;
  }
  if (kind == 0) {
    d[(k * NU) + ia] = sg;
    for (j = 0; j < k; ++j) {
      for (s = 0; s < NX; ++s) {
        if (!(s_w[s] > 0.0)) {
          continue;
        }
        d[s_idx[k][j][ia][s]] += ((((mask >> (unsigned int)t) & 1ULL) != 0ULL) ? -s_w[s] : s_w[s]) * sg;
        ++t;
      }
    }
    return b;
  }
  for (p = 0; p <= k; ++p) { /* fa[p] = f'A^p */
    for (j = 0; j < NX; ++j) {
      resmpc_real acc = 0.0;
      for (i = 0; i < NX; ++i) {
        acc += f[i] * s_Ap[p][i][j];
      }
      fa[p][j] = acc;
    }
  }
  for (i = 0; i < k; ++i) { /* g_i = f'A^(k-1-i) B */
    for (a = 0; a < NU; ++a) {
      resmpc_real acc = 0.0;
      for (j = 0; j < NX; ++j) {
        acc += fa[k - 1 - i][j] * resmpc_df_B[(j * NU) + a];
      }
      g[i][a] = acc;
      d[(i * NU) + a] = acc;
    }
  }
  for (j = 0; j < k; ++j) {
    for (s = 0; s < NX; ++s) {
      resmpc_real ws;
      if (!(s_w[s] > 0.0)) {
        continue;
      }
      ws = (((mask >> (unsigned int)t) & 1ULL) != 0ULL) ? -s_w[s] : s_w[s];
      ++t;
      b -= ws * fa[k - 1 - j][s];
      for (i = j + 1; i < k; ++i) {
        for (a = 0; a < NU; ++a) {
          d[s_idx[i][j][a][s]] += ws * g[i][a];
        }
      }
    }
  }
  for (j = 0; j < NX; ++j) {
    b -= fa[k][j] * s_x0[j];
  }
  return b;
}

/* ---------------------------------------------------------------- exact separation */

/* screening (exact): s_ub[r] is an upper bound of row r's lhs - rhs at the current z. Between two points,
   |g_r(z') - g_r(z)| <= |f_r|_1 D_k with D_k = |dxbar_k|_inf + sum_{j,s} wbar_s |dPhi_kj e_s|_inf (stage k;
   input rows: |dv_k|_inf + sum wbar_s |dM_kj[a, s]|), so a row whose carried bound stays <= 0 is provably
   satisfied and is not evaluated (it could only be selected if violated). */
static resmpc_real s_ub[RESMPC_DF_MAX_NR], s_Gp[NT + 1][MTERM + 1][NX], s_zp[MZ];

/* stage drifts D_k (state rows, k = 1..T) and Du_k (input rows, k = 0..T-1) since the previous point */
static void df_drift(const resmpc_real *z, resmpc_real *D, resmpc_real *Du)
{
  int k, t, i, a;
  for (k = 0; k <= s_T; ++k) {
    resmpc_real d = 0.0, du = 0.0;
    for (i = 0; i < NX; ++i) {
      resmpc_real e = fabs(s_G[k][0][i] - s_Gp[k][0][i]);
      if (e > d) {
        d = e;
      }
    }
    for (a = 0; a < NU && k < s_T; ++a) {
      resmpc_real e = fabs(z[k * NU + a] - s_zp[k * NU + a]);
      if (e > du) {
        du = e;
      }
    }
    for (t = 0; t < s_nterm[k]; ++t) {
      resmpc_real m = 0.0, mu = 0.0;
      for (i = 0; i < NX; ++i) {
        resmpc_real e = fabs(s_G[k][1 + t][i] - s_Gp[k][1 + t][i]);
        if (e > m) {
          m = e;
        }
      }
      for (a = 0; a < NU && k < s_T; ++a) {
        int id = s_idx[k][s_tj[t]][a][s_ts[t]];
        resmpc_real e = fabs(z[id] - s_zp[id]);
        if (e > mu) {
          mu = e;
        }
      }
      d += s_gw[t] * m; du += s_gw[t] * mu;
    }
    D[k] = d * (1.0 + DF_DRIFT_INFLATE); Du[k] = du * (1.0 + DF_DRIFT_INFLATE);    /* rounding of the bound itself */
  }
}

/* every robust row at z (df_predict(z) done): the largest scaled violation, and the (at most KSEL) most
   violated rows above VIOL_TOL in bestr/bestm, decreasing, ties: lower row index. first: no screening. */
static resmpc_real df_separate(const resmpc_real *z, int first, int *nsel, int *bestr, unsigned long long *bestm)
{
  resmpc_real worst = -RESMPC_REAL_BIG, bestv[KSEL], D[NT + 1], Du[NT + 1];
  int r, n = 0, i, t, k, w = 0;
  if (!first) {
    df_drift(z, D, Du);
  }
  for (r = 0; r < s_nr; ++r) {
    resmpc_real g, sc;
    unsigned long long mk = 0;
    int ia = 0, kind;
    resmpc_real sgn = 0.0, fb[NX], b;
    const resmpc_real *f = fb;
    k = 0;
    if (r >= s_nin + s_nst) {                        /* terminal row: f, b read in place */
      kind = 2; k = s_T;
      f = resmpc_df_points[s_q].H + ((r - s_nin - s_nst) * NX);
      b = resmpc_df_points[s_q].h[r - s_nin - s_nst];
    } else {
      kind = df_row_def(r, &k, &ia, &sgn, fb, &b);
    }
    if (!first) {
      resmpc_real bnd;
      if (r >= s_nin) {
        resmpc_real fn = 0.0;
        for (i = 0; i < NX; ++i) {
          fn += fabs(f[i]);
        }
        bnd = fn * D[k];
      } else {
        bnd = Du[k];
      }
      w += NX;
      if (s_ub[r] + bnd <= 0.0) {                    /* provably satisfied */
        s_ub[r] += bnd;
        continue;
      }
    }
    w += (1 + s_nterm[k]) * NX;
    g = df_row(kind, k, ia, sgn, f, b, z, &sc, &mk);
    s_ub[r] = g;
    g /= sc;
    if (g > worst) {
      worst = g;
    }
    if (g > RESMPC_DF_VIOL_TOL && (n < KSEL || g > bestv[n - 1])) {
      int pos = n < KSEL ? n : KSEL - 1;
      while (pos > 0 && bestv[pos - 1] < g) {
        bestv[pos] = bestv[pos - 1]; bestr[pos] = bestr[pos - 1]; bestm[pos] = bestm[pos - 1];
        --pos;
      }
      bestv[pos] = g; bestr[pos] = r; bestm[pos] = mk;
      if (n < KSEL) {
        ++n;
      }
    }
  }
  for (k = 0; k <= s_T; ++k) {
    for (t = 0; t <= s_nterm[k]; ++t) {
      for (i = 0; i < NX; ++i) {
        s_Gp[k][t][i] = s_G[k][t][i];
      }
    }
  }
  for (i = 0; i < s_nz; ++i) {
    s_zp[i] = z[i];
  }
  *nsel = n;
  df_spend(w);
  return worst > -RESMPC_REAL_BIG ? worst : 0.0;
}

/* ---------------------------------------------------------------- cut pool */

/* index of cut (r, mask) in the pool, -1 if absent */
static int df_find_cut(int r, unsigned long long mask)
{
  int c;
  for (c = 0; c < s_nc; ++c) {
    if (s_crow[c] == r && s_cmask[c] == mask) {
      return c;
    }
  }
  return -1;
}

/* ---------------------------------------------------------------- LDP rows */

/* Rinv of the LDP, block diagonal: Rv^-1 (upper triangular) on the first nb = nv variables, the
   diagonal s_rd on the others. Kept both dense by block (s_Rvi, s_rd: the products below exploit the
   structure) and packed upper in s_Rinv (DAQP's layout). Returns 0 if Hv is not positive definite. */
static resmpc_real s_Rvi[NT * NU][NT * NU], s_rd[MW];
static int s_nb;

/* The n variables' simple bounds are DAQP's simple bounds (ms = n): LDP row i < n is row i of Rinv,
   normalised (as daqp_normalize_Rinv does), its scaling in s_scal[i]; rows n.. are the cuts, in s_M. */
static void df_pack_rinv(int n)
{
  int i, j, disp;
  disp = 0;
  for (i = 0; i < n; ++i) {
    resmpc_real nrm = 0.0;
    if (i < s_nb) {
      for (j = i; j < s_nb; ++j) {
        nrm += s_Rvi[i][j] * s_Rvi[i][j];
      }
    } else {
      nrm = s_rd[i] * s_rd[i];
    }
    nrm = 1.0 / sqrt(nrm);
    s_scal[i] = nrm;
    for (j = i; j < n; ++j) {
      s_Rinv[disp++] = nrm * (i < s_nb ? (j < s_nb ? s_Rvi[i][j] : 0.0) : (i == j ? s_rd[i] : 0.0));
    }
  }
}

/* simple bound bl <= z_i <= bu kept in s_lo, s_hi (LDP row i: Rinv's row, scaling from df_pack_rinv) */
static void df_set_bound(int i, resmpc_real bl, resmpc_real bu)
{
  s_lo[i] = bl; s_hi[i] = bu; s_sense[i] = 0;
}

static int df_rinv(int n, int nv, resmpc_real rdiag)
{
  int i, j, k;
  /* Cholesky Hv = R'R, R upper, in s_Rv */
  for (i = 0; i < nv; ++i) {
    for (j = i; j < nv; ++j) {
      resmpc_real acc = s_pair->Hv[(i * nv) + j];
      for (k = 0; k < i; ++k) {
        acc -= s_Rv[k][i] * s_Rv[k][j];
      }
      if (i == j) {
        if (!(acc > 0.0)) {
          return 0;
        }
        s_Rv[i][i] = sqrt(acc);
      } else {
        s_Rv[i][j] = acc / s_Rv[i][i];
      }
    }
  }
  for (j = nv - 1; j >= 0; --j) {            /* column j of R^-1 by back substitution, rows <= j */
    for (i = j; i >= 0; --i) {
      resmpc_real acc = i == j ? 1.0 : 0.0;
      for (k = i + 1; k <= j; ++k) {
        acc -= s_Rv[i][k] * s_Rvi[k][j];
      }
      s_Rvi[i][j] = acc / s_Rv[i][i];
    }
    for (i = j + 1; i < nv; ++i) {
      s_Rvi[i][j] = 0.0;
    }
  }
  s_nb = nv;
  for (i = nv; i < n; ++i) {
    s_rd[i] = rdiag;
  }
  df_pack_rinv(n);
  return 1;
}

/* LDP row `row` (a cut: a'z <= s_cutrhs[row - n]) from the QP row a (n entries): M = scaling a'Rinv */
static int df_set_row(int n, int row, const resmpc_real *a)
{
  resmpc_real *m = s_M + ((row - n) * n), nrm = 0.0;
  int i, j;
  for (j = 0; j < s_nb; ++j) {
    resmpc_real acc = 0.0;
    for (i = 0; i <= j; ++i) {
      acc += a[i] * s_Rvi[i][j];
    }
    m[j] = acc;
    nrm += acc * acc;
  }
  for (j = s_nb; j < n; ++j) {
    m[j] = a[j] * s_rd[j];
    nrm += m[j] * m[j];
  }
  if (!(nrm > 0.0)) {
    return 0;
  }
  nrm = 1.0 / sqrt(nrm);
  for (j = 0; j < n; ++j) {
    m[j] *= nrm;
  }
  s_scal[row] = nrm; s_sense[row] = 0;
  return 1;
}

/* v = Rinv' f and d = scaling b + M v for every row */
static void df_set_rhs(int n, int m)
{
  int i, j;
  for (j = 0; j < s_nb; ++j) {
    resmpc_real acc = 0.0;
    for (i = 0; i <= j; ++i) {
      acc += s_Rvi[i][j] * s_f[i];
    }
    s_v[j] = acc;
  }
  for (j = s_nb; j < n; ++j) {
    s_v[j] = s_rd[j] * s_f[j];
  }
  for (i = 0; i < m; ++i) {
    resmpc_real mv = 0.0;
    if (i < n) {                                   /* simple bound: normalised row i of Rinv */
      const resmpc_real *ri = s_Rinv + DAQP_R_OFFSET(i, n);
      for (j = i; j < n; ++j) {
        mv += ri[j] * s_v[j];
      }
    } else {
      const resmpc_real *mi = s_M + ((i - n) * n);
      for (j = 0; j < n; ++j) {
        mv += mi[j] * s_v[j];
      }
    }
    {
      resmpc_real bu = i < n ? s_hi[i] : s_cutrhs[i - n], bl = i < n ? s_lo[i] : -DF_INF;
      s_du[i] = bu < DF_INF ? (bu * s_scal[i]) + mv : DF_INF;
      s_dl[i] = bl > -DF_INF ? (bl * s_scal[i]) + mv : -DF_INF;
    }
  }
  s_work.m = m;
  s_work.reuse_ind = 0;
  df_spend(m * n);
}

/* empty working set (cold start of the next daqp_ldp) */
static void df_cold(int m)
{
  int i;
  for (i = 0; i < m; ++i) {
    s_sense[i] = 0;
  }
  s_work.n_active = 0; s_work.sing_ind = DAQP_EMPTY_IND; s_work.reuse_ind = 0;
}

/* z = Rinv (u - v) */
static void df_primal(int n, resmpc_real *z)
{
  int i, j;
  for (i = 0; i < s_nb; ++i) {
    resmpc_real acc = 0.0;
    for (j = i; j < s_nb; ++j) {
      acc += s_Rvi[i][j] * (s_u[j] - s_v[j]);
    }
    z[i] = acc;
  }
  for (i = s_nb; i < n; ++i) {
    z[i] = s_rd[i] * (s_u[i] - s_v[i]);
  }
}

/* the proximal weight on M becomes 1 / rdiag^2: Rinv's diagonal on M, the simple-bound rows and the cut rows
   (their M part scaled by the ratio, then normalised again); the next DAQP solve is cold */
static int df_reweight(int n, resmpc_real rdiag)
{
  int c, j;
  resmpc_real ratio;
  if (s_nb >= n) {
    return 1; /* no M entries */
  }
  ratio = rdiag / s_rd[s_nb];
  for (j = s_nb; j < n; ++j) {
    s_rd[j] = rdiag;
  }
  df_pack_rinv(n);
  for (c = 0; c < s_nc; ++c) {
    resmpc_real *m = s_M + (c * n), nrm = 0.0, unscale = 1.0 / s_scal[n + c];
    for (j = 0; j < n; ++j) {
      m[j] *= j < s_nb ? unscale : unscale * ratio;
      nrm += m[j] * m[j];
    }
    if (!(nrm > 0.0) || !df_finite(nrm)) {
      return 0;
    }
    nrm = 1.0 / sqrt(nrm);
    for (j = 0; j < n; ++j) {
      m[j] *= nrm;
    }
    s_scal[n + c] = nrm;
  }
  df_spend((s_nc * n) + (n * n));
  df_cold(n + s_nc);
  return 1;
}

/* ---------------------------------------------------------------- Farkas certificate */

/* Farkas margin of y (multipliers of the cuts (row, mask), c < nc; non-positive or non-finite entries and rows
   that do not exist count as 0) for D z <= rhs(x0), lo <= z <= hi: (min over the box of (D'y)'z - y'rhs) /
   sum_c y_c (1 + |rhs_c| + |d_c|'max(|lo|, |hi|)); > 0 proves the relaxation (hence the problem) empty. The
   denominator makes the margin independent of the scale of y (phase 1's multipliers shrink with its optimal t,
   DAQP's ray has no scale) and bounds the rounding of the numerator. df_farkas_margin: over the pool. */
static resmpc_real df_margin_of(const int *row, const unsigned long long *mask, const resmpc_real *y, int nc)
{
  resmpc_real g[MZ], d[MZ], yr = 0.0, bm = 0.0, mag = 0.0;
  int i, c;
  for (i = 0; i < s_nz; ++i) {
    g[i] = 0.0;
  }
  for (c = 0; c < nc; ++c) {
    resmpc_real rhs, dm = 0.0;
    if (!(y[c] > 0.0) || !df_finite(y[c]) || row[c] < 0 || row[c] >= s_nr) {
      continue;
    }
    rhs = df_cut(row[c], mask[c], d);              /* the cut and its right-hand side at this x0 */
    for (i = 0; i < s_nz; ++i) {
      g[i] += y[c] * d[i];
      dm += fabs(d[i]) * (fabs(s_lo[i]) > fabs(s_hi[i]) ? fabs(s_lo[i]) : fabs(s_hi[i]));
    }
    yr += y[c] * rhs;
    mag += y[c] * (1.0 + fabs(rhs) + dm);
  }
  for (i = 0; i < s_nz; ++i) {
    bm += g[i] > 0.0 ? g[i] * s_lo[i] : g[i] * s_hi[i];
  }
  return mag > 0.0 ? (bm - yr) / mag : 0.0;
}

static resmpc_real df_farkas_margin(const resmpc_real *y) { return df_margin_of(s_crow, s_cmask, y, s_nc); }

/* Farkas vector from DAQP's infeasibility exit: the singular dual direction (lam_star over the working
   set, sign-folded; the relaxation's rows n.. are the cuts, QP units = LDP units x scaling). Returns the
   checked margin (> RESMPC_DF_FARKAS_TOL: certified), -RESMPC_REAL_BIG if no direction is available. */
static resmpc_real s_y[RESMPC_DF_MAX_CUTS];               /* the Farkas vector of the last infeasible verdict */

/* multiplier of working-set entry i, sign-folded (DAQP stores it <= 0 for a row active at its lower bound,
   DAQP_IS_LOWER), in LDP units; *id: its LDP row, *lower: 1 if active at the lower bound */
static resmpc_real df_ws_lam(int i, int *id, int *lower)
{
  *id = s_WS[i];
  *lower = (s_sense[*id] & 2) != 0;
  return *lower ? -s_work.lam_star[i] : s_work.lam_star[i];
}

static resmpc_real df_ray_margin(int n)
{
  resmpc_real *y = s_y;
  int i, c;
  if (s_work.sing_ind == DAQP_EMPTY_IND) {
    return -RESMPC_REAL_BIG;
  }
  for (c = 0; c < s_nc; ++c) {
    y[c] = 0.0;
  }
  for (i = 0; i < s_work.n_active; ++i) {
    int id, lower;
    resmpc_real yi = df_ws_lam(i, &id, &lower);
    if (id >= n && yi > 0.0) {
      y[id - n] = yi * s_scal[id];
    }
  }
  return df_farkas_margin(y);
}

#define DF_OUT_OF_BUDGET (-100)   /* df_daqp: the caller's work budget ran out (not a DAQP exit flag) */

/* One daqp_ldp on the m rows of the workspace (width n), its iterations added to *iterations and counted as work
   (m n each), with at most `want` iterations or, when less, one more than what is left of the caller's work budget
   pays for (DAQP reports ITERLIMIT on reaching its limit before it checks for a verdict, so a solve that the
   budget pays for exactly needs one iteration more). Returns DAQP's exit flag, or DF_OUT_OF_BUDGET when the
   budget stopped it or nothing was left. */
static int df_daqp(int want, int m, int n, int *iterations)
{
  int per = m * n, left = s_cap_work - s_used_work, capped = 0, flag;
  if (s_cap_work > 0) {
    if (left <= 0) {
      return DF_OUT_OF_BUDGET;
    }
    if (left / per < want) { want = (left / per) + 1; capped = 1; }
  }
  s_settings.iter_limit = want;
  flag = daqp_ldp(&s_work);
  *iterations += s_work.iterations;
  df_spend(s_work.iterations * per);
  return flag == DAQP_EXIT_ITERLIMIT && capped ? DF_OUT_OF_BUDGET : flag;
}

/* phase 1 (runtime/control/df_reference._certificate): min 1/2 t^2 + eps/2 |z - c|^2 s.t. D z - s t <= rhs, box, t >= 0;
   proximal steps until the multipliers certify infeasibility. Returns 1 certified, 0 not, -1 error, -2 the
   caller's iteration budget ran out. */
static int df_certify(int *iters, resmpc_real *margin)
{
  int n = s_nz + 1, i, c, step;
  resmpc_real y[RESMPC_DF_MAX_CUTS], row[MW];
  *margin = 0.0;
  /* Rinv: diagonal 1/sqrt(eps) on z, 1 on t */
  s_nb = 0;
  for (i = 0; i < s_nz; ++i) {
    s_rd[i] = 1.0 / sqrt(RESMPC_DF_EPS_PHASE1);
  }
  s_rd[s_nz] = 1.0;
  df_pack_rinv(n);
  df_workspace(n);
  for (i = 0; i < s_nz; ++i) {
    df_set_bound(i, s_lo[i], s_hi[i]);
  }
  df_set_bound(s_nz, 0.0, DF_INF);
  for (c = 0; c < s_nc; ++c) {
    (void)df_cut(s_crow[c], s_cmask[c], row);
    row[s_nz] = -(1.0 + fabs(s_cutrhs[c]));
    if (!df_set_row(n, n + c, row)) {
      return -1;
    }
  }
  for (i = 0; i < s_nz; ++i) {
    s_c[i] = 0.0;
  }
  for (step = 0; step < RESMPC_DF_PHASE1_STEPS; ++step) {
    int flag;
    for (i = 0; i < s_nz; ++i) {
      s_f[i] = -RESMPC_DF_EPS_PHASE1 * s_c[i];
    }
    s_f[s_nz] = 0.0;
    df_set_rhs(n, n + s_nc);
    df_cold(n + s_nc);            /* cold steps: hot-started phase-1 steps were measured to fail */
    flag = df_daqp(RESMPC_DF_DAQP_ITER, n + s_nc, n, iters);
    if (flag == DF_OUT_OF_BUDGET) {
      return -2;
    }
    if (flag != DAQP_EXIT_OPTIMAL) {
      return -1;
    }
    for (c = 0; c < s_nc; ++c) {
      y[c] = 0.0;
    }
    for (i = 0; i < s_work.n_active; ++i) {
      int id = s_WS[i];
      if (id >= n && s_work.lam_star[i] > 0.0) {
        y[id - n] = s_work.lam_star[i] * s_scal[id]; /* QP-row units */
      }
    }
    *margin = df_farkas_margin(y);
    if (*margin > RESMPC_DF_FARKAS_TOL) {
      for (c = 0; c < s_nc; ++c) {
        s_y[c] = y[c];
      }
      return 1;
    }
    df_primal(n, s_z);
    for (i = 0; i < s_nz; ++i) {
      s_c[i] = s_z[i];
    }
  }
  return 0;
}

/* ---------------------------------------------------------------- offline certificates */

/* The pair's stored facet (offline/df_certificates.py) farthest beyond x0: its index, and its box-scaled
   distance h0 + h'x0 in *dist (> 0: beyond it); -1 if the pair stores none. */
static int df_facet(const resmpc_real *x0, resmpc_real *dist)
{
  int k, i, best = -1;
  for (k = 0; k < s_pair->n_cert; ++k) {
    const float *h = s_pair->cert_h + (k * (NX + 1));
    resmpc_real v = (resmpc_real)h[0];
    for (i = 0; i < NX; ++i) {
      v += (resmpc_real)h[i + 1] * x0[i];
    }
    if (best < 0 || v > *dist) { best = k; *dist = v; }
  }
  return best;
}

/* ---------------------------------------------------------------- cut pool in the LDP */

/* append cut (r, mask) as LDP row n + s_nc (width n). Returns 1 added, 0 already there, -1 full / error */
static int df_push_cut(int n, int r, unsigned long long mask)
{
  resmpc_real d[MZ], rhs;
  if (df_find_cut(r, mask) >= 0) {
    return 0;
  }
  if (s_nc >= RESMPC_DF_MAX_CUTS) {
    return -1;
  }
  rhs = df_cut(r, mask, d);
  s_cutrhs[s_nc] = rhs;
  df_spend(n * n);                       /* the row and R^-1 */
  if (!df_set_row(n, n + s_nc, d)) {
    return -1;
  }
  s_crow[s_nc] = r; s_cmask[s_nc] = mask;
  ++s_nc;
  return 1;
}

/* make room for `need` cuts: drop the cuts outside DAQP's working set (order kept), remap the working
   set; returns the number dropped */
static int df_prune(int n, int need)
{
  int c, k = 0, i, map[RESMPC_DF_MAX_CUTS];
  if (s_nc + need <= RESMPC_DF_MAX_CUTS) {
    return 0;
  }
  for (c = 0; c < s_nc; ++c) {
    int row = n + c;
    if (!(s_sense[row] & DAQP_ACTIVE)) { map[c] = -1; continue; }
    map[c] = k;
    if (k != c) {
      int dst = n + k, j;
      for (j = 0; j < n; ++j) {
        s_M[(k * n) + j] = s_M[(c * n) + j];
      }
      s_scal[dst] = s_scal[row]; s_sense[dst] = s_sense[row];
      s_du[dst] = s_du[row]; s_dl[dst] = s_dl[row];
      s_crow[k] = s_crow[c]; s_cmask[k] = s_cmask[c]; s_cutrhs[k] = s_cutrhs[c];
    }
    ++k;
  }
  for (i = 0; i < s_work.n_active; ++i) {
    if (s_WS[i] >= n) {
      s_WS[i] = n + map[s_WS[i] - n];
    }
  }
  for (c = n + k; c < n + s_nc; ++c) {
    s_sense[c] = 0;
  }
  i = s_nc - k;
  s_nc = k;
  s_work.m = n + s_nc;
  return i;
}

/* ---------------------------------------------------------------- lower bound on the cost */

/* acc + x0'Y x0 (the cost's constant), term by term */
static resmpc_real df_plus_x0Yx0(resmpc_real acc, const resmpc_real *x0)
{
  int i, j;
  for (i = 0; i < NX; ++i) {
    for (j = 0; j < NX; ++j) {
      acc += x0[i] * s_pair->Y[(i * NX) + j] * x0[j];
    }
  }
  return acc;
}

/* the cost 1/2 v'Hv v + (F x0)'v + x0'Y x0 at the current point s_z (f0 = F x0) */
static resmpc_real df_cost(const resmpc_real *f0, const resmpc_real *x0)
{
  resmpc_real cst = 0.0;
  const resmpc_real *Hv = s_pair->Hv;
  int i, j;
  for (i = 0; i < s_nv; ++i) {
    resmpc_real hz = 0.0;
    for (j = 0; j < s_nv; ++j) {
      hz += Hv[(i * s_nv) + j] * s_z[j];
    }
    cst += s_z[i] * ((0.5 * hz) + f0[i]);
  }
  return df_plus_x0Yx0(cst, x0);
}

/* A lower bound on the horizon's optimal cost from the relaxation just solved (weak duality): with DAQP's
   multipliers y >= 0 of the active rows (cuts and bounds), min over v free and M in its box of
   J(v) + y'(A z - b) <= min over the relaxation of J <= the optimal cost, since every cut is implied.
   Valid for any y >= 0 (only rounding enters), tight once the proximal step has converged. v part:
   -1/2 |Rv^-T g|^2 with g = F x0 + (A'y)_v; M part: the box minimum of (A'y)_M' M. */
static resmpc_real df_lower_bound(int n, const resmpc_real *f0, const resmpc_real *x0)
{
  resmpc_real w[MW], g[MW], lb = 0.0, yb = 0.0;
  int i, j;
  df_spend((n + s_nc) * n);
  for (j = 0; j < n; ++j) { w[j] = 0.0; g[j] = 0.0; }
  for (i = 0; i < s_work.n_active; ++i) {
    int id, lower;
    resmpc_real lam = df_ws_lam(i, &id, &lower), y, b;
    if (!(lam > 0.0) || !df_finite(lam) || id < 0 || id >= n + s_nc) {
      continue;
    }
    y = lam * s_scal[id];                                 /* QP-row units */
    b = id < n ? (lower ? s_lo[id] : s_hi[id]) : s_cutrhs[id - n];
    if (!df_finite(b)) {
      return -DF_INF;
    }
    if (id < n) {
      g[id] += lower ? -y : y;                            /* a bound row: a = e_id */
    } else {                                              /* a cut: a = (LDP row / scaling) R, R = Rinv^-1 */
      const resmpc_real *m = s_M + ((id - n) * n);
      for (j = 0; j < n; ++j) {
        w[j] += (lower ? -lam : lam) * m[j];
      }
    }
    yb += lower ? -y * b : y * b;
  }
  for (j = 0; j < s_nb; ++j) {                            /* (R' w)_j: Rv upper on v, 1 / rd on M */
    resmpc_real acc = 0.0;
    for (i = 0; i <= j; ++i) {
      acc += w[i] * s_Rv[i][j];
    }
    g[j] += acc;
  }
  if (s_nb < n) {
    resmpc_real rinv = 1.0 / s_rd[s_nb];                       /* s_rd is one value on M */
    for (j = s_nb; j < n; ++j) {
      g[j] += w[j] * rinv;
    }
  }
  for (j = 0; j < s_nv; ++j) {                            /* -1/2 |Rv^-T (f0 + g_v)|^2 */
    resmpc_real acc = 0.0;
    for (i = 0; i <= j; ++i) {
      acc += s_Rvi[i][j] * (f0[i] + g[i]);
    }
    lb -= 0.5 * acc * acc;
  }
  for (j = s_nv; j < n; ++j) {
    resmpc_real lo = g[j] > 0.0 ? s_lo[j] : s_hi[j];
    if (g[j] != 0.0 && !(lo > -DF_INF && lo < DF_INF)) {
      return -DF_INF; /* unbounded direction */
    }
    lb += g[j] * lo;
  }
  lb = df_plus_x0Yx0(lb, x0) - yb;
  return df_finite(lb) ? lb : -DF_INF;
}

/* ---------------------------------------------------------------- main loop */

#define DF_NEXT_ROUND (-1)        /* df_round, df_feasible_point: no verdict yet (not a status) */

/* The linear term at x0: s_f = f0 = F x0 on v, 0 on M; the proximal centre s_c of M: 0 cold; with a warm pool the
   fixed-feedback policy u = K x (the pair's Mc): measured fewer rounds in closed loop, while a cold solve from it
   proves a horizon dominated later (docs/DF_SOLVER.md). Returns the scale of the proximal stop, 1 + max |F x0|. */
static resmpc_real df_linear_term(int n, const resmpc_real *x0, resmpc_real *f0)
{
  resmpc_real fscale = 1.0;
  int i, j;
  for (i = 0; i < n; ++i) {
    s_f[i] = 0.0;
  }
  for (i = 0; i < s_nv; ++i) {
    resmpc_real acc = 0.0;
    for (j = 0; j < NX; ++j) {
      acc += s_pair->F[(i * NX) + j] * x0[j];
    }
    s_f[i] = acc;
    if (fabs(acc) + 1.0 > fscale) {
      fscale = fabs(acc) + 1.0;
    }
  }
  for (i = 0; i < n; ++i) { f0[i] = s_f[i]; s_c[i] = i >= s_nv && s_nc > 0 ? s_pair->Mc[i - s_nv] : 0.0; }
  return fscale;
}

/* The starting cuts into crow0/cmask0: the warm pool (resmpc_df_solve_ws: cuts of (q, n_t) from the caller's
   state). Beyond a stored facet its cuts replace the pool, so the first relaxation is infeasible and its Farkas
   vector is checked like any other; just inside one with no warm pool its cuts seed the pool (the facet only
   chooses cuts, a verdict never rests on it); *beyond = 1 when x0 is more than SEED_DIST beyond it (facets = 0: no
   facet). Returns the number of cuts, or -1 when the pool's carried certificate, re-checked at this x0, proves the
   horizon infeasible without a QP (s_last_farkas and s_last_cuts set). */
static int df_start_cuts(const resmpc_real *x0, int facets, int *crow0, unsigned long long *cmask0, int *beyond)
{
  resmpc_real y0[RESMPC_DF_MAX_CUTS], dist = 0.0;
  int c, k, ncut0 = s_nc, has_y = 0;
  for (c = 0; c < ncut0; ++c) {
    crow0[c] = s_crow[c]; cmask0[c] = s_cmask[c]; y0[c] = s_y[c];
    if (s_y[c] > 0.0) {
      has_y = 1;
    }
  }
  if (has_y != 0) {
    resmpc_real mg = df_margin_of(crow0, cmask0, y0, ncut0);
    if (mg > RESMPC_DF_FARKAS_TOL) {
      s_last_farkas = mg; s_last_cuts = ncut0;
      return -1;
    }
  }
  k = facets ? df_facet(x0, &dist) : -1;
  if (k >= 0 && (dist > 0.0 || (ncut0 == 0 && dist > -RESMPC_DF_SEED_DIST))) {
    int a = s_pair->cert_ptr[k], b = s_pair->cert_ptr[k + 1];
    *beyond = dist > RESMPC_DF_SEED_DIST;
    ncut0 = 0;
    for (c = a; c < b && ncut0 < RESMPC_DF_WARM_CUTS; ++c) {
      int id = s_pair->cert_cut[c];
      if (id >= s_pair->n_cut) {
        continue;
      }
      crow0[ncut0] = s_pair->cut_row[id]; cmask0[ncut0] = s_pair->cut_mask[id]; ++ncut0;
    }
  }
  return ncut0;
}

/* The first LDP: Hessian Hv on v and eps on M, the simple bounds, the starting cuts as rows, no Farkas vector.
   Returns 1, or 0 on a solver error. */
static int df_first_ldp(int n, resmpc_real eps, const int *crow0, const unsigned long long *cmask0, int ncut0)
{
  int i, c;
  if (!df_rinv(n, s_nv, 1.0 / sqrt(eps))) {
    return 0;
  }
  df_workspace(n);
  for (i = 0; i < n; ++i) {
    df_set_bound(i, s_lo[i], s_hi[i]);
  }
  s_nc = 0;
  for (c = 0; c < RESMPC_DF_MAX_CUTS; ++c) {
    s_y[c] = 0.0;
  }
  for (c = 0; c < ncut0; ++c) {
    if (crow0[c] >= 0 && crow0[c] < s_nr && df_push_cut(n, crow0[c], cmask0[c]) < 0) {
      return 0;
    }
  }
  return 1;
}

/* The relaxation of round `rounds` at the proximal centre s_c (weight eps on M). A hot start gets HOT_ITER
   iterations: on a degenerate working set DAQP can take > 1000 before it leaves it, where a cold start from the
   same relaxation takes tens; so a stalled hot start is solved once more cold. Returns DAQP's exit flag, or
   DF_OUT_OF_BUDGET when the caller's budget is spent (before the round or during its solve). */
static int df_solve_relaxation(int n, int rounds, resmpc_real eps, const resmpc_real *f0, int *iterations)
{
  int i, flag;
  for (i = s_nv; i < n; ++i) {
    s_f[i] = -eps * s_c[i];
  }
  for (i = 0; i < s_nv; ++i) {
    s_f[i] = f0[i];
  }
  df_set_rhs(n, n + s_nc);
  if ((s_cap_rounds > 0 && rounds > s_cap_rounds) || (s_cap_work > 0 && s_used_work >= s_cap_work)) {
    return DF_OUT_OF_BUDGET;
  }
  flag = df_daqp(s_work.n_active > 0 ? RESMPC_DF_HOT_ITER : RESMPC_DF_DAQP_ITER, n + s_nc, n, iterations);
  if (flag == DAQP_EXIT_ITERLIMIT || flag == DAQP_EXIT_CYCLE) {   /* hot start stalled: once cold */
    df_cold(n + s_nc);
    flag = df_daqp(RESMPC_DF_DAQP_ITER, n + s_nc, n, iterations);
  }
  return flag;
}

/* An infeasible relaxation: DAQP's ray as the Farkas vector when its margin holds, else phase 1 (df_certify).
   Returns RESMPC_INFEASIBLE (s_last_farkas its margin), RESMPC_BUDGET or RESMPC_ERR_SOLVER. */
static int df_infeasible(int n, int *iterations)
{
  resmpc_real mg = df_ray_margin(n);
  int cf;
  if (mg > RESMPC_DF_FARKAS_TOL) {
    s_last_farkas = mg;
    return RESMPC_INFEASIBLE;
  }
  cf = df_certify(iterations, &mg);
  s_last_farkas = mg;
  return cf == 1 ? RESMPC_INFEASIBLE : cf == -2 ? RESMPC_BUDGET : RESMPC_ERR_SOLVER;
}

/* s_z satisfies every robust row: the optimum once the proximal step has converged (eps dM <= PROX_TOL fscale,
   dM the step on M), else EPS_PROX_FINAL from now on (fast last steps). Returns RESMPC_OK (u0, cost written),
   RESMPC_ERR_SOLVER or DF_NEXT_ROUND. */
static int df_feasible_point(int n, resmpc_real *eps, resmpc_real dM, resmpc_real fscale, const resmpc_real *f0, const resmpc_real *x0,
                             resmpc_real *u0, resmpc_real *cost)
{
  if (*eps * dM <= RESMPC_DF_PROX_TOL * fscale) {
    resmpc_real cst = df_cost(f0, x0);
    int i;
    if (!df_finite(cst) || !DF_CHECK_EXACT(s_z)) {
      return RESMPC_ERR_SOLVER;
    }
    for (i = 0; i < NU; ++i) {
      u0[i] = s_z[i];
    }
    *cost = cst;
    return RESMPC_OK;
  }
  if (*eps > RESMPC_DF_EPS_PROX_FINAL) {
    *eps = RESMPC_DF_EPS_PROX_FINAL;
    if (!df_reweight(n, 1.0 / sqrt(*eps))) {
      return RESMPC_ERR_SOLVER;
    }
  }
  return DF_NEXT_ROUND;
}

/* The rest of a round whose relaxation was solved: its point s_z; RESMPC_DOMINATED once this horizon cannot win
   (the caller has a cheaper one: the relaxation's own point bounds its minimum from above, so the dual bound is
   formed only when that point costs more than `bound`); exact separation of every robust row (screened), the KSEL
   most violated kept; none violated: df_feasible_point; else their cuts join the LDP, the proximal centre moves
   to s_z. Returns a status, or DF_NEXT_ROUND. */
static int df_round(int n, int rounds, resmpc_real *eps, resmpc_real fscale, const resmpc_real *f0, const resmpc_real *x0, resmpc_real bound,
                    resmpc_real *u0, resmpc_real *cost)
{
  int i, sel, added = 0, nsel = 0, bestr[KSEL];
  resmpc_real worst, dM = 0.0;
  unsigned long long bestm[KSEL];
  df_primal(n, s_z);
  for (i = 0; i < n; ++i) {
    if (!df_finite(s_z[i])) {
      return RESMPC_ERR_SOLVER;
    }
  }
  if (bound < DF_INF && df_cost(f0, x0) > bound) {
    resmpc_real lb = df_lower_bound(n, f0, x0);
    if (lb > bound) {
      *cost = lb;
      return RESMPC_DOMINATED;
    }
  }
  df_predict(s_z);
  worst = df_separate(s_z, rounds == 1, &nsel, bestr, bestm);
  for (i = s_nv; i < n; ++i) {
    resmpc_real d = fabs(s_z[i] - s_c[i]);
    if (d > dM) {
      dM = d;
    }
    s_c[i] = s_z[i];
  }
  if (worst <= RESMPC_DF_VIOL_TOL) {
    return df_feasible_point(n, eps, dM, fscale, f0, x0, u0, cost);
  }
  s_last_pruned += df_prune(n, nsel);
  for (sel = 0; sel < nsel; ++sel) {
    int res = df_push_cut(n, bestr[sel], bestm[sel]);
    if (res < 0) {
      return RESMPC_ERR_SOLVER;
    }
    added += res;
  }
  if (!added && *eps * dM <= RESMPC_DF_PROX_TOL * fscale) {
    /* converged, yet rows held in the pool stay violated: the relaxation's own accuracy. Float: the point may still
       satisfy the untightened rows (df_feasible_point's exact check decides); double: tolerance level */
    if (DF_STALL_TRY(worst)) {
      return df_feasible_point(n, eps, dM, fscale, f0, x0, u0, cost);
    }
    return RESMPC_ERR_SOLVER;
  }
  return DF_NEXT_ROUND;
}

/* One solve: the problem data at x0, the starting cuts, then rounds of constraint generation until a verdict
   (at most RESMPC_DF_MAX_ROUNDS). facets = 0: without the stored facets (df_run's retry). */
static int df_run_once(int q, int n_t, const resmpc_real *x0, resmpc_real bound, resmpc_real *u0, resmpc_real *cost,
                       int *iterations, int facets, int *beyond)
{
  int n, rounds, ncut0, crow0[RESMPC_DF_MAX_CUTS];
  resmpc_real fscale, f0[MZ];
  resmpc_real eps = RESMPC_DF_EPS_PROX;   /* damps the zigzag between sign patterns while cuts are found; EPS_PROX_FINAL
                                        from the first point that satisfies every robust row (fast last steps) */
  unsigned long long cmask0[RESMPC_DF_MAX_CUTS];
  s_last_rounds = 0; s_last_cuts = 0; s_last_farkas = 0.0; s_last_pruned = 0;
  if (!df_build(q, n_t, x0)) {
    return RESMPC_ERR_SOLVER;
  }
  n = s_nz;
  fscale = df_linear_term(n, x0, f0);
  ncut0 = df_start_cuts(x0, facets, crow0, cmask0, beyond);
  if (ncut0 < 0) {
    return RESMPC_INFEASIBLE; /* 0 rounds: the caller's pool stays as it was */
  }
  if (!df_first_ldp(n, eps, crow0, cmask0, ncut0)) {
    return RESMPC_ERR_SOLVER;
  }
  for (rounds = 1; rounds <= RESMPC_DF_MAX_ROUNDS; ++rounds) {
    int st, flag = df_solve_relaxation(n, rounds, eps, f0, iterations);
    if (flag == DF_OUT_OF_BUDGET) {
      return RESMPC_BUDGET;
    }
    s_last_rounds = rounds; s_last_cuts = s_nc;
    if (flag == DAQP_EXIT_INFEASIBLE) {
      return df_infeasible(n, iterations);
    }
    if (flag != DAQP_EXIT_OPTIMAL) {
      return RESMPC_ERR_SOLVER; /* DAQP failed cold too (tolerance level) */
    }
    st = df_round(n, rounds, &eps, fscale, f0, x0, bound, u0, cost);
    if (st != DF_NEXT_ROUND) {
      return st;
    }
  }
  return RESMPC_ERR_ITER;
}

/* df_run_once with the stored facets; if x0 is more than SEED_DIST beyond the facet whose cuts started it and
   it ends without a verdict (phase 1 found no Farkas vector with a margin for that infeasible relaxation, or
   DAQP failed), once more from an empty pool without them (seen once in 14,400 `make agreement` x0, at LP
   margin 0.038). Not within SEED_DIST of a facet: such x0 are at tolerance level (the Python solver finds no
   certificate either), and a second solve there raised the worst near-boundary times 1.5-2x. */
static int df_run(int q, int n_t, const resmpc_real *x0, resmpc_real bound, resmpc_real *u0, resmpc_real *cost, int *iterations)
{
  int beyond = 0, st = df_run_once(q, n_t, x0, bound, u0, cost, iterations, 1, &beyond);
  if (st == RESMPC_ERR_SOLVER && beyond) {
    int used = s_last_rounds;
    if (s_cap_rounds > 0 && used >= s_cap_rounds) {
      return RESMPC_BUDGET;
    }
    if (s_cap_rounds > 0) {
      s_cap_rounds -= used; /* the retry gets what the first attempt left */
    }
    s_nc = 0;
    st = df_run_once(q, n_t, x0, bound, u0, cost, iterations, 0, &beyond);
    if (s_last_rounds > 0) {
      s_last_rounds += used; /* both attempts (resmpc_df_last_info, the step's budget) */
    }
  }
  return st;
}

static int df_check(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations)
{
  int i;
  if (u0 != NULL) {
    for (i = 0; i < NU; ++i) {
      u0[i] = 0.0;
    }
  }
  if (cost != NULL) {
    *cost = 0.0;
  }
  if (iterations != NULL) {
    *iterations = 0;
  }
  if (!x0 || !u0 || !cost || !iterations) {
    return RESMPC_ERR_NULL;
  }
  if (q < 0 || q >= RESMPC_DF_NQ || resmpc_df_points[q].nf == 0) {
    return RESMPC_ERR_BAD_Q;
  }
  if (n_t < 2 || n_t > NT || !resmpc_df_pairs[(q * NT) + (n_t - 1)]) {
    return RESMPC_ERR_BAD_HORIZON;
  }
  for (i = 0; i < NX; ++i) {
    if (!df_finite(x0[i])) {
      return RESMPC_ERR_NONFINITE;
    }
  }
  s_pair = resmpc_df_pairs[(q * NT) + (n_t - 1)];
  df_settings(&s_settings);
  return RESMPC_OK;
}

static int df_finish(int st, resmpc_real *u0, resmpc_real *cost)
{
  if (st != RESMPC_OK) {
    int i;
    for (i = 0; i < NU; ++i) {
      u0[i] = 0.0;
    }
    if (st != RESMPC_DOMINATED) {
      *cost = 0.0;
    }
  }
  return st;
}

int resmpc_df_solve(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations)
{
  return resmpc_df_solve_below(0, q, n_t, x0, DF_INF, u0, cost, iterations);
}

int resmpc_df_warm_reset(resmpc_df_warm *w)
{
  if (!w) {
    return RESMPC_ERR_NULL;
  }
  w->q = -1; w->n_t = 0; w->n_cuts = 0;
  return RESMPC_OK;
}

int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost,
                       int *iterations)
{
  if (!w) {
    int st = df_check(q, n_t, x0, u0, cost, iterations);
    return st != RESMPC_OK ? st : RESMPC_ERR_NULL;
  }
  return resmpc_df_solve_below(w, q, n_t, x0, DF_INF, u0, cost, iterations);
}

int resmpc_df_solve_below(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, resmpc_real *u0,
                          resmpc_real *cost, int *iterations)
{
  return resmpc_df_solve_limited(w, q, n_t, x0, bound, 0, 0, u0, cost, iterations);
}

int resmpc_df_solve_limited(resmpc_df_warm *w, int q, int n_t, const resmpc_real *x0, resmpc_real bound, int max_rounds,
                            int max_work, resmpc_real *u0, resmpc_real *cost, int *iterations)
{
  int st = df_check(q, n_t, x0, u0, cost, iterations), c, k;
  s_used_work = 0;
  s_last_rounds = 0; s_last_cuts = 0; s_last_farkas = 0.0;   /* resmpc_df_last_info of a rejected call: none */
  if (st != RESMPC_OK) {
    return st;
  }
  if (max_rounds < 0 || max_work < 0) {
    return RESMPC_ERR_ARG;
  }
  s_cap_rounds = max_rounds < RESMPC_DF_MAX_ROUNDS ? max_rounds : 0;
  s_cap_work = max_work;
  if (bound != bound) {
    bound = DF_INF; /* NaN: no bound */
  }
  s_nc = 0;
  if (w && w->q == q && w->n_t == n_t && w->n_cuts > 0 && w->n_cuts <= RESMPC_DF_WARM_CUTS) {
    for (c = 0; c < w->n_cuts; ++c) {
      s_crow[c] = w->row[c]; s_cmask[c] = w->signs[c]; s_y[c] = w->y[c]; s_nc = c + 1;
    }
  }
  st = df_finish(df_run(q, n_t, x0, bound, u0, cost, iterations), u0, cost);
  /* infeasible in 0 rounds (the carried certificate still holds, no QP solved) or out of budget before a round
     ended: the pool is kept as it is; DAQP's workspace, which the write-back below reads, belongs to an earlier
     solve (found by the control_df fuzz target) */
  if (!w || ((st == RESMPC_INFEASIBLE || st == RESMPC_BUDGET) && s_last_rounds == 0)) {
    return st;
  }
  w->q = q; w->n_t = n_t;
  k = 0;
  if (st == RESMPC_INFEASIBLE) {  /* the certificate's cuts first, with their multipliers, if they all fit */
    int ny = 0;
    for (c = 0; c < s_nc; ++c) {
      if (s_y[c] > 0.0 && df_finite(s_y[c])) {
        ++ny;
      }
    }
    if (ny <= RESMPC_DF_WARM_CUTS) {
      for (c = 0; c < s_nc; ++c) {
        if (s_y[c] > 0.0 && df_finite(s_y[c])) { w->row[k] = s_crow[c]; w->signs[k] = s_cmask[c]; w->y[k] = s_y[c]; ++k;
        }
      }
    }
  }
  for (c = 0; c < s_nc; ++c) {
    s_y[c] = k > 0 && s_y[c] > 0.0 && df_finite(s_y[c]) ? -1.0 : 0.0; /* -1: kept */
  }
  /* then the cuts of the final working set (the active ones), then the latest others; they are LDP rows
     s_work.n + c (phase 1 has one more variable) */
  for (c = 0; c < s_nc && k < RESMPC_DF_WARM_CUTS; ++c) {
    if (s_y[c] == 0.0 && (s_sense[s_work.n + c] & DAQP_ACTIVE)) {
      w->row[k] = s_crow[c]; w->signs[k] = s_cmask[c]; w->y[k] = 0.0; ++k; s_y[c] = -1.0;
    }
  }
  for (c = s_nc - 1; c >= 0 && k < RESMPC_DF_WARM_CUTS; --c) {
    if (s_y[c] == 0.0) { w->row[k] = s_crow[c]; w->signs[k] = s_cmask[c]; w->y[k] = 0.0; ++k;
    }
  }
  w->n_cuts = k;
  return st;
}

int resmpc_df_available(int q, int n_t)
{
  if (q < 0 || q >= RESMPC_DF_NQ || n_t < 2 || n_t > NT) {
    return 0;
  }
  return (resmpc_df_pairs[(q * NT) + (n_t - 1)] != NULL) ? 1 : 0;
}

int resmpc_df_last_work(int *work)
{
  if (!work) {
    return RESMPC_ERR_NULL;
  }
  *work = s_used_work;
  return RESMPC_OK;
}

int resmpc_df_last_info(int *rounds, int *cuts, resmpc_real *farkas)
{
  if (!rounds || !cuts || !farkas) {
    return RESMPC_ERR_NULL;
  }
  *rounds = s_last_rounds; *cuts = s_last_cuts; *farkas = s_last_farkas;
  return RESMPC_OK;
}

#ifdef RESMPC_SINGLE_PRECISION
#include "resmpc_df_single.h"   /* second inclusion: df_check_exact */
#endif
