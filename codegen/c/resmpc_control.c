/* resmpc_control.c -- fixed source (codegen/c/), compiled against the generated resmpc_config.h. */
/* resmpc_control: the whole online step of Algorithm 2 (docs/FORMULATION.md section 5) on caller-owned state.
 *
 * Per call: validate the state (re-initialise at y when invalid); on the first call start the
 * Kalman filter at y (omega_hat = 0); later calls run the filter over the period's sub-step
 * measurements with the input commanded at the previous step and push one alarm per sub-step
 * (r' S^-1 r > T; with RESMPC_DET_GLR the likelihood-ratio test of glr_substep; with RESMPC_DET_LAG >= 1 the
 * fixed-lag test of lag_substep, whose alarms come RESMPC_DET_LAG sub-steps late) into a moving window; omega = mean(alarms) + margin; q = resmpc_select(omega, ||y||);
 * resmpc_step_ws(q, y) with the DF cut pools of the state (warm start). The filter is filterpy's KalmanFilter with H = I (runtime/control/detector.py):
 *   predict  x = As x + Bs u,  P = As P As' + Qf
 *   update   r = y - x,  S = P + Rf,  K = P S^-1,  x = x + K r,
 *            P = (I - K) P (I - K)' + K Rf K'   (Joseph form, as filterpy)
 * S^-1 comes from a Cholesky factorisation (S is symmetric positive definite when the state is valid;
 * otherwise the filter is re-initialised and RESMPC_DET_NUMERIC reported). */
#include <math.h>
#include "resmpc_data.h"

#define NX RESMPC_NX
#define NU RESMPC_NU
#ifndef RESMPC_DET_GLR
#define RESMPC_DET_GLR 0        /* 1: [detector] kind = "glr" (resmpc_config.h emits it then) */
#endif

static int finite_vec(const double *v, int k)
{
    int i;
    for (i = 0; i < k; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* A usable sub-step measurement: finite and not absurdly large (|y_i| <= RESMPC_DET_MAX_ABS, far outside
 * any state box: such a value is a sensor fault, and feeding it would overflow the filter). */
#define RESMPC_DET_MAX_ABS 1e12
static int plausible(const double *y)
{
    int i;
    for (i = 0; i < NX; ++i) {
        if (!isfinite(y[i]) || fabs(y[i]) > RESMPC_DET_MAX_ABS) {
            return 0;
        }
    }
    return 1;
}

static double zero_in_U(int a)                 /* the input 0 clipped into U */
{
    return resmpc_u_min[a] > 0.0 ? resmpc_u_min[a] : (resmpc_u_max[a] < 0.0 ? resmpc_u_max[a] : 0.0);
}

/* kind "lag": no pending sub-step, every slot zero (I - K = I). */
static void lag_clear(resmpc_det_lag_state *g)
{
    int e, i, j;
    g->n_pending = 0;
    for (e = 0; e <= RESMPC_DET_LAG; ++e) {
        g->ok[e] = 0;
        for (i = 0; i < NX; ++i) {
            g->r[e][i] = 0.0;
            g->b[e][i] = 0.0;
            for (j = 0; j < NX; ++j) {
                g->W[e][i][j] = 0.0;
                g->IK[e][i][j] = (i == j) ? 1.0 : 0.0;
            }
        }
    }
}

/* 1 when the pending slots are in their domain: count in 0..RESMPC_DET_LAG, ok bytes 0/1, finite numbers. */
static int lag_valid(const resmpc_det_lag_state *g)
{
    int e;
    if (g->n_pending < 0 || g->n_pending > RESMPC_DET_LAG) {
        return 0;
    }
    for (e = 0; e < g->n_pending; ++e) {
        if (g->ok[e] > 1 || !finite_vec(g->r[e], NX) || !finite_vec(g->b[e], NX)
            || !finite_vec(&g->W[e][0][0], NX * NX) || !finite_vec(&g->IK[e][0][0], NX * NX)) {
            return 0;
        }
    }
    return 1;
}

/* Reset the filter: x = y (non-finite entries as 0; y NULL: x = 0), P = P0, no alarms, previous input
 * 0 clipped into U; started = 1 when y is given (the filter runs from it), else 0 (init). */
static void start_filter(resmpc_controller *c, const double *y)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        c->x[i] = (y != 0 && isfinite(y[i])) ? y[i] : 0.0;
        for (j = 0; j < NX; ++j) {
            c->P[i][j] = resmpc_det_P0[i][j];
        }
    }
    for (i = 0; i < NU; ++i) {
        c->u_prev[i] = zero_in_U(i);
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        c->alarm[i] = 0;
    }
    c->n_flags = 0;
    c->head = 0;
    lag_clear(&c->lag);
    c->started = y != 0 ? 1 : 0;
    (void)resmpc_warm_reset(&c->warm);
    c->magic = RESMPC_CONTROLLER_MAGIC;
}

