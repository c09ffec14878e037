"""`resmpc faults`: parse the options, call resmpc.runtime.studies.faults, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import nonneg_int, positive_float

import json
import sys
from pathlib import Path
from resmpc.offline.artifact import check_matches, load_sets, write_atomic
from resmpc.offline.config import load_config
from resmpc.runtime.studies.faults import (FAULTS, run_fault)


def cmd_faults(args) -> int:
    cfg = load_config(args.config)
    sets = load_sets(args.sets)
    check_matches(cfg, sets)
    res = {}
    for f in (args.faults.split(",") if args.faults else FAULTS):
        r = run_fault(cfg, sets, f, lib_path=args.lib, seed=args.seed, t_final=args.t_final)
        res[f] = r
        print(f"{f:15s} inputs finite/in U {r['inputs_finite']}/{r['inputs_in_U']}, X violations "
              f"{r['state_violations']}, fallback steps {r['fallback_steps']}, statuses {r['statuses']}")
    out = Path(args.out)
    write_atomic(out / "faults.json", json.dumps(res, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out / 'faults.json'}", file=sys.stderr)
    return 0 if all(r["inputs_finite"] and r["inputs_in_U"] for r in res.values()) else 1


def add_parser(sub) -> None:
    p = sub.add_parser("faults", help="fault injection in closed loop on the C controller -> DIR/faults.json")
    p.add_argument("--config", required=True)
    p.add_argument("--sets", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--lib", default=None, help="C library (default build/c/libresmpc.so)")
    p.add_argument("--faults", default=None, help=f"comma-separated subset of {','.join(FAULTS)}")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--t-final", type=positive_float, default=20.0, dest="t_final")
    p.set_defaults(func=cmd_faults)
