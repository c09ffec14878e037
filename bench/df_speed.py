"""Quick DF-only speed check of the pure-C step (bench/bench_main.c) on a fixed, saved set of states. Not a test.

`make bench` is the full comparison; this is the before/after loop for the DF solver alone. The states
(bench.closed_loop + bench.boundary_states, the same generators as `make bench`) are written once to
--states (an .npz) and reused, so two libraries are timed on exactly the same x0:

  python bench/df_speed.py --qs 0,12 --states build/df_speed/states.npz            # make or load states
  python bench/df_speed.py --states build/df_speed/states.npz --lib-dir build/c --reps 3

Prints per q: the DF full step (resmpc_step_with(FULL)) median / max of the min-of-reps time on the
closed-loop and on the near-boundary states, and the slowest infeasible per-horizon verdict
(resmpc_solve_with(FULL, q, h), min-of-reps) on the near-boundary states; then the same states warm-started in
file order (resmpc_step_ws, as resmpc_control runs them); --json writes the same numbers.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

ROOT = bench.ROOT


def make_states(lib, sets, qs, traj, steps, boundary, bisect, seed) -> dict:
    """{q: (closed-loop states, near-boundary states)} from the generators of bench.py."""
    pairs = {tuple(x) for x in json.loads((ROOT / "generated_c" / "resmpc_df_manifest.json").read_text())["pairs"]}
    out = {}
    for q in qs:
        xs, _, _ = bench.closed_loop(lib, sets, q, traj, steps, seed)
        if len(xs) == 0:
            continue
        hs = [h for h in range(2, int(sets.N) + 1) if (q, h) in pairs]
        out[q] = (xs, bench.boundary_states(lib, sets, q, xs, hs, boundary, bisect, seed))
    return out


def write_x(path: Path, by_q: dict) -> Path:
    rec = np.concatenate([np.column_stack([np.full(len(x), q, float), x]) for q, x in by_q.items() if len(x)])
    np.ascontiguousarray(rec, dtype="<f8").tofile(path)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--lib-dir", default=str(ROOT / "build" / "c"))
    ap.add_argument("--out", default=str(ROOT / "build" / "df_speed"))
    ap.add_argument("--states", default=None, help=".npz of states: loaded when it exists, else made and saved")
    ap.add_argument("--qs", default="all")
    ap.add_argument("--traj", type=int, default=5)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--boundary", type=int, default=3)
    ap.add_argument("--bisect", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3, help="passes (min-of-reps per state)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.control.cbinding import CLibrary

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lib_dir = Path(a.lib_dir)
    st_path = Path(a.states) if a.states else out / "states.npz"
    if st_path.exists():
        z = np.load(st_path)
        states = {int(k[3:]): (z[k], z["bd_" + k[3:]]) for k in z.files if k.startswith("cl_")}
    else:
        sets = load_sets(a.sets)
        lib = CLibrary(lib_dir / "libresmpc.so")
        qs = [int(p.q) for p in sets.points if p.certified] if a.qs == "all" else [int(s) for s in a.qs.split(",")]
        states = make_states(lib, sets, qs, a.traj, a.steps, a.boundary, a.bisect, a.seed)
        np.savez(st_path, **{f"cl_{q}": v[0] for q, v in states.items()}, **{f"bd_{q}": v[1] for q, v in states.items()})
    exe = bench.build_c(out, lib_dir)
    _, cl = bench.run_c(exe, "df", write_x(out / "cl.bin", {q: v[0] for q, v in states.items()}), a.reps)
    bfile = write_x(out / "bd.bin", {q: v[1] for q, v in states.items()})
    _, bd = bench.run_c(exe, "df", bfile, a.reps)
    bh = bench.run_c_horizons(exe, "dfh", bfile, a.reps)
    _, clw = bench.run_c(exe, "dfw", out / "cl.bin", a.reps)        # warm-started in file order (resmpc_step_ws)
    _, bdw = bench.run_c(exe, "dfw", bfile, a.reps)
    res = {}
    print("| q | states | step median µs | step max µs | boundary states | bd median µs | bd max µs | "
          "infeasible verdicts | infeasible max µs | ERR_ITER | ERR_SOLVER |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    allc, allb, allinf = [], [], []
    for q in sorted(states):
        c = np.array([r[5] for r in cl if r[1] == q]) * 1e-3
        b = np.array([r[5] for r in bd if r[1] == q]) * 1e-3
        hv = [x for (qq, h), rows in bh.items() if qq == q for x in rows]
        inf = np.array([x[3] for x in hv if x[0] == 1]) * 1e-3
        n_iter = sum(x[0] == 7 for x in hv)
        n_solv = sum(x[0] == 8 for x in hv)
        allc += list(c); allb += list(b); allinf += list(inf)
        res[q] = dict(states=len(c), median_us=float(np.median(c)), max_us=float(c.max()),
                      bd_states=len(b), bd_median_us=float(np.median(b)) if len(b) else None,
                      bd_max_us=float(b.max()) if len(b) else None, infeasible=len(inf),
                      infeasible_max_us=float(inf.max()) if len(inf) else None, err_iter=n_iter, err_solver=n_solv)
        r = res[q]
        print(f"| {q} | {len(c)} | {r['median_us']:.0f} | {r['max_us']:.0f} | {len(b)} | "
              f"{r['bd_median_us'] or 0:.0f} | {r['bd_max_us'] or 0:.0f} | {len(inf)} | {r['infeasible_max_us'] or 0:.0f} "
              f"| {n_iter} | {n_solv} |")
    tot = dict(median_us=float(np.median(allc)), max_us=float(np.max(allc)),
               bd_median_us=float(np.median(allb)) if allb else None, bd_max_us=float(np.max(allb)) if allb else None,
               infeasible_max_us=float(np.max(allinf)) if allinf else None)
    print(f"| all | {len(allc)} | {tot['median_us']:.0f} | {tot['max_us']:.0f} | {len(allb)} | "
          f"{tot['bd_median_us'] or 0:.0f} | {tot['bd_max_us'] or 0:.0f} | {len(allinf)} | "
          f"{tot['infeasible_max_us'] or 0:.0f} | | |")
    w = {k: bench.c_stats(v) for k, v in (("closed_loop", clw), ("boundary", bdw))}
    print(f"warm-started (resmpc_step_ws in file order): closed loop median {w['closed_loop']['min_median_us']:.0f} "
          f"max {w['closed_loop']['min_max_us']:.0f} µs; boundary median {w['boundary']['min_median_us']:.0f} "
          f"max {w['boundary']['min_max_us']:.0f} µs")
    if a.json:
        Path(a.json).write_text(json.dumps(dict(per_q=res, overall=tot, warm=w), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
