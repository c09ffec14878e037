"""Near-boundary check of the C DF solver (issue 28 item 4; `make bench` runs it as its own row). Not a test.

States: for every generated DF pair (q, N_t) with a non-empty feasible region, `--rays` random rays from a deep
interior point, each placed at relative offsets 1e-7, 1e-6 and 1e-4 inside and outside the region's boundary
(tests/near_boundary.py, from sets.json alone with HiGHS), each with its scaled LP margin of the full standard
form (offline/df_rows.min_violation, re-solved warm). Cached in --out/states.npz (reused when it exists and the
sets file's sha256 and the arguments match).

C (bench/bench_main.c on --lib-dir/libresmpc.a, min of --reps passes, the calling thread's CPU time, so time spent
preempted on a shared machine is not counted):
- the horizon each state was placed for: resmpc_solve_with(FULL, q, N_t) (mode dfh, every horizon of q is solved;
  only the placed one is reported): status, time;
- the full step resmpc_step_with(FULL, q, x0) (mode df): time.
Reported (stdout and --out/df_near.json, df_near.md): statuses by offset and side; wrong verdicts (OK at an LP
margin > 1e-9, INFEASIBLE at a margin < -1e-9); RESMPC_ERR_SOLVER / ERR_ITER at |margin| >= 1e-6 (item 4: none);
per offset and side the verdict time median / max; infeasible verdicts max (target 300 us); full step median /
max (target 1 ms).

  python bench/df_near.py --sets build/acc/sets.json --lib-dir build/c --out build/bench/df_near
"""
from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests"))
import bench  # noqa: E402

STATUS = {0: "OK", 1: "INFEASIBLE", 7: "ERR_ITER", 8: "ERR_SOLVER", 13: "BUDGET"}
DECIDED_MARGIN = 1e-6       # item 4: no solver error at |LP margin| >= this
WRONG_MARGIN = 1e-9         # a verdict is wrong when the LP margin contradicts it by more than this
TARGET_INFEASIBLE_US = 300.0
TARGET_STEP_US = 1000.0
CLOCK = "cpu"               # bench_main.c: the thread's CPU time (the machine may be shared; preemption not counted)


def make_states(sets, pairs, rays, seed) -> dict:
    """Arrays q, n_t, x, side, offset, ray, margin over every pair (tests/near_boundary.ray_states)."""
    import near_boundary as nb
    cols: dict = {k: [] for k in ("q", "n_t", "x", "side", "offset", "ray", "margin")}
    for q, h in pairs:
        r = nb.ray_states(sets, q, h, rays, seed=seed)
        if r is None or len(r.x) == 0:
            continue
        k = len(r.x)
        cols["q"].append(np.full(k, q)); cols["n_t"].append(np.full(k, h)); cols["x"].append(r.x)
        cols["side"].append(r.side); cols["offset"].append(r.offset); cols["ray"].append(r.ray)
        cols["margin"].append(r.margin)
        print(f"  states (q={q}, N_t={h}): {k}", flush=True)
    return {k: np.concatenate(v) for k, v in cols.items()}


def summarise(st: dict, status, t_h_us, t_step_us) -> dict:
    """The report's numbers (module docstring) from per-state statuses and times."""
    margin, side, off = st["margin"], st["side"], st["offset"]
    rows = []
    for delta in sorted(set(off.tolist())):
        for s, name in ((-1.0, "inside"), (1.0, "outside")):
            sel = (off == delta) & (side == s)
            hist = {STATUS.get(int(v), str(int(v))): int(np.sum(status[sel] == v)) for v in np.unique(status[sel])}
            rows.append(dict(offset=delta, side=name, states=int(sel.sum()), status=hist,
                             margin_min=float(np.min(margin[sel])), margin_max=float(np.max(margin[sel])),
                             verdict_median_us=float(np.median(t_h_us[sel])), verdict_max_us=float(np.max(t_h_us[sel])),
                             step_median_us=float(np.median(t_step_us[sel])), step_max_us=float(np.max(t_step_us[sel]))))
    wrong_ok = (status == 0) & (margin > WRONG_MARGIN)
    wrong_inf = (status == 1) & (margin < -WRONG_MARGIN)
    undecided = ~np.isin(status, (0, 1))
    big = np.abs(margin) >= DECIDED_MARGIN
    inf = status == 1
    worst = int(np.argmax(np.where(inf, t_h_us, -1.0))) if inf.any() else None
    worst_step = int(np.argmax(t_step_us))
    fail = np.flatnonzero(undecided & big)
    return dict(
        states=int(len(status)), pairs=int(len(set(zip(st["q"].tolist(), st["n_t"].tolist())))), by_offset=rows,
        wrong_ok=int(wrong_ok.sum()), wrong_infeasible=int(wrong_inf.sum()),
        undecided=int(undecided.sum()), undecided_at_margin_ge_1e6=int(len(fail)),
        undecided_margins=sorted(float(m) for m in margin[undecided]),
        failures=[dict(q=int(st["q"][i]), n_t=int(st["n_t"][i]), x0=st["x"][i].tolist(), status=int(status[i]),
                       margin=float(margin[i]), offset=float(off[i]), side=float(side[i])) for i in fail[:50]],
        infeasible_verdicts=int(inf.sum()),
        infeasible_max_us=float(t_h_us[inf].max()) if inf.any() else None,
        infeasible_median_us=float(np.median(t_h_us[inf])) if inf.any() else None,
        infeasible_worst=(dict(q=int(st["q"][worst]), n_t=int(st["n_t"][worst]), x0=st["x"][worst].tolist(),
                               us=float(t_h_us[worst])) if worst is not None else None),
        step_median_us=float(np.median(t_step_us)), step_max_us=float(np.max(t_step_us)),
        step_worst=dict(q=int(st["q"][worst_step]), n_t=int(st["n_t"][worst_step]),
                        x0=st["x"][worst_step].tolist(), us=float(t_step_us[worst_step])),
        targets=dict(infeasible_us=TARGET_INFEASIBLE_US, step_us=TARGET_STEP_US, decided_margin=DECIDED_MARGIN),
        meets=dict(no_undecided_at_1e6=len(fail) == 0, no_wrong=int(wrong_ok.sum() + wrong_inf.sum()) == 0,
                   infeasible=bool(not inf.any() or t_h_us[inf].max() <= TARGET_INFEASIBLE_US),
                   step=bool(np.max(t_step_us) <= TARGET_STEP_US)))


