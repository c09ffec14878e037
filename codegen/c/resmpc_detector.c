/* resmpc_detector.c -- fixed source (codegen/c/), compiled against the generated resmpc_config.h. */
/* The residual detector of resmpc_control (docs/FORMULATION.md section 5) on the filter fields of the
 * caller-owned state: per sub-step the Kalman filter on the sub-step model with the commanded input, and the
 * alarm test of its residual (r' S^-1 r > T; with RESMPC_DET_GLR the likelihood-ratio test of glr_substep; with
 * RESMPC_DET_LAG >= 1 the fixed-lag test of lag_substep, whose alarms come RESMPC_DET_LAG sub-steps late).
 * The filter is filterpy's KalmanFilter with H = I (runtime/control/detector.py):
 *   predict  x = As x + Bs u,  P = As P As' + Qf
 *   update   r = y - x,  S = P + Rf,  K = P S^-1,  x = x + K r,
 *            P = (I - K) P (I - K)' + K Rf K'   (Joseph form, as filterpy)
 * S^-1 comes from a Cholesky factorisation (S is symmetric positive definite when the state is valid;
 * otherwise the caller re-initialises the filter and reports RESMPC_DET_NUMERIC). */
#include <tgmath.h>   /* type-generic: sqrt, fabs in resmpc_real (no promotion in the float build) */
#include <stddef.h>
#include "resmpc_data.h"
#include "resmpc_detector.h"

#define NX RESMPC_NX
#define NU RESMPC_NU
#ifndef RESMPC_DET_GLR
#define RESMPC_DET_GLR 0        /* 1: [detector] kind = "glr" (resmpc_config.h emits it then) */
#endif

int resmpc_det_finite(const resmpc_real *v, int k)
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
static int plausible(const resmpc_real *y)
{
    int i;
    for (i = 0; i < NX; ++i) {
        if (!isfinite(y[i]) || fabs(y[i]) > RESMPC_DET_MAX_ABS) {
            return 0;
        }
    }
    return 1;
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
        if (g->ok[e] > 1u || !resmpc_det_finite(g->r[e], NX) || !resmpc_det_finite(g->b[e], NX)
            || !resmpc_det_finite(&g->W[e][0][0], NX * NX) || !resmpc_det_finite(&g->IK[e][0][0], NX * NX)) {
            return 0;
        }
    }
    return 1;
}

int resmpc_det_start(resmpc_controller *c, const resmpc_real *y)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        c->x[i] = (y != NULL && isfinite(y[i])) ? y[i] : 0.0;
        for (j = 0; j < NX; ++j) {
            c->P[i][j] = resmpc_det_P0[i][j];
        }
    }
    lag_clear(&c->lag);
    return RESMPC_OK;
}

/* In-place Cholesky S = L L' (lower triangle of L); 0 when S is not positive definite. */
static int cholesky(resmpc_real S[NX][NX], resmpc_real L[NX][NX])
{
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            L[i][j] = 0.0;
        }
    }
    for (j = 0; j < NX; ++j) {
        resmpc_real d = S[j][j];
        for (k = 0; k < j; ++k) {
            d -= L[j][k] * L[j][k];
        }
        if (!(d > 0.0) || !isfinite(d)) {
            return 0;
        }
        L[j][j] = sqrt(d);
        for (i = j + 1; i < NX; ++i) {
            resmpc_real v = S[i][j];
            for (k = 0; k < j; ++k) {
                v -= L[i][k] * L[j][k];
            }
            L[i][j] = v / L[j][j];
        }
    }
    return 1;
}

