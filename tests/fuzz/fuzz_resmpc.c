/* libFuzzer harness for resmpc_solve / resmpc_step (docs/C_API.md), test code (C99).
 *
 * Input (tests/fuzz/fuzz_input.h): flags byte, q (int32), n_t (int32), x0 (RESMPC_NX coordinates,
 * mode byte + 8 bytes each), a feedback-kind byte for the resmpc_*_with calls (& 3: DEFAULT, FULL,
 * FIXED, 3 = a raw int32 follows: unknown kinds -> RESMPC_ERR_ARG; absent = DEFAULT). flags: bits 0-1 q mode, bits 2-3 n_t mode, bit 4 NULL-pointer probes,
 * bits 5-6 the byte pattern the output structs are pre-filled with (0xff = NaN doubles and -1 ints),
 * bit 7 (DF build) also call resmpc_df_solve directly with the raw arguments.
 *
 * Aborts (a libFuzzer crash) on: a status outside the documented set of the entry point, a return
 * value different from out->status, a non-finite or out-of-U input, a non-finite or (when not
 * solved) non-zero cost, n_t outside 0..N, a status that contradicts the validation contract
 * (BAD_Q / NONFINITE / OUTSIDE_X / BAD_HORIZON in the precedence of resmpc_step.c), a fallback
 * input different from K_q x0 saturated to U (or 0 clipped into U), a resmpc_step choice other than
 * the least-cost horizon with the documented tie rule, and any difference between resmpc_step and
 * resmpc_solve for the same arguments (the fuzzed and the chosen horizon, bitwise) or between two
 * identical calls; resmpc_solve/step and resmpc_solve_with/step_with(kind) are both exercised. Built with -fsanitize=fuzzer,address,undefined by tests/fuzz/fuzz.py.
 * RESMPC_FUZZ_TRACE=1 in the environment prints the decoded arguments and the statuses (replay). */
#include "fuzz_checks.h"
#if RESMPC_WITH_DF
#include "resmpc_df.h"
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#if RESMPC_WITH_DF
static void check_df_direct(int q, int n_t, const double *x0)
{
    double u0[RESMPC_NU], cost;
    int it, st, a;
    prefill(u0, sizeof u0, 0);
    prefill(&cost, sizeof cost, 0);
    prefill(&it, sizeof it, 0);
    st = resmpc_df_solve(q, n_t, x0, u0, &cost, &it);
    FZ_REQUIRE(st == RESMPC_OK || st == RESMPC_INFEASIBLE || st == RESMPC_ERR_ITER || st == RESMPC_ERR_SOLVER
               || st == RESMPC_ERR_BAD_HORIZON || st == RESMPC_ERR_BAD_Q || st == RESMPC_ERR_NONFINITE,
               "resmpc_df_solve(q=%d, n_t=%d) returned %d", q, n_t, st);
    for (a = 0; a < RESMPC_NU; ++a) {
        FZ_REQUIRE(isfinite(u0[a]), "resmpc_df_solve: u0[%d] = %g (status %d)", a, u0[a], st);
    }
    FZ_REQUIRE(isfinite(cost) && (st == RESMPC_OK || cost == 0.0), "resmpc_df_solve: cost %g (status %d)", cost, st);
    FZ_REQUIRE(it >= 0, "resmpc_df_solve: iterations %d", it);
    FZ_REQUIRE(resmpc_df_solve(q, n_t, x0, 0, &cost, &it) == RESMPC_ERR_NULL, "resmpc_df_solve(u0 = NULL)");
    FZ_REQUIRE(resmpc_df_solve(q, n_t, 0, u0, &cost, &it) == RESMPC_ERR_NULL, "resmpc_df_solve(x0 = NULL)");
}
#endif

/* plain: resmpc_solve / resmpc_step; else resmpc_solve_with / resmpc_step_with(kind) */
static int solve_k(int plain, int kind, int q, int n_t, const double *x0, resmpc_solution *o)
{
    return plain ? resmpc_solve(q, n_t, x0, o) : resmpc_solve_with(kind, q, n_t, x0, o);
}

static int step_k(int plain, int kind, int q, const double *x0, resmpc_step_result *o)
{
    return plain ? resmpc_step(q, x0, o) : resmpc_step_with(kind, q, x0, o);
}

/* one horizon twice, the adaptive step, each horizon again; the step result in *r */
/* One call of each kind on the fuzzed arguments. resmpc_solve's result is checked against resmpc_step's result for
   the same horizon (bitwise: two computations of the same thing, which also checks repeatability), and on the
   chosen horizon; a second identical resmpc_solve (iterations and u bitwise too) runs where the step cannot vouch
   for it (a horizon the step stopped early, or another horizon chosen) and on inputs with flag bit 5. */
