/* resmpc_ff.c -- fixed-feedback horizons N_t >= 2 (NOT IN THE PAPER) on DAQP's dual active-set core
 * (fixed source: codegen/c/resmpc_ff.c). The tables come from `resmpc codegen --feedback fixed`
 * (resmpc_ff_data.c, resmpc_ff_config.h; offline: condensing, row reduction, LDP transform, see
 * resmpc.codegen.ff_tables, resmpc.offline.ldp). Online: d = d0 + D x0, v = V x0 + v0, daqp_ldp on a static workspace (cold
 * start: deterministic, history independent), acceptance check of every row, x = Rinv (u - v),
 * formulation cost. No malloc, no recursion, no VLAs, no stdio. */
#include <stddef.h>
#include "resmpc_ff_tables.h"
#include "resmpc_real.h"   /* before daqp.h: selects c_float */
#include "daqp.h"
#include "resmpc_daqp_ws.h"

/* DAQP must be built in the controller's precision (c_float == resmpc_real): the const tables are passed as-is */
typedef char resmpc_ff_c_float_is_real[sizeof(c_float) == sizeof(resmpc_real) ? 1 : -1];

/* static DAQP workspace and scratch (one solve at a time) */
static resmpc_real s_du[RESMPC_FF_MAX_NR], s_dl[RESMPC_FF_MAX_NR], s_Mu[RESMPC_FF_MAX_NR];
static int s_sense[RESMPC_FF_MAX_NR];
static resmpc_real s_u[RESMPC_FF_MAX_NV + 1], s_xold[RESMPC_FF_MAX_NV + 1], s_v[RESMPC_FF_MAX_NV + 1];
static resmpc_real s_lam[RESMPC_FF_MAX_NV + 1], s_lam_star[RESMPC_FF_MAX_NV + 1], s_D[RESMPC_FF_MAX_NV + 1];
static resmpc_real s_xldl[RESMPC_FF_MAX_NV + 1], s_zldl[RESMPC_FF_MAX_NV + 1];
static resmpc_real s_L[(RESMPC_FF_MAX_NV + 1) * (RESMPC_FF_MAX_NV + 2) / 2];
static int s_WS[RESMPC_FF_MAX_NV + 1], s_prox[RESMPC_FF_MAX_NV + 1];
static DAQPSettings s_settings;
static DAQPWorkspace s_work;

static resmpc_real ff_abs(resmpc_real a) { return a < 0.0 ? -a : a; }
static int ff_finite(resmpc_real a) { return a == a && a < RESMPC_REAL_BIG && a > -RESMPC_REAL_BIG; }

static void ff_settings(DAQPSettings *s)
{
  /* daqp_ldp runs iterations 1 .. iter_limit - 1 */
  (void)resmpc_daqp_settings(s, RESMPC_FF_PRIMAL_TOL, RESMPC_FF_DUAL_TOL, RESMPC_FF_ZERO_TOL, RESMPC_FF_PIVOT_TOL,
                             RESMPC_FF_PROGRESS_TOL, RESMPC_FF_CYCLE_TOL, RESMPC_FF_MAX_ITER + 1,
                             RESMPC_FF_FVAL_BOUND, RESMPC_FF_RHO_SOFT, RESMPC_FF_SING_TOL, RESMPC_FF_REFACTOR_TOL);
}

/* the workspace DAQP's setup would build, from our tables and static buffers (resmpc_daqp_ws.h);
   DAQP only reads M, scaling and Rinv (the casts drop const, nothing writes through them) */
static void ff_workspace(DAQPWorkspace *w, const resmpc_ff_problem *p)
{
  resmpc_daqp_buffers b;
  b.M = (c_float *)p->M; b.dupper = s_du; b.dlower = s_dl; b.scaling = (c_float *)p->scaling; b.Mu = s_Mu;
  b.Rinv = (c_float *)p->Rinv; b.sense = s_sense;
  b.v = s_v; b.u = s_u; b.xold = s_xold; b.lam = s_lam; b.lam_star = s_lam_star; b.D = s_D;
  b.xldl = s_xldl; b.zldl = s_zldl; b.L = s_L; b.WS = s_WS; b.prox_mask = s_prox;
  (void)resmpc_daqp_workspace(w, &b, &s_settings, p->nv, p->nr);
}

int resmpc_ff_available(int q, int n_t)
{
  if (q < 0 || q >= RESMPC_FF_NQ || n_t < 1 || n_t > RESMPC_FF_N) {
    return 0;
  }
  return resmpc_ff_table[(q * RESMPC_FF_N) + (n_t - 1)].avail;
}

