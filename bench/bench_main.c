/* Pure-C timing loop for resmpc_df_solve (benchmark harness, not product code: uses stdio).
   usage: bench_df Q N_T X0_FILE REPS   (X0_FILE: raw little-endian doubles, 3 per state)
   prints one JSON object: per-call median / max in microseconds over all x0 and reps. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "resmpc_df.h"

static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }

int main(int argc, char **argv)
{
  static double x0[3 * 4096], t[4096 * 8];
  int q, h, reps, n = 0, i, r, k = 0, nok = 0, itmax = 0, st;
  double u, c, tmax = 0.0;
  FILE *f;
  if (argc < 5) return 2;
  q = atoi(argv[1]); h = atoi(argv[2]); reps = atoi(argv[4]);
  if (reps > 8) reps = 8;
  f = fopen(argv[3], "rb");
  if (!f) return 2;
  n = (int)(fread(x0, sizeof(double), 3 * 4096, f) / 3);
  fclose(f);
  for (r = 0; r < reps; ++r)
    for (i = 0; i < n; ++i) {
      struct timespec a, b;
      int it;
      clock_gettime(CLOCK_MONOTONIC, &a);
      st = resmpc_df_solve(q, h, &x0[3 * i], &u, &c, &it);
      clock_gettime(CLOCK_MONOTONIC, &b);
      t[k] = (double)(b.tv_sec - a.tv_sec) * 1e6 + (double)(b.tv_nsec - a.tv_nsec) * 1e-3;
      if (t[k] > tmax) tmax = t[k];
      if (r == 0 && st == 0) ++nok;
      if (it > itmax) itmax = it;
      ++k;
    }
  qsort(t, (size_t)k, sizeof(double), cmp);
  printf("{\"q\": %d, \"n_t\": %d, \"calls\": %d, \"feasible\": %d, \"median_us\": %.3f, \"max_us\": %.3f, \"max_iter\": %d}\n",
         q, h, k, nok, k ? t[k / 2] : 0.0, tmax, itmax);
  return 0;
}
