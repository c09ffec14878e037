/* libFuzzer harness for the online step resmpc_control (Algorithm 2 on caller-owned state) and
 * resmpc_select, test code (C99). A short closed-loop episode per input; between steps the
 * controller struct's bytes / fields are corrupted.
 *
 * Input (tests/fuzz/fuzz_input.h primitives): flags byte (bit 0: start from the input's raw bytes
 * instead of resmpc_controller_init = "never initialised"; bits 1-2 output pre-fill pattern; bit 3:
 * NULL-pointer probes), the number of steps (1..8), then per step: an op byte (bits 0-1: number of
 * corruptions, bits 2-3: sub-step measurement mode, bit 4: n_sub as raw int32, bit 5: y_sub NULL,
 * bit 6: y NULL), the corruptions (a byte XOR at an offset, a double field := a decoded value, an int
 * field := raw int32 (magic, started, n_flags, head, the budget's rounds or work, or a small budget that
 * stops horizons), an alarm byte := raw byte), y (RESMPC_NX coordinates), n_sub, the sub-step
 * measurements (all equal to y = frozen sensor; y + seeded noise of a chosen amplitude; noise plus one
 * decoded row = spike/NaN; noise with seeded dropouts to special values), and a raw (omega, ||y||)
 * pair for resmpc_select.
 *
 * Aborts on: a status outside {OK, FALLBACK, NONFINITE, OUTSIDE_X, NULL, ARG, STATE}, return value !=
 * out->status, u non-finite or outside U, a state whose fields are out of their documented domain
 * (magic, started, n_flags, head, alarm bytes, non-finite x / P / u_prev, u_prev outside U, P not
 * symmetric positive definite, a negative budget field) not reported as RESMPC_ERR_STATE + RESMPC_DET_RESET (or a valid one
 * reported so), a state left invalid after a call from a valid state (when the values involved are
 * <= 1e100 in magnitude),
 * RESMPC_ERR_ARG / _NULL changing the state, unknown flag bits, omega_hat outside [0, 1], non-finite
 * statistics/residuals, alarm != (statistic > threshold), a q that is not certified, the embedded
 * resmpc_step result violating the resmpc_step contract (fuzz_checks.h), and any difference between
 * two runs of the same step on byte-identical copies of the state (no hidden global state). */
#include "fuzz_checks.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FZ_BIG 1e100
#define FZ_CONTROL_STATUSES "OK, FALLBACK, NONFINITE, OUTSIDE_X, NULL, ARG, STATE"

static unsigned known_flags(void)
{
    unsigned m = RESMPC_SEL_OMEGA_ABOVE | RESMPC_SEL_YNORM_ABOVE | RESMPC_SEL_NO_POINT | RESMPC_DET_NONFINITE
                 | RESMPC_DET_RESET | RESMPC_DET_NUMERIC | RESMPC_DET_FIRST;
#ifdef RESMPC_DET_FROZEN
    m |= RESMPC_DET_FROZEN;
#endif
#ifdef RESMPC_SEL_BUDGET
    m |= RESMPC_SEL_BUDGET;
#endif
#ifdef RESMPC_DET_NO_DATA
    m |= RESMPC_DET_NO_DATA;
#endif
    return m;
}

static int control_status_ok(int st)
{
    return st == RESMPC_OK || st == RESMPC_FALLBACK || st == RESMPC_ERR_NONFINITE || st == RESMPC_ERR_OUTSIDE_X
           || st == RESMPC_ERR_NULL || st == RESMPC_ERR_ARG || st == RESMPC_ERR_STATE;
}

