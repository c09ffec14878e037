"""`resmpc value`: parse the options, call resmpc.runtime.studies.value, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import fraction, int_at_least, nonneg_int, positive_float, positive_int

import sys


def cmd_value(args) -> int:
    from resmpc.offline.compute import sets_for
    from resmpc.offline.config import load_config
    from resmpc.runtime.studies.value import CONTROLLERS, attach_value, run_value
    from resmpc.runtime.studies.worstcase import default_adversaries, default_budget
    cfg = load_config(args.config)
    names = None
    if args.adversaries:
        known = [a.name for a in default_adversaries(cfg, 0.0)]
        names = [n.strip() for n in args.adversaries.split(",") if n.strip()]
        bad = [n for n in names if n not in known]
        if bad or not names:
            print(f"resmpc: error: value: --adversaries: unknown {bad or names}; choose from {sorted(known)}",
                  file=sys.stderr)
            return 2
    ctls = CONTROLLERS
    if args.controllers:
        ctls = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
        bad = [n for n in ctls if n not in CONTROLLERS]
        if bad or not ctls or "resilient_df" not in ctls:
            print(f"resmpc: error: value: --controllers: unknown {bad or list(ctls)} (resilient_df is required); "
                  f"choose from {list(CONTROLLERS)}", file=sys.stderr)
            return 2
    sets = sets_for(cfg, args.sets, args.out, jobs=2, progress=None if args.quiet else sys.stderr)
    advs = None
    if names:
        W = default_budget(sets) if args.omega_budget is None else float(args.omega_budget)
        known = {a.name: a for a in default_adversaries(cfg, W)}
        advs = [known[n] for n in names]
    command = "resmpc " + " ".join(sys.argv[1:]) if args.command_text is None else args.command_text
    s = run_value(cfg, sets, args.out, runs=args.runs, t_final=args.t_final, seed=args.seed, lib_path=args.lib,
                  roa_grid=args.roa_grid, roa_t_final=args.roa_t_final, ic_scale=args.ic_scale, adversaries=advs,
                  budget=args.omega_budget, controllers=ctls, progress=not args.quiet, command=command)
    for c in s["cells"]:
        for n in s["controllers"]:
            r = s["table"][c][n]
            print(f"{c:8s} {n:22s} left X {r['runs_violated']:3d}/{r['runs']} (upper95 {r['violation_upper95']:.3f})  "
                  f"cost mean {r['mean_cost']:.5g} p95 {r['p95_cost']:.5g}")
    for n, a in s["roa"]["per_controller"].items():
        print(f"roa {n:22s} {a['kept']}/{s['roa']['points']} lattice states kept (volume {a['volume']:.4g})")
    print(f"wrote {args.out}/summary.json VALUE.md value_roa.png ({s['wall_seconds']:.0f} s)")
    if args.attach:
        print(f"wrote the value table into {attach_value(args.attach, s)} and REPORT.md")
    return 0


def add_parser(sub) -> None:
    """Register `value` on the CLI's subparsers."""
    p = sub.add_parser("value", help="value table: resilient DF/FF vs robust fixed q, sat(K_q x), MPC; regions of "
                                     "attraction under the worst-case adversary")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None)
    p.add_argument("--lib", default=None, help="C library with both feedback kinds (WITH_DF=1 WITH_FF=1)")
    p.add_argument("--runs", type=positive_int, default=100, help="seeded runs per cell (default 100)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final",
                   help="seconds per run (default: the config's t_final)")
    p.add_argument("--roa-grid", type=int_at_least(2), default=21, dest="roa_grid",
                   help="lattice points per axis of X for the regions of attraction (default 21)")
    p.add_argument("--roa-t-final", type=positive_float, default=None, dest="roa_t_final",
                   help="seconds per lattice run (default: --t-final)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--ic-scale", type=positive_float, default=1.0, dest="ic_scale")
    p.add_argument("--omega-budget", type=fraction, default=None, dest="omega_budget")
    p.add_argument("--adversaries", default=None, help="comma-separated subset of greedy, drift5, large_u "
                                                       "(default: all three; the first one is the ROA's)")
    p.add_argument("--controllers", default=None, help="comma-separated subset (default: all)")
    p.add_argument("--attach", default=None, metavar="DIR",
                   help="also write the table into DIR/summary.json and DIR/REPORT.md of `resmpc experiment`")
    p.add_argument("--command-text", default=None, dest="command_text")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_value)