/* inv(S) from its Cholesky factor: column by column, L z = e_c, L' w = z. */
static void chol_inverse(resmpc_real L[NX][NX], resmpc_real Si[NX][NX])
{
    int c, i, k;
    for (c = 0; c < NX; ++c) {
        resmpc_real z[NX] = {0};
        for (i = 0; i < NX; ++i) {
            resmpc_real v = (i == c) ? 1.0 : 0.0;
            for (k = 0; k < i; ++k) {
                v -= L[i][k] * z[k];
            }
            z[i] = v / L[i][i];
        }
        for (i = NX - 1; i >= 0; --i) {
            resmpc_real v = z[i];
            for (k = i + 1; k < NX; ++k) {
                v -= L[k][i] * Si[k][c];
            }
            Si[i][c] = v / L[i][i];
        }
    }
}

static int pd_check(const resmpc_real *P)      /* P: NX x NX row-major */
{
    resmpc_real S[NX][NX], L[NX][NX];
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            S[i][j] = (i == j) ? P[(i * NX) + i] : (0.5 * P[(i * NX) + j]) + (0.5 * P[(j * NX) + i]);   /* no overflow */
        }
    }
    return cholesky(S, L);
}

int resmpc_det_valid(const resmpc_controller *c)
{
    int i;
    if (!resmpc_det_finite(c->x, NX) || !resmpc_det_finite(&c->P[0][0], NX * NX) || !lag_valid(&c->lag)) {
        return 0;
    }
    for (i = 0; i < NX; ++i) {
        int j;
        if (!(c->P[i][i] > 0.0)) {
            return 0;
        }
        for (j = 0; j < i; ++j) {           /* symmetric up to rounding */
            resmpc_real d = c->P[i][j] - c->P[j][i];
            if (fabs(d) > (1e-9 * sqrt(c->P[i][i] * c->P[j][j])) + RESMPC_REAL_TINY) {
                return 0;
            }
        }
    }
    return pd_check(&c->P[0][0]);           /* positive definite (Cholesky succeeds) */
}

/* After an update: P := (P + P')/2 (rounding), then 1 when x is finite and P positive definite;
 * 0 (overflow, or definiteness lost to rounding on an ill-conditioned P): the caller re-initialises. */
static int settle(resmpc_controller *c)
{
    int i, j;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < i; ++j) {
            resmpc_real v = (0.5 * c->P[i][j]) + (0.5 * c->P[j][i]);
            c->P[i][j] = v;
            c->P[j][i] = v;
        }
    }
    return resmpc_det_finite(c->x, NX) && resmpc_det_finite(&c->P[0][0], NX * NX) && pd_check(&c->P[0][0]);
}

#if RESMPC_DET_GLR
/* [detector] kind = "glr" (runtime/control/detector.py): b = Bs u_prev (the input a DoS removes), w = S^-1 b,
 * statistic z = -w'r / sqrt(b'w) (0 when b'w is not positive), alarm z > T; on an alarm the prediction
 * and the residual move to the blocked hypothesis (xp -= b, r += b) before the update.
 * Returns 0, or 1 on an overflow (the caller reports RESMPC_DET_NUMERIC). */
