"""`resmpc offline`: Algorithm 1 for every grid point of a config -> DIR/sets.json, report.txt."""
from __future__ import annotations

from resmpc.runtime.cli.args import positive_int

import sys

from resmpc.offline.compute import compute_sets
from resmpc.offline.config import load_config


def cmd_offline(args) -> int:
    run = compute_sets(load_config(args.config), args.out, jobs=args.jobs,
                       progress=None if args.quiet else sys.stderr, scheduler=args.scheduler)
    if not args.quiet:
        print(run.report)
    print(f"wrote {run.path}")
    return 0


def add_parser(sub) -> None:
    o = sub.add_parser("offline", help="Algorithm 1: robust sets for every grid point -> DIR/sets.json")
    o.add_argument("--config", required=True)
    o.add_argument("--out", required=True)
    o.add_argument("--jobs", type=positive_int, default=2,
                   help="worker processes of the embedded Dask cluster (1: in this process)")
    o.add_argument("--scheduler", default=None,
                   help="address of an existing Dask scheduler (e.g. tcp://host:8786) instead of the embedded one")
    o.add_argument("--quiet", action="store_true")
    o.set_defaults(func=cmd_offline)
