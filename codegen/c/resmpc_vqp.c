/* resmpc_vqp.c -- exact N_t = 1 problem for more than one input (fixed source: codegen/c/), compiled
 * (with DAQP's core) only when the generated resmpc_config.h has RESMPC_HAVE_CLIP 0 (m > 1).
 *
 *   min_v  v'Rv + x1'QN x1 + x0'Q x0,   x1 = A x0 + B v,
 *   s.t.   u_min <= v <= u_max,   G_k v <= c_r(k)(x0) = c0_r - max_i H_r (A + dA_i) x0,
 *
 * G_k = H_r (B + dB_j) (the vertex rows of docs/FORMULATION.md section 4 reduced by the max over the dA
 * vertices, duplicates dropped; tables: resmpc.offline.vqp_tables). Online: y_i = Av[i] x0 and c_r as
 * in the clip; facets with some G_jr == 0 need c_r >= 0; then DAQP's LDP (tables = what DAQP's setup
 * would compute: normalised rows M, scaling, Rinv, v = V x0) on a static workspace, cold start
 * (deterministic, history independent), acceptance check of every row in QP units, v = Rinv (u - v_ldp),
 * formulation cost. An infeasibility exit counts only with a Farkas vector whose margin is checked here. No malloc, no recursion, no VLAs, no stdio; at most RESMPC_VQP_MAX_ITER iterations. */
#include "resmpc_data.h"

#if RESMPC_HAVE_CLIP
/* m = 1: the interval clip (resmpc_clip.c) solves N_t = 1; nothing here (CMake does not compile this file
   then, but tools that take every fixed source, e.g. cppcheck, may) */
typedef int resmpc_vqp_single_input_unused;
#else
#include "resmpc_real.h"   /* before daqp.h: selects c_float */
#include "daqp.h"
#include "resmpc_daqp_ws.h"

#define NX RESMPC_NX
#define NU RESMPC_NU
#define MR RESMPC_VQP_MAX_ROWS

/* DAQP must be built in the controller's precision (c_float == resmpc_real): the const tables are passed as-is */
typedef char resmpc_vqp_c_float_is_real[sizeof(c_float) == sizeof(resmpc_real) ? 1 : -1];

static resmpc_real s_du[MR], s_dl[MR], s_Mu[MR], s_c[RESMPC_VQP_MAX_FACETS];
static int s_sense[MR];
static resmpc_real s_u[NU + 1], s_xold[NU + 1], s_v[NU + 1], s_lam[NU + 1], s_lam_star[NU + 1], s_D[NU + 1];
static resmpc_real s_xldl[NU + 1], s_zldl[NU + 1], s_L[(NU + 1) * (NU + 2) / 2];
static int s_WS[NU + 1], s_prox[NU + 1];
static DAQPSettings s_settings;
static DAQPWorkspace s_work;

static resmpc_real vqp_abs(resmpc_real a) { return a < 0.0 ? -a : a; }
static int vqp_finite(resmpc_real a) { return a == a && a < RESMPC_REAL_BIG && a > -RESMPC_REAL_BIG; }

static void vqp_settings(DAQPSettings *s)
{
    /* daqp_ldp runs iterations 1 .. iter_limit - 1 */
    (void)resmpc_daqp_settings(s, RESMPC_VQP_PRIMAL_TOL, RESMPC_VQP_DUAL_TOL, RESMPC_VQP_ZERO_TOL,
                               RESMPC_VQP_PIVOT_TOL, RESMPC_VQP_PROGRESS_TOL, RESMPC_VQP_CYCLE_TOL,
                               RESMPC_VQP_MAX_ITER + 1, RESMPC_VQP_FVAL_BOUND, RESMPC_VQP_RHO_SOFT,
                               RESMPC_VQP_SING_TOL, RESMPC_VQP_REFACTOR_TOL);
}

/* the workspace DAQP's setup would build, from our tables and static buffers (resmpc_daqp_ws.h);
   DAQP only reads M, scaling and Rinv (the casts drop const, nothing writes through them) */
static void vqp_workspace(DAQPWorkspace *w, const resmpc_vqp *p)
{
    resmpc_daqp_buffers b;
    b.M = (c_float *)p->M; b.dupper = s_du; b.dlower = s_dl; b.scaling = (c_float *)p->scaling; b.Mu = s_Mu;
    b.Rinv = (c_float *)p->Rinv; b.sense = s_sense;
    b.v = s_v; b.u = s_u; b.xold = s_xold; b.lam = s_lam; b.lam_star = s_lam_star; b.D = s_D;
    b.xldl = s_xldl; b.zldl = s_zldl; b.L = s_L; b.WS = s_WS; b.prox_mask = s_prox;
    (void)resmpc_daqp_workspace(w, &b, &s_settings, NU, NU + p->n_g);
}

