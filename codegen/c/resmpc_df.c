/* Disturbance-feedback horizons N_t >= 2: exact constraint generation on z = (v, M) with DAQP's dual
 * active-set core (the algorithm of runtime/df_cg.py; formulation in docs/DF_SOLVER.md).
 *
 * Per call: the robust rows of (q, N_t) are rebuilt from the tables (A powers, B, H, h, wbar, X, U of
 * resmpc_df_data.c); the relaxation (implied simple bounds + cuts) is solved as a DAQP LDP whose
 * Hessian is Hv on v and EPS_PROX on M (a proximal step, M has no cost); the exact separation oracle
 * adds the cuts of the most violated rows; stop at a scaled violation <= VIOL_TOL with a converged
 * proximal step. An infeasible relaxation is proved by a Farkas vector (phase-1 multipliers) whose
 * margin is checked here with the exact box minimum. No malloc, no recursion, no VLAs, no stdio;
 * bounded loops (RESMPC_DF_MAX_ROUNDS, RESMPC_DF_MAX_CUTS, DAQP iteration limit). */
#include "resmpc_df.h"
#include "daqp.h"

#include <math.h>

#define NX RESMPC_DF_NX
#define NU RESMPC_DF_NU
#define NT RESMPC_DF_N
#define MZ RESMPC_DF_MAX_NZ
#define MW (MZ + 1)                                   /* LDP width (phase 1 adds the slack t) */
#define MROWS (MW + RESMPC_DF_MAX_CUTS)
#define MTERM RESMPC_DF_MAX_TERMS
#define DF_INF 1e30

/* DAQP must be built in double precision */
typedef char df_c_float_is_double[sizeof(c_float) == sizeof(double) ? 1 : -1];
typedef char df_terms_fit_mask[MTERM <= 64 ? 1 : -1];

/* ---------------------------------------------------------------- per-call problem data (static) */
static int s_nz, s_nv, s_nr, s_T;
static int s_idx[NT][NT][NU][NX];                     /* position of M_kj[a, s] in z, -1 none */
static int s_kind[RESMPC_DF_MAX_NR], s_stage[RESMPC_DF_MAX_NR], s_ia[RESMPC_DF_MAX_NR];
static double s_sign[RESMPC_DF_MAX_NR], s_b[RESMPC_DF_MAX_NR];
static double s_cx[RESMPC_DF_MAX_NR][NX];            /* f'A^k (state rows) */
static double s_fa[RESMPC_DF_MAX_NR][NT][NX];        /* f'A^p, p = 0..k-1 */
static double s_g[RESMPC_DF_MAX_NR][NT][NU];         /* f'A^(k-1-i) B, i = 0..k-1 */
static double s_rhs[RESMPC_DF_MAX_NR], s_scale[RESMPC_DF_MAX_NR], s_viol[RESMPC_DF_MAX_NR];
static unsigned long long s_mask[RESMPC_DF_MAX_NR];
/* screening of the separation (exact): s_lip[r] bounds |g_r(z') - g_r(z)| / |z' - z|_inf, s_ub[r] is an upper
   bound of g_r (lhs - rhs) at the current z; a row with s_ub[r] <= 0 is provably not violated and is not
   evaluated (its term signs are only needed when it is violated) */
static double s_lip[RESMPC_DF_MAX_NR], s_ub[RESMPC_DF_MAX_NR], s_zprev[MZ];
static double s_lo[MW], s_hi[MW], s_w[NX];
static double s_Ap[NT + 1][NX][NX];
static const resmpc_df_pair *s_pair;

/* cut pool of the current solve */
static int s_nc;
static int s_crow[RESMPC_DF_MAX_CUTS];
static unsigned long long s_cmask[RESMPC_DF_MAX_CUTS];
static double s_cd[RESMPC_DF_MAX_CUTS][MZ], s_ce[RESMPC_DF_MAX_CUTS];

/* DAQP LDP workspace */
static double s_M[MROWS * MW], s_du[MROWS], s_dl[MROWS], s_scal[MROWS], s_bu[MROWS], s_bl[MROWS], s_Mu[MROWS];
static int s_sense[MROWS];
static double s_Rinv[MW * (MW + 1) / 2];
static double s_v[MW + 1], s_u[MW + 1], s_xold[MW + 1], s_lam[MW + 1], s_lam_star[MW + 1], s_D[MW + 1];
static double s_xldl[MW + 1], s_zldl[MW + 1], s_L[(MW + 1) * (MW + 2) / 2];
static int s_WS[MW + 1], s_prox[MW + 1];
static double s_f[MW], s_z[MW], s_c[MW], s_Rv[NT * NU][NT * NU];
static DAQPSettings s_settings;
static DAQPWorkspace s_work;
static int s_last_rounds, s_last_cuts;
static double s_last_farkas;

