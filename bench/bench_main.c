/* Pure-C timing loop for the generated controller (benchmark harness for bench/bench.py, not product
 * code: uses stdio). Linked against build/c/libresmpc.a (+ libresmpc_daqp.a, -lm).
 *
 *   bench_c MODE X0_FILE REPS [callgrind | cpu]
 *
 * MODE    clip : resmpc_solve(q, 1, x0, &sol)                               (N_t = 1, interval clip)
 *         ff   : resmpc_step_with(RESMPC_FEEDBACK_FIXED, q, x0, &res)       (full step, fixed feedback)
 *         df   : resmpc_step_with(RESMPC_FEEDBACK_FULL, q, x0, &res)        (full step, disturbance feedback)
 *         dfw  : resmpc_step_ws(&warm, RESMPC_FEEDBACK_FULL, q, x0, &res)  (full step, DF warm-started from
 *                the previous state's cut pools, as resmpc_control does; the pools are emptied when q changes
 *                and at the start of every pass, so every pass sees the same sequence)
 *         dfh / ffh : resmpc_solve_with(FULL / FIXED, q, h, x0, &sol) for every h = 2..N with a generated
 *                solver (resmpc_df_available / resmpc_ff_available == 1): the horizons of a step one by one
 * X0_FILE raw little-endian doubles, one record (q, x_1 .. x_NX) per state (q stored as a double).
 * REPS    passes over all the states, in file order (consecutive calls are different states). The time of
 *         pass 1 is the "single-shot" time of a state, the minimum over the REPS passes its "min-of-k" time.
 *
 * Output (stdout, one line each):
 *   avail Q H DF FF          per q in the file and H = 2..N: resmpc_df_available / resmpc_ff_available
 *   state I Q STATUS N_T SINGLE_NS MIN_NS MAX_NS
 *                            per state, in file order (STATUS / N_T of the last call; times in ns,
 *                            clock_gettime(CLOCK_MONOTONIC) around the one call)
 *   hor I Q H STATUS ITERATIONS SINGLE_NS MIN_NS
 *                            dfh / ffh instead of "state": per state and horizon
 *   done CALLS SINK
 *
 * With the 5th argument "cpu" the times are the calling thread's CPU time (CLOCK_THREAD_CPUTIME_ID) instead of
 * CLOCK_MONOTONIC: time the process spent preempted on a loaded machine is not counted (bench/df_near.py).
 *
 * With the 5th argument "callgrind" (run under valgrind --tool=callgrind --collect-atstart=no):
 * one pass, collection switched on only around each call (CALLGRIND_TOGGLE_COLLECT) and the counters
 * dumped after the last state of every q (CALLGRIND_DUMP_STATS_AT("bench MODE q=Q n=COUNT")), so each dump
 * holds exactly the instructions executed inside the library calls of that q.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "resmpc.h"
#ifdef BENCH_CALLGRIND
#include <valgrind/callgrind.h>
#else
#define CALLGRIND_TOGGLE_COLLECT
#define CALLGRIND_DUMP_STATS_AT(s) ((void)(s))
#endif

int resmpc_df_available(int q, int n_t);   /* generated_c/resmpc_df.h, resmpc_ff.h */
int resmpc_ff_available(int q, int n_t);

#define MAXS 20000
#define REC (1 + RESMPC_NX)

static double xs[MAXS][RESMPC_NX];
static int qs[MAXS], st_last[MAXS], nt_last[MAXS];
static double t_single[MAXS], t_min[MAXS], t_max[MAXS];
static double th_single[MAXS][RESMPC_N + 1], th_min[MAXS][RESMPC_N + 1];
static int sth[MAXS][RESMPC_N + 1], ith[MAXS][RESMPC_N + 1];

