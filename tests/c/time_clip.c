/* Timing of the generated N_t = 1 clip and of resmpc_step (not a test; `resmpc_ctime`). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "resmpc.h"
#include "resmpc_data.h"

#define SAMPLES 2000
#define REPEAT 50

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    static double xs[SAMPLES][RESMPC_NX];
    unsigned long st = 1UL;
    int q, i, k, s, nfeas;
    double sink = 0.0, t0, t_all, t_step, t_feas, wsum = 0.0, wstep = 0.0;
    int ncert = 0;
    printf("  q  rows  feasible  solve(n_t=1) ns/call  (x0 near origin)  step ns/call\n");
    for (q = 0; q < RESMPC_NQ; ++q) {
        resmpc_solution so;
        resmpc_step_result r;
        if (!resmpc_points[q].certified) {
            continue;
        }
        for (i = 0; i < SAMPLES; ++i) {   /* half from 10 % of X (mostly feasible), half from X */
            for (s = 0; s < RESMPC_NX; ++s) {
                double f;
                st = (st * 1103515245UL + 12345UL) & 0x7fffffffUL;
                f = (double)st / 2147483648.0;
                xs[i][s] = (i % 2 ? 1.0 : 0.1) * (resmpc_x_min[s] + (resmpc_x_max[s] - resmpc_x_min[s]) * f);
            }
        }
        nfeas = 0;
        t0 = now();
        for (k = 0; k < REPEAT; ++k) {
            for (i = 0; i < SAMPLES; ++i) {
                resmpc_solve(q, 1, xs[i], &so);
                sink += so.u[0];
            }
        }
        t_all = (now() - t0) / (REPEAT * SAMPLES);
        t0 = now();
        for (k = 0; k < REPEAT; ++k) {
            for (i = 0; i < SAMPLES; i += 2) {
                resmpc_solve(q, 1, xs[i], &so);
                sink += so.u[0];
            }
        }
        t_feas = (now() - t0) / (REPEAT * (SAMPLES / 2));
        for (i = 0; i < SAMPLES; ++i) {
            nfeas += resmpc_solve(q, 1, xs[i], &so) == RESMPC_OK;
        }
        t0 = now();
        k = 0;
        do {                              /* at least 0.1 s (the DF horizons take milliseconds) */
            resmpc_step(q, xs[k % SAMPLES], &r);
            sink += r.u[0];
            ++k;
        } while (now() - t0 < 0.1 || k < 100);
        t_step = (now() - t0) / k;
        printf("%3d  %4d  %8d  %20.1f  %18.1f  %12.1f\n", q, resmpc_points[q].n_rows, nfeas, 1e9 * t_all,
               1e9 * t_feas, 1e9 * t_step);
        wsum += t_feas;
        wstep += t_step;
        ++ncert;
    }
    printf("DF horizons %s\n", resmpc_has_df() ? "compiled in" : "not compiled in (N_t = 1 only)");
    printf("mean over %d certified points: solve(n_t=1) %.1f ns (near-origin x0), step %.1f ns  [sink %g]\n",
           ncert, 1e9 * wsum / ncert, 1e9 * wstep / ncert, sink);
    return 0;
}