static double df_abs(double a) { return a < 0.0 ? -a : a; }
static int df_finite(double a) { return a == a && a < 1e300 && a > -1e300; }

static void df_settings(DAQPSettings *s)
{
  s->primal_tol = RESMPC_DF_PRIMAL_TOL;
  s->dual_tol = 1e-12;
  s->zero_tol = 1e-11;
  s->pivot_tol = 1e-8;
  s->progress_tol = 1e-14;
  s->cycle_tol = 10;
  s->iter_limit = RESMPC_DF_DAQP_ITER;
  s->fval_bound = 1e30;
  s->eps_prox = 0.0;
  s->eta_prox = 0.0;
  s->rho_soft = 1e-6;
  s->rel_subopt = 0.0;
  s->abs_subopt = 0.0;
  s->sing_tol = 3.7e-11;
  s->refactor_tol = 1e-9;
  s->time_limit = 0.0;
  s->w_soft = 0.0;
  s->eq_reduction = DAQP_EQ_REDUCTION_OFF;
  s->presolve = 0;
}

/* the workspace DAQP's setup would build, on our static buffers (cold: empty working set) */
static void df_workspace(int n)
{
  DAQPWorkspace *w = &s_work;
  int i;
  w->qp = 0;
  w->n = n; w->m = 0; w->ms = 0;
  w->M = s_M; w->dupper = s_du; w->dlower = s_dl;
  w->Rinv = s_Rinv; w->v = s_v; w->sense = s_sense;
  w->scaling = s_scal; w->RinvD = 0;
  w->x = s_u; w->xold = s_xold;
  w->lam = s_lam; w->lam_star = s_lam_star; w->u = s_u; w->fval = 0.0;
  w->L = s_L; w->D = s_D; w->xldl = s_xldl; w->zldl = s_zldl; w->reuse_ind = 0;
  w->WS = s_WS; w->n_active = 0;
  w->iterations = 0; w->sing_ind = DAQP_EMPTY_IND;
  w->prox_mask = s_prox; w->n_prox = 0;
  w->soft_slack = 0.0;
  w->settings = &s_settings;
  w->bnb = 0; w->outer_iter = 1; w->hierarchy = 0; w->avi = 0; w->eq = 0; w->timer = 0;
  w->Mu = s_Mu;
  w->rho_ls = 0; w->rho_us = 0; w->w_ls = 0; w->w_us = 0;
  w->state = 0;
  for (i = 0; i <= MW; ++i) { s_u[i] = 0.0; s_xold[i] = 0.0; s_lam[i] = 0.0; s_lam_star[i] = 0.0; }
}

/* ---------------------------------------------------------------- robust rows */

/* s_lip[r] = |a_r|_1 + sum_t w_t |alpha_t|_1 (rows 0..s_nr-1): |g_r(z') - g_r(z)| <= s_lip[r] |z' - z|_inf */
static void df_lipschitz(void)
{
  int r, j, s, i, a;
  for (r = 0; r < s_nr; ++r) {
    int k = s_stage[r];
    double L = 0.0;
    if (s_kind[r] == 0) L = 1.0;
    else for (i = 0; i < k; ++i) for (a = 0; a < NU; ++a) L += df_abs(s_g[r][i][a]);
    for (j = 0; j < k; ++j) for (s = 0; s < NX; ++s) {
      double la = 0.0;
      if (!(s_w[s] > 0.0)) continue;
      if (s_kind[r] == 0) la = 1.0;
      else for (i = j + 1; i < k; ++i) for (a = 0; a < NU; ++a) la += df_abs(s_g[r][i][a]);
      L += s_w[s] * la;
    }
    s_lip[r] = L * (1.0 + 1e-12);      /* rounding of the bound itself */
  }
}