/* the documented domain of every field of resmpc_controller (resmpc.h comments) */
static int state_in_domain(const resmpc_controller *c)
{
    int i, j;
    if (c->magic != RESMPC_CONTROLLER_MAGIC || (c->started != 0 && c->started != 1) || c->n_flags < 0
        || c->n_flags > RESMPC_DET_WINDOW || c->head < 0 || c->head >= RESMPC_DET_WINDOW
        || c->budget.rounds < 0 || c->budget.work < 0) {
        return 0;
    }
    if ((c->selection != RESMPC_SELECT_PAPER && c->selection != RESMPC_SELECT_HOLD) || !(c->hold_boost >= 0.0)
        || !(c->hold_boost <= 1.0) || !(c->hold_decay >= 0.0) || !(c->hold_decay <= 1.0)
        || !(c->omega_held >= 0.0) || !isfinite(c->omega_held)) {         /* the grid-point selection (resmpc.h) */
        return 0;
    }
    if (c->lag.n_pending < 0 || c->lag.n_pending > RESMPC_DET_LAG) {      /* kind "lag" slots (resmpc.h) */
        return 0;
    }
    for (i = 0; i < c->lag.n_pending; ++i) {
        const double *v = &c->lag.r[i][0];
        if (c->lag.ok[i] > 1) {
            return 0;
        }
        for (j = 0; j < RESMPC_NX; ++j) {
            if (!isfinite(v[j]) || !isfinite(c->lag.b[i][j])) {
                return 0;
            }
        }
        for (j = 0; j < RESMPC_NX * RESMPC_NX; ++j) {
            if (!isfinite((&c->lag.W[i][0][0])[j]) || !isfinite((&c->lag.IK[i][0][0])[j])) {
                return 0;
            }
        }
    }
    for (i = 0; i < RESMPC_DET_WINDOW; ++i) {
        if (c->alarm[i] > 1) {
            return 0;
        }
    }
    for (i = 0; i < RESMPC_NX; ++i) {
        if (!isfinite(c->x[i]) || !(c->P[i][i] > 0.0)) {
            return 0;
        }
        for (j = 0; j < RESMPC_NX; ++j) {
            if (!isfinite(c->P[i][j])) {
                return 0;
            }
        }
    }
    for (i = 0; i < RESMPC_NX; ++i) {                   /* P symmetric up to rounding (as resmpc_control.c) */
        for (j = 0; j < i; ++j) {
            if (fabs(c->P[i][j] - c->P[j][i]) > 1e-9 * sqrt(c->P[i][i] * c->P[j][j]) + 1e-300) {
                return 0;
            }
        }
    }
    {                                                   /* and positive definite: Cholesky of (P + P')/2 */
        double L[RESMPC_NX][RESMPC_NX];
        int k;
        for (j = 0; j < RESMPC_NX; ++j) {
            double d = c->P[j][j];
            for (k = 0; k < j; ++k) {
                d -= L[j][k] * L[j][k];
            }
            if (!(d > 0.0) || !isfinite(d)) {
                return 0;
            }
            L[j][j] = sqrt(d);
            for (i = j + 1; i < RESMPC_NX; ++i) {
                double v = 0.5 * c->P[i][j] + 0.5 * c->P[j][i];
                for (k = 0; k < j; ++k) {
                    v -= L[i][k] * L[j][k];
                }
                L[i][j] = v / L[j][j];
            }
        }
    }
    for (i = 0; i < RESMPC_NU; ++i) {
        if (!isfinite(c->u_prev[i]) || c->u_prev[i] < resmpc_u_min[i] || c->u_prev[i] > resmpc_u_max[i]) {
            return 0;
        }
    }
    return 1;
}

static int state_moderate(const resmpc_controller *c)   /* no entry can overflow in one period */
{
    int i, j;
    for (i = 0; i < RESMPC_NX; ++i) {
        if (fabs(c->x[i]) > FZ_BIG) {
            return 0;
        }
        for (j = 0; j < RESMPC_NX; ++j) {
            if (fabs(c->P[i][j]) > FZ_BIG) {
                return 0;
            }
        }
    }
    return 1;
}

static int values_moderate(const double *v, int n)       /* non-finite entries are skipped by the filter */
{
    int i;
    for (i = 0; i < n; ++i) {
        if (isfinite(v[i]) && fabs(v[i]) > FZ_BIG) {
            return 0;
        }
    }
    return 1;
}

