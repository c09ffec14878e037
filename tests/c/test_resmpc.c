/* C unit tests of the generated controller (run by ctest as resmpc_ctest).
 * Generic over the generated data: uses only resmpc.h / resmpc_data.h. */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include "resmpc.h"
#include "resmpc_data.h"
#include "check.h"



static double sat(double v, int a)
{
    return v < resmpc_u_min[a] ? resmpc_u_min[a] : (v > resmpc_u_max[a] ? resmpc_u_max[a] : v);
}

static int u_in_U(const double *u)
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        if (!isfinite(u[a]) || u[a] < resmpc_u_min[a] || u[a] > resmpc_u_max[a]) {
            return 0;
        }
    }
    return 1;
}

static int u_is_zero_input(const double *u)     /* 0 clipped into U */
{
    int a;
    for (a = 0; a < RESMPC_NU; ++a) {
        if (u[a] != sat(0.0, a)) {
            return 0;
        }
    }
    return 1;
}

static int u_is_fallback(int q, const double *x, const double *u)   /* K_q x saturated to U */
{
    int a, s;
    for (a = 0; a < RESMPC_NU; ++a) {
        double acc = 0.0;
        for (s = 0; s < RESMPC_NX; ++s) {
            acc += resmpc_points[q].K[a][s] * x[s];
        }
        if (!isfinite(acc)) {
            acc = 0.0;
        }
        if (fabs(u[a] - sat(acc, a)) > 1e-12 * (1.0 + fabs(acc))) {
            return 0;
        }
    }
    return 1;
}

static unsigned long lcg_state = 12345UL;
static double urand(void)     /* deterministic uniform in [0, 1) */
{
    lcg_state = (lcg_state * 1103515245UL + 12345UL) & 0x7fffffffUL;
    return (double)lcg_state / 2147483648.0;
}

static void random_x(double *x)
{
    int s;
    for (s = 0; s < RESMPC_NX; ++s) {
        x[s] = resmpc_x_min[s] + (resmpc_x_max[s] - resmpc_x_min[s]) * urand();
    }
}

static int first_certified(void)
{
    int q;
    for (q = 0; q < RESMPC_NQ; ++q) {
        if (resmpc_points[q].certified) {
            return q;
        }
    }
    return -1;
}

static int last_certified(void)
{
    int q;
    for (q = RESMPC_NQ - 1; q >= 0; --q) {
        if (resmpc_points[q].certified) {
            return q;
        }
    }
    return -1;
}

static void test_names(void)
{
    int s;
    for (s = 0; s <= 9; ++s) {
        CHECK(resmpc_status_name(s) != 0 && resmpc_status_name(s)[0] == 'R', "status %d", s);
    }
    CHECK(resmpc_status_name(RESMPC_ERR_ITER)[7] == 'E', "name %s", resmpc_status_name(RESMPC_ERR_ITER));
    CHECK(resmpc_status_name(-3)[7] == 'U', "unknown name");
    CHECK(resmpc_has_df() == 0 || resmpc_has_df() == 1, "has_df");
}

static void test_null(void)
{
    int q = first_certified();
    double x[RESMPC_NX] = {0};
    resmpc_step_result r;
    resmpc_solution s;
    r.u[0] = NAN;
    CHECK(resmpc_step(q, 0, &r) == RESMPC_ERR_NULL, "step x0 NULL");
    CHECK(r.status == RESMPC_ERR_NULL && r.n_t == 0 && u_in_U(r.u) && u_is_zero_input(r.u), "step NULL out");
    CHECK(r.cost == 0.0 && r.status_h[0] == RESMPC_ERR_NULL && r.cost_h[0] == 0.0, "step NULL fields");
    CHECK(resmpc_step(q, x, 0) == RESMPC_ERR_NULL, "step out NULL");
    s.u[0] = NAN;
    CHECK(resmpc_solve(q, 1, 0, &s) == RESMPC_ERR_NULL, "solve x0 NULL");
    CHECK(s.status == RESMPC_ERR_NULL && u_in_U(s.u) && u_is_zero_input(s.u) && s.cost == 0.0, "solve NULL out");
    CHECK(resmpc_solve(q, 1, x, 0) == RESMPC_ERR_NULL, "solve out NULL");
}