static int df_build(int q, int T)
{
  const resmpc_df_point *pt = &resmpc_df_points[q];
  int k, j, a, s, r, i, p, pos;
  s_T = T; s_nv = T * NU;
  for (s = 0; s < NX; ++s) s_w[s] = pt->wbar[s];
  pos = s_nv;
  for (k = 0; k < NT; ++k) for (j = 0; j < NT; ++j) for (a = 0; a < NU; ++a) for (s = 0; s < NX; ++s)
    s_idx[k][j][a][s] = -1;
  for (k = 1; k < T; ++k) for (j = 0; j < k; ++j) for (a = 0; a < NU; ++a) for (s = 0; s < NX; ++s)
    if (s_w[s] > 0.0) s_idx[k][j][a][s] = pos++;
  s_nz = pos;
  if (s_nz > MZ) return 0;
  /* A powers */
  for (i = 0; i < NX; ++i) for (j = 0; j < NX; ++j) s_Ap[0][i][j] = i == j ? 1.0 : 0.0;
  for (p = 1; p <= T; ++p)
    for (i = 0; i < NX; ++i) for (j = 0; j < NX; ++j) {
      double acc = 0.0;
      for (k = 0; k < NX; ++k) acc += s_Ap[p - 1][i][k] * resmpc_df_A[k * NX + j];
      s_Ap[p][i][j] = acc;
    }
  /* rows: input box k = 0..T-1, state box k = 1..T-1, terminal k = T (offline/df_rows.robust_rows) */
  r = 0;
  for (k = 0; k < T; ++k) for (a = 0; a < NU; ++a) for (s = 0; s < 2; ++s) {
    s_kind[r] = 0; s_stage[r] = k; s_ia[r] = a; s_sign[r] = s == 0 ? 1.0 : -1.0;
    s_b[r] = s == 0 ? resmpc_df_u_max[a] : -resmpc_df_u_min[a];
    ++r;
  }
  for (k = 1; k <= T; ++k) {
    int nrow = k < T ? 2 * NX : pt->nf;
    int rr;
    for (rr = 0; rr < nrow; ++rr) {
      double f[NX];
      if (r >= RESMPC_DF_MAX_NR) return 0;
      for (i = 0; i < NX; ++i) f[i] = 0.0;
      if (k < T) {
        f[rr / 2] = rr % 2 == 0 ? 1.0 : -1.0;
        s_b[r] = rr % 2 == 0 ? resmpc_df_x_max[rr / 2] : -resmpc_df_x_min[rr / 2];
        s_kind[r] = 1;
      } else {
        for (i = 0; i < NX; ++i) f[i] = pt->H[rr * NX + i];
        s_b[r] = pt->h[rr];
        s_kind[r] = 2;
      }
      s_stage[r] = k;
      for (p = 0; p <= k; ++p) {
        double *dst = p < k ? s_fa[r][p] : s_cx[r];
        for (j = 0; j < NX; ++j) {
          double acc = 0.0;
          for (i = 0; i < NX; ++i) acc += f[i] * s_Ap[p][i][j];
          dst[j] = acc;
        }
      }
      for (i = 0; i < k; ++i)                     /* g_i = (f'A^(k-1-i)) B */
        for (a = 0; a < NU; ++a) {
          double acc = 0.0;
          for (j = 0; j < NX; ++j) acc += s_fa[r][k - 1 - i][j] * resmpc_df_B[j * NU + a];
          s_g[r][i][a] = acc;
        }
      ++r;
    }
  }
  s_nr = r;
  df_lipschitz();
  /* implied simple bounds */
  for (k = 0; k < T; ++k) for (a = 0; a < NU; ++a) {
    s_lo[k * NU + a] = resmpc_df_u_min[a];
    s_hi[k * NU + a] = resmpc_df_u_max[a];
  }
  for (k = 1; k < T; ++k) for (j = 0; j < k; ++j) for (a = 0; a < NU; ++a) for (s = 0; s < NX; ++s)
    if (s_idx[k][j][a][s] >= 0) {
      double bnd = (resmpc_df_u_max[a] - resmpc_df_u_min[a]) / (2.0 * s_w[s]);
      s_lo[s_idx[k][j][a][s]] = -bnd;
      s_hi[s_idx[k][j][a][s]] = bnd;
    }
  return 1;
}

/* alpha_t' z + beta_t of term (j, s) of row r */
static double df_term(int r, int j, int s, const double *z)
{
  int k = s_stage[r], i, a;
  double e;
  if (s_kind[r] == 0) return s_sign[r] * z[s_idx[k][j][s_ia[r]][s]];
  e = s_fa[r][k - 1 - j][s];
  for (i = j + 1; i < k; ++i) for (a = 0; a < NU; ++a) e += s_g[r][i][a] * z[s_idx[i][j][a][s]];
  return e;
}

