/* resmpc_daqp_ws.h -- the DAQP workspace that daqp_setup would build, wired onto caller-owned static
 * buffers (no allocation), and its settings: shared by the fixed-feedback (resmpc_ff.c), disturbance-feedback
 * (resmpc_df.c) and vertex-QP (resmpc_vqp.c) solvers. Header-only (static functions): each solver compiles it, so no build file
 * (CMake, ecu/Makefile, tests) has to list another source. */
#ifndef RESMPC_DAQP_WS_H
#define RESMPC_DAQP_WS_H

#include "resmpc_real.h"   /* first: it selects DAQP's c_float (DAQP_SINGLE_PRECISION) */
#include "daqp.h"

/* Buffers of an LDP with n variables (all of length n + 1 unless stated): M (rows x n, row-major),
   dupper/dlower/scaling/sense/Mu (rows), Rinv (packed upper, n (n + 1) / 2), v, u (= x), xold, lam,
   lam_star, D, xldl, zldl, WS, prox_mask, L ((n + 1) (n + 2) / 2). DAQP only reads M, Rinv, scaling. */
typedef struct {
    resmpc_real *M, *dupper, *dlower, *scaling, *Mu, *Rinv;
    int *sense;
    resmpc_real *v, *u, *xold, *lam, *lam_star, *D, *xldl, *zldl, *L;
    int *WS, *prox_mask;
} resmpc_daqp_buffers;

/* w <- an LDP workspace of n variables and m general rows (no simple bounds) on the buffers b, with
   settings s; empty working set (cold start). Returns 0. */
static int resmpc_daqp_workspace(DAQPWorkspace *w, const resmpc_daqp_buffers *b, DAQPSettings *s, int n, int m)
{
    w->qp = 0;
    w->n = n; w->m = m; w->ms = 0;
    w->M = b->M; w->dupper = b->dupper; w->dlower = b->dlower;
    w->Rinv = b->Rinv; w->v = b->v; w->sense = b->sense;
    w->scaling = b->scaling; w->RinvD = 0;
    w->x = b->u; w->xold = b->xold;                /* x aliases u, as in DAQP's own workspace */
    w->lam = b->lam; w->lam_star = b->lam_star; w->u = b->u; w->fval = 0.0;
    w->L = b->L; w->D = b->D; w->xldl = b->xldl; w->zldl = b->zldl; w->reuse_ind = 0;
    w->WS = b->WS; w->n_active = 0;
    w->iterations = 0; w->sing_ind = DAQP_EMPTY_IND;
    w->prox_mask = b->prox_mask; w->n_prox = 0;
    w->soft_slack = 0.0;
    w->settings = s;
    w->bnb = 0; w->outer_iter = 1; w->hierarchy = 0; w->avi = 0; w->eq = 0; w->timer = 0;
    w->Mu = b->Mu;
    w->rho_ls = 0; w->rho_us = 0; w->w_ls = 0; w->w_us = 0;
    w->state = 0;
    return 0;
}

/* s <- DAQP settings of a plain LDP (no proximal term, soft constraints, sub-optimality, time limit,
   equality reduction or presolve) with the given tolerances; iter_limit as DAQP counts it. Returns 0. */
static int resmpc_daqp_settings(DAQPSettings *s, resmpc_real primal_tol, resmpc_real dual_tol, resmpc_real zero_tol,
                                resmpc_real pivot_tol, resmpc_real progress_tol, int cycle_tol, int iter_limit,
                                resmpc_real fval_bound, resmpc_real rho_soft, resmpc_real sing_tol, resmpc_real refactor_tol)
{
    s->primal_tol = primal_tol; s->dual_tol = dual_tol; s->zero_tol = zero_tol; s->pivot_tol = pivot_tol;
    s->progress_tol = progress_tol; s->cycle_tol = cycle_tol; s->iter_limit = iter_limit;
    s->fval_bound = fval_bound; s->eps_prox = 0.0; s->eta_prox = 0.0; s->rho_soft = rho_soft;
    s->rel_subopt = 0.0; s->abs_subopt = 0.0; s->sing_tol = sing_tol; s->refactor_tol = refactor_tol;
    s->time_limit = 0.0; s->w_soft = 0.0; s->eq_reduction = DAQP_EQ_REDUCTION_OFF; s->presolve = 0;
    return 0;
}

#endif /* RESMPC_DAQP_WS_H */