static void test_bad_q(void)
{
    int bad[4];
    int nb = 0, i, q;
    double x[RESMPC_NX] = {0};
    bad[nb++] = -1;
    bad[nb++] = RESMPC_NQ;
    bad[nb++] = INT_MAX;
    for (q = 0; q < RESMPC_NQ; ++q) {
        if (!resmpc_points[q].certified) {
            bad[nb++] = q;             /* an uncertified grid point */
            break;
        }
    }
    for (i = 0; i < nb; ++i) {
        resmpc_step_result r;
        resmpc_solution s;
        r.u[0] = NAN;
        s.u[0] = NAN;
        CHECK(resmpc_step(bad[i], x, &r) == RESMPC_ERR_BAD_Q, "step q=%d", bad[i]);
        CHECK(r.q == bad[i] && r.n_t == 0 && u_in_U(r.u) && u_is_zero_input(r.u), "step q=%d out", bad[i]);
        CHECK(resmpc_solve(bad[i], 1, x, &s) == RESMPC_ERR_BAD_Q, "solve q=%d", bad[i]);
        CHECK(s.status == RESMPC_ERR_BAD_Q && u_in_U(s.u) && s.cost == 0.0, "solve q=%d out", bad[i]);
    }
}

static void test_nonfinite(void)
{
    double vals[3];
    int q, s, k, h;
    vals[0] = NAN;
    vals[1] = INFINITY;
    vals[2] = -INFINITY;
    for (q = 0; q < RESMPC_NQ; ++q) {
        if (!resmpc_points[q].certified) {
            continue;
        }
        for (s = 0; s < RESMPC_NX; ++s) {
            for (k = 0; k < 3; ++k) {
                double x[RESMPC_NX] = {0};
                resmpc_step_result r;
                resmpc_solution so;
                x[s] = vals[k];
                CHECK(resmpc_step(q, x, &r) == RESMPC_ERR_NONFINITE, "q=%d s=%d k=%d", q, s, k);
                CHECK(u_in_U(r.u) && u_is_zero_input(r.u) && r.n_t == 0 && r.cost == 0.0, "q=%d nonfinite u", q);
                for (h = 0; h < RESMPC_N; ++h) {
                    CHECK(r.status_h[h] == RESMPC_ERR_NONFINITE && r.cost_h[h] == 0.0, "status_h %d", h);
                }
                for (h = 1; h <= RESMPC_N; ++h) {
                    CHECK(resmpc_solve(q, h, x, &so) == RESMPC_ERR_NONFINITE, "solve q=%d h=%d", q, h);
                    CHECK(u_in_U(so.u) && so.cost == 0.0 && isfinite(so.cost), "solve nonfinite u");
                }
            }
        }
    }
}

static void test_outside_x(void)
{
    int q = last_certified(), s;
    for (s = 0; s < RESMPC_NX; ++s) {
        double x[RESMPC_NX] = {0};
        resmpc_step_result r;
        resmpc_solution so;
        x[s] = resmpc_x_max[s] + 1.0;
        CHECK(resmpc_step(q, x, &r) == RESMPC_ERR_OUTSIDE_X, "above s=%d", s);
        CHECK(u_in_U(r.u) && u_is_fallback(q, x, r.u) && r.n_t == 0, "outside fallback u");
        CHECK(resmpc_solve(q, 1, x, &so) == RESMPC_ERR_OUTSIDE_X && u_is_fallback(q, x, so.u), "solve outside");
        x[s] = resmpc_x_min[s] - 1e-6;
        CHECK(resmpc_step(q, x, &r) == RESMPC_ERR_OUTSIDE_X, "below s=%d", s);
        x[s] = resmpc_x_max[s] + 0.5e-9;          /* within the 1e-9 tolerance of the reference */
        CHECK(resmpc_step(q, x, &r) != RESMPC_ERR_OUTSIDE_X, "tolerance s=%d", s);
    }
    {   /* huge finite state: K x0 overflows, u must still be finite in U */
        double x[RESMPC_NX];
        resmpc_step_result r;
        for (s = 0; s < RESMPC_NX; ++s) {
            x[s] = (s % 2 == 0) ? 1e308 : -1e308;
        }
        CHECK(resmpc_step(q, x, &r) == RESMPC_ERR_OUTSIDE_X && u_in_U(r.u), "huge x0");
    }
}