/* lhs - rhs of robust row r at z (s_rhs set for x0); signs of its terms into *mask */
static double df_row(int r, const double *z, unsigned long long *mask)
{
  int k = s_stage[r], j, s, t = 0;
  double acc = 0.0;
  unsigned long long mk = 0;
  if (s_kind[r] == 0) {
    acc = s_sign[r] * z[k * NU + s_ia[r]];
  } else {
    int i, a;
    for (i = 0; i < k; ++i) for (a = 0; a < NU; ++a) acc += s_g[r][i][a] * z[i * NU + a];
  }
  for (j = 0; j < k; ++j) for (s = 0; s < NX; ++s) {
    double e;
    if (!(s_w[s] > 0.0)) continue;
    e = df_term(r, j, s, z);
    if (e < 0.0) { mk |= 1ULL << t; acc -= s_w[s] * e; } else acc += s_w[s] * e;
    ++t;
  }
  *mask = mk;
  return acc - s_rhs[r];
}

/* cut of row r for the signs in mask: d' z <= e - cx' x0 */
static void df_cut(int r, unsigned long long mask, double *d, double *e)
{
  int k = s_stage[r], i, j, a, s, t = 0;
  double c = s_b[r];
  for (i = 0; i < s_nz; ++i) d[i] = 0.0;
  if (s_kind[r] == 0) d[k * NU + s_ia[r]] = s_sign[r];
  else for (i = 0; i < k; ++i) for (a = 0; a < NU; ++a) d[i * NU + a] = s_g[r][i][a];
  for (j = 0; j < k; ++j) for (s = 0; s < NX; ++s) {
    double ws;
    if (!(s_w[s] > 0.0)) continue;
    ws = (mask >> t) & 1ULL ? -s_w[s] : s_w[s];
    ++t;
    if (s_kind[r] == 0) { d[s_idx[k][j][s_ia[r]][s]] += ws * s_sign[r]; continue; }
    c -= ws * s_fa[r][k - 1 - j][s];
    for (i = j + 1; i < k; ++i) for (a = 0; a < NU; ++a) d[s_idx[i][j][a][s]] += ws * s_g[r][i][a];
  }
  *e = c;
}

static int df_add_cut(int r, unsigned long long mask)
{
  int c;
  for (c = 0; c < s_nc; ++c) if (s_crow[c] == r && s_cmask[c] == mask) return 0;
  if (s_nc >= RESMPC_DF_MAX_CUTS) return -1;
  s_crow[s_nc] = r; s_cmask[s_nc] = mask;
  df_cut(r, mask, s_cd[s_nc], &s_ce[s_nc]);
  ++s_nc;
  return 1;
}

/* ---------------------------------------------------------------- LDP rows */

/* Rinv of the LDP, block diagonal: Rv^-1 (upper triangular) on the first nb = nv variables, the
   diagonal s_rd on the others. Kept both dense by block (s_Rvi, s_rd: the products below exploit the
   structure) and packed upper in s_Rinv (DAQP's layout). Returns 0 if Hv is not positive definite. */
static double s_Rvi[NT * NU][NT * NU], s_rd[MW];
static int s_nb;

static void df_pack_rinv(int n)
{
  int i, j, disp;
  for (i = 0, disp = 0; i < n; ++i)
    for (j = i; j < n; ++j) s_Rinv[disp++] = i < s_nb ? (j < s_nb ? s_Rvi[i][j] : 0.0) : (i == j ? s_rd[i] : 0.0);
}

static int df_rinv(int n, int nv, double rdiag)
{
  int i, j, k;
  /* Cholesky Hv = R'R, R upper, in s_Rv */
  for (i = 0; i < nv; ++i)
    for (j = i; j < nv; ++j) {
      double acc = s_pair->Hv[i * nv + j];
      for (k = 0; k < i; ++k) acc -= s_Rv[k][i] * s_Rv[k][j];
      if (i == j) {
        if (!(acc > 0.0)) return 0;
        s_Rv[i][i] = sqrt(acc);
      } else {
        s_Rv[i][j] = acc / s_Rv[i][i];
      }
    }
  for (j = nv - 1; j >= 0; --j) {            /* column j of R^-1 by back substitution, rows <= j */
    for (i = j; i >= 0; --i) {
      double acc = i == j ? 1.0 : 0.0;
      for (k = i + 1; k <= j; ++k) acc -= s_Rv[i][k] * s_Rvi[k][j];
      s_Rvi[i][j] = acc / s_Rv[i][i];
    }
    for (i = j + 1; i < nv; ++i) s_Rvi[i][j] = 0.0;
  }
  s_nb = nv;
  for (i = nv; i < n; ++i) s_rd[i] = rdiag;
  df_pack_rinv(n);
  return 1;
}