static void corrupt(fz_reader *rd, resmpc_controller *c)
{
    uint8_t kind = fz_u8(rd), idx = fz_u8(rd);
    double *dbl[RESMPC_NX + RESMPC_NX * RESMPC_NX + RESMPC_NU];
    int i, j, n = 0;
    for (i = 0; i < RESMPC_NX; ++i) {
        dbl[n++] = &c->x[i];
    }
    for (i = 0; i < RESMPC_NX; ++i) {
        for (j = 0; j < RESMPC_NX; ++j) {
            dbl[n++] = &c->P[i][j];
        }
    }
    for (i = 0; i < RESMPC_NU; ++i) {
        dbl[n++] = &c->u_prev[i];
    }
    switch (kind % 4u) {
    case 0: {                                                   /* flip bits of one byte */
        unsigned char *b = (unsigned char *)c;
        b[(size_t)idx % sizeof *c] ^= fz_u8(rd);
        break;
    }
    case 1:                                                     /* a double field := decoded value */
        *dbl[idx % (unsigned)n] = fz_coord(rd, (int)(idx % (unsigned)RESMPC_NX));
        break;
    case 2: {                                                   /* an int field := raw int32 */
        int32_t v = fz_i32(rd);
        switch (idx % 8u) {
        case 0: c->magic = (unsigned int)(uint32_t)v; break;
        case 1: c->started = (int)v; break;
        case 2: c->n_flags = (int)v; break;
        case 3: c->head = (int)v; break;
        case 4: c->budget.rounds = (int)v; break;                   /* any: a negative one is invalid */
        case 5: c->budget.work = (int)v; break;
        case 6: c->budget.rounds = (int)(v & 7); break;             /* small budgets that stop horizons */
        default: c->budget.work = (int)(v & 0x1ffff); break;
        }
        break;
    }
    default:                                                    /* an alarm byte := raw byte */
        c->alarm[idx % (unsigned)RESMPC_DET_WINDOW] = fz_u8(rd);
        break;
    }
}

static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s;
}

static void substeps(fz_reader *rd, unsigned mode, const double *y, int n, double *ys)
{
    uint32_t seed = fz_u32(rd);
    uint8_t amp = fz_u8(rd), extra = fz_u8(rd);
    int k, s;
    /* noise: uniform in +- 10^-(amp % 8) of the half-width of X; mode 0 = no noise (frozen sensor) */
    for (k = 0; k < n; ++k) {
        for (s = 0; s < RESMPC_NX; ++s) {
            double hw = 0.5 * (resmpc_x_max[s] - resmpc_x_min[s]);
            double e = ((double)(lcg(&seed) >> 8) / 16777216.0 * 2.0 - 1.0) * hw * pow(10.0, -(double)(amp % 8u));
            ys[k * RESMPC_NX + s] = (mode == 0 || !isfinite(y[s])) ? y[s] : y[s] + e;
        }
    }
    if (mode == 2 && n > 0) {                                   /* one decoded row: spike, NaN, ... */
        fz_state(rd, &ys[(extra % (unsigned)n) * RESMPC_NX]);
    } else if (mode == 3) {                                     /* seeded dropouts to special values */
        for (k = 0; k < n; ++k) {
            for (s = 0; s < RESMPC_NX; ++s) {
                if (lcg(&seed) % 16u == 0u) {
                    ys[k * RESMPC_NX + s] = fz_special(s, extra + (unsigned)k);
                }
            }
        }
    }
}