static void test_bad_horizon(void)
{
    int q = first_certified(), h;
    double x[RESMPC_NX] = {0};
    int bad[3];
    bad[0] = 0;
    bad[1] = -1;
    bad[2] = RESMPC_N + 1;
    for (h = 0; h < 3; ++h) {
        resmpc_solution so;
        CHECK(resmpc_solve(q, bad[h], x, &so) == RESMPC_ERR_BAD_HORIZON, "n_t=%d", bad[h]);
        CHECK(u_in_U(so.u) && u_is_fallback(q, x, so.u) && so.cost == 0.0, "bad horizon u");
    }
    if (resmpc_default_feedback() == 0) {           /* N_t = 1-only library */
        for (h = 2; h <= RESMPC_N; ++h) {
            resmpc_solution so;
            CHECK(resmpc_solve(q, h, x, &so) == RESMPC_ERR_BAD_HORIZON, "no DF n_t=%d", h);
            CHECK(u_in_U(so.u) && so.iterations == 0, "no DF u");
        }
    }
    for (h = 2; h <= RESMPC_N; ++h) {               /* a feedback kind that is not compiled in */
        resmpc_solution so;
        if (!resmpc_has_df()) {
            CHECK(resmpc_solve_with(RESMPC_FEEDBACK_FULL, q, h, x, &so) == RESMPC_ERR_BAD_HORIZON, "no DF");
        }
        if (!resmpc_has_ff()) {
            CHECK(resmpc_solve_with(RESMPC_FEEDBACK_FIXED, q, h, x, &so) == RESMPC_ERR_BAD_HORIZON, "no FF");
        }
    }
    {
        resmpc_solution so;
        resmpc_step_result st;
        CHECK(resmpc_solve_with(7, q, 1, x, &so) == RESMPC_ERR_ARG && u_in_U(so.u), "unknown feedback (solve)");
        CHECK(resmpc_step_with(-1, q, x, &st) == RESMPC_ERR_ARG && u_in_U(st.u) && st.n_t == 0,
              "unknown feedback (step)");
        CHECK(resmpc_default_feedback() == (resmpc_has_df() ? RESMPC_FEEDBACK_FULL
                                            : (resmpc_has_ff() ? RESMPC_FEEDBACK_FIXED : 0)), "default feedback");
    }
}

static void test_origin(void)
{
    int q, a;
    double x[RESMPC_NX] = {0};
    for (q = 0; q < RESMPC_NQ; ++q) {
        resmpc_step_result r;
        resmpc_solution so;
        int zero = 1;
        if (!resmpc_points[q].certified) {
            continue;
        }
        CHECK(resmpc_solve(q, 1, x, &so) == RESMPC_OK, "origin q=%d status %d", q, so.status);
        for (a = 0; a < RESMPC_NU; ++a) {
            zero = zero && so.u[a] == 0.0;
        }
        /* the clip needs no iterations; the m > 1 vertex QP (DAQP) may report some */
        CHECK(zero && so.cost == 0.0 && (!RESMPC_HAVE_CLIP || so.iterations == 0), "origin q=%d u %g cost %g",
              q, so.u[0], so.cost);
        CHECK(resmpc_step(q, x, &r) == RESMPC_OK && r.n_t >= 1 && r.q == q, "origin step q=%d", q);
        CHECK(r.status_h[0] == RESMPC_OK && u_in_U(r.u), "origin step q=%d", q);
    }
}