/* LDP row `row` from the QP row a (n entries), bounds [bl, bu]: M = scaling a'Rinv */
static int df_set_row(int n, int row, const double *a, double bl, double bu)
{
  double *m = s_M + row * n, nrm = 0.0;
  int i, j;
  for (j = 0; j < s_nb; ++j) {
    double acc = 0.0;
    for (i = 0; i <= j; ++i) acc += a[i] * s_Rvi[i][j];
    m[j] = acc;
    nrm += acc * acc;
  }
  for (j = s_nb; j < n; ++j) {
    m[j] = a[j] * s_rd[j];
    nrm += m[j] * m[j];
  }
  if (!(nrm > 0.0)) return 0;
  nrm = 1.0 / sqrt(nrm);
  for (j = 0; j < n; ++j) m[j] *= nrm;
  s_scal[row] = nrm; s_bu[row] = bu; s_bl[row] = bl; s_sense[row] = 0;
  return 1;
}

/* v = Rinv' f and d = scaling b + M v for every row */
static void df_set_rhs(int n, int m)
{
  int i, j;
  for (j = 0; j < s_nb; ++j) {
    double acc = 0.0;
    for (i = 0; i <= j; ++i) acc += s_Rvi[i][j] * s_f[i];
    s_v[j] = acc;
  }
  for (j = s_nb; j < n; ++j) s_v[j] = s_rd[j] * s_f[j];
  for (i = 0; i < m; ++i) {
    double mv = 0.0;
    const double *mi = s_M + i * n;
    for (j = 0; j < n; ++j) mv += mi[j] * s_v[j];
    s_du[i] = s_bu[i] < DF_INF ? s_bu[i] * s_scal[i] + mv : DF_INF;
    s_dl[i] = s_bl[i] > -DF_INF ? s_bl[i] * s_scal[i] + mv : -DF_INF;
  }
  s_work.m = m;
  s_work.reuse_ind = 0;
}

/* empty working set (cold start of the next daqp_ldp) */
static void df_cold(int m)
{
  int i;
  for (i = 0; i < m; ++i) s_sense[i] = 0;
  s_work.n_active = 0; s_work.sing_ind = DAQP_EMPTY_IND; s_work.reuse_ind = 0;
}

/* z = Rinv (u - v) */
static void df_primal(int n, double *z)
{
  int i, j;
  for (i = 0; i < s_nb; ++i) {
    double acc = 0.0;
    for (j = i; j < s_nb; ++j) acc += s_Rvi[i][j] * (s_u[j] - s_v[j]);
    z[i] = acc;
  }
  for (i = s_nb; i < n; ++i) z[i] = s_rd[i] * (s_u[i] - s_v[i]);
}

/* ---------------------------------------------------------------- Farkas certificate */

static double s_cutrhs[RESMPC_DF_MAX_CUTS];    /* right-hand sides of the cuts at this x0 */

/* Farkas margin of y (cut multipliers, negative entries count as 0) for D z <= rhs, lo <= z <= hi:
   (min over the box of (D'y)'z - y'rhs) / (1 + |y'rhs|); > 0 proves the relaxation (hence the problem) empty */
static double df_farkas_margin(const double *y)
{
  double g[MZ], yr = 0.0, bm = 0.0;
  int i, c;
  for (i = 0; i < s_nz; ++i) g[i] = 0.0;
  for (c = 0; c < s_nc; ++c) {
    if (!(y[c] > 0.0)) continue;
    for (i = 0; i < s_nz; ++i) g[i] += y[c] * s_cd[c][i];
    yr += y[c] * s_cutrhs[c];
  }
  for (i = 0; i < s_nz; ++i) bm += g[i] > 0.0 ? g[i] * s_lo[i] : g[i] * s_hi[i];
  return (bm - yr) / (1.0 + df_abs(yr));
}

/* Farkas vector from DAQP's infeasibility exit: the singular dual direction (lam_star over the working
   set, sign-folded; the relaxation's rows n.. are the cuts, QP units = LDP units x scaling). Returns the
   checked margin (> RESMPC_DF_FARKAS_TOL: certified), -1e300 if no direction is available. */
static double df_ray_margin(int n)
{
  double y[RESMPC_DF_MAX_CUTS];
  int i, c;
  if (s_work.sing_ind == DAQP_EMPTY_IND) return -1e300;
  for (c = 0; c < s_nc; ++c) y[c] = 0.0;
  for (i = 0; i < s_work.n_active; ++i) {
    int id = s_WS[i];
    double yi = (s_sense[id] & 2) ? -s_lam_star[i] : s_lam_star[i];     /* DAQP_IS_LOWER */
    if (id >= n && yi > 0.0) y[id - n] = yi * s_scal[id];
  }
  return df_farkas_margin(y);
}