static void check_select(fz_reader *rd)
{
    double omega = fz_coord(rd, 0), ynorm = fz_coord(rd, 1);
    int q = -7, fl = -7, st;
    st = resmpc_select(omega, ynorm, &q, &fl);
    FZ_REQUIRE(st == RESMPC_OK || st == RESMPC_FALLBACK, "resmpc_select(%g, %g) returned %d", omega, ynorm, st);
    FZ_REQUIRE(q >= 0 && q < RESMPC_NQ && resmpc_certified[q], "resmpc_select(%g, %g): q %d", omega, ynorm, q);
    FZ_REQUIRE((fl & ~(RESMPC_SEL_OMEGA_ABOVE | RESMPC_SEL_YNORM_ABOVE | RESMPC_SEL_NO_POINT)) == 0,
               "resmpc_select: flags 0x%x", fl);
    FZ_REQUIRE((st == RESMPC_FALLBACK) == ((fl & RESMPC_SEL_NO_POINT) != 0), "resmpc_select: status %d flags 0x%x",
               st, fl);
    FZ_REQUIRE(resmpc_select(omega, ynorm, 0, &fl) == RESMPC_ERR_NULL
               && resmpc_select(omega, ynorm, &q, 0) == RESMPC_ERR_NULL, "resmpc_select(NULL)");
}

static void check_zero_input(const double *u, const char *what)
{
    double ref[RESMPC_NU];
    fallback_ref(0, u, 0, ref);
    check_fallback(u, ref, -1, what);
}