/* the clip's cost is the formulation cost of its input; step without DF = the N_t = 1 problem */
static void test_clip_consistency(void)
{
    int q, i, s, t, feasible = 0, infeasible = 0;
    for (q = 0; q < RESMPC_NQ; ++q) {
        if (!resmpc_points[q].certified) {
            continue;
        }
        for (i = 0; i < 300; ++i) {
            double x[RESMPC_NX], x1[RESMPC_NX], c;
            resmpc_solution so, so2;
            resmpc_step_result r;
            random_x(x);
            if (i % 2 == 0) {
                for (s = 0; s < RESMPC_NX; ++s) {
                    x[s] *= 0.05;              /* near the origin: mostly feasible */
                }
            }
            resmpc_solve(q, 1, x, &so);
            resmpc_solve(q, 1, x, &so2);
            CHECK(so.status == so2.status && so.cost == so2.cost, "deterministic");
            for (s = 0; s < RESMPC_NU; ++s) {
                CHECK(so.u[s] == so2.u[s], "deterministic u[%d]", s);
            }
            CHECK(so.status == RESMPC_OK || so.status == RESMPC_INFEASIBLE, "status %d", so.status);
            CHECK(u_in_U(so.u), "u in U");
            if (!resmpc_has_df()) {       /* with DF every step runs the OSQP solvers: too slow here */
                resmpc_step(q, x, &r);
            }
            if (so.status == RESMPC_OK) {
                ++feasible;
                c = 0.0;
                for (s = 0; s < RESMPC_NX; ++s) {
                    x1[s] = 0.0;
                    for (t = 0; t < RESMPC_NU; ++t) {
                        x1[s] += resmpc_B[s][t] * so.u[t];
                    }
                    for (t = 0; t < RESMPC_NX; ++t) {
                        x1[s] += resmpc_A[s][t] * x[t];
                    }
                }
                for (s = 0; s < RESMPC_NU; ++s) {
                    for (t = 0; t < RESMPC_NU; ++t) {
                        c += so.u[s] * resmpc_R[s][t] * so.u[t];
                    }
                }
                for (s = 0; s < RESMPC_NX; ++s) {
                    for (t = 0; t < RESMPC_NX; ++t) {
                        c += x1[s] * resmpc_points[q].QN[s][t] * x1[t] + x[s] * resmpc_Q[s][t] * x[t];
                    }
                }
                CHECK(fabs(c - so.cost) <= 1e-9 * (1.0 + fabs(c)), "cost %.17g vs %.17g", so.cost, c);
                if (resmpc_default_feedback() == 0) {
                    CHECK(r.status == RESMPC_OK && r.n_t == 1 && r.cost == so.cost, "step = clip");
                    for (s = 0; s < RESMPC_NU; ++s) {
                        CHECK(r.u[s] == so.u[s], "step = clip u[%d]", s);
                    }
                }
            } else {
                ++infeasible;
                CHECK(so.cost == 0.0 && u_is_fallback(q, x, so.u), "infeasible u = fallback");
                if (resmpc_default_feedback() == 0) {
                    CHECK(r.status == RESMPC_FALLBACK && r.n_t == 0 && u_is_fallback(q, x, r.u), "step fallback");
                }
            }
        }
    }
    CHECK(feasible > 0 && infeasible > 0, "feasible %d infeasible %d", feasible, infeasible);
}