static clockid_t clk = CLOCK_MONOTONIC;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(clk, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

enum { M_CLIP, M_FF, M_DF, M_DFH, M_FFH, M_DFW };

static resmpc_warm warm;    /* dfw: the cut pools carried from state to state */

/* one library call; returns the status, writes n_t (clip: 1 when solved) and adds u to *sink */
static int call(int mode, int q, const double *x0, int *n_t, double *sink)
{
    int st;
    if (mode == M_CLIP) {
        resmpc_solution so;
        st = resmpc_solve(q, 1, x0, &so);
        *n_t = st == RESMPC_OK;
        *sink += so.u[0];
    } else {
        resmpc_step_result r;
        st = resmpc_step_ws(mode == M_DFW ? &warm : 0, mode == M_FF ? RESMPC_FEEDBACK_FIXED : RESMPC_FEEDBACK_FULL,
                            q, x0, &r);
        *n_t = r.n_t;
        *sink += r.u[0];
    }
    return st;
}

int main(int argc, char **argv)
{
    static double buf[MAXS * REC];
    int mode, reps, ns, i, r, h, cg, calls = 0;
    double sink = 0.0;
    FILE *f;
    if (argc < 4) {
        fprintf(stderr, "usage: %s clip|ff|df|dfw|dfh|ffh X0_FILE REPS [callgrind|cpu]\n", argv[0]);
        return 2;
    }
    if (!strcmp(argv[1], "clip")) mode = M_CLIP;
    else if (!strcmp(argv[1], "ff")) mode = M_FF;
    else if (!strcmp(argv[1], "df")) mode = M_DF;
    else if (!strcmp(argv[1], "dfh")) mode = M_DFH;
    else if (!strcmp(argv[1], "ffh")) mode = M_FFH;
    else if (!strcmp(argv[1], "dfw")) mode = M_DFW;
    else { fprintf(stderr, "unknown mode %s\n", argv[1]); return 2; }
    reps = atoi(argv[3]);
    if (reps < 1) reps = 1;
    cg = argc > 4 && !strcmp(argv[4], "callgrind");
    if (argc > 4 && !strcmp(argv[4], "cpu")) clk = CLOCK_THREAD_CPUTIME_ID;
    if (mode == M_DFH || mode == M_FFH) cg = 0;
    if (cg) reps = 1;
    f = fopen(argv[2], "rb");
    if (!f) { fprintf(stderr, "cannot open %s\n", argv[2]); return 2; }
    ns = (int)(fread(buf, sizeof(double), (size_t)MAXS * REC, f) / REC);
    fclose(f);
    for (i = 0; i < ns; ++i) {
        int s;
        qs[i] = (int)buf[i * REC];
        for (s = 0; s < RESMPC_NX; ++s) xs[i][s] = buf[i * REC + 1 + s];
        t_min[i] = 1e300;
        t_max[i] = 0.0;
    }
    for (i = 0; i < ns; ++i)
        if (i == 0 || qs[i] != qs[i - 1])
            for (h = 2; h <= RESMPC_N; ++h)
                printf("avail %d %d %d %d\n", qs[i], h, resmpc_has_df() ? resmpc_df_available(qs[i], h) : 0,
                       resmpc_has_ff() ? resmpc_ff_available(qs[i], h) : 0);
    if (mode == M_DFH || mode == M_FFH) {        /* the horizons of a step one by one */
        int fb = mode == M_DFH ? RESMPC_FEEDBACK_FULL : RESMPC_FEEDBACK_FIXED;
        for (r = 0; r < reps; ++r)
            for (i = 0; i < ns; ++i)
                for (h = 2; h <= RESMPC_N; ++h) {
                    resmpc_solution so;
                    double a, t;
                    if ((mode == M_DFH ? (resmpc_has_df() ? resmpc_df_available(qs[i], h) : 0)
                                       : (resmpc_has_ff() ? resmpc_ff_available(qs[i], h) : 0)) != 1)
                        continue;
                    a = now_ns();
                    sth[i][h] = resmpc_solve_with(fb, qs[i], h, xs[i], &so);
                    t = now_ns() - a;
                    ith[i][h] = so.iterations;
                    sink += so.u[0];
                    if (r == 0 || t < th_min[i][h]) th_min[i][h] = t;
                    if (r == 0) th_single[i][h] = t;
                    ++calls;
                }
        for (i = 0; i < ns; ++i)
            for (h = 2; h <= RESMPC_N; ++h)
                if ((mode == M_DFH ? (resmpc_has_df() ? resmpc_df_available(qs[i], h) : 0)
                                   : (resmpc_has_ff() ? resmpc_ff_available(qs[i], h) : 0)) == 1)
                    printf("hor %d %d %d %d %d %.0f %.0f\n", i, qs[i], h, sth[i][h], ith[i][h], th_single[i][h],
                           th_min[i][h]);
        printf("done %d %g\n", calls, sink);
        return 0;
    }
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < ns; ++i) {
            double a, b, t;
            int nt;
            if (i == 0 || qs[i] != qs[i - 1]) (void)resmpc_warm_reset(&warm);
            if (cg) {
                CALLGRIND_TOGGLE_COLLECT;
                st_last[i] = call(mode, qs[i], xs[i], &nt, &sink);
                CALLGRIND_TOGGLE_COLLECT;
                if (i + 1 == ns || qs[i + 1] != qs[i]) {
                    char tag[96];
                    int k = i, cnt = 0;
                    while (k >= 0 && qs[k] == qs[i]) { ++cnt; --k; }
                    sprintf(tag, "bench %s q=%d n=%d", argv[1], qs[i], cnt);
                    CALLGRIND_DUMP_STATS_AT(tag);
                }
                a = b = 0.0;
            } else {
                a = now_ns();
                st_last[i] = call(mode, qs[i], xs[i], &nt, &sink);
                b = now_ns();
            }
            nt_last[i] = nt;
            t = b - a;
            if (r == 0) t_single[i] = t;
            if (t < t_min[i]) t_min[i] = t;
            if (t > t_max[i]) t_max[i] = t;
            ++calls;
        }
    }
    for (i = 0; i < ns; ++i)
        printf("state %d %d %d %d %.0f %.0f %.0f\n", i, qs[i], st_last[i], nt_last[i], t_single[i], t_min[i],
               t_max[i]);
    printf("done %d %g\n", calls, sink);
    return 0;
}