/* one resmpc_control call on c with the contract checks; returns its status */
static int control_checked(resmpc_controller *c, const double *y, const double *ys, int n_sub, unsigned pattern)
{
    static resmpc_control_result out, out2;
    static resmpc_controller copy, before;
    int ret, ret2, k, s, in_domain = state_in_domain(c), processed, want_state;
    int moderate = in_domain && state_moderate(c) && (y == 0 || values_moderate(y, RESMPC_NX))
                   && (ys == 0 || n_sub < 0 || n_sub > RESMPC_SUBSTEPS || values_moderate(ys, n_sub * RESMPC_NX));
    memcpy(&before, c, sizeof before);
    memcpy(&copy, c, sizeof copy);
    prefill(&out, sizeof out, pattern);
    prefill(&out2, sizeof out2, pattern);
    ret = resmpc_control(c, y, ys, n_sub, &out);
    ret2 = resmpc_control(&copy, y, ys, n_sub, &out2);          /* same bytes in, same bytes out */
    FZ_REQUIRE(ret2 == ret && memcmp(&out, &out2, sizeof out) == 0 && memcmp(c, &copy, sizeof copy) == 0,
               "resmpc_control not repeatable on identical state (%d/%d)", ret, ret2);

    FZ_REQUIRE(control_status_ok(ret), "resmpc_control returned %d (allowed: " FZ_CONTROL_STATUSES ")", ret);
    FZ_REQUIRE(ret == out.status, "resmpc_control returned %d, out->status %d", ret, out.status);
    FZ_REQUIRE(strcmp(resmpc_status_name(ret), "RESMPC_UNKNOWN") != 0, "status %d has no name", ret);
    check_input(out.u, "resmpc_control");
    FZ_REQUIRE(((unsigned)out.flags & ~known_flags()) == 0, "resmpc_control: unknown flags 0x%x", out.flags);

    if (y == 0) {
        FZ_REQUIRE(ret == RESMPC_ERR_NULL, "resmpc_control(y = NULL) returned %s", resmpc_status_name(ret));
    } else if (n_sub < 0 || n_sub > RESMPC_SUBSTEPS || (n_sub > 0 && ys == 0)) {
        FZ_REQUIRE(ret == RESMPC_ERR_ARG, "resmpc_control(n_sub = %d, y_sub %s) returned %s", n_sub,
                   ys ? "set" : "NULL", resmpc_status_name(ret));
    }
    processed = ret != RESMPC_ERR_NULL && ret != RESMPC_ERR_ARG;
    if (!processed) {
        FZ_REQUIRE(memcmp(c, &before, sizeof before) == 0, "resmpc_control %s changed the state",
                   resmpc_status_name(ret));
        check_zero_input(out.u, "resmpc_control rejected call");
        FZ_REQUIRE(out.n_t == 0 && out.cost == 0.0 && out.n_sub == 0, "resmpc_control rejected call: outputs");
        return ret;
    }
    want_state = !in_domain;
    FZ_REQUIRE(want_state == (ret == RESMPC_ERR_STATE),
               "state %s the documented domain, resmpc_control returned %s (flags 0x%x)",
               in_domain ? "within" : "outside", resmpc_status_name(ret), out.flags);
    FZ_REQUIRE(want_state == ((out.flags & RESMPC_DET_RESET) != 0), "RESMPC_DET_RESET 0x%x vs status %s", out.flags,
               resmpc_status_name(ret));
    FZ_REQUIRE(!moderate || state_in_domain(c), "resmpc_control left the state outside its domain "
               "(magic %x started %d n_flags %d head %d x0 %g P00 %g u_prev %g)", c->magic, c->started, c->n_flags,
               c->head, c->x[0], c->P[0][0], c->u_prev[0]);
    for (k = 0; k < RESMPC_NU; ++k) {
        FZ_REQUIRE(same_double(c->u_prev[k], out.u[k]), "u_prev %.17g is not the commanded %.17g", c->u_prev[k],
                   out.u[k]);
    }

    FZ_REQUIRE(out.omega_hat >= 0.0 && out.omega_hat <= 1.0, "omega_hat %g", out.omega_hat);
    FZ_REQUIRE(isfinite(out.omega) && (c->selection == RESMPC_SELECT_HOLD ? out.omega >= out.omega_hat + resmpc_det_margin
                                      : out.omega == out.omega_hat + resmpc_det_margin), "omega %g", out.omega);
    FZ_REQUIRE(out.ynorm >= 0.0, "ynorm %g", out.ynorm);        /* +inf when y is not finite */
    FZ_REQUIRE(out.n_sub >= 0 && out.n_sub <= n_sub, "n_sub %d of %d", out.n_sub, n_sub);
    if (out.flags & RESMPC_DET_FIRST) {
        FZ_REQUIRE(out.omega_hat == 0.0 && out.n_sub == 0, "first step: omega_hat %g n_sub %d", out.omega_hat,
                   out.n_sub);
    } else if (!(out.flags & RESMPC_DET_NUMERIC)) {
        FZ_REQUIRE(out.n_sub == n_sub, "n_sub %d processed of %d without a reset", out.n_sub, n_sub);
    }
    for (k = 0; k < RESMPC_SUBSTEPS; ++k) {
        FZ_REQUIRE(isfinite(out.statistic[k]) && out.alarm[k] <= 1, "sub-step %d: statistic %g alarm %d", k,
                   out.statistic[k], out.alarm[k]);
        FZ_REQUIRE(out.alarm[k] == (out.statistic[k] > resmpc_det_threshold ? 1 : 0), "sub-step %d: alarm %d, "
                   "statistic %g, threshold %g", k, out.alarm[k], out.statistic[k], resmpc_det_threshold);
        for (s = 0; s < RESMPC_NX; ++s) {
            FZ_REQUIRE(isfinite(out.residual[k][s]), "sub-step %d: residual %g", k, out.residual[k][s]);
            FZ_REQUIRE(k < out.n_sub || out.residual[k][s] == 0.0, "unprocessed sub-step %d: residual", k);
        }
        FZ_REQUIRE(k < out.n_sub || (out.statistic[k] == 0.0 && out.alarm[k] == 0), "unprocessed sub-step %d", k);
    }
    FZ_REQUIRE(out.q >= 0 && out.q < RESMPC_NQ && resmpc_certified[out.q], "q %d", out.q);
    if (!(out.flags & RESMPC_SEL_NO_POINT)) {
        int st = out.step.status;
        check_step(RESMPC_FEEDBACK_DEFAULT, out.q, y, st, &out.step);
        FZ_REQUIRE(ret == (want_state ? RESMPC_ERR_STATE : st), "status %s, step %s", resmpc_status_name(ret),
                   resmpc_status_name(st));
        FZ_REQUIRE(out.n_t == out.step.n_t && same_double(out.cost, out.step.cost), "n_t/cost differ from step");
        {
            int stopped = 0;
            for (k = 0; k < RESMPC_N; ++k) {
                stopped |= out.step.status_h[k] == RESMPC_BUDGET;
            }
            FZ_REQUIRE(stopped == ((out.flags & RESMPC_SEL_BUDGET) != 0), "RESMPC_SEL_BUDGET 0x%x, a horizon "
                       "stopped by the budget: %d", out.flags, stopped);
        }
        for (k = 0; k < RESMPC_NU; ++k) {
            FZ_REQUIRE(same_double(out.u[k], out.step.u[k]), "u %.17g, step.u %.17g", out.u[k], out.step.u[k]);
        }
    }
    return ret;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static resmpc_controller ctrl;
    static double ys[RESMPC_SUBSTEPS * RESMPC_NX];
    fz_reader rd;
    unsigned flags, pattern;
    int steps, t, k;

    rd.d = data;
    rd.n = size;
    rd.pos = 0;
    flags = fz_u8(&rd);
    pattern = (flags >> 1) & 3u;
    steps = 1 + (int)(fz_u8(&rd) % 8u);
    if (flags & 1u) {                                   /* never initialised: whatever bytes were there */
        unsigned char *b = (unsigned char *)&ctrl;
        size_t i;
        for (i = 0; i < sizeof ctrl; ++i) {
            b[i] = fz_u8(&rd);
        }
    } else {
        prefill(&ctrl, sizeof ctrl, pattern);
        FZ_REQUIRE(resmpc_controller_init(&ctrl) == RESMPC_OK, "resmpc_controller_init");
        FZ_REQUIRE(state_in_domain(&ctrl), "resmpc_controller_init left the state outside its domain");
    }
    FZ_REQUIRE(resmpc_controller_init(0) == RESMPC_ERR_NULL, "resmpc_controller_init(NULL)");
    if (flags & 8u) {                                   /* NULL pointers: a status, state untouched */
        static resmpc_control_result out;
        double y0[RESMPC_NX] = {0.0};
        FZ_REQUIRE(resmpc_control(&ctrl, y0, ys, 0, 0) == RESMPC_ERR_NULL, "resmpc_control(out = NULL)");
        prefill(&out, sizeof out, pattern);
        FZ_REQUIRE(resmpc_control(0, y0, ys, 0, &out) == RESMPC_ERR_NULL && out.status == RESMPC_ERR_NULL,
                   "resmpc_control(ctrl = NULL)");
        check_input(out.u, "resmpc_control(ctrl = NULL)");
        check_zero_input(out.u, "resmpc_control(ctrl = NULL)");
    }
    for (t = 0; t < steps; ++t) {
        uint8_t op = fz_u8(&rd);
        double y[RESMPC_NX];
        int n_sub;
        for (k = 0; k < (int)(op & 3u); ++k) {
            corrupt(&rd, &ctrl);
        }
        fz_state(&rd, y);
        n_sub = (op & 0x10u) ? (int)fz_i32(&rd) : (int)(fz_u8(&rd) % (uint8_t)(RESMPC_SUBSTEPS + 1));
        substeps(&rd, (op >> 2) & 3u, y,
                 n_sub >= 0 && n_sub <= RESMPC_SUBSTEPS ? n_sub : RESMPC_SUBSTEPS, ys);
        if (getenv("RESMPC_FUZZ_TRACE") != 0) {
            fprintf(stderr, "resmpc fuzz: step %d op 0x%02x n_sub %d y[0] %.17g y[NX-1] %.17g magic %x\n", t, op,
                    n_sub, y[0], y[RESMPC_NX - 1], ctrl.magic);
            fprintf(stderr, "resmpc fuzz:   state in domain %d, x[0] %.17g, P:", state_in_domain(&ctrl), ctrl.x[0]);
            for (k = 0; k < RESMPC_NX * RESMPC_NX; ++k) {
                fprintf(stderr, " %.6g", ctrl.P[k / RESMPC_NX][k % RESMPC_NX]);
            }
            fprintf(stderr, "\n");
        }
        control_checked(&ctrl, (op & 0x40u) ? 0 : y, (op & 0x20u) ? 0 : ys, n_sub, pattern);
        check_select(&rd);
    }
    return 0;
}
