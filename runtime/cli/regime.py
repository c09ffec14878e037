"""`resmpc regime`: parse the options, call resmpc.runtime.studies.regime, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import nonneg_int, positive_float, positive_int

import sys
from resmpc.runtime.studies.report_md import render_regime
from resmpc.runtime.studies.regime import (QUICK, parse_floats, run_regime)


def cmd_regime(args) -> int:
    from resmpc.offline.compute import sets_for
    from resmpc.offline.config import load_config
    cfg = load_config(args.config)
    try:
        starts = parse_floats(args.starts, "--starts") if args.starts else None
        scales = parse_floats(args.ic_scales, "--ic-scales") if args.ic_scales else None
        ws = parse_floats(args.intensities, "--intensities") if args.intensities else None
    except ValueError as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2
    tau = float(cfg.model.tau)
    if args.quick:
        T = args.t_final if args.t_final is not None else QUICK["t_final_periods"] * tau
        runs = args.runs if args.runs is not None else QUICK["runs"]
        starts = starts or (0.0, round(round(T / 2 / tau) * tau, 10))
        scales = scales or QUICK["ic_scales"]
        ws = ws or QUICK["intensities"]
    else:
        T = args.t_final if args.t_final is not None else 4.0
        runs = args.runs if args.runs is not None else 3
    command = "resmpc " + " ".join(sys.argv[1:]) if args.command_text is None else args.command_text
    sets = sets_for(cfg, args.sets, args.out, jobs=2, progress=None)
    try:
        s = run_regime(cfg, sets, args.out, starts=starts, ic_scales=scales, intensities=ws, runs=runs, t_final=T,
                       seed=args.seed, lib_path=args.lib, command=command, progress=not args.quiet)
    except ValueError as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2
    print(render_regime(s))
    print(f"wrote {args.out}/regime.json REGIME.md regime.png ({s['wall_seconds']:.0f} s)")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("regime", help="regime map: improvement and violation rate vs attack start, x0 scale, omega")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None)
    p.add_argument("--starts", default=None, help="attack starts [s], comma-separated (default 0, T/4, T/2)")
    p.add_argument("--ic-scales", default=None, dest="ic_scales", help="x0 scales in (0, 1] (default 0.25,0.5,1)")
    p.add_argument("--intensities", default=None, help="blocked fraction per period (default 0.2,0.4)")
    p.add_argument("--runs", type=positive_int, default=None, help="runs per cell (default 3; quick 1)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final", help="default 4 s; quick 8 periods")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--lib", default=None)
    p.add_argument("--command-text", default=None, dest="command_text",
                   help="the command written into the caption (default: this process's arguments)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_regime)
