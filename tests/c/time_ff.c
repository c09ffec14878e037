/* Timing of the fixed-feedback horizons (resmpc_ff_solve, DAQP) and of a full step over all horizons
 * (N_t = 1 clip via resmpc_solve + resmpc_ff_solve for N_t = 2..N). Not a test:
 * `resmpc_ff_time [FILE [REPEAT]]` (REPEAT = 1 for `valgrind --tool=callgrind`: instruction counts).
 *
 * States: FILE (lines "q x_1 .. x_n", e.g. closed-loop states) or, without FILE, per certified q up to
 * SAMPLES seeded states from X shrunk towards the origin (radius factor r^2) that are feasible for
 * some horizon (FILE "-": these). Every state is timed REPEAT times (default 20); its time is the minimum over the repeats (removes
 * preemption by the other processes); reported: median and max over the states, and the raw maximum
 * over every single call. One line per q; the "all" columns are the full step. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "resmpc.h"
#include "resmpc_data.h"
#include "resmpc_ff.h"

#define SAMPLES 1000
#define CANDIDATES 20000
#define REPEAT_DEFAULT 20
#define MAXS 20000

static double xs[MAXS][RESMPC_NX];
static int qs[MAXS];
static double t_h[RESMPC_N + 1][MAXS], t_all[MAXS];

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int k)
{
    qsort(v, (size_t)k, sizeof(double), cmp);
    return k ? (k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2])) : 0.0;
}

static double vmax(const double *v, int k)
{
    double m = 0.0;
    int i;
    for (i = 0; i < k; ++i) m = v[i] > m ? v[i] : m;
    return m;
}

/* one full step: clip + every fixed-feedback horizon; returns the number of feasible horizons */
static int all_horizons(int q, const double *x0, double *sink, int *maxit)
{
    resmpc_solution so;
    double u, c;
    int h, it, nf = 0;
    nf += resmpc_solve(q, 1, x0, &so) == RESMPC_OK;
    *sink += so.u[0];
    for (h = 2; h <= RESMPC_N; ++h) {
        nf += resmpc_ff_solve(q, h, x0, &u, &c, &it) == RESMPC_OK;
        *sink += u + c;
        if (it > *maxit) *maxit = it;
    }
    return nf;
}

int main(int argc, char **argv)
{
    unsigned long st = 12345UL;
    int ns = 0, q, i, k, h, s, repeat = REPEAT_DEFAULT, from_file = argc > 1 && argv[1][0] != '-';
    double sink = 0.0, worst_all = 0.0, med_all_max = 0.0;
    if (argc > 2) repeat = atoi(argv[2]) > 0 ? atoi(argv[2]) : 1;
    if (from_file) {                     /* states from a file */
        FILE *f = fopen(argv[1], "r");
        if (!f) { fprintf(stderr, "cannot open %s\n", argv[1]); return 1; }
        while (ns < MAXS && fscanf(f, "%d", &qs[ns]) == 1) {
            for (s = 0; s < RESMPC_NX; ++s) if (fscanf(f, "%lf", &xs[ns][s]) != 1) { fclose(f); return 1; }
            ++ns;
        }
        fclose(f);
    }
    printf("DAQP fixed-feedback horizons; times in microseconds (per state: min over %d repeats)\n", repeat);
    printf("  q  states  maxit");
    for (h = 2; h <= RESMPC_N; ++h) printf("   N_t=%d med/max", h);
    printf("   all med / max / raw max\n");
    for (q = 0; q < RESMPC_NQ; ++q) {
        int nq = 0, maxit = 0, c;
        double raw = 0.0;
        static double x[MAXS][RESMPC_NX];
        if (!resmpc_points[q].certified) continue;
        if (from_file) {
            for (i = 0; i < ns; ++i) if (qs[i] == q) { for (s = 0; s < RESMPC_NX; ++s) x[nq][s] = xs[i][s]; ++nq; }
        } else {
            for (c = 0; c < CANDIDATES && nq < SAMPLES; ++c) {
                double r;
                st = (st * 1103515245UL + 12345UL) & 0x7fffffffUL;
                r = (double)st / 2147483648.0;
                for (s = 0; s < RESMPC_NX; ++s) {
                    double f;
                    st = (st * 1103515245UL + 12345UL) & 0x7fffffffUL;
                    f = (double)st / 2147483648.0;
                    x[nq][s] = r * r * (resmpc_x_min[s] + (resmpc_x_max[s] - resmpc_x_min[s]) * f);
                }
                if (all_horizons(q, x[nq], &sink, &maxit) > 0) ++nq;
            }
        }
        if (!nq) continue;
        for (i = 0; i < nq; ++i) {
            for (h = 1; h <= RESMPC_N; ++h) t_h[h][i] = 1e30;
            t_all[i] = 1e30;
            for (k = 0; k < repeat; ++k) {
                double t0, t1, u, cc;
                int it;
                for (h = 2; h <= RESMPC_N; ++h) {
                    t0 = now();
                    resmpc_ff_solve(q, h, x[i], &u, &cc, &it);
                    t1 = now() - t0;
                    sink += u;
                    if (t1 < t_h[h][i]) t_h[h][i] = t1;
                    if (it > maxit) maxit = it;
                }
                t0 = now();
                all_horizons(q, x[i], &sink, &maxit);
                t1 = now() - t0;
                if (t1 < t_all[i]) t_all[i] = t1;
                if (t1 > raw) raw = t1;
            }
        }
        printf("%3d  %6d  %5d", q, nq, maxit);
        for (h = 2; h <= RESMPC_N; ++h) {
            double mx = vmax(t_h[h], nq);
            printf("   %6.3f/%6.3f", 1e6 * median(t_h[h], nq), 1e6 * mx);
        }
        {
            double mx = vmax(t_all, nq), md = median(t_all, nq);
            printf("   %6.3f / %6.3f / %6.3f\n", 1e6 * md, 1e6 * mx, 1e6 * raw);
            if (mx > worst_all) worst_all = mx;
            if (md > med_all_max) med_all_max = md;
        }
    }
    printf("largest median of a full step %.3f us, largest per-state max %.3f us  [sink %g]\n",
           1e6 * med_all_max, 1e6 * worst_all, sink);
    return 0;
}