static int cholesky(double S[NX][NX], double L[NX][NX]);

static void default_budget(resmpc_controller *c)   /* at init and after a reset */
{
    c->budget.rounds = RESMPC_BUDGET_ROUNDS;
    c->budget.work = RESMPC_BUDGET_WORK;
}

static int pd_check(const double *P)      /* P: NX x NX row-major */
{
    double S[NX][NX], L[NX][NX];
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            S[i][j] = (i == j) ? P[i * NX + i] : 0.5 * P[i * NX + j] + 0.5 * P[j * NX + i];   /* no overflow */
        }
    }
    return cholesky(S, L);
}

/* 1 when every field is in its domain (a corrupted or uninitialised struct gives 0):
 * magic, counters, alarm bytes, finite x, P symmetric positive definite, u_prev in U, budget >= 0. */
static int state_valid(const resmpc_controller *c)
{
    int i;
    if (c->magic != RESMPC_CONTROLLER_MAGIC || (c->started != 0 && c->started != 1)
        || c->n_flags < 0 || c->n_flags > RESMPC_DET_WINDOW || c->head < 0 || c->head >= RESMPC_DET_WINDOW
        || c->budget.rounds < 0 || c->budget.work < 0) {
        return 0;
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        if (c->alarm[i] > 1) {
            return 0;
        }
    }
    if (!finite_vec(c->x, NX) || !finite_vec(&c->P[0][0], NX * NX) || !finite_vec(c->u_prev, NU)
        || !lag_valid(&c->lag)) {
        return 0;
    }
    for (i = 0; i < NX; ++i) {
        int j;
        if (!(c->P[i][i] > 0.0)) {
            return 0;
        }
        for (j = 0; j < i; ++j) {           /* symmetric up to rounding */
            double d = c->P[i][j] - c->P[j][i];
            if (fabs(d) > 1e-9 * sqrt(c->P[i][i] * c->P[j][j]) + 1e-300) {
                return 0;
            }
        }
    }
    if (!pd_check(&c->P[0][0])) {           /* positive definite (Cholesky succeeds) */
        return 0;
    }
    for (i = 0; i < NU; ++i) {
        if (c->u_prev[i] < resmpc_u_min[i] || c->u_prev[i] > resmpc_u_max[i]) {
            return 0;
        }
    }
    return 1;
}

/* In-place Cholesky S = L L' (lower triangle of L); 0 when S is not positive definite. */
static int cholesky(double S[NX][NX], double L[NX][NX])
{
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            L[i][j] = 0.0;
        }
    }
    for (j = 0; j < NX; ++j) {
        double d = S[j][j];
        for (k = 0; k < j; ++k) {
            d -= L[j][k] * L[j][k];
        }
        if (!(d > 0.0) || !isfinite(d)) {
            return 0;
        }
        L[j][j] = sqrt(d);
        for (i = j + 1; i < NX; ++i) {
            double v = S[i][j];
            for (k = 0; k < j; ++k) {
                v -= L[i][k] * L[j][k];
            }
            L[i][j] = v / L[j][j];
        }
    }
    return 1;
}

/* inv(S) from its Cholesky factor: column by column, L z = e_c, L' w = z. */
static void chol_inverse(double L[NX][NX], double Si[NX][NX])
{
    int c, i, k;
    for (c = 0; c < NX; ++c) {
        double z[NX] = {0.0};
        for (i = 0; i < NX; ++i) {
            double v = (i == c) ? 1.0 : 0.0;
            for (k = 0; k < i; ++k) {
                v -= L[i][k] * z[k];
            }
            z[i] = v / L[i][i];
        }
        for (i = NX - 1; i >= 0; --i) {
            double v = z[i];
            for (k = i + 1; k < NX; ++k) {
                v -= L[k][i] * Si[k][c];
            }
            Si[i][c] = v / L[i][i];
        }
    }
}

