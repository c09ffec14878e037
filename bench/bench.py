"""Side-by-side benchmark of the online step (`make bench` -> build/bench/bench.json, bench.md). Not a test.

Problem instances: per certified grid point q, `--traj` closed-loop trajectories of `--steps` states each,
x_{k+1} = clip_X(A_tau x_k + B_tau u_k) (nominal model of the sets), u_k = the generated C controller's
full step with disturbance feedback (resmpc_step_with(RESMPC_FEEDBACK_FULL), the paper's controller,
through ctypes), starts seeded (numpy default_rng(seed, q)) uniform in X shrunk towards the origin
(radius factor r^2) and accepted when that step is feasible (n_t > 0). Every method below runs on these
states: the C programs on all of them ("C states"), the Python-side methods on an evenly spaced subsample
of `--py-states` of them ("common states"); ratios are always computed on the common states.

Methods (per call = one N_t = 1 solve or one whole step over the horizons):
  C pure loop   bench/bench_main.c linked against build/c/libresmpc.a, clock_gettime(CLOCK_MONOTONIC)
                around each call; `reps` passes over the states: "single" = the pass-1 time of a state,
                "min" = its minimum over the passes (min-of-k, removes preemption on the shared machine).
                clip: resmpc_solve(q, 1, x0); ff: resmpc_step_with(FIXED, q, x0); df: resmpc_step_with(FULL, ..).
  C ctypes      runtime/control/cbinding.py CLibrary.solve(q, 1, x0) / .step(q, x0, feedback=..): min over
                `--ctypes-reps` calls for clip / ff; df: the single call made while generating the trajectory.
  Python ref    ReferenceSolver(sets, feedback="fixed"|"full") (Clarabel, 1e-10): solve_one(q, 1, x0) for
                N_t = 1 (the Python interval clip, min of 3), solve(q, x0) for a step (every horizon 1..N,
                single call; `ref_same_qps`: the sum of its per-horizon solve times over the horizons the C
                solves, i.e. without the ones the C knows to be infeasible everywhere).
  Ipopt         CasADi conic('nlpsol', ipopt) on the same standard-form QPs (offline/qp.py: vertex_qp for
                N_t = 1, df_qp(feedback) for N_t >= 2), built once per (q, N_t); a step = the sum over the
                horizons the C solves (N_t = 1 + every generated N_t >= 2) of one solve each. A QP whose bounds
                cross at x0 (casadi refuses it: 'ill-posed') counts with the time of that refusal. The N_t = 1
                vertex QP (4 variables, ~64 x facets rows: 0.02-1.8 s in Ipopt) is timed on the first
                `--ipopt-vertex-states` common states only; their median stands in for the other states.
  OSQP (Python) osqp.OSQP on the same QPs (OSQP_SETTINGS: the settings of the former OSQP DF path in C, removed
                from the generated C) + OSQP's own polish; set up once per (q, N_t), bounds updated per x0; a step
                summed as for Ipopt (a comparison only).
Near-boundary states (`--boundary` per q and horizon): bisection (`--bisect` steps, the C verdict of
resmpc_solve_with(FULL, q, N_t)) between a feasible closed-loop state and an infeasible point of X, both end
points kept; the C DF step (pure-C loop, min-of-`--c-reps-df`) and the per-horizon verdict times run on them
too ("boundary"), and their infeasible verdicts are timed separately.
The DF (full-feedback) Ipopt / OSQP comparisons run on `--df-py-qs` (default every certified q; 'even' =
every other one, about halves their ~4 min on 2 shared cores); the FF and N_t = 1 ones always on every q.

callgrind: valgrind --tool=callgrind --collect-atstart=no on the pure-C loop, one pass, collection only
inside the library calls, one dump per q -> instructions per call (repeatable; `--cg-df-qs`,
`--cg-df-states` limit the DF runs, which are ~50x slower under valgrind).

bench.json keys
  meta       sets, fingerprint, library, host (cores, load average before/after), arguments, wall seconds
             per phase, solver settings, targets (the issue's), df_py_qs, cg_df_qs
  per_q      one entry per q: q, facets (terminal-set facets), omega, ynorm, states (C), py_states (common),
             df_horizons / ff_horizons (N_t >= 2 with a generated solver), qp (sizes per kind 'vertex' /
             'df' / 'ff' and N_t: n_var, n_row, nnz_A), df_size (the largest generated DF QP: n_t, n_var,
             n_row, nnz_A), c_loop[kind] and c_loop_common[kind] (kind = clip / ff / df: single_median_us,
             single_max_us, min_median_us, min_max_us, raw_max_us (slowest single call of any pass),
             feasible (states with status OK), n_t_hist ({n_t: count})), ctypes[kind] (median_us, max_us),
             ref / ipopt / osqp[kind] (median_us, max_us; ref df/ff also ref_same_qps_*; ipopt/osqp:
             failures = calls that raised / were refused), ratios[kind][other] = median_other / C median
             (C min-of-k on the common states; `_single`: against the C single-shot median; `_max`: ratio of
             the maxima); other = ref, ref_same_qps, ipopt, osqp and, for ff / df with horizons >= 2,
             ipopt_ge2 / osqp_ge2 (the step without the N_t = 1 vertex QP), agreement[kind] (max |u_C - u_ref|
             and n_t mismatches on the common states, C through ctypes), c_horizons[df|ff][N_t] (C
             resmpc_solve_with per horizon on the common states: median_us, max_us (min of `--c-reps-dfh` /
             `--c-reps` passes), iter_median, iter_max, status_hist), ref[df|ff].per_horizon_median_us,
             ipopt / osqp[kind].per_horizon_median_us, callgrind[kind] (ir_per_call, states).
  overall    per kind: c_min_median_us / c_min_max_us / c_single_* / c_raw_max_us pooled over every C state of
             every q, ratios[other] (pooled = median_other / median_C over the common states of every q that
             has it, min_per_q and min_q, qs; for ref / ipopt: target, meets_pooled, meets_every_q, q_below),
             target_median_us / target_max_us, meets_median / meets_max, q_over_median / q_over_max.
bench.md: the same as tables.
"""
from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("clip", "ff", "df")
KIND_TITLE = {"clip": "N_t = 1 (resmpc_solve, clip)", "ff": "full step, fixed feedback (DAQP)",
              "df": "full step, disturbance feedback (constraint generation on DAQP)"}
# the issue's targets (issue #4): C per call, and speed-up on the same steps in the same run
TARGETS = {"clip_us": 1.0, "ff_step_us": 20.0, "df_step_median_us": 200.0, "df_step_max_us": 2000.0,
           "df_infeasible_us": 300.0, "ratio_ref": 50.0, "ratio_ipopt": 40.0, "df_ratio_ref": 40.0,
           "df_ratio_ipopt": 100.0}