def placed_horizon(exe: Path, xfile: Path, n_t: np.ndarray, reps: int) -> tuple[np.ndarray, np.ndarray]:
    """Status and min-of-reps time (µs) of resmpc_solve_with(FULL, q, N_t) at each state's own horizon N_t (mode
    dfh solves every horizon of q; the other rows are dropped)."""
    r = subprocess.run([str(exe), "dfh", str(xfile), str(reps), CLOCK], capture_output=True, text=True, check=True)
    status = np.full(len(n_t), -1)
    t = np.full(len(n_t), np.nan)
    for line in r.stdout.splitlines():
        w = line.split()
        if w[0] == "hor" and int(w[3]) == int(n_t[int(w[1])]):
            status[int(w[1])], t[int(w[1])] = int(w[4]), float(w[7]) * 1e-3
    if np.any(status < 0):
        raise SystemExit(f"{exe}: no dfh row for {int(np.sum(status < 0))} states")
    return status, t


def markdown(s: dict) -> str:
    out = [f"Near-boundary states: {s['states']} over {s['pairs']} DF pairs (rays at relative offsets from each "
           "feasible region's boundary; C min-of-reps thread CPU times, µs).", "",
           "| offset | side | states | statuses | LP margin min / max | verdict median / max | step median / max |",
           "|---|---|---|---|---|---|---|"]
    for r in s["by_offset"]:
        hist = ", ".join(f"{k} {v}" for k, v in sorted(r["status"].items()))
        out.append(f"| {r['offset']:.0e} | {r['side']} | {r['states']} | {hist} | {r['margin_min']:.2g} / "
                   f"{r['margin_max']:.2g} | {r['verdict_median_us']:.0f} / {r['verdict_max_us']:.0f} | "
                   f"{r['step_median_us']:.0f} / {r['step_max_us']:.0f} |")
    out += ["", f"- wrong verdicts: {s['wrong_ok']} OK beyond the boundary, {s['wrong_infeasible']} INFEASIBLE inside "
            f"(LP margin beyond ±{WRONG_MARGIN:g})",
            f"- no verdict (ERR_SOLVER / ERR_ITER): {s['undecided']}, of them at |LP margin| >= {DECIDED_MARGIN:g}: "
            f"{s['undecided_at_margin_ge_1e6']}",
            f"- infeasible verdicts: {s['infeasible_verdicts']}, median {s['infeasible_median_us'] or 0:.0f} µs, "
            f"max {s['infeasible_max_us'] or 0:.0f} µs (target {TARGET_INFEASIBLE_US:.0f})",
            f"- full step: median {s['step_median_us']:.0f} µs, max {s['step_max_us']:.0f} µs "
            f"(target {TARGET_STEP_US:.0f})"]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--lib-dir", default=str(ROOT / "build" / "c"))
    ap.add_argument("--out", default=str(ROOT / "build" / "bench" / "df_near"))
    ap.add_argument("--rays", type=int, default=10, help="rays per pair")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3, help="C passes (min-of-reps per state)")
    ap.add_argument("--pairs", default="", help="q,n;q,n (default: every generated DF pair)")
    a = ap.parse_args(argv)
    from resmpc.offline.artifact import load_sets

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    sets = load_sets(a.sets)
    gen_pairs = [tuple(p) for p in json.loads((ROOT / "generated_c" / "resmpc_df_manifest.json").read_text())["pairs"]]
    pairs = ([tuple(int(v) for v in s.split(",")) for s in a.pairs.split(";")] if a.pairs else gen_pairs)
    key = json.dumps(dict(sets=hashlib.sha256(Path(a.sets).read_bytes()).hexdigest(), rays=a.rays, seed=a.seed,
                          pairs=pairs))
    cache = out / "states.npz"
    if cache.exists() and str(np.load(cache)["key"]) == key:
        z = np.load(cache)
        st = {k: z[k] for k in z.files if k != "key"}
    else:
        st = make_states(sets, pairs, a.rays, a.seed)
        np.savez(cache, key=np.array(key), **st)
    t_states = time.time() - t0
    xfile = out / "x0_near.bin"
    rec = np.column_stack([st["q"].astype(float), st["x"]])
    np.ascontiguousarray(rec, dtype="<f8").tofile(xfile)
    exe = bench.build_c(out, Path(a.lib_dir))
    status, t_h = placed_horizon(exe, xfile, st["n_t"], a.reps)
    _, step = bench.run_c(exe, "df", xfile, a.reps, CLOCK)
    t_step = np.array([r[5] for r in step]) * 1e-3
    s = summarise(st, status, t_h, t_step)
    s["meta"] = dict(sets=a.sets, lib_dir=a.lib_dir, rays=a.rays, seed=a.seed, reps=a.reps,
                     seconds_states=t_states, seconds=time.time() - t0, loadavg=os.getloadavg())
    np.savez(out / "per_state.npz", status=status, verdict_us=t_h, step_us=t_step, **st)
    (out / "df_near.json").write_text(json.dumps(s, indent=1) + "\n")
    md = markdown(s)
    (out / "df_near.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