/* After an update: P := (P + P')/2 (rounding), then 1 when x is finite and P positive definite;
 * 0 (overflow, or definiteness lost to rounding on an ill-conditioned P): the caller re-initialises. */
static int settle(resmpc_controller *c)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < i; ++j) {
            double v = 0.5 * c->P[i][j] + 0.5 * c->P[j][i];
            c->P[i][j] = v;
            c->P[j][i] = v;
        }
    }
    return finite_vec(c->x, NX) && finite_vec(&c->P[0][0], NX * NX) && pd_check(&c->P[0][0]);
}

#if RESMPC_DET_GLR
/* [detector] kind = "glr" (runtime/control/detector.py): b = Bs u_prev (the input a DoS removes), w = S^-1 b,
 * statistic z = -w'r / sqrt(b'w) (0 when b'w is not positive), alarm z > T; on an alarm the prediction
 * and the residual move to the blocked hypothesis (xp -= b, r += b) before the update.
 * Returns 0, or 1 on an overflow (the caller reports RESMPC_DET_NUMERIC). */
static int glr_substep(const resmpc_controller *c, double Si[NX][NX], double *xp, double *r, double *stat,
                       unsigned char *alarm)
{
    double b[NX], d = 0.0, wr = 0.0;
    int i, k;
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NU; ++k) {
            v += resmpc_det_Bs[i][k] * c->u_prev[k];
        }
        b[i] = v;
    }
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += Si[i][k] * b[k];
        }
        d += b[i] * v;                         /* (S^-1 b)_i = v */
        wr += v * r[i];
    }
    *stat = (d > 0.0 && isfinite(d)) ? -wr / sqrt(d) : 0.0;
    if (!isfinite(*stat)) {
        return 1;
    }
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
    if (*alarm) {
        for (i = 0; i < NX; ++i) {
            xp[i] -= b[i];
            r[i] += b[i];
        }
    }
    return 0;
}
#endif

#if RESMPC_DET_LAG > 0
/* [detector] kind = "lag" (NOT IN THE PAPER; runtime/control/detector.py _lag_step), after this sub-step's update (or
 * prediction only, ok = 0): store it (residual r, S^-1, I - K, b = Bs u_prev), and once RESMPC_DET_LAG + 1 are
 * pending decide the oldest: signature mu_0 = -b_0, mu_{e+1} = As (I - K_e) mu_e; statistic N - D/2 with
 * N = sum mu_e' W_e r_e, D = sum mu_e' W_e mu_e (0 when not finite or ok_0 = 0); alarm when > T; on an alarm the
 * stored residuals move to the blocked hypothesis (r_e -= mu_e) and so does the estimate (x += (I - K) mu of
 * the newest). Returns 1 when a decision was made (*stat, *alarm hold it), else 0. */
static int lag_substep(resmpc_controller *c, const double *r, double Si[NX][NX], double IK[NX][NX], int ok,
                       double *stat, unsigned char *alarm)
{
    resmpc_det_lag_state *g = &c->lag;
    double mu[NX], post[NX], mus[RESMPC_DET_LAG + 1][NX], N = 0.0, D = 0.0;
    int e = g->n_pending, i, j, k;
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NU; ++k) {
            v += resmpc_det_Bs[i][k] * c->u_prev[k];
        }
        g->b[e][i] = v;
        g->r[e][i] = ok ? r[i] : 0.0;
        for (j = 0; j < NX; ++j) {
            g->W[e][i][j] = ok ? Si[i][j] : 0.0;
            g->IK[e][i][j] = ok ? IK[i][j] : (i == j ? 1.0 : 0.0);
        }
    }
    g->ok[e] = ok ? 1 : 0;
    g->n_pending = e + 1;
    if (g->n_pending <= RESMPC_DET_LAG) {
        return 0;
    }
    for (i = 0; i < NX; ++i) {
        mu[i] = -g->b[0][i];
        post[i] = 0.0;
    }
    for (e = 0; e < g->n_pending; ++e) {
        for (i = 0; i < NX; ++i) {
            double w = 0.0, p = 0.0;
            for (k = 0; k < NX; ++k) {
                w += g->W[e][i][k] * mu[k];
                p += g->IK[e][i][k] * mu[k];
            }
            N += w * g->r[e][i];
            D += w * mu[i];
            post[i] = p;
            mus[e][i] = mu[i];
        }
        for (i = 0; i < NX; ++i) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += resmpc_det_As[i][k] * post[k];
            }
            mu[i] = v;
        }
    }
    *stat = (g->ok[0] && isfinite(N) && isfinite(D)) ? N - 0.5 * D : 0.0;   /* 0: its measurement was not used */
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
    if (*alarm) {
        for (e = 0; e < g->n_pending; ++e) {
            for (i = 0; i < NX; ++i) {
                g->r[e][i] -= mus[e][i];
            }
        }
        for (i = 0; i < NX; ++i) {
            c->x[i] += post[i];
        }
    }
    for (e = 1; e < g->n_pending; ++e) {       /* drop the decided sub-step */
        g->ok[e - 1] = g->ok[e];
        for (i = 0; i < NX; ++i) {
            g->r[e - 1][i] = g->r[e][i];
            g->b[e - 1][i] = g->b[e][i];
            for (j = 0; j < NX; ++j) {
                g->W[e - 1][i][j] = g->W[e][i][j];
                g->IK[e - 1][i][j] = g->IK[e][i][j];
            }
        }
    }
    g->n_pending -= 1;
    return 1;
}
#endif