# ----------------------------------------------------------------------------- build


def build_c(out: Path, lib_dir: Path) -> Path:
    """bench_c: bench_main.c linked against lib_dir/libresmpc.a (+ libresmpc_daqp.a when built, -lm)."""
    a = lib_dir / "libresmpc.a"
    if not a.exists():
        raise SystemExit(f"{a}: missing; run `make codegen` first")
    libs = [a] + [p for p in [lib_dir / "libresmpc_daqp.a"] if p.exists()]
    src = ROOT / "bench" / "bench_main.c"
    exe = out / "bench_c"
    deps = [src, *libs, ROOT / "generated_c" / "resmpc_config.h", ROOT / "codegen" / "c" / "resmpc.h"]
    if exe.exists() and all(exe.stat().st_mtime >= d.stat().st_mtime for d in deps):
        return exe
    cg = ["-DBENCH_CALLGRIND"] if Path("/usr/include/valgrind/callgrind.h").exists() else []
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", *cg,
                    "-I", str(ROOT / "generated_c"), "-I", str(ROOT / "codegen" / "c"), str(src), *map(str, libs), "-lm", "-o", str(exe)], check=True)
    return exe


def run_c(exe: Path, mode: str, xfile: Path, reps: int, clock: str = ""):
    """(avail {(q, h): (df, ff)}, states [(i, q, status, n_t, single_ns, min_ns, max_ns)]); clock "cpu": thread CPU
    time (bench_main.c)."""
    r = subprocess.run([str(exe), mode, str(xfile), str(reps), *([clock] if clock else [])], capture_output=True,
                       text=True, check=True)
    avail, states = {}, []
    for line in r.stdout.splitlines():
        w = line.split()
        if w[0] == "avail":
            avail[(int(w[1]), int(w[2]))] = (int(w[3]), int(w[4]))
        elif w[0] == "state":
            states.append((int(w[1]), int(w[2]), int(w[3]), int(w[4]), float(w[5]), float(w[6]), float(w[7])))
    return avail, states


def run_c_horizons(exe: Path, mode: str, xfile: Path, reps: int) -> dict:
    """dfh / ffh: {(q, h): [(status, iterations, single_ns, min_ns) per state]}."""
    r = subprocess.run([str(exe), mode, str(xfile), str(reps)], capture_output=True, text=True, check=True)
    res: dict = {}
    for line in r.stdout.splitlines():
        w = line.split()
        if w[0] == "hor":
            res.setdefault((int(w[2]), int(w[3])), []).append((int(w[4]), int(w[5]), float(w[6]), float(w[7])))
    return res


def horizon_stats(rows) -> dict:
    mn = np.array([r[3] for r in rows]) * 1e-3
    it = np.array([r[1] for r in rows])
    st: dict = {}
    for r in rows:
        st[str(r[0])] = st.get(str(r[0]), 0) + 1
    return {"median_us": float(np.median(mn)), "max_us": float(mn.max()), "iter_median": float(np.median(it)),
            "iter_max": int(it.max()), "status_hist": dict(sorted(st.items()))}


def callgrind(exe: Path, mode: str, xfile: Path, out: Path) -> dict:
    """{q: (instructions inside the calls, number of calls)} from one valgrind run (one dump per q)."""
    d = out / "callgrind"
    d.mkdir(parents=True, exist_ok=True)
    for f in d.glob(f"cg_{mode}.*"):
        f.unlink()
    subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no",
                    f"--callgrind-out-file={d}/cg_{mode}.%p", str(exe), mode, str(xfile), "1", "callgrind"],
                   capture_output=True, text=True, check=True)
    res = {}
    for f in sorted(d.glob(f"cg_{mode}.*")):
        txt = f.read_text(errors="replace")
        m = re.search(r"^desc: Trigger: Client Request: bench \w+ q=(\d+) n=(\d+)", txt, re.M)
        s = re.search(r"^summary:\s*(\d+)", txt, re.M) or re.search(r"^totals:\s*(\d+)", txt, re.M)
        if m and s:
            res[int(m.group(1))] = (int(s.group(1)), int(m.group(2)))
    return res


# ----------------------------------------------------------------------------- instances


def closed_loop(lib, sets, q, n_traj, steps, seed):
    """States along closed loops of the C DF step at q; also the ctypes time (ns) and result of each call."""
    rng = np.random.default_rng([seed, q])
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    A, B = np.asarray(sets.A, float), np.asarray(sets.B, float)
    xs, ts, res = [], [], []
    tries = 0
    while len(xs) < n_traj * steps and tries < 100 * n_traj:
        tries += 1
        x = (lo + (hi - lo) * rng.random(lo.size)) * rng.random() ** 2
        for k in range(steps):
            x = np.ascontiguousarray(x, dtype=np.float64)
            t0 = time.perf_counter_ns()
            r = lib.step(q, x, feedback="full", raise_errors=False)
            t = time.perf_counter_ns() - t0
            if k == 0 and r.n_t == 0:
                break
            xs.append(x.copy())
            ts.append(t)
            res.append(r)
            x = np.clip(A @ x + B @ r.u, lo, hi)
    return np.array(xs).reshape(-1, sets.n), np.array(ts, float), res


# ----------------------------------------------------------------------------- Python-side solvers


def ipopt_solver(qp):
    """CasADi conic('nlpsol', ipopt) on a StandardQP; returns solve(x0) -> ok flag (False: refused/raised)."""
    import casadi as ca
    from resmpc.offline import qp as qpmod
    P = sp.csc_matrix(qp.P)
    A = sp.csc_matrix(qp.A)
    H = ca.DM(ca.Sparsity(P.shape[0], P.shape[1], P.indptr.tolist(), P.indices.tolist()), P.data)
    Am = ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data)
    S = ca.conic("S", "nlpsol", {"h": H.sparsity(), "a": Am.sparsity()},
                 {"nlpsol": "ipopt", "nlpsol_options": {"ipopt.print_level": 0, "print_time": False,
                                                        "ipopt.sb": "yes"}, "error_on_fail": False})
    g = np.asarray(qp.q, float)

    def solve(x0):
        l, u = qpmod.bounds(qp, x0)
        try:
            S(h=H, g=g, a=Am, lba=np.where(np.isfinite(l), l, -1e20), uba=np.where(np.isfinite(u), u, 1e20))
        except RuntimeError:       # bounds cross at x0 ('ill-posed problem detected'): infeasible
            return False
        return True
    return solve