/* phase 1 (runtime/df_cg._certificate): min 1/2 t^2 + eps/2 |z - c|^2 s.t. D z - s t <= rhs, box, t >= 0;
   proximal steps until the multipliers certify infeasibility. Returns 1 certified, 0 not, -1 error. */
static int df_certify(int *iters, double *margin)
{
  int n = s_nz + 1, i, c, step;
  double y[RESMPC_DF_MAX_CUTS], row[MW];
  *margin = 0.0;
  /* Rinv: diagonal 1/sqrt(eps) on z, 1 on t */
  s_nb = 0;
  for (i = 0; i < s_nz; ++i) s_rd[i] = 1.0 / sqrt(RESMPC_DF_EPS_PHASE1);
  s_rd[s_nz] = 1.0;
  df_pack_rinv(n);
  df_workspace(n);
  for (i = 0; i < n; ++i) row[i] = 0.0;
  for (i = 0; i < s_nz; ++i) {
    row[i] = 1.0;
    if (!df_set_row(n, i, row, s_lo[i], s_hi[i])) return -1;
    row[i] = 0.0;
  }
  row[s_nz] = 1.0;
  if (!df_set_row(n, s_nz, row, 0.0, DF_INF)) return -1;
  for (c = 0; c < s_nc; ++c) {
    for (i = 0; i < s_nz; ++i) row[i] = s_cd[c][i];
    row[s_nz] = -(1.0 + df_abs(s_cutrhs[c]));
    if (!df_set_row(n, n + c, row, -DF_INF, s_cutrhs[c])) return -1;
  }
  for (i = 0; i < s_nz; ++i) s_c[i] = 0.0;
  for (step = 0; step < RESMPC_DF_PHASE1_STEPS; ++step) {
    int flag;
    for (i = 0; i < s_nz; ++i) s_f[i] = -RESMPC_DF_EPS_PHASE1 * s_c[i];
    s_f[s_nz] = 0.0;
    df_set_rhs(n, n + s_nc);
    df_cold(n + s_nc);            /* cold steps: hot-started phase-1 steps were measured to fail */
    flag = daqp_ldp(&s_work);
    *iters += s_work.iterations;
    if (flag != DAQP_EXIT_OPTIMAL) return -1;
    for (c = 0; c < s_nc; ++c) y[c] = 0.0;
    for (i = 0; i < s_work.n_active; ++i) {
      int id = s_WS[i];
      if (id >= n && s_lam_star[i] > 0.0) y[id - n] = s_lam_star[i] * s_scal[id];   /* QP-row units */
    }
    *margin = df_farkas_margin(y);
    if (*margin > RESMPC_DF_FARKAS_TOL) return 1;
    df_primal(n, s_z);
    for (i = 0; i < s_nz; ++i) s_c[i] = s_z[i];
  }
  return 0;
}

/* ---------------------------------------------------------------- main loop */