/* One sub-step. Returns 0, RESMPC_DET_NONFINITE (y not finite: predict only, no alarm) or
 * RESMPC_DET_NUMERIC (S or the updated P not positive definite, or an overflow; the caller resets). */
static int filter_substep(resmpc_controller *c, const double *y, double *stat, unsigned char *alarm,
                          double *res, int *decided)
{
    double xp[NX], Pp[NX][NX], T1[NX][NX], S[NX][NX], L[NX][NX], Si[NX][NX], K[NX][NX], IK[NX][NX];
    double r[NX];
    int i, j, k;
    *stat = 0.0;
    *alarm = 0;
    *decided = RESMPC_DET_LAG > 0 ? 0 : 1;
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += resmpc_det_As[i][k] * c->x[k];
        }
        for (k = 0; k < NU; ++k) {
            v += resmpc_det_Bs[i][k] * c->u_prev[k];
        }
        xp[i] = v;
    }
    for (i = 0; i < NX; ++i) {                 /* T1 = As P */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += resmpc_det_As[i][k] * c->P[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* Pp = T1 As' + Qf */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * resmpc_det_As[j][k];
            }
            Pp[i][j] = v + resmpc_det_Qf[i][j];
        }
    }
    for (i = 0; i < NX; ++i) {
        res[i] = 0.0;
    }
    if (!plausible(y)) {
        for (i = 0; i < NX; ++i) {
            c->x[i] = xp[i];
            for (j = 0; j < NX; ++j) {
                c->P[i][j] = Pp[i][j];
            }
        }
#if RESMPC_DET_LAG > 0
        *decided = lag_substep(c, res, Pp, Pp, 0, stat, alarm);   /* the matrices are unused when ok = 0 */
#endif
        return settle(c) ? RESMPC_DET_NONFINITE : RESMPC_DET_NUMERIC;
    }
    for (i = 0; i < NX; ++i) {
        r[i] = y[i] - xp[i];
        for (j = 0; j < NX; ++j) {
            S[i][j] = Pp[i][j] + resmpc_det_Rf[i][j];
        }
    }
    if (!cholesky(S, L)) {
        return RESMPC_DET_NUMERIC;
    }
    chol_inverse(L, Si);
    for (i = 0; i < NX; ++i) {                 /* K = Pp Si, statistic r' Si r */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += Pp[i][k] * Si[k][j];
            }
            K[i][j] = v;
        }
    }
#if RESMPC_DET_GLR
    if (glr_substep(c, Si, xp, r, stat, alarm) != 0) {
        return RESMPC_DET_NUMERIC;
    }
#elif RESMPC_DET_LAG > 0
    /* decided after the update (lag_substep below) */