/* c_r = c0_r - max_i H_r (A + dA_i) x0 for every facet (the clip's reduction) */
static void vqp_rhs(const resmpc_vqp *p, const resmpc_real *x0)
{
    resmpc_real y[RESMPC_NA_MAX][NX];
    int i, r, s, t;
    for (i = 0; i < p->n_a; ++i) {
        const resmpc_real *Mi = p->Av + i * (NX * NX);
        for (s = 0; s < NX; ++s) {
            resmpc_real acc = 0.0;
            for (t = 0; t < NX; ++t) {
                acc += Mi[s * NX + t] * x0[t];
            }
            y[i][s] = acc;
        }
    }
    for (r = 0; r < p->n_rows; ++r) {
        const resmpc_real *row = p->hc + r * (NX + 1);
        resmpc_real mx = -RESMPC_REAL_BIG;
        for (i = 0; i < p->n_a; ++i) {
            resmpc_real acc = 0.0;
            for (s = 0; s < NX; ++s) {
                acc += row[s] * y[i][s];
            }
            if (acc > mx) {
                mx = acc;
            }
        }
        s_c[r] = row[NX] - mx;
    }
}

/* Farkas check of DAQP's infeasibility exit: y = the singular dual direction over the working set (QP units =
   LDP units x scaling; the reduced rows only, the U box enters exactly through its minimum):
   margin = (min over U of (sum_k y_k G_k)'v - sum_k y_k c_k) / (1 + |y'c|) > 0 proves the QP infeasible
   (every v in U satisfying the rows would give (G'y)'v <= y'c). -RESMPC_REAL_BIG: no direction available. */
static resmpc_real vqp_ray_margin(const resmpc_vqp *p)
{
    resmpc_real g[NU], yc = 0.0, bm = 0.0;
    int i, j;
    if (s_work.sing_ind == DAQP_EMPTY_IND) {
        return -RESMPC_REAL_BIG;
    }
    for (j = 0; j < NU; ++j) {
        g[j] = 0.0;
    }
    for (i = 0; i < s_work.n_active; ++i) {
        int id = s_WS[i];
        resmpc_real yi = (s_sense[id] & 2) ? -s_work.lam_star[i] : s_work.lam_star[i];     /* DAQP_IS_LOWER */
        if (id >= NU && id < NU + p->n_g && yi > 0.0) {
            const resmpc_real *gk = p->G + (id - NU) * NU;
            yi *= p->scaling[id];
            for (j = 0; j < NU; ++j) {
                g[j] += yi * gk[j];
            }
            yc += yi * s_c[p->grow[id - NU]];
        }
    }
    for (j = 0; j < NU; ++j) {
        bm += g[j] > 0.0 ? g[j] * resmpc_u_min[j] : g[j] * resmpc_u_max[j];
    }
    return (bm - yc) / (1.0 + vqp_abs(yc));
}

/* The LDP's data at x0: v_ldp = V x0 (s_v), the bounds d = scaling bound + M v_ldp of the U box rows and of the
 * reduced rows (s_du, s_dl), every row inactive, s_u = 0. */
static void vqp_ldp_bounds(const resmpc_vqp *p, const resmpc_real *x0, int nr)
{
    int i, j, k;
    for (i = 0; i < NU; ++i) {                     /* v_ldp = V x0 */
        resmpc_real a = 0.0;
        for (j = 0; j < NX; ++j) {
            a += p->V[i][j] * x0[j];
        }
        s_v[i] = a;
        s_u[i] = 0.0;
    }
    for (k = 0; k < nr; ++k) {                     /* d = scaling bound + M v_ldp */
        const resmpc_real *mk = p->M + k * NU;
        resmpc_real mv = 0.0;
        for (j = 0; j < NU; ++j) {
            mv += mk[j] * s_v[j];
        }
        if (k < NU) {
            s_du[k] = p->scaling[k] * resmpc_u_max[k] + mv;
            s_dl[k] = p->scaling[k] * resmpc_u_min[k] + mv;
        } else {
            s_du[k] = p->scaling[k] * s_c[p->grow[k - NU]] + mv;
            s_dl[k] = -RESMPC_VQP_INF;
        }
        s_sense[k] = 0;
    }
}

/* Acceptance of DAQP's point s_u in QP units: finite, in U and within every reduced row, up to
 * RESMPC_VQP_CHECK_TOL (1 + |bound|). Returns 1 when accepted, else 0. */