int resmpc_ff_solve(int q, int n_t, const resmpc_real *x0, resmpc_real *u0, resmpc_real *cost, int *iterations)
{
  const resmpc_ff_problem *p;
  DAQPWorkspace *w = &s_work;
  int i, j, nv, nr, flag, has_eq = 0;
  resmpc_real c;
  if (u0 != NULL) {
    for (i = 0; i < RESMPC_FF_NU; ++i) {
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
  if (q < 0 || q >= RESMPC_FF_NQ || !resmpc_ff_certified[q]) {
    return RESMPC_ERR_BAD_Q;
  }
  if (n_t < 2 || n_t > RESMPC_FF_N) {
    return RESMPC_ERR_BAD_HORIZON;
  }
  for (i = 0; i < RESMPC_FF_NX; ++i) {
    if (!ff_finite(x0[i])) {
      return RESMPC_ERR_NONFINITE;
    }
  }
  {
    const resmpc_ff_entry *t = &resmpc_ff_table[(q * RESMPC_FF_N) + (n_t - 1)];
    if (t->avail == 2) {
      return RESMPC_INFEASIBLE; /* certified offline: infeasible for every x0 in X */
    }
    if (t->avail != 1) {
      return RESMPC_ERR_BAD_HORIZON;
    }
    p = t->p;
  }
  nv = p->nv; nr = p->nr;
  ff_settings(&s_settings);
  ff_workspace(w, p);
  /* LDP right-hand sides and v at this x0; crossed bounds are infeasible, equal ones become
     equalities (what DAQP's daqp_check_bounds does on an update) */
  for (i = 0; i < nr; ++i) {
    const resmpc_real *du = p->Du + (i * RESMPC_FF_NX), *dl = p->Dl + (i * RESMPC_FF_NX);
    resmpc_real a = p->du0[i], b = p->dl0[i];
    for (j = 0; j < RESMPC_FF_NX; ++j) { a += du[j] * x0[j]; b += dl[j] * x0[j]; }
    s_du[i] = a; s_dl[i] = b; s_sense[i] = 0;
    if (a - b < -s_settings.primal_tol * p->scaling[i]) {
      return RESMPC_INFEASIBLE;
    }
    if (a - b < s_settings.zero_tol) { s_sense[i] = DAQP_ACTIVE | DAQP_IMMUTABLE | DAQP_AUTO_EQUALITY; has_eq = 1; }
  }
  for (i = 0; i < nv; ++i) {
    resmpc_real a = p->v0 ? p->v0[i] : 0.0;
    for (j = 0; j < RESMPC_FF_NX; ++j) {
      a += p->V[(i * RESMPC_FF_NX) + j] * x0[j];
    }
    s_v[i] = a; s_u[i] = 0.0;
  }
  if (has_eq && daqp_reactivate_constraints(w) < 0) {
    return RESMPC_INFEASIBLE; /* inconsistent equalities */
  }
  flag = daqp_ldp(w);
  *iterations = w->iterations > RESMPC_FF_MAX_ITER ? RESMPC_FF_MAX_ITER : w->iterations;
  if (flag == DAQP_EXIT_INFEASIBLE) {
    return RESMPC_INFEASIBLE;
  }
  if (flag == DAQP_EXIT_ITERLIMIT) {
    return RESMPC_ERR_ITER;
  }
  if (flag != DAQP_EXIT_OPTIMAL) {
    return RESMPC_ERR_SOLVER;
  }
  /* acceptance: every row within RESMPC_FF_CHECK_TOL (1 + |bound|) in the units of the QP (row i of the LDP is
     scaling_i times row i of the QP), u finite */
  for (i = 0; i < nv; ++i) {
    if (!ff_finite(s_u[i])) {
      return RESMPC_ERR_SOLVER;
    }
  }
  for (i = 0; i < nr; ++i) {
    const resmpc_real *mi = p->M + (i * nv);
    resmpc_real a = 0.0;
    for (j = 0; j < nv; ++j) {
      a += mi[j] * s_u[j];
    }
    if (s_du[i] < RESMPC_FF_INF && a - s_du[i] > RESMPC_FF_CHECK_TOL * (p->scaling[i] + ff_abs(s_du[i]))) {
      return RESMPC_ERR_SOLVER;
    }
    if (s_dl[i] > -RESMPC_FF_INF && s_dl[i] - a > RESMPC_FF_CHECK_TOL * (p->scaling[i] + ff_abs(s_dl[i]))) {
      return RESMPC_ERR_SOLVER;
    }
  }
  ldp2qp_solution(w);                                  /* s_u <- x = Rinv (u - v) */
  c = p->c;
  for (i = 0; i < nv; ++i) {
    resmpc_real hx = 0.0, f = p->f0 ? p->f0[i] : 0.0;
    for (j = 0; j < nv; ++j) {
      hx += p->H[(i * nv) + j] * s_u[j];
    }
    for (j = 0; j < RESMPC_FF_NX; ++j) {
      f += p->F[(i * RESMPC_FF_NX) + j] * x0[j];
    }
    c += s_u[i] * ((0.5 * hx) + f);
  }
  for (i = 0; i < RESMPC_FF_NX; ++i) {
    resmpc_real yx = p->y1 ? p->y1[i] : 0.0;
    for (j = 0; j < RESMPC_FF_NX; ++j) {
      yx += p->Y[(i * RESMPC_FF_NX) + j] * x0[j];
    }
    c += x0[i] * yx;
  }
  if (!ff_finite(c)) {
    return RESMPC_ERR_SOLVER;
  }
  for (i = 0; i < RESMPC_FF_NU; ++i) {
    if (!ff_finite(s_u[i])) {
      return RESMPC_ERR_SOLVER;
    }
  }
  for (i = 0; i < RESMPC_FF_NU; ++i) {
    u0[i] = s_u[i];
  }
  *cost = c;
  return RESMPC_OK;
}