static void exercise(int plain, int kind, unsigned flags, int q, int n_t, const double *x0, resmpc_step_result *r)
{
    resmpc_solution so, so2;
    int k, ret, ret2, a, valid_h = n_t >= 1 && n_t <= RESMPC_N;

    prefill(&so, sizeof so, flags >> 5);
    ret = solve_k(plain, kind, q, n_t, x0, &so);
    check_solution(kind, q, n_t, x0, ret, &so);

    prefill(r, sizeof *r, flags >> 5);
    ret2 = step_k(plain, kind, q, x0, r);
    check_step(kind, q, x0, ret2, r);
    if (getenv("RESMPC_FUZZ_TRACE") != 0) {
        fprintf(stderr, "resmpc fuzz: feedback %d%s: solve %s; step %s n_t %d u %.17g, per horizon:", kind,
                plain ? " (plain)" : "", resmpc_status_name(so.status), resmpc_status_name(ret2), r->n_t, r->u[0]);
        for (k = 0; k < RESMPC_N; ++k) {
            fprintf(stderr, " %s", resmpc_status_name(r->status_h[k]));
        }
        fprintf(stderr, "\n");
    }
    if (!valid_h || r->status_h[n_t - 1] == RESMPC_DOMINATED || ret2 != RESMPC_OK || r->n_t != n_t
        || (flags & 0x20u)) {
        prefill(&so2, sizeof so2, (flags >> 5) + 1u);
        ret2 = solve_k(plain, kind, q, n_t, x0, &so2);
        FZ_REQUIRE(ret2 == ret && same_double(so2.cost, so.cost) && so2.iterations == so.iterations,
                   "resmpc_solve not repeatable: %d/%d cost %.17g/%.17g", ret, ret2, so.cost, so2.cost);
        for (a = 0; a < RESMPC_NU; ++a) {
            FZ_REQUIRE(same_double(so2.u[a], so.u[a]), "resmpc_solve not repeatable: u %.17g/%.17g", so.u[a],
                       so2.u[a]);
        }
    }
    if (valid_h && r->status_h[n_t - 1] == RESMPC_DOMINATED) {
        /* stopped early by its cost bound: the full solve has no solution (infeasible, or a solver failure the
           bound spared the step), or costs at least that bound and leaves the step's choice as it is */
        k = n_t - 1;
        FZ_REQUIRE(so.status == RESMPC_INFEASIBLE || so.status == RESMPC_ERR_SOLVER || so.status == RESMPC_ERR_ITER
                   || (so.status == RESMPC_OK && so.cost >= r->cost_h[k] - 1e-9 * (1.0 + fabs(so.cost))),
                   "horizon %d stopped at cost bound %.17g: resmpc_solve %d cost %.17g", n_t, r->cost_h[k],
                   so.status, so.cost);
        FZ_REQUIRE(tie_choice_with(r, k, so.status, so.cost) == r->n_t,
                   "horizon %d (resmpc_solve %d cost %.17g) would change the step's choice %d", n_t, so.status,
                   so.cost, r->n_t);
    } else if (valid_h) {
        k = n_t - 1;
        FZ_REQUIRE(so.status == r->status_h[k] && same_double(so.cost, r->cost_h[k]),
                   "horizon %d: resmpc_solve %d cost %.17g, resmpc_step %d cost %.17g", n_t, so.status,
                   so.cost, r->status_h[k], r->cost_h[k]);
    }
    if (r->status == RESMPC_OK && r->n_t >= 1 && r->n_t <= RESMPC_N) {
        k = r->n_t - 1;
        if (r->n_t != n_t) {                       /* else: so is that horizon's resmpc_solve */
            prefill(&so, sizeof so, flags >> 5);
            ret2 = solve_k(plain, kind, q, r->n_t, x0, &so);
            FZ_REQUIRE(ret2 == r->status_h[k] && same_double(so.cost, r->cost_h[k]),
                       "chosen horizon %d: resmpc_solve %d cost %.17g, resmpc_step %d cost %.17g", r->n_t, ret2,
                       so.cost, r->status_h[k], r->cost_h[k]);
        }
        for (a = 0; a < RESMPC_NU; ++a) {
            FZ_REQUIRE(same_double(so.u[a], r->u[a]), "chosen horizon %d: u %.17g vs %.17g", r->n_t,
                       so.u[a], r->u[a]);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader rd;
    unsigned flags, kb;
    int q, n_t, k, ret, kind;
    double x0[RESMPC_NX];
    resmpc_solution so;
    resmpc_step_result r, r2;

    rd.d = data;
    rd.n = size;
    rd.pos = 0;
    flags = fz_u8(&rd);
    q = fz_q(&rd, flags & 3u);
    n_t = fz_nt(&rd, (flags >> 2) & 3u);
    fz_state(&rd, x0);
    kb = fz_u8(&rd);                                /* feedback kind of the _with calls (absent: DEFAULT) */
    kind = (kb & 3u) == 3u ? (int)fz_i32(&rd) : (int)(kb & 3u);
    if (getenv("RESMPC_FUZZ_TRACE") != 0) {         /* replaying a crash: the decoded arguments */
        fprintf(stderr, "resmpc fuzz: flags 0x%02x q %d n_t %d kind %d x0", flags, q, n_t, kind);
        for (k = 0; k < RESMPC_NX; ++k) {
            fprintf(stderr, " %.17g", x0[k]);
        }
        fprintf(stderr, "\n");
    }

    exercise(1, RESMPC_FEEDBACK_DEFAULT, flags, q, n_t, x0, &r);
    if (fz_resolve(kind) != RESMPC_FEEDBACK_FULL) { /* the _with entry points (DF: covered by the above) */
        exercise(0, kind, flags, q, n_t, x0, &r2);
        if (kind == RESMPC_FEEDBACK_DEFAULT) {
            FZ_REQUIRE(r2.status == r.status && r2.n_t == r.n_t && same_double(r2.u[0], r.u[0])
                       && same_double(r2.cost, r.cost), "resmpc_step_with(DEFAULT) differs from resmpc_step");
        }
    }

    if (flags & 0x10u) {                            /* NULL pointers: a status, outputs defined */
        double ref[RESMPC_NU];
        fallback_ref(0, x0, 0, ref);
        prefill(&so, sizeof so, flags >> 5);
        ret = resmpc_solve(q, n_t, 0, &so);
        FZ_REQUIRE(ret == RESMPC_ERR_NULL && so.status == RESMPC_ERR_NULL, "resmpc_solve(x0 = NULL): %d", ret);
        check_input(so.u, "resmpc_solve(x0 = NULL)");
        check_fallback(so.u, ref, ret, "resmpc_solve(x0 = NULL)");
        FZ_REQUIRE(so.cost == 0.0 && so.iterations == 0, "resmpc_solve(x0 = NULL): cost/iterations not written");
        FZ_REQUIRE(resmpc_solve(q, n_t, x0, 0) == RESMPC_ERR_NULL, "resmpc_solve(out = NULL)");
        FZ_REQUIRE(resmpc_solve_with(kind, q, n_t, x0, 0) == RESMPC_ERR_NULL, "resmpc_solve_with(out = NULL)");
        prefill(&r, sizeof r, flags >> 5);
        ret = resmpc_step(q, 0, &r);
        FZ_REQUIRE(ret == RESMPC_ERR_NULL && r.status == RESMPC_ERR_NULL && r.n_t == 0 && r.q == q && r.cost == 0.0,
                   "resmpc_step(x0 = NULL): %d", ret);
        check_input(r.u, "resmpc_step(x0 = NULL)");
        check_fallback(r.u, ref, ret, "resmpc_step(x0 = NULL)");
        for (k = 0; k < RESMPC_N; ++k) {
            FZ_REQUIRE(r.status_h[k] == RESMPC_ERR_NULL && r.cost_h[k] == 0.0, "resmpc_step(x0 = NULL): horizon %d",
                       k + 1);
        }
        FZ_REQUIRE(resmpc_step(q, x0, 0) == RESMPC_ERR_NULL, "resmpc_step(out = NULL)");
        FZ_REQUIRE(resmpc_step_with(kind, q, x0, 0) == RESMPC_ERR_NULL, "resmpc_step_with(out = NULL)");
    }
    FZ_REQUIRE(resmpc_status_name(n_t) != 0 && resmpc_status_name(q) != 0, "resmpc_status_name returned NULL");
    FZ_REQUIRE(resmpc_default_feedback() == (resmpc_has_df() ? RESMPC_FEEDBACK_FULL
                                             : (resmpc_has_ff() ? RESMPC_FEEDBACK_FIXED : 0)),
               "resmpc_default_feedback %d", resmpc_default_feedback());
#if RESMPC_WITH_DF
    if (flags & 0x80u) {                            /* the per-horizon DF solver on raw arguments */
        check_df_direct(q, n_t, x0);
    }
#endif
    return 0;
}