static int vqp_accept(const resmpc_vqp *p)
{
    int i, j, k;
    for (i = 0; i < NU; ++i) {
        if (!vqp_finite(s_u[i])) {
            return 0;
        }
    }
    for (i = 0; i < NU; ++i) {
        if (s_u[i] - resmpc_u_max[i] > RESMPC_VQP_CHECK_TOL * (1.0 + vqp_abs(resmpc_u_max[i]))
            || resmpc_u_min[i] - s_u[i] > RESMPC_VQP_CHECK_TOL * (1.0 + vqp_abs(resmpc_u_min[i]))) {
            return 0;
        }
    }
    for (k = 0; k < p->n_g; ++k) {
        const resmpc_real *gk = p->G + k * NU;
        resmpc_real a = 0.0, b = s_c[p->grow[k]];
        for (j = 0; j < NU; ++j) {
            a += gk[j] * s_u[j];
        }
        if (a - b > RESMPC_VQP_CHECK_TOL * (1.0 + vqp_abs(b))) {
            return 0;
        }
    }
    return 1;
}

/* The cost v'Rv + x1'QN x1 + x0'Q x0 at v = s_u, x1 = A x0 + B v (as the clip). */
static resmpc_real vqp_cost(int q, const resmpc_real *x0)
{
    resmpc_real x1[NX], c = 0.0;
    int i, j, s, t;
    for (s = 0; s < NX; ++s) {
        resmpc_real acc = 0.0;
        for (t = 0; t < NX; ++t) {
            acc += resmpc_A[s][t] * x0[t];
        }
        for (i = 0; i < NU; ++i) {
            acc += resmpc_B[s][i] * s_u[i];
        }
        x1[s] = acc;
    }
    for (i = 0; i < NU; ++i) {
        for (j = 0; j < NU; ++j) {
            c += s_u[i] * resmpc_R[i][j] * s_u[j];
        }
    }
    for (t = 0; t < NX; ++t) {
        resmpc_real w1 = 0.0, w0 = 0.0;
        for (s = 0; s < NX; ++s) {
            w1 += x1[s] * resmpc_points[q].QN[s][t];
            w0 += x0[s] * resmpc_Q[s][t];
        }
        c += w1 * x1[t] + w0 * x0[t];
    }
    return c;
}

int resmpc_vqp_solve(int q, const resmpc_real *x0, resmpc_real *v, resmpc_real *cost, int *iterations)
{
    const resmpc_vqp *p;
    DAQPWorkspace *w = &s_work;
    int i, flag, nr;
    resmpc_real c;
    for (i = 0; i < NU; ++i) {
        v[i] = 0.0;
    }
    *cost = 0.0;
    *iterations = 0;
    if (q < 0 || q >= RESMPC_NQ || !resmpc_points[q].certified) {
        return RESMPC_ERR_BAD_Q;
    }
    p = &resmpc_vqp_points[q];
    if (p->n_a < 1 || p->n_a > RESMPC_NA_MAX || p->n_rows < 1 || p->n_rows > RESMPC_VQP_MAX_FACETS
        || p->n_g < 0 || NU + p->n_g > MR || p->hc == 0 || p->Av == 0 || p->M == 0 || p->scaling == 0
        || (p->n_g > 0 && (p->G == 0 || p->grow == 0))) {
        return RESMPC_ERR_SOLVER;
    }
    nr = NU + p->n_g;
    vqp_rhs(p, x0);
    if (p->gzero != 0) {
        for (i = 0; i < p->n_rows; ++i) {
            if (p->gzero[i] != 0 && !(s_c[i] >= 0.0)) {
                return RESMPC_INFEASIBLE;
            }
        }
    }
    vqp_settings(&s_settings);
    vqp_workspace(w, p);
    vqp_ldp_bounds(p, x0, nr);
    flag = daqp_ldp(w);
    *iterations = w->iterations > RESMPC_VQP_MAX_ITER ? RESMPC_VQP_MAX_ITER : w->iterations;
    if (flag == DAQP_EXIT_INFEASIBLE) {           /* only with a verified Farkas vector */
        return vqp_ray_margin(p) > RESMPC_VQP_FARKAS_TOL ? RESMPC_INFEASIBLE : RESMPC_ERR_SOLVER;
    }
    if (flag == DAQP_EXIT_ITERLIMIT) {
        return RESMPC_ERR_ITER;
    }
    if (flag != DAQP_EXIT_OPTIMAL) {
        return RESMPC_ERR_SOLVER;
    }
    ldp2qp_solution(w);                            /* s_u <- v = Rinv (u - v_ldp) */
    if (!vqp_accept(p)) {
        return RESMPC_ERR_SOLVER;
    }
    c = vqp_cost(q, x0);
    if (!vqp_finite(c)) {
        return RESMPC_ERR_SOLVER;
    }
    for (i = 0; i < NU; ++i) {
        v[i] = s_u[i];
    }
    *cost = c;
    return RESMPC_OK;
}
#endif /* !RESMPC_HAVE_CLIP */
