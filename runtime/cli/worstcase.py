"""`resmpc worstcase`: parse the options, call resmpc.runtime.studies.worstcase, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import fraction, nonneg_int, positive_float, positive_int

import sys
from resmpc.runtime.studies.worstcase import (default_adversaries, default_budget, run_worstcase)


def cmd_worstcase(args) -> int:
    from resmpc.offline.compute import sets_for
    from resmpc.offline.config import load_config
    cfg = load_config(args.config)
    sets = sets_for(cfg, args.sets, args.out, jobs=2, progress=None if args.quiet else sys.stderr)
    runs = args.runs if args.runs is not None else (4 if args.quick else 100)
    T = args.t_final if args.t_final is not None else (2.0 if args.quick else None)
    backend = args.backend
    if backend is None:
        from resmpc.runtime.control.cbinding import library_usable
        backend = "c" if library_usable(sets, args.lib)[0] else "python"
    advs = None
    if args.adversaries:
        W = default_budget(sets) if args.omega_budget is None else float(args.omega_budget)
        known = {a.name: a for a in default_adversaries(cfg, W)}
        names = [n.strip() for n in args.adversaries.split(",") if n.strip()]
        bad = [n for n in names if n not in known]
        if bad or not names:
            print(f"resmpc: error: --adversaries: unknown {bad or names}; choose from {sorted(known)}", file=sys.stderr)
            return 2
        advs = [known[n] for n in names]
    s = run_worstcase(cfg, sets, args.out, runs=runs, t_final=T, seed=args.seed, backend=backend, lib_path=args.lib,
                      feedback=args.feedback, budget=args.omega_budget, ic_scale=args.ic_scale, adversaries=advs,
                      horizons=[1] if backend == "python" else None, progress=not args.quiet,
                      step_budget=args.step_budget)
    for a, d in s["results"].items():
        for c, r in d.items():
            print(f"{a:8s} {c:28s} violated runs {r['runs_with_violation']:3d}/{r['runs']}  instants "
                  f"{r['violation_instants']:4d}  max excess {r['max_excess']:.3g}  cost {r['mean_cost']:.5g}  "
                  f"fallback {r['fallback_steps']}")
    print(f"wrote {args.out}/summary.json table.md WORSTCASE.md worstcase.png worstcase_run0.png ({s['wall_seconds']:.0f} s)")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("worstcase", help="controllers against the worst-case adversary inside the certified budget")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None)
    p.add_argument("--runs", type=positive_int, default=None, help="seeded runs (default 100; quick 4)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--backend", choices=("c", "python"), default=None)
    p.add_argument("--lib", default=None)
    p.add_argument("--feedback", choices=("full", "fixed"), default=None,
                   help="C library feedback kind (default: the library's default)")
    p.add_argument("--omega-budget", type=fraction, default=None, dest="omega_budget",
                   help="adversary's per-period omega bound (default: largest omega_q certified at every level)")
    p.add_argument("--ic-scale", type=positive_float, default=1.0, dest="ic_scale")
    p.add_argument("--adversaries", default=None,
                   help="comma-separated subset of greedy, drift5, large_u (default: all three)")
    p.add_argument("--step-budget", default=None, dest="step_budget", metavar="ROUNDS,WORK",
                   help="--backend c: the work budget of each resmpc_control step of the detector controller "
                        "(DF rounds, work; 0 = no limit)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_worstcase)