#else
    for (i = 0; i < NX; ++i) {
        double v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += Si[i][k] * r[k];
        }
        *stat += r[i] * v;
    }
    if (!isfinite(*stat)) {
        return RESMPC_DET_NUMERIC;
    }
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
#endif
    for (i = 0; i < NX; ++i) {
        double v = xp[i];
        for (k = 0; k < NX; ++k) {
            v += K[i][k] * r[k];
        }
        c->x[i] = v;
        res[i] = r[i];
        for (j = 0; j < NX; ++j) {
            IK[i][j] = (i == j ? 1.0 : 0.0) - K[i][j];
        }
    }
    for (i = 0; i < NX; ++i) {                 /* T1 = IK Pp */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += IK[i][k] * Pp[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* S := K Rf (reuse) */
        for (j = 0; j < NX; ++j) {
            double v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += K[i][k] * resmpc_det_Rf[k][j];
            }
            S[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* P = T1 IK' + (K Rf) K' */
        for (j = 0; j < NX; ++j) {
            double v = 0.0, w = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * IK[j][k];
                w += S[i][k] * K[j][k];
            }
            c->P[i][j] = v + w;
        }
    }
#if RESMPC_DET_LAG > 0
    *decided = lag_substep(c, r, Si, IK, 1, stat, alarm);
#endif
    return settle(c) ? 0 : RESMPC_DET_NUMERIC;
}

static void push_alarm(resmpc_controller *c, unsigned char a)
{
    c->alarm[c->head] = a;
    c->head = (c->head + 1) % RESMPC_DET_WINDOW;
    if (c->n_flags < RESMPC_DET_WINDOW) {
        ++c->n_flags;
    }
}

static double omega_hat(const resmpc_controller *c)
{
    int i, s = 0;
    if (c->n_flags == 0) {
        return 0.0;
    }
    for (i = 0; i < c->n_flags; ++i) {       /* the n_flags most recent entries */
        int j = (c->head - 1 - i + 2 * RESMPC_DET_WINDOW) % RESMPC_DET_WINDOW;
        s += c->alarm[j];
    }
    return (double)s / (double)c->n_flags;
}

int resmpc_select(double omega, double ynorm, int *q, int *flags)
{
    int iy = RESMPC_N_Y - 1, io, f = 0, found = -1, last = -1, k;
    if (q == 0 || flags == 0) {
        return RESMPC_ERR_NULL;
    }
    if (isnan(omega)) {
        omega = INFINITY;                        /* unknown intensity: the most robust point */
    }
    for (k = 0; k < RESMPC_N_Y; ++k) {
        if (resmpc_ynorm_levels[k] >= ynorm) {
            iy = k;
            break;
        }
    }
    if (k == RESMPC_N_Y) {
        f |= RESMPC_SEL_YNORM_ABOVE;
    }
    for (io = 0; io < RESMPC_N_OMEGA; ++io) {
        const resmpc_point *p = &resmpc_points[io * RESMPC_N_Y + iy];
        if (!p->certified) {
            continue;
        }
        last = io * RESMPC_N_Y + iy;
        if (found < 0 && p->omega >= omega) {
            found = last;
        }
    }
    if (last < 0) {                            /* no certified point at this level */
        int best = -1;
        for (k = 0; k < RESMPC_NQ; ++k) {
            const resmpc_point *p = &resmpc_points[k];
            if (p->certified && (best < 0 || p->i_y > resmpc_points[best].i_y
                                 || (p->i_y == resmpc_points[best].i_y && p->omega > resmpc_points[best].omega))) {
                best = k;
            }
        }
        *q = best;
        *flags = f | RESMPC_SEL_NO_POINT;
        return RESMPC_FALLBACK;
    }
    if (found < 0) {
        found = last;
        f |= RESMPC_SEL_OMEGA_ABOVE;
    }
    *q = found;
    *flags = f;
    return RESMPC_OK;
}

int resmpc_controller_init(resmpc_controller *ctrl)
{
    if (ctrl == 0) {
        return RESMPC_ERR_NULL;
    }
    start_filter(ctrl, 0);
    default_budget(ctrl);
    return RESMPC_OK;
}

static void clear_result(resmpc_control_result *out)
{
    int i, k;
    for (i = 0; i < NU; ++i) {
        out->u[i] = zero_in_U(i);
        out->step.u[i] = out->u[i];
    }
    out->status = RESMPC_OK;
    out->n_t = 0;
    out->q = -1;
    out->flags = 0;
    out->cost = 0.0;
    out->omega_hat = 0.0;
    out->omega = 0.0;
    out->ynorm = 0.0;
    out->n_sub = 0;
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {
        out->statistic[k] = 0.0;
        out->alarm[k] = 0;
        for (i = 0; i < NX; ++i) {
            out->residual[k][i] = 0.0;
        }
    }
    out->step.n_t = 0;
    out->step.status = RESMPC_OK;
    out->step.q = -1;
    out->step.cost = 0.0;
    for (k = 0; k < RESMPC_N; ++k) {
        out->step.status_h[k] = RESMPC_OK;
        out->step.cost_h[k] = 0.0;
    }
}

