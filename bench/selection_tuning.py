"""Tuning of the hold selection (NOT IN THE PAPER; [detector] selection = "hold", hold_boost, hold_decay).

    .venv/bin/python bench/selection_tuning.py --config configs/acc.toml --sets build/acc/sets.json \
        --lib build/c/libresmpc.so --runs 6 --boost 0,0.1,0.2 --decay 0.001,0.005 --out build/selection_tuning/acc

Not part of `make test`. For every (hold_boost, hold_decay) of the grid, `--runs` closed loops of the nominal
scenario with the resilient controller in mode 'detector' (the C library's resmpc_control), and the same loops with
the paper's selection: premise coverage (share of the blocked input, blocked sub-steps x |u|, in periods whose true
omega <= omega_q of the grid point used; runtime/studies/experiment.py premise) and the mean cost against the paper's.
Seeds: SeedSequence(TUNING_SEED_BASE + 500) (>= 10000, so never an evaluation seed of `resmpc experiment`).
Outputs: OUT/selection_tuning.json and OUT/selection_tuning.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from resmpc.offline.artifact import load_sets
from resmpc.offline.config import load_config
from resmpc.runtime.control.detector import TUNING_SEED_BASE
from resmpc.runtime.sim.closed_loop import run_simulation
from resmpc.runtime.studies.experiment import premise

SEED = TUNING_SEED_BASE + 500


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def _run(cfg, sets, args, selection: str, work: Path) -> dict:
    traces = []
    s = run_simulation(cfg, sets, controller="resilient", scenario="nominal", runs=args.runs, seed=SEED, out=work,
                       t_final=args.t_final, backend="c", lib_path=args.lib, mode="detector", progress=None,
                       selection=selection, feedback=None,
                       on_run=lambda i, x0, tr, ctl, secs: traces.append(tr))
    return dict(premise(traces, sets), mean_cost=float(s["mean_cost"]), violations=int(s["violations"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--sets", required=True)
    ap.add_argument("--lib", required=True)
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--t-final", type=float, default=None, dest="t_final")
    ap.add_argument("--boost", type=_floats, default=[0.0, 0.1, 0.2])
    ap.add_argument("--decay", type=_floats, default=[0.001, 0.005])
    ap.add_argument("--start", type=_floats, default=[0.0, 0.5])
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    base = load_config(args.config)
    sets = load_sets(args.sets)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    paper = _run(base, sets, args, "paper", out / "runs_paper")
    rows = []
    for st in args.start:
        for b in args.boost:
            for d in args.decay:
                cfg = dataclasses.replace(base, detector=dataclasses.replace(base.detector, hold_boost=b, hold_decay=d,
                                                                             hold_start=st))
                r = _run(cfg, sets, args, "hold", out / "runs_hold")
                r.update(hold_boost=b, hold_decay=d, hold_start=st,
                         cost_over_paper_pct=100.0 * (r["mean_cost"] - paper["mean_cost"]) / paper["mean_cost"])
                rows.append(r)
                print(f"start {st:g} boost {b:g} decay {d:g}: coverage {r['premise_coverage']:.3f} "
                      f"cost {r['cost_over_paper_pct']:+.2f} %", file=sys.stderr)
    doc = {"config": base.name, "seed": SEED, "runs": args.runs, "t_final": args.t_final, "paper": paper, "hold": rows,
           "wall_seconds": time.perf_counter() - t0}
    (out / "selection_tuning.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    md = [f"# Hold selection tuning ({base.name}; seed {SEED}, {args.runs} runs, nominal scenario)", "",
          f"paper's selection: premise coverage {paper['premise_coverage']:.3f}, mean cost {paper['mean_cost']:.6g}", "",
          "| hold_start | hold_boost | hold_decay | premise coverage | periods omega > omega_q | mean cost | vs paper's "
          "| violations |", "|---|---|---|---|---|---|---|---|"]
    md += [f"| {r['hold_start']:g} | {r['hold_boost']:g} | {r['hold_decay']:g} | {r['premise_coverage']:.3f} | "
           f"{r['periods_omega_above_omega_q']} of {r['periods']} | {r['mean_cost']:.6g} | "
           f"{r['cost_over_paper_pct']:+.2f} % | {r['violations']} |" for r in rows]
    (out / "selection_tuning.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
