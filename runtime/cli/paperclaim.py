"""`resmpc paperclaim`: parse the options, call resmpc.runtime.studies.paper_claim, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import nonneg_int, positive_float, positive_int

from resmpc.runtime.studies.paper_claim import run_paper_claim


def cmd_paperclaim(args) -> int:
    from resmpc.offline.compute import sets_for
    from resmpc.offline.config import load_config
    cfg = load_config(args.config)
    sets = sets_for(cfg, args.sets, args.out, jobs=2, progress=None)
    runs = args.runs if args.runs is not None else (2 if args.quick else 10)
    T = args.t_final if args.t_final is not None else (3.0 if args.quick else None)
    s = run_paper_claim(cfg, sets, args.out, runs=runs, t_final=T, seed=args.seed, lib_path=args.lib,
                        progress=not args.quiet)
    print(s["table_md"])
    print(f"wrote {args.out}/summary.json table.md ({s['wall_seconds']:.0f} s)")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("paperclaim", help="the paper's 38 %%: baseline variants x protocols against the resilient one")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None)
    p.add_argument("--runs", type=positive_int, default=None)
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--lib", default=None)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_paperclaim)
