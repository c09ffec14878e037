"""DF benchmark (`make bench` -> build/bench/bench.json). Not a test.

x0: states visited by the reference controller (ReferenceSolver.solve, nominal model A_tau, B_tau)
in closed loop from seeded initial states, per grid point q. On the same x0 per (q, N_t):
generated C resmpc_df_solve in a pure-C loop (bench_main.c), the Python reference (Clarabel 1e-10),
CasADi qpsol('nlpsol', ipopt) on the same QP, OSQP from Python (same settings, its own polish).
Plus valgrind callgrind instruction counts of the pure-C loop (one pass over the x0).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[1]


def build(sets_path: Path, out: Path) -> Path:
    from resmpc.codegen import df_osqp
    from resmpc.offline.artifact import load_sets
    gen = ROOT / "generated_c"
    man = json.loads((gen / "resmpc_df_manifest.json").read_text())
    osq = out / "osqp_df"
    stamp = osq / "workspaces.txt"
    if not stamp.exists() or stamp.stat().st_mtime < (gen / "resmpc_df_manifest.json").stat().st_mtime:
        files = df_osqp.osqp_generate(load_sets(sets_path), osq, [tuple(x) for x in man["solvable"]])
        (osq / "workspaces.txt").write_text("".join(f + "\n" for f in files))
    obj = out / "obj"
    obj.mkdir(parents=True, exist_ok=True)
    objs = []
    inc = ["-I", str(osq / "inc" / "public"), "-I", str(osq / "inc" / "private"), "-I", str(osq)]
    for f in sorted((osq / "src").glob("*.c")) + sorted(osq.glob("*_workspace.c")):
        o = obj / f"osqp_{f.stem}.o"
        if not o.exists() or o.stat().st_mtime < f.stat().st_mtime:
            subprocess.run(["gcc", "-O2", "-w", *inc, "-c", str(f), "-o", str(o)], check=True)
        objs.append(o)
    for f in sorted(gen.glob("resmpc_df*.c")) + [ROOT / "bench" / "bench_main.c"]:
        o = obj / f"{f.stem}.o"
        flags = ["-std=c99", "-O2", "-Wall", "-Wextra"] + (["-pedantic", "-Werror"] if f.name != "bench_main.c" else [])
        subprocess.run(["gcc", *flags, "-I", str(gen), "-I", str(osq / "inc" / "public"), "-c", str(f), "-o", str(o)],
                       check=True)
        objs.append(o)
    exe = out / "bench_df"
    subprocess.run(["gcc", "-o", str(exe), *map(str, objs), "-lm"], check=True)
    return exe


def closed_loop_states(sets, ref, q, n_traj, steps, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    xs = []
    tries = 0
    while len(xs) < n_traj * steps and tries < 50 * n_traj:
        tries += 1
        x = (lo + (hi - lo) * rng.random(lo.size)) * rng.random() ** 2
        if not ref.feasible(q, x):
            continue
        for _ in range(steps):
            xs.append(x.copy())
            r = ref.solve(q, x)
            x = np.clip(A @ x + B @ np.asarray(r.u, float).reshape(-1), lo, hi)
    return np.array(xs)


def timeit(fn, xs):
    ts = []
    for x in xs:
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts) * 1e6, max(ts) * 1e6


def ipopt_solver(qp):
    import casadi as ca
    P = sp.csc_matrix(qp.P)
    A = sp.csc_matrix(qp.A)
    H = ca.DM(ca.Sparsity(P.shape[0], P.shape[1], P.indptr.tolist(), P.indices.tolist()), P.data)
    Am = ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data)
    S = ca.conic("S", "nlpsol", {"h": H.sparsity(), "a": Am.sparsity()},
                 {"nlpsol": "ipopt", "nlpsol_options": {"ipopt.print_level": 0, "print_time": False,
                                                        "ipopt.sb": "yes"}, "error_on_fail": False})
    from resmpc.offline import qp as qpmod

    def solve(x0):
        l, u = qpmod.bounds(qp, x0)
        return S(h=H, g=qp.q, a=Am, lba=np.where(np.isfinite(l), l, -1e20), uba=np.where(np.isfinite(u), u, 1e20))
    return solve


def osqp_py(qp):
    import osqp
    from resmpc.codegen.df_osqp import OSQP_SETTINGS
    from resmpc.offline import qp as qpmod
    l, u = qpmod.bounds(qp, np.zeros(qp.n))
    m = osqp.OSQP()
    st = dict(OSQP_SETTINGS)
    st["polishing"] = True
    m.setup(sp.triu(qp.P).tocsc(), qp.q, qp.A.tocsc(), np.maximum(l, -1e30), np.minimum(u, 1e30), **st)

    def solve(x0):
        l, u = qpmod.bounds(qp, x0)
        m.update(l=np.maximum(l, -1e30), u=np.minimum(u, 1e30))
        return m.solve()
    return solve


def callgrind(exe, q, h, xfile, out):
    cg = out / f"callgrind_q{q}_n{h}.out"
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}", str(exe), str(q), str(h),
                        str(xfile), "1"], capture_output=True, text=True)
    m = re.search(r"Collected\s*:\s*(\d+)", r.stderr)
    return int(m.group(1)) if m else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--out", default=str(ROOT / "build" / "bench"))
    ap.add_argument("--qs", default="0,5,10,13,16")
    ap.add_argument("--traj", type=int, default=4)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--no-ipopt", action="store_true")
    a = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.reference import ReferenceSolver
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    exe = build(Path(a.sets), out)
    sets = load_sets(a.sets)
    ref = ReferenceSolver(sets)
    man = json.loads((ROOT / "generated_c" / "resmpc_df_manifest.json").read_text())
    solvable = {tuple(x) for x in man["solvable"]}
    rows = []
    for q in [int(s) for s in a.qs.split(",")]:
        xs = closed_loop_states(sets, ref, q, a.traj, a.steps, seed=q)
        if len(xs) == 0:
            print(f"q={q}: no feasible start found", file=sys.stderr)
            continue
        xfile = out / f"x0_q{q}.bin"
        np.ascontiguousarray(xs, dtype="<f8").tofile(xfile)
        for h in range(2, int(sets.N) + 1):
            qp = ref.problem(q, h)
            row = dict(q=q, n_t=h, n_var=qp.n_var, n_row=qp.n_row, nnz_A=int(qp.A.nnz), samples=len(xs),
                       generated=(q, h) in solvable)
            c = json.loads(subprocess.run([str(exe), str(q), str(h), str(xfile), "5"], capture_output=True,
                                          text=True, check=True).stdout)
            row.update(c_median_us=c["median_us"], c_max_us=c["max_us"], c_feasible=c["feasible"],
                       c_max_iter=c["max_iter"])
            row["ref_median_us"], row["ref_max_us"] = timeit(lambda x: ref.solve_one(q, h, x), xs)
            if row["generated"]:
                row["osqp_py_median_us"], row["osqp_py_max_us"] = timeit(osqp_py(qp), xs)
                if not a.no_ipopt:
                    row["ipopt_median_us"], row["ipopt_max_us"] = timeit(ipopt_solver(qp), xs)
                row["callgrind_Ir_per_call"] = (callgrind(exe, q, h, xfile, out) or 0) / len(xs)
            cm = max(row["c_median_us"], 1e-3)
            row["ratio_ref_over_c"] = row["ref_median_us"] / cm
            if "ipopt_median_us" in row:
                row["ratio_ipopt_over_c"] = row["ipopt_median_us"] / cm
            print(json.dumps(row), flush=True)
            rows.append(row)
    (out / "bench.json").write_text(json.dumps(dict(sets=a.sets, rows=rows, osqp_settings=man["osqp_settings"],
                                                    polish=man["polish"]), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