static int glr_substep(const resmpc_controller *c, resmpc_real Si[NX][NX], resmpc_real *xp, resmpc_real *r, resmpc_real *stat,
                       unsigned char *alarm)
{
    resmpc_real b[NX], d = 0.0, wr = 0.0;
    int i, k;
    for (i = 0; i < NX; ++i) {
        resmpc_real v = 0.0;
        for (k = 0; k < NU; ++k) {
            v += resmpc_det_Bs[i][k] * c->u_prev[k];
        }
        b[i] = v;
    }
    for (i = 0; i < NX; ++i) {
        resmpc_real v = 0.0;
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
    if (*alarm != 0) {
        for (i = 0; i < NX; ++i) {
            xp[i] -= b[i];
            r[i] += b[i];
        }
    }
    return 0;
}
#endif

#if RESMPC_DET_LAG > 0
/* kind "lag": append this sub-step to the pending slots (residual r, S^-1, I - K, b = Bs u_prev; ok = 0: its
 * measurement was not used, W = 0 and I - K = I). */
static void lag_push(resmpc_controller *c, const resmpc_real *r, resmpc_real Si[NX][NX], resmpc_real IK[NX][NX], int ok)
{
    resmpc_det_lag_state *g = &c->lag;
    int e = g->n_pending, i, j, k;
    for (i = 0; i < NX; ++i) {
        resmpc_real v = 0.0;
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
}

/* kind "lag": drop the oldest (decided) pending sub-step, the others move up one slot. */
static void lag_drop_oldest(resmpc_det_lag_state *g)
{
    int e, i, j;
    for (e = 1; e < g->n_pending; ++e) {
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
}

/* [detector] kind = "lag" (NOT IN THE PAPER; runtime/control/detector.py _lag_step), after this sub-step's update (or
 * prediction only, ok = 0): store it (lag_push), and once RESMPC_DET_LAG + 1 are pending decide the oldest:
 * signature mu_0 = -b_0, mu_{e+1} = As (I - K_e) mu_e; statistic N - D/2 with N = sum mu_e' W_e r_e,
 * D = sum mu_e' W_e mu_e (0 when not finite or ok_0 = 0); alarm when > T; on an alarm the stored residuals move
 * to the blocked hypothesis (r_e -= mu_e) and so does the estimate (x += (I - K) mu of the newest). Returns 1
 * when a decision was made (*stat, *alarm hold it), else 0. */
static int lag_substep(resmpc_controller *c, const resmpc_real *r, resmpc_real Si[NX][NX], resmpc_real IK[NX][NX], int ok,
                       resmpc_real *stat, unsigned char *alarm)
{
    resmpc_det_lag_state *g = &c->lag;
    resmpc_real mu[NX], post[NX], mus[RESMPC_DET_LAG + 1][NX], N = 0.0, D = 0.0;
    int e, i, k;
    lag_push(c, r, Si, IK, ok);
    if (g->n_pending <= RESMPC_DET_LAG) {
        return 0;
    }
    for (i = 0; i < NX; ++i) {
        mu[i] = -g->b[0][i];
        post[i] = 0.0;
    }
    for (e = 0; e < g->n_pending; ++e) {
        for (i = 0; i < NX; ++i) {
            resmpc_real w = 0.0, p = 0.0;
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
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += resmpc_det_As[i][k] * post[k];
            }
            mu[i] = v;
        }
    }
    *stat = (g->ok[0] && isfinite(N) && isfinite(D)) ? N - (0.5 * D) : 0.0;   /* 0: its measurement was not used */
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
    if (*alarm != 0) {
        for (e = 0; e < g->n_pending; ++e) {
            for (i = 0; i < NX; ++i) {
                g->r[e][i] -= mus[e][i];
            }
        }
        for (i = 0; i < NX; ++i) {
            c->x[i] += post[i];
        }
    }
    lag_drop_oldest(g);
    return 1;
}
#endif

/* Prediction of the filter: xp = As x + Bs u_prev, Pp = As P As' + Qf (T1 = As P first). */
static void predict(const resmpc_controller *c, resmpc_real *xp, resmpc_real Pp[NX][NX])
{
    resmpc_real T1[NX][NX];
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        resmpc_real v = 0.0;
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
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += resmpc_det_As[i][k] * c->P[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* Pp = T1 As' + Qf */
        for (j = 0; j < NX; ++j) {
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * resmpc_det_As[j][k];
            }
            Pp[i][j] = v + resmpc_det_Qf[i][j];
        }
    }
}

/* Residual and gain at a usable y: r = y - xp, S = Pp + Rf, Si = S^-1 (Cholesky), K = Pp Si.
 * Returns 1, or 0 when S is not positive definite. */
static int gain(const resmpc_real *y, const resmpc_real *xp, resmpc_real Pp[NX][NX], resmpc_real *r, resmpc_real Si[NX][NX],
                resmpc_real K[NX][NX])
{
    resmpc_real S[NX][NX], L[NX][NX];
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        r[i] = y[i] - xp[i];
        for (j = 0; j < NX; ++j) {
            S[i][j] = Pp[i][j] + resmpc_det_Rf[i][j];
        }
    }
    if (!cholesky(S, L)) {
        return 0;
    }
    chol_inverse(L, Si);
    for (i = 0; i < NX; ++i) {                 /* K = Pp Si */
        for (j = 0; j < NX; ++j) {
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += Pp[i][k] * Si[k][j];
            }
            K[i][j] = v;
        }
    }
    return 1;
}

