"""Long agreement campaign (`make agreement` -> build/agreement/agreement.json). Not part of `make test`.

Every generated (q, N_t >= 2) pair of the sets: SAMPLES seeded x0 (tests/test_c_df.py `_samples`: uniform
in X shrunk towards the origin, so inside and outside the feasible regions), C resmpc_df_solve (library
built like tests/test_c_df.py from the same emit + OSQP generator) against the Python reference
(Clarabel 1e-10). Per pair: samples, verdict mismatches (each with the LP minimal bound violation of the
reference problem at that x0 as the margin), solver failures (ERR_ITER / ERR_SOLVER), max |du|/(1+|u|),
max cost rel error, C and reference median / max time, C iterations median / max.
"""
from __future__ import annotations

import argparse
import ctypes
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
    from test_c_df import _samples, build_df_library
    from resmpc.codegen import df_osqp
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.reference import ReferenceSolver
    TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13, tol_ktratio=1e-12, max_iter=400)
    sets = load_sets(a.sets)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.pairs:
        pairs = [tuple(int(v) for v in s.split(",")) for s in a.pairs.split(";")]
    else:
        pairs = [(int(p.q), h) for p in sets.points if p.certified for h in range(2, int(sets.N) + 1)]
    lib, man = build_df_library(sets, out / "lib", pairs)
    so = ctypes.CDLL(str(lib))
    f = so.resmpc_df_solve
    D = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [ctypes.c_int, ctypes.c_int, D, D, D, ctypes.POINTER(ctypes.c_int)]
    f.restype = ctypes.c_int
    ref = ReferenceSolver(sets)
    # arbiter for |du| above the target: the reference's 1e-10 gap leaves ~1e-5 absolute on costs ~1e5,
    # so a disagreement is re-judged against the same problem solved at 1e-14 (as tests/test_c_ff.py)
    tight = ReferenceSolver(sets, settings=TIGHT)
    solvable = {tuple(x) for x in man["solvable"]}
    rows = []
    t_all = time.time()
    for q, h in pairs:
        if (q, h) not in solvable:
            continue
        qp = ref.problem(q, h)
        tc, tr, its = [], [], []
        worst_u = worst_c = 0.0
        fails, wrong, arbitrated = [], [], []
        n_ok = n_inf = 0
        for x0 in _samples(sets, q, h, a.samples):
            x = np.ascontiguousarray(x0, dtype=float)
            u = np.zeros(int(sets.m))
            c = ctypes.c_double()
            it = ctypes.c_int()
            t = time.perf_counter()
            st = f(q, h, x.ctypes.data_as(D), u.ctypes.data_as(D), ctypes.byref(c), ctypes.byref(it))
            tc.append(time.perf_counter() - t)
            its.append(it.value)
            t = time.perf_counter()
            r = ref.solve_one(q, h, x)
            tr.append(time.perf_counter() - t)
            if st not in (0, 1):
                fails.append(dict(x0=x.tolist(), status=st, ref=r.status, iterations=it.value))
                continue
            if (st == 0) != (r.status == "ok"):
                wrong.append(dict(x0=x.tolist(), status=st, ref=r.status, ref_detail=r.detail,
                                  lp_min_violation=df_osqp.min_violation(qp, x)))
                continue
            if st == 0:
                n_ok += 1
                du = float(np.max(np.abs(u - r.v[0]) / (1 + np.abs(r.v[0]))))
                if du > 1e-6:
                    rt = tight.solve_one(q, h, x)
                    du_t = float(np.max(np.abs(u - rt.v[0]) / (1 + np.abs(rt.v[0])))) if rt.status == "ok" else du
                    arbitrated.append(dict(x0=x.tolist(), du_default=du, du_tight=du_t,
                                           ref_default_vs_tight=float(np.max(np.abs(r.v[0] - rt.v[0])))
                                           if rt.status == "ok" else None))
                    du = du_t
                worst_u = max(worst_u, du)
                worst_c = max(worst_c, abs(c.value - r.cost) / (1 + abs(r.cost)))
            else:
                n_inf += 1
        row = dict(q=q, n_t=h, n_var=qp.n_var, n_row=qp.n_row, samples=a.samples, feasible=n_ok, infeasible=n_inf,
                   verdict_mismatches=len(wrong), solver_failures=len(fails), max_du_rel=worst_u,
                   max_cost_rel=worst_c, c_median_ms=statistics.median(tc) * 1e3, c_max_ms=max(tc) * 1e3,
                   ref_median_ms=statistics.median(tr) * 1e3, ref_max_ms=max(tr) * 1e3,
                   c_iter_median=statistics.median(its), c_iter_max=max(its), mismatches=wrong, failures=fails,
                   arbitrated=arbitrated)
        print(json.dumps({k: v for k, v in row.items() if k not in ("mismatches", "failures", "arbitrated")}),
              flush=True)
        rows.append(row)
    tot = dict(pairs=len(rows), samples=sum(r["samples"] for r in rows),
               verdict_mismatches=sum(r["verdict_mismatches"] for r in rows),
               solver_failures=sum(r["solver_failures"] for r in rows),
               max_du_rel=max((r["max_du_rel"] for r in rows), default=0.0),
               max_cost_rel=max((r["max_cost_rel"] for r in rows), default=0.0),
               never_feasible=man["never"], seconds=time.time() - t_all)
    (out / "agreement.json").write_text(json.dumps(dict(sets=a.sets, total=tot, rows=rows,
                                                        osqp_settings=df_osqp.OSQP_SETTINGS,
                                                        polish=df_osqp.POLISH), indent=1) + "\n")
    print(json.dumps(tot))
    bad = tot["verdict_mismatches"] + tot["solver_failures"]
    return 0 if bad == 0 and tot["max_du_rel"] <= 1e-6 and tot["max_cost_rel"] <= 1e-6 else 1


if __name__ == "__main__":
    raise SystemExit(main())
