"""Single vs double precision of the generated C controller on the same states (-> build/precision/precision.json).

Not a test (tests/c/test_c_f32.py checks the soundness property); the measurement behind docs/PRECISION.md.
Both libraries are built from one generated folder (`resmpc compile --precision double|single`, DF horizons only).
Every state x is rounded to float32 first (what the single-precision library gets) and both libraries see that x.

States
  bench      per q in --qs: closed loops of the double library's DF step (bench.closed_loop, the generator of
             `make bench`) and bisected near-boundary states (bench.boundary_states), as `make bench`
  rays       per (q, N_t) pair of --qs: --rays random directions from a feasible closed-loop state; the boundary
             t* of the double library's verdict along each (bisection to 1e-13 relative), then the states at
             relative offsets --offsets inside (t* (1 - e)) and outside (t* (1 + e)); --lp: the LP margin
             (offline/df_rows.min_violation, the exact reference) of every state the float library calls OK

Per horizon (resmpc_solve_with(FULL, q, N_t)): the status pair (double, single), and for both OK
|du0| / (1 + |u0|); per step (resmpc_step_with(FULL, q)): chosen N_t pair and |du| / (1 + |u|).

  .venv/bin/python bench/precision.py [--qs 0,4,8,12] [--rays 4] [--lp]
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402

ROOT = bench.ROOT
OFFSETS = (1e-6, 1e-4, 1e-2)
STATUS = {0: "OK", 1: "INFEASIBLE", 7: "ERR_ITER", 8: "ERR_SOLVER", 12: "DOMINATED", 13: "BUDGET"}


def build_libs(gen: Path, out: Path, jobs: int) -> dict:
    """{precision: libresmpc.so} for double and single, DF horizons only."""
    from resmpc.codegen import build
    return {p: build.build(gen, out / p, feedback=("full",), jobs=jobs, precision=p,
                           targets=("resmpc_shared",)).shared for p in ("double", "single")}


def f32(x) -> np.ndarray:
    """x rounded to the nearest float32, as float64 (what both libraries are given)."""
    return np.asarray(np.asarray(x, np.float64).astype(np.float32), np.float64)


def ray_states(dlib, sets, q: int, h: int, starts, n_rays: int, offsets, rng) -> list:
    """[(offset, side, x)] around the double verdict's boundary along random rays from feasible starts."""
    lo, hi = np.asarray(sets.x_min, float), np.asarray(sets.x_max, float)

    def ok(x):
        return dlib.solve(q, h, f32(x), feedback="full", raise_errors=False).status == 0
    feas = [x for x in starts if ok(x)]
    out = []
    for i in range(min(n_rays, len(feas))):
        c = feas[(i * 5) % len(feas)]
        d = rng.standard_normal(lo.size) * (hi - lo)
        # the farthest t with c + t d in X, then the verdict's boundary in (0, t_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            tm = np.min(np.where(d > 0, (hi - c) / d, np.where(d < 0, (lo - c) / d, np.inf)))
        if not np.isfinite(tm) or ok(c + tm * d):
            continue
        a, b = 0.0, tm
        while b - a > 1e-13 * b:
            m = 0.5 * (a + b)
            if ok(c + m * d):
                a = m
            else:
                b = m
        for e in offsets:
            out.append((e, "inside", c + a * (1 - e) * d))
            out.append((e, "outside", c + b * (1 + e) * d))
    return out


def rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / (1.0 + np.abs(np.asarray(a)))))