int resmpc_control(resmpc_controller *ctrl, const double *y, const double *y_sub, int n_sub,
                   resmpc_control_result *out)
{
    int reset = 0, st, i, sel_flags = 0, q = -1;
    if (out == 0) {
        return RESMPC_ERR_NULL;
    }
    clear_result(out);
    if (ctrl == 0 || y == 0) {
        out->status = RESMPC_ERR_NULL;
        return RESMPC_ERR_NULL;
    }
    if (n_sub < 0 || n_sub > RESMPC_SUBSTEPS || (n_sub > 0 && y_sub == 0)) {
        out->status = RESMPC_ERR_ARG;            /* state untouched; u = 0 clipped into U */
        return RESMPC_ERR_ARG;
    }
    if (!state_valid(ctrl)) {
        reset = 1;
        out->flags |= RESMPC_DET_RESET;
        ctrl->started = 0;
        default_budget(ctrl);
    }
    if (!ctrl->started) {
        start_filter(ctrl, y);
        out->flags |= RESMPC_DET_FIRST;
    } else {
        int k;
        if (n_sub == 0) {
            out->flags |= RESMPC_DET_NO_DATA;
        } else if (n_sub >= 2) {
            int same = 1;
            for (k = 1; k < n_sub && same; ++k) {
                for (i = 0; i < NX; ++i) {
                    same = same && (y_sub[k * NX + i] == y_sub[i]);
                }
            }
            if (same) {
                out->flags |= RESMPC_DET_FROZEN;
            }
        }
        for (k = 0; k < n_sub; ++k) {
            int decided = 1;
            int f = filter_substep(ctrl, &y_sub[k * NX], &out->statistic[k], &out->alarm[k], out->residual[k],
                                   &decided);
            if (f == RESMPC_DET_NUMERIC) {
                out->flags |= RESMPC_DET_NUMERIC;
                out->statistic[k] = 0.0;
                out->alarm[k] = 0;
                for (i = 0; i < NX; ++i) {
                    out->residual[k][i] = 0.0;       /* not processed: as the other unused rows */
                }
                start_filter(ctrl, y);
                break;
            }
            out->flags |= f;
            if (decided) {                       /* kind "lag": none in the first RESMPC_DET_LAG sub-steps */
                push_alarm(ctrl, out->alarm[k]);
            }
            out->n_sub = k + 1;
        }
    }
    out->omega_hat = omega_hat(ctrl);
    out->omega = out->omega_hat + resmpc_det_margin;
    if (finite_vec(y, NX)) {
        double ss = 0.0;
        for (i = 0; i < NX; ++i) {
            ss += y[i] * y[i];
        }
        out->ynorm = sqrt(ss);
    } else {
        out->ynorm = INFINITY;
    }
    st = resmpc_select(out->omega, out->ynorm, &q, &sel_flags);
    out->flags |= sel_flags;
    out->q = q;
    if (st == RESMPC_FALLBACK) {                 /* no certified point at this ||y|| level */
        (void)resmpc_fallback_input(q, y, out->u);
        out->step.q = q;
        out->step.status = RESMPC_FALLBACK;
        for (i = 0; i < NU; ++i) {
            out->step.u[i] = out->u[i];
        }
    } else {
        int k;
        st = resmpc_step_budget(&ctrl->warm, RESMPC_FEEDBACK_DEFAULT, q, y, &ctrl->budget, &out->step);
        for (k = 0; k < RESMPC_N; ++k) {
            if (out->step.status_h[k] == RESMPC_BUDGET) {
                out->flags |= RESMPC_SEL_BUDGET;
            }
        }
        for (i = 0; i < NU; ++i) {
            out->u[i] = out->step.u[i];
        }
        out->n_t = out->step.n_t;
        out->cost = out->step.cost;
    }
    for (i = 0; i < NU; ++i) {
        ctrl->u_prev[i] = out->u[i];
    }
    out->status = reset ? RESMPC_ERR_STATE : st;
    return out->status;
}
