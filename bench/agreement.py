"""Long agreement campaign (`make agreement` -> build/agreement/agreement.json). Not part of `make test`.

Every generated (q, N_t >= 2) pair of the sets: SAMPLES seeded x0 (tests/c/test_c_df.py `samples`: uniform
in X shrunk towards the origin, so inside and outside the feasible regions), the C constraint-generation
solver (library built like tests/c/test_c_df.py from codegen/c/resmpc_df.c + the df_tables data) against
Clarabel on the full standard form at 1e-14 and the Python CG solver (runtime/control/df_reference.py). Per pair:
verdict mismatches (each with the LP margin of the full problem at that x0), solver failures
(ERR_ITER / ERR_SOLVER, each with its LP margin), max |du|/(1+|u|), max cost rel error, C time
median / max, rounds / cuts max.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--out", default=str(ROOT / "build" / "agreement"))
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--pairs", default="", help="q,n;q,n (default: every generated pair)")
    a = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from test_c_df import TIGHT, DFLib, build_df_library, samples
    from resmpc.codegen import df_tables
    from resmpc.offline import df_rows as dr
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.control import df_reference as df_ref
    from resmpc.runtime.control.reference import ReferenceSolver
    sets = load_sets(a.sets)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.pairs:
        pairs = [tuple(int(v) for v in s.split(",")) for s in a.pairs.split(";")]
    else:
        pairs = [(int(p.q), h) for p in sets.points if p.certified for h in range(2, int(sets.N) + 1)]
    lib_path, man = build_df_library(sets, out / "lib", pairs)
    lib = DFLib(lib_path, int(sets.m))
    tight = ReferenceSolver(sets, settings=TIGHT)
    rows_out = []
    t_all = time.time()
    for q, h in pairs:
        qp = tight.problem(q, h)
        rows = dr.df_rows(sets, sets.points[q], h)
        tc, rounds, cuts = [], [], []
        worst_u = worst_c = 0.0
        fails, wrong = [], []
        n_ok = n_inf = 0
        for x0 in samples(sets, q, h, a.samples):
            x = np.ascontiguousarray(x0, dtype=float)
            t = time.perf_counter()
            st, u, c, it = lib.solve(q, h, x)
            tc.append(time.perf_counter() - t)
            r_, k_, _ = lib.info()
            rounds.append(r_); cuts.append(k_)
            r = tight.solve_one(q, h, x)
            py = df_ref.solve(rows, x)
            if st not in (0, 1):
                fails.append(dict(x0=x.tolist(), status=st, ref=r.status, py=py.status,
                                  lp_margin=dr.min_violation(qp, x)))
                continue
            if (st == 0) != (r.status == "ok") or (st == 0) != (py.status == "ok"):
                wrong.append(dict(x0=x.tolist(), status=st, ref=r.status, py=py.status,
                                  lp_margin=dr.min_violation(qp, x)))
                continue
            if st == 0:
                n_ok += 1
                worst_u = max(worst_u, float(np.max(np.abs(u - r.v[0]) / (1 + np.abs(r.v[0])))),
                              float(np.max(np.abs(u - py.v[0]) / (1 + np.abs(py.v[0])))))
                worst_c = max(worst_c, abs(c - r.cost) / (1 + abs(r.cost)))
            else:
                n_inf += 1
        row = dict(q=q, n_t=h, nz=rows.nz, robust_rows=rows.nr, samples=a.samples, feasible=n_ok,
                   infeasible=n_inf, verdict_mismatches=len(wrong), solver_failures=len(fails),
                   err_iter=sum(1 for f in fails if f["status"] == 7), max_du_rel=worst_u, max_cost_rel=worst_c,
                   c_median_us=statistics.median(tc) * 1e6, c_max_us=max(tc) * 1e6,
                   rounds_median=statistics.median(rounds), rounds_max=max(rounds), cuts_max=max(cuts),
                   mismatches=wrong, failures=fails)
        print(json.dumps({k: v for k, v in row.items() if k not in ("mismatches", "failures")}), flush=True)
        rows_out.append(row)
    tot = dict(pairs=len(rows_out), samples=sum(r["samples"] for r in rows_out),
               verdict_mismatches=sum(r["verdict_mismatches"] for r in rows_out),
               solver_failures=sum(r["solver_failures"] for r in rows_out),
               err_iter=sum(r["err_iter"] for r in rows_out),
               max_du_rel=max((r["max_du_rel"] for r in rows_out), default=0.0),
               max_cost_rel=max((r["max_cost_rel"] for r in rows_out), default=0.0),
               rounds_max=max((r["rounds_max"] for r in rows_out), default=0),
               cuts_max=max((r["cuts_max"] for r in rows_out), default=0), seconds=time.time() - t_all)
    (out / "agreement.json").write_text(json.dumps(dict(sets=a.sets, total=tot, rows=rows_out,
                                                        settings=df_tables.SETTINGS), indent=1) + "\n")
    print(json.dumps(tot))
    bad = tot["verdict_mismatches"] + tot["solver_failures"]
    return 0 if bad == 0 and tot["max_du_rel"] <= 1e-8 and tot["max_cost_rel"] <= 1e-8 else 1


if __name__ == "__main__":
    raise SystemExit(main())