def summary(vals: list) -> dict:
    if not vals:
        return {"n": 0}
    v = np.asarray(vals, float)
    return {"n": int(v.size), "median": float(np.median(v)), "p90": float(np.quantile(v, 0.9)), "max": float(v.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default=str(ROOT / "build" / "acc" / "sets.json"))
    ap.add_argument("--gen", default=str(ROOT / "generated_c"))
    ap.add_argument("--out", default=str(ROOT / "build" / "precision"))
    ap.add_argument("--qs", default="0,4,8,12")
    ap.add_argument("--traj", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--boundary", type=int, default=3)
    ap.add_argument("--rays", type=int, default=4)
    ap.add_argument("--offsets", default=",".join(f"{e:g}" for e in OFFSETS))
    ap.add_argument("--lp", action="store_true", help="LP margin of every state the float library calls OK")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.control.cbinding import CLibrary
    sets = load_sets(a.sets)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    so = build_libs(Path(a.gen), out, a.jobs)
    dlib, slib = CLibrary(so["double"]), CLibrary(so["single"])
    pairs = {tuple(x) for x in json.loads((Path(a.gen) / "resmpc_df_manifest.json").read_text())["pairs"]}
    qs = [int(v) for v in a.qs.split(",") if v != ""]
    offsets = [float(v) for v in a.offsets.split(",")]
    rng = np.random.default_rng(a.seed)
    ref = None
    if a.lp:
        from resmpc.offline import df_rows as dr
        from resmpc.runtime.control.reference import ReferenceSolver
        ref = ReferenceSolver(sets)
    horizon = {"bench": Counter(), **{f"rays {e:g} {s}": Counter() for e in offsets for s in ("inside", "outside")}}
    du_h = {k: [] for k in horizon}
    step_nt, du_step = Counter(), []
    lp_single_ok = []
    for q in qs:
        xs, _, _ = bench.closed_loop(dlib, sets, q, a.traj, a.steps, a.seed)
        if len(xs) == 0:
            continue
        hs = [h for h in range(2, int(sets.N) + 1) if (q, h) in pairs]
        bd = bench.boundary_states(dlib, sets, q, xs, hs, a.boundary, 30, a.seed)
        for x in np.concatenate([xs, bd]):
            x = f32(x)
            sd = dlib.step(q, x, feedback="full", raise_errors=False)
            ss = slib.step(q, x, feedback="full", raise_errors=False)
            step_nt[f"{sd.n_t}->{ss.n_t}"] += 1
            if sd.status == 0 and ss.status == 0:
                du_step.append(rel(sd.u, ss.u))
            for h in hs:
                rd = dlib.solve(q, h, x, feedback="full", raise_errors=False)
                rs = slib.solve(q, h, x, feedback="full", raise_errors=False)
                horizon["bench"][f"{STATUS.get(rd.status, rd.status)}->{STATUS.get(rs.status, rs.status)}"] += 1
                if rd.status == 0 and rs.status == 0:
                    du_h["bench"].append(rel(rd.u, rs.u))
        for h in hs:
            for e, side, x in ray_states(dlib, sets, q, h, xs, a.rays, offsets, rng):
                x = f32(x)
                rd = dlib.solve(q, h, x, feedback="full", raise_errors=False)
                rs = slib.solve(q, h, x, feedback="full", raise_errors=False)
                key = f"rays {e:g} {side}"
                horizon[key][f"{STATUS.get(rd.status, rd.status)}->{STATUS.get(rs.status, rs.status)}"] += 1
                if rd.status == 0 and rs.status == 0:
                    du_h[key].append(rel(rd.u, rs.u))
                if ref is not None and rs.status == 0:
                    lp_single_ok.append({"q": q, "n_t": h, "offset": e, "side": side,
                                         "lp_margin": dr.min_violation(ref.problem(q, h), x)})
    doc = {"meta": {"sets": sets.name, "qs": qs, "offsets": offsets, "rays": a.rays, "seed": a.seed,
                    "libraries": {k: str(v) for k, v in so.items()},
                    "note": "status pairs double->single per (q, N_t) solve; du = |u0_double - u0_single| / "
                            "(1 + |u0_double|) where both are OK; x rounded to float32 for both"},
           "horizons": {k: {"status_pairs": dict(sorted(v.items())), "du0": summary(du_h[k])}
                        for k, v in horizon.items()},
           "steps": {"chosen_n_t_pairs": dict(sorted(step_nt.items())), "du": summary(du_step)}}
    if ref is not None:
        m = [r["lp_margin"] for r in lp_single_ok]
        doc["lp_margin_of_single_ok"] = {"n": len(m), "max": max(m) if m else None,
                                         "positive": sum(1 for v in m if v > 0), "states": lp_single_ok}
    (out / "precision.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: v for k, v in doc.items() if k != "lp_margin_of_single_ok"}, indent=1))
    if ref is not None:
        print("LP margin of single-precision OK states:", {k: v for k, v in doc["lp_margin_of_single_ok"].items()
                                                           if k != "states"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