/* fallback path: states of X where no horizon is feasible */
static void test_fallback(void)
{
    int q = last_certified(), found = 0, i, s, h;
    int tries = (1 << RESMPC_NX) + (resmpc_has_df() ? 100 : 2000);
    for (i = 0; i < tries && found < 5; ++i) {
        double x[RESMPC_NX];
        resmpc_step_result r;
        if (i < (1 << RESMPC_NX)) {
            for (s = 0; s < RESMPC_NX; ++s) {   /* the corners of X first */
                x[s] = ((i >> s) & 1) ? resmpc_x_max[s] : resmpc_x_min[s];
            }
        } else {
            random_x(x);
        }
        if (resmpc_step(q, x, &r) != RESMPC_FALLBACK) {
            continue;
        }
        ++found;
        CHECK(r.n_t == 0 && r.cost == 0.0 && u_in_U(r.u) && u_is_fallback(q, x, r.u), "fallback u");
        for (h = 0; h < RESMPC_N; ++h) {
            CHECK(r.status_h[h] != RESMPC_OK && r.cost_h[h] == 0.0, "fallback status_h[%d] = %d", h, r.status_h[h]);
        }
    }
    CHECK(found > 0, "no fallback state found at q=%d", q);
}

/* resmpc_control: argument errors, corrupted state, non-finite measurements, selection */
static void test_control(void)
{
    resmpc_controller c;
    resmpc_control_result r;
    double y[RESMPC_NX], ysub[RESMPC_SUBSTEPS][RESMPC_NX];
    int s, k, q, f, st, trial;
    for (s = 0; s < RESMPC_NX; ++s) {
        y[s] = 0.0;
    }
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {
        for (s = 0; s < RESMPC_NX; ++s) {
            ysub[k][s] = 0.0;
        }
    }
    CHECK(resmpc_control(&c, y, 0, 0, 0) == RESMPC_ERR_NULL, "NULL out");
    CHECK(resmpc_controller_init(0) == RESMPC_ERR_NULL, "NULL init");
    CHECK(resmpc_control(0, y, 0, 0, &r) == RESMPC_ERR_NULL && u_is_zero_input(r.u), "NULL ctrl");
    CHECK(resmpc_control(&c, 0, 0, 0, &r) == RESMPC_ERR_NULL && u_is_zero_input(r.u), "NULL y");
    CHECK(resmpc_controller_init(&c) == RESMPC_OK, "init");
    st = resmpc_control(&c, y, &ysub[0][0], 0, &r);
    CHECK(st == RESMPC_OK && st == r.status && (r.flags & RESMPC_DET_FIRST) && r.n_sub == 0 && u_in_U(r.u),
          "first step st=%d flags=%d", st, r.flags);
    CHECK(resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS + 1, &r) == RESMPC_ERR_ARG && u_is_zero_input(r.u),
          "n_sub too large");
    CHECK(resmpc_control(&c, y, &ysub[0][0], -1, &r) == RESMPC_ERR_ARG, "n_sub negative");
    CHECK(resmpc_control(&c, y, 0, 3, &r) == RESMPC_ERR_ARG, "y_sub NULL with n_sub > 0");
    st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
    CHECK(st == RESMPC_OK && r.n_sub == RESMPC_SUBSTEPS && !(r.flags & RESMPC_DET_FIRST) && u_in_U(r.u),
          "period st=%d n_sub=%d", st, r.n_sub);
    CHECK(r.flags & RESMPC_DET_FROZEN, "identical sub-step measurements flagged frozen: flags=%d", r.flags);
    st = resmpc_control(&c, y, &ysub[0][0], 0, &r);
    CHECK(st == RESMPC_OK && (r.flags & RESMPC_DET_NO_DATA), "no sub-step data flagged: flags=%d", r.flags);
    ysub[3][1] = NAN;
    ysub[5][0] = INFINITY;
    st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
    CHECK(st == RESMPC_OK && (r.flags & RESMPC_DET_NONFINITE) && r.alarm[3] == 0 && r.statistic[3] == 0.0
          && u_in_U(r.u), "non-finite sub-step st=%d flags=%d", st, r.flags);
    CHECK(isfinite(c.x[0]) && isfinite(c.P[0][0]), "filter state stays finite");
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {         /* finite but absurd measurements: skipped, no overflow */
        ysub[k][0] = (k % 2) ? 1e308 : -1e308;
    }
    st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
    CHECK(st == RESMPC_OK && (r.flags & RESMPC_DET_NONFINITE) && u_in_U(r.u), "huge sub-steps st=%d", st);
    st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
    CHECK(st == RESMPC_OK && !(r.flags & RESMPC_DET_RESET), "huge sub-steps do not corrupt the state: st=%d", st);
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {
        ysub[k][0] = 0.0;
    }
    ysub[3][1] = 0.0;
    ysub[5][0] = 0.0;
    y[0] = NAN;
    st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
    CHECK(st == RESMPC_ERR_NONFINITE && r.n_t == 0 && u_is_zero_input(r.u) && isinf(r.ynorm), "NaN y st=%d", st);
    y[0] = 0.0;
    /* corrupted state: every field in turn, then random bytes; always a defined result */
    for (trial = 0; trial < 12 + 200; ++trial) {
        unsigned char *b = (unsigned char *)&c;
        resmpc_controller_init(&c);
        (void)resmpc_control(&c, y, &ysub[0][0], 0, &r);
        switch (trial) {
        case 0: c.magic = 0; break;
        case 1: c.started = 7; break;
        case 2: c.n_flags = RESMPC_DET_WINDOW + 1; break;
        case 3: c.head = -1; break;
        case 4: c.P[0][0] = NAN; break;
        case 5: c.P[1][1] = -1.0; break;
        case 6: c.u_prev[0] = resmpc_u_max[0] * 2.0 + 1.0; break;
        case 7: c.alarm[0] = 9; break;
        case 8: c.P[0][1] = -62.49; c.P[1][0] = 0.0; break;             /* asymmetric (fuzzer find) */
        case 9: c.P[0][1] = c.P[1][0] = 10.0; break;                   /* symmetric, indefinite */
        case 10: c.lag.n_pending = RESMPC_DET_LAG + 1; break;          /* kind "lag" slots */
        case 11: c.lag.n_pending = -1; break;
        default:
            for (k = 0; k < 16; ++k) {
                b[(unsigned long)(urand() * (double)sizeof c) % sizeof c] = (unsigned char)(urand() * 256.0);
            }
        }
        st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
        CHECK(u_in_U(r.u) && st == r.status, "corrupted state trial %d: st=%d", trial, st);
        CHECK(trial >= 12 || (st == RESMPC_ERR_STATE && (r.flags & RESMPC_DET_RESET)), "trial %d st=%d", trial, st);
        st = resmpc_control(&c, y, &ysub[0][0], RESMPC_SUBSTEPS, &r);
        CHECK(st == RESMPC_OK && !(r.flags & RESMPC_DET_RESET), "after reset trial %d: st=%d", trial, st);
    }
    /* selection: monotone in omega; above the grid flagged */
    CHECK(resmpc_select(0.0, 0.0, &q, &f) == RESMPC_OK && resmpc_points[q].certified && f == 0, "select origin");
    CHECK(resmpc_select(2.0, 0.0, &q, &f) == RESMPC_OK && (f & RESMPC_SEL_OMEGA_ABOVE), "select omega above");
    CHECK(resmpc_select(0.0, INFINITY, &q, &f) != RESMPC_ERR_NULL && (f & RESMPC_SEL_YNORM_ABOVE), "select ynorm");
    CHECK(resmpc_select(NAN, 0.0, &q, &f) == RESMPC_OK && (f & RESMPC_SEL_OMEGA_ABOVE), "select NaN omega");
    CHECK(resmpc_select(0.0, 0.0, 0, &f) == RESMPC_ERR_NULL, "select NULL");
}

int main(void)
{
    test_names();
    test_null();
    test_bad_q();
    test_nonfinite();
    test_outside_x();
    test_bad_horizon();
    test_origin();
    test_clip_consistency();
    test_fallback();
    test_control();
    printf("resmpc_ctest: %d checks, %d failures (NX=%d NU=%d NQ=%d N=%d, DF %s)\n", checks, failures,
           RESMPC_NX, RESMPC_NU, RESMPC_NQ, RESMPC_N, resmpc_has_df() ? "on" : "off");
    return failures == 0 ? 0 : 1;
}