static int df_run(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{
  int i, j, r, n;
  double fscale = 1.0;
  s_last_rounds = 0; s_last_cuts = 0; s_last_farkas = 0.0;
  if (!df_build(q, n_t)) return RESMPC_ERR_SOLVER;
  n = s_nz;
  for (r = 0; r < s_nr; ++r) {
    double acc = s_b[r];
    if (s_kind[r] != 0) for (i = 0; i < NX; ++i) acc -= s_cx[r][i] * x0[i];
    s_rhs[r] = acc;
    s_scale[r] = 1.0 + df_abs(acc);
  }
  for (i = 0; i < n; ++i) s_f[i] = 0.0;
  for (i = 0; i < s_nv; ++i) {
    double acc = 0.0;
    for (j = 0; j < NX; ++j) acc += s_pair->F[i * NX + j] * x0[j];
    s_f[i] = acc;
    if (df_abs(acc) + 1.0 > fscale) fscale = df_abs(acc) + 1.0;
  }
  {
    double f0[MZ];
    int c, rounds;
    for (i = 0; i < n; ++i) { f0[i] = s_f[i]; s_c[i] = 0.0; }
    if (!df_rinv(n, s_nv, 1.0 / sqrt(RESMPC_DF_EPS_PROX))) return RESMPC_ERR_SOLVER;
    df_workspace(n);
    {
      double row[MZ];
      for (i = 0; i < n; ++i) row[i] = 0.0;
      for (i = 0; i < n; ++i) {
        row[i] = 1.0;
        if (!df_set_row(n, i, row, s_lo[i], s_hi[i])) return RESMPC_ERR_SOLVER;
        row[i] = 0.0;
      }
    }
    for (c = 0; c < s_nc; ++c) {
      double acc = s_ce[c];
      int rr = s_crow[c];
      if (s_kind[rr] != 0) for (j = 0; j < NX; ++j) acc -= s_cx[rr][j] * x0[j];
      s_cutrhs[c] = acc;
      if (!df_set_row(n, n + c, s_cd[c], -DF_INF, acc)) return RESMPC_ERR_SOLVER;
    }
    for (rounds = 1; rounds <= RESMPC_DF_MAX_ROUNDS; ++rounds) {
      int flag, added = 0, sel;
      double worst = -1e300, dM = 0.0;
      for (i = s_nv; i < n; ++i) s_f[i] = -RESMPC_DF_EPS_PROX * s_c[i];
      for (i = 0; i < s_nv; ++i) s_f[i] = f0[i];
      df_set_rhs(n, n + s_nc);
      flag = daqp_ldp(&s_work);
      *iterations += s_work.iterations;
      if (flag == DAQP_EXIT_ITERLIMIT || flag == DAQP_EXIT_CYCLE) {   /* hot start stalled: once cold */
        df_cold(n + s_nc);
        flag = daqp_ldp(&s_work);
        *iterations += s_work.iterations;
      }
      s_last_rounds = rounds; s_last_cuts = s_nc;
      if (flag == DAQP_EXIT_INFEASIBLE) {
        double mg = df_ray_margin(n);
        int cf;
        if (mg > RESMPC_DF_FARKAS_TOL) {
          s_last_farkas = mg;
          return RESMPC_INFEASIBLE;
        }
        cf = df_certify(iterations, &mg);
        s_last_farkas = mg;
        return cf == 1 ? RESMPC_INFEASIBLE : RESMPC_ERR_SOLVER;
      }
      if (flag != DAQP_EXIT_OPTIMAL) return RESMPC_ERR_SOLVER;   /* DAQP failed cold too (tolerance level) */
      df_primal(n, s_z);
      for (i = 0; i < n; ++i) if (!df_finite(s_z[i])) return RESMPC_ERR_SOLVER;
      {
        double dz = 0.0;
        for (i = 0; i < n; ++i) {
          double d = rounds == 1 ? 0.0 : df_abs(s_z[i] - s_zprev[i]);
          if (d > dz) dz = d;
          s_zprev[i] = s_z[i];
        }
        for (r = 0; r < s_nr; ++r) {
          double g;
          if (rounds > 1 && s_ub[r] + s_lip[r] * dz <= 0.0) {     /* provably satisfied at z */
            s_ub[r] += s_lip[r] * dz;
            g = s_ub[r] / s_scale[r];
          } else {
            s_ub[r] = df_row(r, s_z, &s_mask[r]);
            g = s_ub[r] / s_scale[r];
          }
          s_viol[r] = g;
          if (g > worst) worst = g;
        }
      }
      for (i = s_nv; i < n; ++i) {
        double d = df_abs(s_z[i] - s_c[i]);
        if (d > dM) dM = d;
        s_c[i] = s_z[i];
      }
      if (worst <= RESMPC_DF_VIOL_TOL) {
        if (RESMPC_DF_EPS_PROX * dM <= RESMPC_DF_PROX_TOL * fscale) {
          double cst = 0.0;
          const double *Hv = s_pair->Hv;
          for (i = 0; i < s_nv; ++i) {
            double hz = 0.0;
            for (j = 0; j < s_nv; ++j) hz += Hv[i * s_nv + j] * s_z[j];
            cst += s_z[i] * (0.5 * hz + f0[i]);
          }
          for (i = 0; i < NX; ++i) for (j = 0; j < NX; ++j) cst += x0[i] * s_pair->Y[i * NX + j] * x0[j];
          if (!df_finite(cst)) return RESMPC_ERR_SOLVER;
          for (i = 0; i < NU; ++i) u0[i] = s_z[i];
          *cost = cst;
          return RESMPC_OK;
        }
        continue;
      }
      /* the CUTS_PER_ROUND most violated rows (ties: lower row index), one cut each */
      for (sel = 0; sel < RESMPC_DF_CUTS_PER_ROUND; ++sel) {
        int best = -1, res;
        double bv = RESMPC_DF_VIOL_TOL;
        for (r = 0; r < s_nr; ++r) if (s_viol[r] > bv) { bv = s_viol[r]; best = r; }
        if (best < 0) break;
        s_viol[best] = -1e300;
        res = df_add_cut(best, s_mask[best]);
        if (res < 0) return RESMPC_ERR_ITER;
        if (res > 0) {
          int cc = s_nc - 1;
          double acc = s_ce[cc];
          if (s_kind[best] != 0) for (j = 0; j < NX; ++j) acc -= s_cx[best][j] * x0[j];
          s_cutrhs[cc] = acc;
          if (!df_set_row(n, n + cc, s_cd[cc], -DF_INF, acc)) return RESMPC_ERR_SOLVER;
          ++added;
        }
      }
      if (!added && RESMPC_DF_EPS_PROX * dM <= RESMPC_DF_PROX_TOL * fscale) return RESMPC_ERR_SOLVER;
    }
  }
  return RESMPC_ERR_ITER;
}

static int df_check(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{
  int i;
  if (u0) for (i = 0; i < NU; ++i) u0[i] = 0.0;
  if (cost) *cost = 0.0;
  if (iterations) *iterations = 0;
  if (!x0 || !u0 || !cost || !iterations) return RESMPC_ERR_NULL;
  if (q < 0 || q >= RESMPC_DF_NQ || resmpc_df_points[q].nf == 0) return RESMPC_ERR_BAD_Q;
  if (n_t < 2 || n_t > NT || !resmpc_df_pairs[q * NT + (n_t - 1)]) return RESMPC_ERR_BAD_HORIZON;
  for (i = 0; i < NX; ++i) if (!df_finite(x0[i])) return RESMPC_ERR_NONFINITE;
  s_pair = resmpc_df_pairs[q * NT + (n_t - 1)];
  df_settings(&s_settings);
  return RESMPC_OK;
}

static int df_finish(int st, double *u0, double *cost)
{
  if (st != RESMPC_OK) {
    int i;
    for (i = 0; i < NU; ++i) u0[i] = 0.0;
    *cost = 0.0;
  }
  return st;
}

int resmpc_df_solve(int q, int n_t, const double *x0, double *u0, double *cost, int *iterations)
{
  int st = df_check(q, n_t, x0, u0, cost, iterations);
  if (st != RESMPC_OK) return st;
  s_nc = 0;
  return df_finish(df_run(q, n_t, x0, u0, cost, iterations), u0, cost);
}

int resmpc_df_warm_reset(resmpc_df_warm *w)
{
  if (!w) return RESMPC_ERR_NULL;
  w->q = -1; w->n_t = 0; w->n_cuts = 0;
  return RESMPC_OK;
}

int resmpc_df_solve_ws(resmpc_df_warm *w, int q, int n_t, const double *x0, double *u0, double *cost,
                       int *iterations)
{
  int st = df_check(q, n_t, x0, u0, cost, iterations), c, k;
  if (st != RESMPC_OK) return st;
  if (!w) return RESMPC_ERR_NULL;
  s_nc = 0;
  if (!df_build(q, n_t)) return RESMPC_ERR_SOLVER;
  if (w->q == q && w->n_t == n_t && w->n_cuts > 0 && w->n_cuts <= RESMPC_DF_MAX_CUTS / 2) {
    for (c = 0; c < w->n_cuts; ++c) {
      if (w->row[c] < 0 || w->row[c] >= s_nr) { s_nc = 0; break; }
      if (df_add_cut(w->row[c], w->signs[c]) < 0) break;
    }
  }
  st = df_finish(df_run(q, n_t, x0, u0, cost, iterations), u0, cost);
  w->q = q; w->n_t = n_t;
  k = s_nc <= RESMPC_DF_MAX_CUTS ? s_nc : RESMPC_DF_MAX_CUTS;
  for (c = 0; c < k; ++c) { w->row[c] = s_crow[c]; w->signs[c] = s_cmask[c]; }
  w->n_cuts = k;
  return st;
}

int resmpc_df_available(int q, int n_t)
{
  if (q < 0 || q >= RESMPC_DF_NQ || n_t < 2 || n_t > NT) return 0;
  return resmpc_df_pairs[q * NT + (n_t - 1)] ? 1 : 0;
}

int resmpc_df_last_info(int *rounds, int *cuts, double *farkas)
{
  if (!rounds || !cuts || !farkas) return RESMPC_ERR_NULL;
  *rounds = s_last_rounds; *cuts = s_last_cuts; *farkas = s_last_farkas;
  return RESMPC_OK;
}
