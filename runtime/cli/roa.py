"""`resmpc roa`: parse the options, call resmpc.runtime.studies.roa, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import int_at_least, nonneg_int, positive_int

import json
import sys
from pathlib import Path
from resmpc.offline.artifact import write_atomic
from resmpc.offline.compute import sets_for
from resmpc.offline.config import load_config
from resmpc.runtime.studies.roa import (estimate_roa, plot_roa, slice_feasibility)


def cmd_roa(args) -> int:
    cfg = load_config(args.config)
    out = Path(args.out)
    sets = sets_for(cfg, args.sets, out, jobs=args.jobs, progress=None)
    qs = [args.q] if args.q is not None else [p.q for p in sets.certified]
    if not qs:
        print("resmpc: error: no certified grid point", file=sys.stderr)
        return 2
    for q in qs:
        if not (0 <= q < len(sets.points)) or not sets.points[q].certified:
            print(f"resmpc: error: grid point q={q} is not certified", file=sys.stderr)
            return 2
    doc = {"config": cfg.name, "points": []}
    out.mkdir(parents=True, exist_ok=True)
    for q in qs:
        res = estimate_roa(sets, q, args.samples, args.seed, feedback=args.feedback,
                           progress=None if args.quiet else sys.stderr)
        if sets.n > 2:
            res["_slices"] = slice_feasibility(sets, q, args.slice_grid, feedback=args.feedback)
            res["slices"] = [{"plane": sl["plane"], "grid": args.slice_grid,
                              "fraction": {str(h): float(f.mean()) for h, f in sl["feasible"].items()}}
                             for sl in res["_slices"]]
        png = out / (f"roa_q{q}.png" if len(qs) > 1 else "roa.png")
        plot_roa(sets, res, png)
        doc["points"].append({k: v for k, v in res.items() if not k.startswith("_")})
        line = " ".join(f"N{h}={d['fraction']:.3f}" for h, d in res["per_horizon"].items())
        print(f"q={q} omega={res['omega']:.3f} ||y||={res['ynorm']:.2f}: {line} "
              f"adaptive={res['adaptive']['fraction']:.3f}  ({png})")
    write_atomic(out / "roa.json", json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out / 'roa.json'}")
    return 0


def add_parser(sub) -> None:
    """Register `roa` on the CLI's subparsers."""
    p = sub.add_parser("roa", help="region of attraction per horizon -> DIR/roa.json, DIR/roa.png")
    p.add_argument("--config", required=True)
    p.add_argument("--sets", default=None, help="sets.json (default: compute into OUT/sets)")
    p.add_argument("--q", type=nonneg_int, default=None, help="grid point (default: every certified one)")
    p.add_argument("--samples", type=positive_int, default=500)
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--slice-grid", type=int_at_least(2), default=21, dest="slice_grid",
                   help="lattice size of the coordinate-plane slices drawn for n > 2")
    p.add_argument("--feedback", choices=("full", "fixed"), default="full")
    p.add_argument("--jobs", type=positive_int, default=2)
    p.add_argument("--out", required=True)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_roa)