def osqp_solver(qp, settings: dict):
    """osqp.OSQP on a StandardQP (settings + polishing); returns solve(x0) -> ok flag."""
    import osqp
    from resmpc.offline import qp as qpmod
    big = 1e30
    l, u = qpmod.bounds(qp, np.zeros(qp.n))
    l, u = np.maximum(l, -big), np.minimum(u, big)
    m = osqp.OSQP()
    st = dict(settings)
    st["polishing"] = True
    m.setup(sp.triu(qp.P).tocsc(), np.asarray(qp.q, float), qp.A.tocsc(), np.minimum(l, u), np.maximum(l, u), **st)

    def solve(x0):
        lo, hi = qpmod.bounds(qp, x0)
        lo, hi = np.maximum(lo, -big), np.minimum(hi, big)
        if np.any(lo > hi):        # OSQP refuses crossing bounds: infeasible at x0
            return False
        try:
            m.update(l=lo, u=hi)
            m.solve(raise_error=False)
        except ValueError:
            return False
        return True
    return solve


# the former generated OSQP DF path's settings (its manifest), for the Python OSQP comparison only
OSQP_SETTINGS = {"adaptive_rho": True, "adaptive_rho_interval": 50, "check_termination": 10, "eps_abs": 0.01,
                 "eps_dual_inf": 1e-05, "eps_prim_inf": 1e-05, "eps_rel": 0.01, "max_iter": 4000, "rho": 0.1,
                 "scaling": 0, "sigma": 1e-06, "verbose": False, "warm_starting": False}


def boundary_states(lib, sets, q, xs, horizons, per_h, bisect, seed):
    """Near-boundary x0 per horizon: bisection between a feasible state of xs and an infeasible point of X
    (C verdicts of resmpc_solve_with(FULL, q, h)); both end points of each bisection."""
    rng = np.random.default_rng([seed, q, 17])
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)
    out = []

    def ok(h, x):
        return lib.solve(q, h, np.ascontiguousarray(x, dtype=np.float64), feedback="full",
                         raise_errors=False).status == 0
    for h in horizons:
        feas = [x for x in xs if ok(h, x)]
        for i in range(min(per_h, len(feas))):
            xi = None
            for _ in range(100):
                c = lo + (hi - lo) * rng.random(lo.size)
                if not ok(h, c):
                    xi = c
                    break
            if xi is None:
                break
            a, b = feas[(i * 7) % len(feas)].copy(), xi
            for _ in range(bisect):
                m = 0.5 * (a + b)
                if ok(h, m):
                    a = m
                else:
                    b = m
            out += [a, b]
    return np.array(out).reshape(-1, sets.n)


def time_calls(fn, xs, reps=1):
    """Per-state time in microseconds (min over reps) and the number of False returns (first pass)."""
    out = np.empty(len(xs))
    bad = 0
    for i, x in enumerate(xs):
        best = np.inf
        for r in range(reps):
            t0 = time.perf_counter_ns()
            ok = fn(x)
            t = time.perf_counter_ns() - t0
            best = min(best, t)
            if r == 0 and ok is False:
                bad += 1
        out[i] = best * 1e-3
    return out, bad


# ----------------------------------------------------------------------------- statistics


def mm(v) -> dict:
    v = np.asarray(v, float)
    return {"median_us": float(np.median(v)), "max_us": float(np.max(v))} if v.size else {}


def c_stats(rows) -> dict:
    if not rows:
        return {}
    single = np.array([r[4] for r in rows]) * 1e-3
    mn = np.array([r[5] for r in rows]) * 1e-3
    raw = np.array([r[6] for r in rows]) * 1e-3
    hist: dict = {}
    for r in rows:
        hist[str(r[3])] = hist.get(str(r[3]), 0) + 1
    return {"single_median_us": float(np.median(single)), "single_max_us": float(single.max()),
            "min_median_us": float(np.median(mn)), "min_max_us": float(mn.max()), "raw_max_us": float(raw.max()),
            "feasible": int(sum(r[2] == 0 for r in rows)), "n_t_hist": dict(sorted(hist.items()))}


def ratio(a, b):
    return float(a / b) if b and b > 0 and a is not None else None


def fmt(v, nd=1):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if abs(v) >= 1000:
        return f"{v:,.0f}".replace(",", " ")
    if abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.{nd}f}" if abs(v) >= 1 else f"{v:.{max(nd, 2)}f}"