#if !RESMPC_DET_GLR && !(RESMPC_DET_LAG > 0)
/* The chi-square test (the paper's): statistic r' Si r, alarm when > T. Returns 0, or 1 on an overflow. */
static int chi2_test(resmpc_real Si[NX][NX], const resmpc_real *r, resmpc_real *stat, unsigned char *alarm)
{
    int i, k;
    for (i = 0; i < NX; ++i) {
        resmpc_real v = 0.0;
        for (k = 0; k < NX; ++k) {
            v += Si[i][k] * r[k];
        }
        *stat += r[i] * v;
    }
    if (!isfinite(*stat)) {
        return 1;
    }
    *alarm = (*stat > resmpc_det_threshold) ? 1 : 0;
    return 0;
}
#endif

/* The update: x = xp + K r, res = r, IK = I - K, and the Joseph form P = IK Pp IK' + (K Rf) K'. */
static void update(resmpc_controller *c, const resmpc_real *xp, resmpc_real Pp[NX][NX], resmpc_real K[NX][NX], const resmpc_real *r,
                   resmpc_real *res, resmpc_real IK[NX][NX])
{
    resmpc_real T1[NX][NX], KR[NX][NX];
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        resmpc_real v = xp[i];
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
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += IK[i][k] * Pp[k][j];
            }
            T1[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* KR = K Rf */
        for (j = 0; j < NX; ++j) {
            resmpc_real v = 0.0;
            for (k = 0; k < NX; ++k) {
                v += K[i][k] * resmpc_det_Rf[k][j];
            }
            KR[i][j] = v;
        }
    }
    for (i = 0; i < NX; ++i) {                 /* P = T1 IK' + KR K' */
        for (j = 0; j < NX; ++j) {
            resmpc_real v = 0.0, w = 0.0;
            for (k = 0; k < NX; ++k) {
                v += T1[i][k] * IK[j][k];
                w += KR[i][k] * K[j][k];
            }
            c->P[i][j] = v + w;
        }
    }
}

int resmpc_det_substep(resmpc_controller *c, const resmpc_real *y, resmpc_real *stat, unsigned char *alarm, resmpc_real *res,
                       int *decided)
{
    resmpc_real xp[NX], Pp[NX][NX], Si[NX][NX], K[NX][NX], IK[NX][NX], r[NX];
    int i, j;
    *stat = 0.0;
    *alarm = 0;
    *decided = RESMPC_DET_LAG > 0 ? 0 : 1;
    predict(c, xp, Pp);
    for (i = 0; i < NX; ++i) {
        res[i] = 0.0;
    }
    if (!plausible(y)) {                       /* predict only */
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
    if (!gain(y, xp, Pp, r, Si, K)) {
        return RESMPC_DET_NUMERIC;
    }
#if RESMPC_DET_GLR
    if (glr_substep(c, Si, xp, r, stat, alarm) != 0) {
        return RESMPC_DET_NUMERIC;
    }
#elif RESMPC_DET_LAG > 0
    /* decided after the update (lag_substep below) */
#else
    if (chi2_test(Si, r, stat, alarm) != 0) {
        return RESMPC_DET_NUMERIC;
    }
#endif
    update(c, xp, Pp, K, r, res, IK);
#if RESMPC_DET_LAG > 0
    *decided = lag_substep(c, r, Si, IK, 1, stat, alarm);
#endif
    return settle(c) ? 0 : RESMPC_DET_NUMERIC;
}