# ----------------------------------------------------------------------------- main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--lib-dir", default=str(ROOT / "build" / "c"), help="libresmpc.a/.so (make codegen)")
    ap.add_argument("--out", default=str(ROOT / "build" / "bench"))
    ap.add_argument("--qs", default="all", help="certified q to run, comma separated (default all)")
    ap.add_argument("--traj", type=int, default=5, help="closed-loop trajectories per q")
    ap.add_argument("--steps", type=int, default=8, help="states per trajectory")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--py-states", type=int, default=30, help="common states per q for the Python-side methods")
    ap.add_argument("--c-reps", type=int, default=200, help="passes of the pure-C loop, clip and ff")
    ap.add_argument("--c-reps-df", type=int, default=3, help="passes of the pure-C loop, df")
    ap.add_argument("--c-reps-dfh", type=int, default=3,
                    help="passes of the per-horizon DF loop (resmpc_solve_with, common states); min-of-k as the "
                         "DF step (1 pass: one preempted call of ~10 us read 332 us on this 2-core VM)")
    ap.add_argument("--ctypes-reps", type=int, default=20)
    ap.add_argument("--df-py-qs", default="all",
                    help="q for the DF Ipopt / OSQP comparison: 'all', 'even' (every other certified q), "
                         "'none' or a list")
    ap.add_argument("--ipopt-vertex-states", type=int, default=3,
                    help="common states on which Ipopt solves the N_t = 1 vertex QP (slow); their median is used "
                         "for the other states")
    ap.add_argument("--no-ipopt", action="store_true")
    ap.add_argument("--no-osqp", action="store_true")
    ap.add_argument("--no-callgrind", action="store_true")
    ap.add_argument("--cg-df-qs", default="0,3,14", help="q for the DF callgrind runs")
    ap.add_argument("--cg-df-states", type=int, default=10, help="states per q in the DF callgrind runs")
    ap.add_argument("--boundary", type=int, default=3, help="near-boundary bisections per q and DF horizon")
    ap.add_argument("--bisect", type=int, default=30, help="bisection steps per near-boundary state")
    ap.add_argument("--near-rays", type=int, default=10,
                    help="rays per DF pair of the near-boundary row (bench/df_near.py; 0: not run)")
    a = ap.parse_args(argv)
    t_start = time.time()
    phase: dict = {}

    from resmpc.offline.fingerprint import sets_fingerprint
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.control.cbinding import CLibrary
    from resmpc.runtime.control.reference import CLARABEL_SETTINGS, ReferenceSolver

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lib_dir = Path(a.lib_dir)
    sets = load_sets(a.sets)
    lib = CLibrary(lib_dir / "libresmpc.so")
    lib.check_sets(sets)
    if not (lib.has_df and lib.has_ff):
        raise SystemExit(f"{lib.path}: needs the DF and FF horizons (has_df={lib.has_df}, has_ff={lib.has_ff})")
    exe = build_c(out, lib_dir)
    certified = [int(p.q) for p in sets.points if p.certified]
    qs = certified if a.qs == "all" else [int(s) for s in a.qs.split(",") if s.strip()]
    if a.df_py_qs == "all":
        df_py_qs = set(qs)
    elif a.df_py_qs == "even":
        df_py_qs = set(qs[::2])
    elif a.df_py_qs == "none":
        df_py_qs = set()
    else:
        df_py_qs = {int(s) for s in a.df_py_qs.split(",")}
    load0 = os.getloadavg()
    N = int(sets.N)
    print(f"bench: {len(qs)} q, {a.traj}x{a.steps} states per q, {a.py_states} common; DF Ipopt/OSQP on q "
          f"{sorted(df_py_qs)}", flush=True)

    # -- instances (closed loops of the C DF step; the ctypes DF timing comes from these calls)
    t0 = time.time()
    inst = {}
    for q in qs:
        xs, t_ct, res = closed_loop(lib, sets, q, a.traj, a.steps, a.seed)
        if len(xs) == 0:
            print(f"q={q}: no feasible start found", file=sys.stderr)
            continue
        sub = np.unique(np.linspace(0, len(xs) - 1, min(a.py_states, len(xs))).round().astype(int))
        inst[q] = dict(xs=xs, ct_df=t_ct * 1e-3, res_df=res, sub=sub)
    qs = [q for q in qs if q in inst]
    df_pairs = {tuple(x) for x in json.loads((ROOT / "generated_c" / "resmpc_df_manifest.json").read_text())["pairs"]}
    for q in qs:
        hs = [h for h in range(2, N + 1) if (q, h) in df_pairs]
        inst[q]["bd"] = boundary_states(lib, sets, q, inst[q]["xs"], hs, a.boundary, a.bisect, a.seed)
    rec = np.concatenate([np.column_stack([np.full(len(inst[q]["xs"]), q, float), inst[q]["xs"]]) for q in qs])
    xfile = out / "x0.bin"
    np.ascontiguousarray(rec, dtype="<f8").tofile(xfile)
    phase["instances_s"] = time.time() - t0

    # -- pure-C loop
    t0 = time.time()
    cres, avail = {}, {}
    for mode in KINDS:
        av, st = run_c(exe, mode, xfile, a.c_reps_df if mode == "df" else a.c_reps)
        avail.update(av)
        cres[mode] = st
        print(f"C loop {mode}: {len(st)} states", flush=True)
    byq = {m: {q: [r for r in cres[m] if r[1] == q] for q in qs} for m in KINDS}
    # the horizons one by one (resmpc_solve_with), on the common states
    rec = np.concatenate([np.column_stack([np.full(len(inst[q]["sub"]), q, float), inst[q]["xs"][inst[q]["sub"]]])
                          for q in qs])
    cfile = out / "x0_common.bin"
    np.ascontiguousarray(rec, dtype="<f8").tofile(cfile)
    hor = {}
    for mode, reps in (("dfh", a.c_reps_dfh), ("ffh", a.c_reps)):
        hor[mode] = run_c_horizons(exe, mode, cfile, reps)
    # near-boundary states: the DF step and its horizons one by one
    bq = [q for q in qs if len(inst[q]["bd"])]
    rec = np.concatenate([np.column_stack([np.full(len(inst[q]["bd"]), q, float), inst[q]["bd"]]) for q in bq])
    bfile = out / "x0_boundary.bin"
    np.ascontiguousarray(rec, dtype="<f8").tofile(bfile)
    _, bd_step = run_c(exe, "df", bfile, a.c_reps_df)
    bd_hor = run_c_horizons(exe, "dfh", bfile, a.c_reps_df)
    # the same states warm-started in file order (resmpc_step_ws, the cut pools carried from state to state of
    # one q, as resmpc_control carries them from period to period; the closed-loop states are trajectories)
    _, cl_warm = run_c(exe, "dfw", xfile, a.c_reps_df)
    _, bd_warm = run_c(exe, "dfw", bfile, a.c_reps_df)
    print(f"C loop df boundary: {len(bd_step)} states (+ warm-started)", flush=True)
    phase["c_loop_s"] = time.time() - t0

    # -- ctypes (clip, ff)
    t0 = time.time()
    ct = {}
    for q in qs:
        xs = inst[q]["xs"]
        tc, _ = time_calls(lambda x: lib.solve(q, 1, x, raise_errors=False), xs, a.ctypes_reps)
        ff_res = [lib.step(q, x, feedback="fixed", raise_errors=False) for x in xs]
        tf, _ = time_calls(lambda x: lib.step(q, x, feedback="fixed", raise_errors=False), xs, a.ctypes_reps)
        ct[q] = dict(clip=tc, ff=tf, df=inst[q]["ct_df"], ff_res=ff_res)
    phase["ctypes_s"] = time.time() - t0

    # -- Python side
    ref = {"full": ReferenceSolver(sets, feedback="full"), "fixed": ReferenceSolver(sets, feedback="fixed")}
    osqp_settings = dict(OSQP_SETTINGS)
    per_q = []
    t_ref = t_ipopt = t_osqp = 0.0
    for q in qs:
        p = sets.points[q]
        xs_all = inst[q]["xs"]
        sub = inst[q]["sub"]
        xs = xs_all[sub]
        df_h = [h for h in range(2, N + 1) if avail.get((q, h), (0, 0))[0] == 1]
        ff_h = [h for h in range(2, N + 1) if avail.get((q, h), (0, 0))[1] == 1]
        entry = dict(q=q, facets=int(len(p.h)), omega=float(p.omega), ynorm=float(p.ynorm), states=len(xs_all),
                     py_states=len(xs), df_horizons=df_h, ff_horizons=ff_h, qp={}, c_loop={}, c_loop_common={},
                     ctypes={}, ref={}, ipopt={}, osqp={}, ratios={}, agreement={}, callgrind={})
        qps = {"vertex": {1: ref["full"].problem(q, 1)},
               "df": {h: ref["full"].problem(q, h) for h in range(2, N + 1)},
               "ff": {h: ref["fixed"].problem(q, h) for h in range(2, N + 1)}}
        for kind, d in qps.items():
            entry["qp"][kind] = {str(h): dict(n_var=int(qp.n_var), n_row=int(qp.n_row), nnz_A=int(qp.A.nnz))
                                 for h, qp in d.items()}
        if df_h:
            h = max(df_h, key=lambda k: qps["df"][k].n_row)
            entry["df_size"] = dict(n_t=h, **entry["qp"]["df"][str(h)])
        for m in KINDS:
            rows = byq[m][q]
            entry["c_loop"][m] = c_stats(rows)
            entry["c_loop_common"][m] = c_stats([rows[i] for i in sub])
            entry["ctypes"][m] = mm(ct[q][m])
        c_min = {m: np.array([byq[m][q][i][5] for i in sub]) * 1e-3 for m in KINDS}
        c_single = {m: np.array([byq[m][q][i][4] for i in sub]) * 1e-3 for m in KINDS}

        # reference (one untimed warm-up solve per problem at the first state)
        t0 = time.time()
        ref["full"].solve(q, xs[0])
        ref["fixed"].solve(q, xs[0])
        tr_clip, _ = time_calls(lambda x: ref["full"].solve_one(q, 1, x), xs, 3)
        rr = {}
        for fb, kind, hs in (("fixed", "ff", ff_h), ("full", "df", df_h)):
            tt, same, res = [], [], []
            for x in xs:
                t1 = time.perf_counter_ns()
                r = ref[fb].solve(q, x)
                tt.append((time.perf_counter_ns() - t1) * 1e-3)
                same.append(sum(r.solutions[h].seconds for h in [1] + hs) * 1e6)
                res.append(r)
            rr[kind] = (np.array(tt), np.array(same), res)
        entry["ref"]["clip"] = mm(tr_clip)
        for kind in ("ff", "df"):
            tt, same, res = rr[kind]
            entry["ref"][kind] = dict(**mm(tt), ref_same_qps_median_us=float(np.median(same)),
                                      ref_same_qps_max_us=float(np.max(same)),
                                      per_horizon_median_us={str(h): float(np.median([r.solutions[h].seconds * 1e6
                                                                                      for r in res]))
                                                             for h in range(1, N + 1)})
            c_r = [ct[q]["ff_res"][i] for i in sub] if kind == "ff" else [inst[q]["res_df"][i] for i in sub]
            du = [abs(float(c.u[0]) - float(r.u[0])) for c, r in zip(c_r, res)]
            entry["agreement"][kind] = dict(max_abs_du=float(max(du)),
                                            n_t_mismatch=int(sum(c.n_t != r.n_t for c, r in zip(c_r, res))))
        t_ref += time.time() - t0
        others = {"clip": {"ref": tr_clip}, "ff": {"ref": rr["ff"][0], "ref_same_qps": rr["ff"][1]},
                  "df": {"ref": rr["df"][0], "ref_same_qps": rr["df"][1]}}
        # the C horizons one by one (common states)
        entry["c_horizons"] = {kind: {str(h): horizon_stats(hor[mode][(q, h)]) for h in hs if (q, h) in hor[mode]}
                               for kind, mode, hs in (("df", "dfh", df_h), ("ff", "ffh", ff_h))}
        # near-boundary states: C step, horizons, infeasible verdicts; the reference step on a subsample
        bxs = inst[q]["bd"]
        if len(bxs):
            bsub = np.unique(np.linspace(0, len(bxs) - 1, min(a.py_states, len(bxs))).round().astype(int))
            t_bref, _ = time_calls(lambda x: ref["full"].solve(q, x), bxs[bsub])
            brows = [r for r in bd_step if r[1] == q]
            entry["boundary"] = dict(states=len(bxs), step=c_stats(brows),
                                     horizons={str(h): horizon_stats(bd_hor[(q, h)]) for h in df_h if (q, h) in bd_hor},
                                     ref_step=mm(t_bref),
                                     ratio_ref=ratio(float(np.median(t_bref)),
                                                     float(np.median([brows[i][5] for i in bsub])) * 1e-3))

        # Ipopt / OSQP on the same QPs
        for name, make, skip in (("ipopt", ipopt_solver, a.no_ipopt),
                                 ("osqp", lambda qp: osqp_solver(qp, osqp_settings), a.no_osqp)):
            if skip:
                continue
            t0 = time.time()
            per_h, fails = {}, {}
            jobs = [("vertex", 1)] + [("ff", h) for h in ff_h] + ([("df", h) for h in df_h] if q in df_py_qs else [])
            for kind, h in jobs:
                fn = make(qps[kind][h])
                fn(xs[0])                                  # warm-up (first-call allocations)
                if name == "ipopt" and kind == "vertex" and a.ipopt_vertex_states < len(xs):
                    # Ipopt on the N_t = 1 vertex QP takes 0.02-1.8 s: timed on the first K common states,
                    # their median stands for the others (entry["ipopt"]["clip"]["timed_states"])
                    t, fails[(kind, h)] = time_calls(fn, xs[:max(1, a.ipopt_vertex_states)])
                    per_h[(kind, h)] = np.concatenate([t, np.full(len(xs) - len(t), np.median(t))])
                    vertex_timed = len(t)
                else:
                    per_h[(kind, h)], fails[(kind, h)] = time_calls(fn, xs)
                    if kind == "vertex":
                        vertex_timed = len(xs)
            step = {"clip": per_h[("vertex", 1)],
                    "ff": per_h[("vertex", 1)] + sum((per_h[("ff", h)] for h in ff_h), np.zeros(len(xs)))}
            if q in df_py_qs:
                step["df"] = per_h[("vertex", 1)] + sum((per_h[("df", h)] for h in df_h), np.zeros(len(xs)))
            for kind, v in step.items():
                hk = {"clip": [("vertex", 1)], "ff": [("vertex", 1)] + [("ff", h) for h in ff_h],
                      "df": [("vertex", 1)] + [("df", h) for h in df_h]}[kind]
                entry[name][kind] = dict(**mm(v), failures=int(sum(fails[k] for k in hk)),
                                         per_horizon_median_us={str(k[1]): float(np.median(per_h[k])) for k in hk},
                                         vertex_timed_states=vertex_timed)
                others[kind][name] = v
                if kind != "clip" and (ff_h if kind == "ff" else df_h):   # the step without the N_t = 1 QP
                    others[kind][name + "_ge2"] = v - per_h[("vertex", 1)]
            dt = time.time() - t0
            if name == "ipopt":
                t_ipopt += dt
            else:
                t_osqp += dt
        for kind in KINDS:
            entry["ratios"][kind] = {}
            cm, cs = float(np.median(c_min[kind])), float(np.median(c_single[kind]))
            for name, v in others[kind].items():
                entry["ratios"][kind][name] = ratio(float(np.median(v)), cm)
                entry["ratios"][kind][name + "_single"] = ratio(float(np.median(v)), cs)
                entry["ratios"][kind][name + "_max"] = ratio(float(np.max(v)), float(np.max(c_min[kind])))
        entry["_common"] = {kind: {"c": c_min[kind], **others[kind]} for kind in KINDS}
        per_q.append(entry)
        print(f"q={q:2d} facets {entry['facets']:3d}  C clip {entry['c_loop']['clip']['min_median_us']:.2f} us  "
              f"ff {entry['c_loop']['ff']['min_median_us']:.2f} us  df {entry['c_loop']['df']['min_median_us']:.0f}"
              f"/{entry['c_loop']['df']['min_max_us']:.0f} us  ratios df ref {entry['ratios']['df']['ref']:.2f} "
              f"ff ref {entry['ratios']['ff']['ref']:.0f}  ({time.time() - t_start:.0f} s)", flush=True)
    phase.update(reference_s=t_ref, ipopt_s=t_ipopt, osqp_s=t_osqp)

    # -- callgrind
    t0 = time.time()
    cg_note = ""
    if a.no_callgrind:
        cg_note = "skipped (--no-callgrind)"
    elif shutil.which("valgrind") is None:
        cg_note = "skipped: valgrind not installed"
    else:
        cg_df_qs = [q for q in (int(s) for s in a.cg_df_qs.split(",") if s.strip()) if q in inst]
        for mode in KINDS:
            if mode == "df":
                sel = [(q, inst[q]["xs"][:a.cg_df_states]) for q in cg_df_qs]
            else:
                sel = [(q, inst[q]["xs"]) for q in qs]
            if not sel:
                continue
            r = np.concatenate([np.column_stack([np.full(len(x), q, float), x]) for q, x in sel])
            f = out / f"x0_cg_{mode}.bin"
            np.ascontiguousarray(r, dtype="<f8").tofile(f)
            for q, (ir, n) in callgrind(exe, mode, f, out).items():
                e = next(e for e in per_q if e["q"] == q)
                e["callgrind"][mode] = dict(ir_per_call=ir / max(n, 1), states=n)
    phase["callgrind_s"] = time.time() - t0

    # -- overall
    overall = {}
    for kind in KINDS:
        rows = cres[kind]
        mn = np.array([r[5] for r in rows]) * 1e-3
        sg = np.array([r[4] for r in rows]) * 1e-3
        o = dict(c_min_median_us=float(np.median(mn)), c_min_max_us=float(mn.max()),
                 c_single_median_us=float(np.median(sg)), c_single_max_us=float(sg.max()),
                 c_raw_max_us=float(max(r[6] for r in rows)) * 1e-3, ratios={})
        for name in ("ref", "ref_same_qps", "ipopt", "ipopt_ge2", "osqp", "osqp_ge2"):
            es = [e for e in per_q if name in e["_common"][kind]]
            if not es:
                continue
            c = np.concatenate([e["_common"][kind]["c"] for e in es])
            v = np.concatenate([e["_common"][kind][name] for e in es])
            per = [(e["ratios"][kind][name], e["q"]) for e in es if e["ratios"][kind][name] is not None]
            o["ratios"][name] = dict(pooled=ratio(float(np.median(v)), float(np.median(c))),
                                     min_per_q=min(per)[0], min_q=min(per)[1], qs=[e["q"] for e in es])
        overall[kind] = o
    tg = TARGETS
    lim = {"clip": (tg["clip_us"], tg["clip_us"]), "ff": (tg["ff_step_us"], tg["ff_step_us"]),
           "df": (tg["df_step_median_us"], tg["df_step_max_us"])}
    for kind in KINDS:
        o = overall[kind]
        lm, lx = lim[kind]
        o["target_median_us"], o["target_max_us"] = lm, lx
        o["meets_median"] = o["c_min_median_us"] <= lm
        o["meets_max"] = o["c_min_max_us"] <= lx
        o["q_over_median"] = [e["q"] for e in per_q if e["c_loop"][kind]["min_median_us"] > lm]
        o["q_over_max"] = [e["q"] for e in per_q if e["c_loop"][kind]["min_max_us"] > lx]
        for name, t in (("ref", tg["df_ratio_ref" if kind == "df" else "ratio_ref"]),
                        ("ipopt", tg["df_ratio_ipopt" if kind == "df" else "ratio_ipopt"])):
            if name in o["ratios"]:
                rr_ = o["ratios"][name]
                rr_["target"] = t
                rr_["meets_pooled"] = rr_["pooled"] >= t
                rr_["meets_every_q"] = rr_["min_per_q"] >= t
                rr_["q_below"] = [e["q"] for e in per_q if (e["ratios"][kind].get(name) or 1e9) < t]
    # near-boundary DF step pooled over q; infeasible verdicts (single horizons, closed-loop + boundary states)
    overall["df_boundary"] = c_stats(bd_step)
    overall["df_warm"] = dict(c_stats(cl_warm), target_median_us=tg["df_step_median_us"],
                              target_max_us=tg["df_step_max_us"])
    overall["df_warm"]["meets_median"] = overall["df_warm"]["min_median_us"] <= tg["df_step_median_us"]
    overall["df_warm"]["meets_max"] = overall["df_warm"]["min_max_us"] <= tg["df_step_max_us"]
    overall["df_boundary_warm"] = c_stats(bd_warm)
    inf = np.array([r[3] for d in (hor["dfh"], bd_hor) for rows in d.values() for r in rows if r[0] == 1]) * 1e-3
    overall["df_infeasible_verdict"] = dict(n=int(inf.size), median_us=float(np.median(inf)) if inf.size else None,
                                            max_us=float(inf.max()) if inf.size else None,
                                            target_max_us=TARGETS["df_infeasible_us"])
    bst = [r[0] for d in (hor["dfh"], bd_hor) for rows in d.values() for r in rows]
    overall["df_horizon_status_hist"] = {str(k): bst.count(k) for k in sorted(set(bst))}
    for e in per_q:
        del e["_common"]
    phase["total_s"] = time.time() - t_start
    meta = dict(sets=str(a.sets), fingerprint=sets_fingerprint(sets), library=str(lib.path),
                bench_c=str(exe), host=dict(cores=os.cpu_count(), machine=platform.machine(),
                                            processor=platform.processor(), load_before=load0,
                                            load_after=os.getloadavg()),
                args=vars(a), phases_s=phase, targets=TARGETS, df_py_qs=sorted(df_py_qs),
                cg_df_qs=a.cg_df_qs, cg_df_states=a.cg_df_states, callgrind_note=cg_note,
                osqp_settings=osqp_settings, clarabel=CLARABEL_SETTINGS,
                ipopt="casadi conic('nlpsol', ipopt), Ipopt defaults (tol 1e-8), print_level 0",
                date=time.strftime("%Y-%m-%d %H:%M:%S"))
    if a.near_rays > 0:       # issue 28: states at relative offsets from every DF pair's boundary (bench/df_near.py)
        t0 = time.time()
        import df_near
        df_near.main(["--sets", str(a.sets), "--lib-dir", str(a.lib_dir), "--out", str(out / "df_near"),
                      "--rays", str(a.near_rays), "--seed", str(a.seed)])
        overall["df_near"] = json.loads((out / "df_near" / "df_near.json").read_text())
        phase["df_near_s"] = time.time() - t0
        meta["phases_s"] = phase
    doc = dict(meta=meta, per_q=per_q, overall=overall)
    (out / "bench.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "bench.md").write_text(markdown(doc))
    print(f"bench: {out / 'bench.json'}, {out / 'bench.md'} ({phase['total_s']:.0f} s)")
    return 0


def markdown(doc) -> str:
    per_q, ov, meta = doc["per_q"], doc["overall"], doc["meta"]
    a = meta["args"]
    L = [f"# Benchmark of the online step (`make bench`, {meta['date']})", "",
         f"Sets `{meta['sets']}` (fingerprint {meta['fingerprint'][:12]}…), {len(per_q)} certified q, "
         f"{a['traj']}×{a['steps']} closed-loop states per q (C), {a['py_states']} common states per q (Python side); "
         f"C pure loop min-of-{a['c_reps']} (clip, FF) / min-of-{a['c_reps_df']} (DF) per state; "
         f"DF Ipopt/OSQP on q {meta['df_py_qs']}. Host: {meta['host']['cores']} cores (shared), load "
         f"{meta['host']['load_before'][0]:.1f} → {meta['host']['load_after'][0]:.1f}; "
         f"wall {meta['phases_s']['total_s']:.0f} s.", "",
         "Times in µs per call: median / max over the states (C: min-of-k per state; single = first pass). "
         "Ratio = median of the other method / C pure-loop median on the same (common) states. "
         "'same QPs': the reference's solve times summed over the horizons the C solves (the C skips the "
         "horizons it knows to be infeasible everywhere; the reference solves every N_t). "
         "'N_t≥2': the Ipopt step without its N_t = 1 vertex QP (4 variables, ~64 × facets rows, the slowest part "
         "of an Ipopt step).", "",
         "## Against the targets (C pure loop, all states of all q)", "",
         "| | C median | C max | C single median / max | target med / max | met | × ref (min q) | "
         "× ref same QPs (min q) | × Ipopt (min q) | × Ipopt N_t≥2 (min q) | × OSQP-py |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for kind in KINDS:
        o = ov[kind]
        r = o["ratios"]

        def rt(n):
            if n not in r:
                return "–"
            x = r[n]
            return f"{fmt(x['pooled'])} ({fmt(x['min_per_q'])} q{x['min_q']})"
        met = ("yes" if o["meets_median"] and o["meets_max"] else
               f"**no**: median over on q {o['q_over_median'] or '–'}; max over on q {o['q_over_max'] or '–'}")
        L.append(f"| {KIND_TITLE[kind]} | {fmt(o['c_min_median_us'], 2)} | {fmt(o['c_min_max_us'], 2)} | "
                 f"{fmt(o['c_single_median_us'], 2)} / {fmt(o['c_single_max_us'], 2)} | {fmt(o['target_median_us'])} / "
                 f"{fmt(o['target_max_us'])} | {met} | {rt('ref')} | {rt('ref_same_qps')} | {rt('ipopt')} | "
                 f"{rt('ipopt_ge2')} | {fmt(r['osqp']['pooled'], 2) if 'osqp' in r else '–'} |")
    L += ["", f"Ratio targets: ≥ {TARGETS['ratio_ref']:.0f}× the Python reference, ≥ {TARGETS['ratio_ipopt']:.0f}× "
          "CasADi + Ipopt, per q. Below target:"]
    for kind in KINDS:
        for n in ("ref", "ipopt"):
            if n in ov[kind]["ratios"]:
                L.append(f"- {kind} vs {n}: q {ov[kind]['ratios'][n]['q_below'] or 'none'}")
    L += ["", "## C per q (pure loop; ctypes = the CLibrary call from Python)", "",
          "| q | facets | largest DF QP (N_t: vars × rows, nnz A) | DF N_t | FF N_t | clip med / max | clip ctypes | "
          "FF step med / max | FF ctypes | DF step med / max | DF single max | DF ctypes |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in per_q:
        c, t = e["c_loop"], e["ctypes"]
        ds = e.get("df_size")
        dstr = f"{ds['n_t']}: {ds['n_var']} × {ds['n_row']}, {ds['nnz_A']}" if ds else "none"
        L.append(f"| {e['q']} | {e['facets']} | {dstr} | {','.join(map(str, e['df_horizons'])) or '–'} | "
                 f"{','.join(map(str, e['ff_horizons'])) or '–'} | {fmt(c['clip']['min_median_us'], 2)} / "
                 f"{fmt(c['clip']['min_max_us'], 2)} | {fmt(t['clip']['median_us'], 2)} | "
                 f"{fmt(c['ff']['min_median_us'], 2)} / {fmt(c['ff']['min_max_us'], 2)} | {fmt(t['ff']['median_us'], 2)} | "
                 f"{fmt(c['df']['min_median_us'])} / {fmt(c['df']['min_max_us'])} | {fmt(c['df']['single_max_us'])} | "
                 f"{fmt(t['df']['median_us'])} |")

    def g(d, k):
        return fmt(d.get(k, {}).get("median_us"))
    L += ["", "## N_t = 1 and fixed-feedback step: other methods (median µs, common states) and ratios", "",
          "| q | ref clip | × | Ipopt N_t=1 | × | OSQP N_t=1 | ref FF step | × | × same QPs | Ipopt FF | × | × N_t≥2 | "
          "OSQP FF |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in per_q:
        r = e["ratios"]
        L.append(f"| {e['q']} | {g(e['ref'], 'clip')} | {fmt(r['clip'].get('ref'))} | {g(e['ipopt'], 'clip')} | "
                 f"{fmt(r['clip'].get('ipopt'))} | {g(e['osqp'], 'clip')} | {g(e['ref'], 'ff')} | {fmt(r['ff'].get('ref'))} | "
                 f"{fmt(r['ff'].get('ref_same_qps'))} | {g(e['ipopt'], 'ff')} | {fmt(r['ff'].get('ipopt'))} | "
                 f"{fmt(r['ff'].get('ipopt_ge2'))} | {g(e['osqp'], 'ff')} |")
    L += ["", "## Disturbance-feedback step: other methods (median µs, common states) and ratios", "",
          "| q | C DF step | ref DF step | × | × same QPs | Ipopt DF | × | × N_t≥2 | OSQP-py DF | × | × N_t≥2 |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in per_q:
        r = e["ratios"]["df"]
        L.append(f"| {e['q']} | {fmt(e['c_loop_common']['df']['min_median_us'])} | {g(e['ref'], 'df')} | "
                 f"{fmt(r.get('ref'), 2)} | {fmt(r.get('ref_same_qps'), 2)} | {g(e['ipopt'], 'df')} | "
                 f"{fmt(r.get('ipopt'), 2)} | {fmt(r.get('ipopt_ge2'), 2)} | {g(e['osqp'], 'df')} | "
                 f"{fmt(r.get('osqp'), 2)} | {fmt(r.get('osqp_ge2'), 2)} |")
    L += ["", "## Disturbance-feedback horizons one by one (resmpc_solve_with(FULL, q, N_t), common states)", "",
          "What drives the DF step: per (q, N_t) the QP size (offline/qp.py df_qp), the C time (median / max, µs), "
          "the iterations the C reports (median / max) and the statuses (0 OK, 1 infeasible, 7 iteration cap, "
          "8 solver error), next to the same QP in the reference (Clarabel), Ipopt and OSQP from Python (median µs).",
          "", "| q | N_t | vars × rows (nnz A) | C med / max | iterations med / max | statuses | ref | Ipopt | OSQP-py |",
          "|---|---|---|---|---|---|---|---|---|"]
    for e in per_q:
        for h, c in e.get("c_horizons", {}).get("df", {}).items():
            sz = e["qp"]["df"][h]
            L.append(f"| {e['q']} | {h} | {sz['n_var']} × {sz['n_row']} ({sz['nnz_A']}) | {fmt(c['median_us'])} / "
                     f"{fmt(c['max_us'])} | {c['iter_median']:.0f} / {c['iter_max']} | "
                     f"{', '.join(f'{k}: {v}' for k, v in c['status_hist'].items())} | "
                     f"{fmt(e['ref']['df']['per_horizon_median_us'].get(h))} | "
                     f"{fmt(e['ipopt'].get('df', {}).get('per_horizon_median_us', {}).get(h))} | "
                     f"{fmt(e['osqp'].get('df', {}).get('per_horizon_median_us', {}).get(h))} |")
    L += ["", "## callgrind (pure-C loop, one pass; instructions inside the library calls, per call)", ""]
    if meta["callgrind_note"]:
        L.append(meta["callgrind_note"])
    else:
        L += ["| q | N_t = 1 | FF step | DF step (states) |", "|---|---|---|---|"]
        for e in per_q:
            cg = e["callgrind"]
            if not cg:
                continue
            dfc = f"{cg['df']['ir_per_call']:,.0f} ({cg['df']['states']})".replace(",", " ") if "df" in cg else "–"
            L.append(f"| {e['q']} | {fmt(cg.get('clip', {}).get('ir_per_call'))} | "
                     f"{fmt(cg.get('ff', {}).get('ir_per_call'))} | {dfc} |")
    L += ["", "## Agreement on the common states (C through ctypes vs the Python reference)", "",
          "| q | FF max abs du | FF n_t mismatches | DF max abs du | DF n_t mismatches |", "|---|---|---|---|---|"]
    for e in per_q:
        g2 = e["agreement"]
        L.append(f"| {e['q']} | {g2['ff']['max_abs_du']:.1e} | {g2['ff']['n_t_mismatch']} | "
                 f"{g2['df']['max_abs_du']:.1e} | {g2['df']['n_t_mismatch']} |")
    bo, iv = ov.get("df_boundary", {}), ov.get("df_infeasible_verdict", {})
    if bo:
        tg = meta["targets"]
        L += ["", "## DF step on near-boundary states (bisection per horizon, both end points)", "",
              f"Pooled: C DF step min-of-{a['c_reps_df']} median {fmt(bo['min_median_us'])} µs, max "
              f"{fmt(bo['min_max_us'])} µs (targets {tg['df_step_median_us']:.0f} / {tg['df_step_max_us']:.0f}); "
              f"infeasible verdicts (single horizons, closed-loop + boundary states, n = {iv['n']}): median "
              f"{fmt(iv['median_us'])} µs, max {fmt(iv['max_us'])} µs (target {tg['df_infeasible_us']:.0f}); "
              f"horizon statuses {ov.get('df_horizon_status_hist')}.", "",
              "| q | states | C DF step med / max (µs) | feasible | ref DF step med (µs) | × ref |", "|---|---|---|---|---|---|"]
        for e in per_q:
            b = e.get("boundary")
            if b:
                L.append(f"| {e['q']} | {b['states']} | {fmt(b['step']['min_median_us'])} / {fmt(b['step']['min_max_us'])} | "
                         f"{b['step']['feasible']} | {fmt(b['ref_step'].get('median_us'))} | {fmt(b['ratio_ref'], 1)} |")
    wo, wb = ov.get("df_warm", {}), ov.get("df_boundary_warm", {})
    if wo:
        L += ["", "## DF step warm-started from the previous state (resmpc_step_ws, what resmpc_control runs)", "",
              f"The same states in file order (closed loop: the trajectories), the cut pools and infeasibility "
              f"certificates carried from one state of a q to the next: closed-loop states median "
              f"{fmt(wo['min_median_us'])} µs, max {fmt(wo['min_max_us'])} µs (targets "
              f"{wo['target_median_us']:.0f} / {wo['target_max_us']:.0f}: median "
              f"{'met' if wo['meets_median'] else 'NOT met'}, max {'met' if wo['meets_max'] else 'NOT met'}); "
              f"near-boundary states median {fmt(wb.get('min_median_us'))} µs, max {fmt(wb.get('min_max_us'))} µs."]
    if ov.get("df_near"):
        import df_near
        L += ["", "## DF horizons at relative offsets from their boundary (bench/df_near.py)", "",
              df_near.markdown(ov["df_near"])]
    ph = meta["phases_s"]
    L += ["", "Wall seconds per phase: " + ", ".join(f"{k[:-2]} {v:.0f}" for k, v in ph.items()), ""]
    return "\n".join(L)


if __name__ == "__main__":
    raise SystemExit(main())
