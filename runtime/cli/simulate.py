"""`resmpc simulate`: parse the options, call resmpc.runtime.sim.closed_loop, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import horizons as horizon_list, nonneg_int, positive_float, positive_int

import sys
from pathlib import Path
from resmpc.offline.compute import sets_for
from resmpc.offline.config import SELECTIONS, load_config
from resmpc.runtime.sim.closed_loop import run_simulation


def cmd_simulate(args) -> int:
    cfg = load_config(args.config)
    out = Path(args.out)
    sets = sets_for(cfg, args.sets, out, jobs=args.jobs, progress=None if args.quiet else sys.stderr)
    if sets.name and sets.name != cfg.name:
        print(f"resmpc: warning: sets are for '{sets.name}', config is '{cfg.name}'", file=sys.stderr)
    s = run_simulation(cfg, sets, controller=args.controller, scenario=args.scenario, runs=args.runs,
                       seed=args.seed, out=out, t_final=args.t_final, feedback=args.feedback,
                       progress=None if args.quiet else sys.stderr, backend=args.backend,
                       lib_path=args.lib, horizons=args.horizons, bound=args.bound, mode=args.mode,
                       ic_horizons=args.ic_horizons, step_budget=args.step_budget, selection=args.selection)
    print(f"{args.controller} / {args.scenario}: mean cost {s['mean_cost']:.6g} over {args.runs} runs, "
          f"violations {s['violations']}, non-ok steps {s['infeasible_steps']}, "
          f"fallback steps {s['fallback_steps']}"
          + (f", N_t histogram {s['n_t_histogram']}" if s["n_t_histogram"] else ""))
    for w in s["warnings"]:
        print(f"resmpc: warning: {w}", file=sys.stderr)
    print(f"wrote {out / 'summary.json'}")
    return 0


def add_parser(sub) -> None:
    """Register `simulate` on the CLI's subparsers."""
    p = sub.add_parser("simulate", help="closed-loop runs (resilient or MPC baseline) -> DIR/summary.json")
    p.add_argument("--config", required=True)
    p.add_argument("--controller", choices=("resilient", "mpc"), default="resilient")
    p.add_argument("--scenario", choices=("nominal", "stress"), default="nominal")
    p.add_argument("--runs", type=positive_int, default=10)
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None, help="sets.json (default: compute into OUT/sets)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final")
    p.add_argument("--feedback", choices=("full", "fixed"), default=None,
                   help="N_t >= 2 kind: full (disturbance feedback, the paper's) or fixed from K_q (NOT IN THE PAPER); "
                        "default: the library's own kind with --backend c, full with the Python reference. A kind the "
                        "library does not have is refused")
    p.add_argument("--bound", choices=("paper", "centred"), default="paper",
                   help="N_t > 1 net-additive bound: paper (over X x U) or centred input over the "
                        "terminal set's bounding box (NOT IN THE PAPER; python backend)")
    p.add_argument("--backend", choices=("python", "c"), default="python",
                   help="per-step solve: python reference (default) or the generated C library")
    p.add_argument("--lib", default=None, help="C library for --backend c (default build/c/libresmpc.so)")
    p.add_argument("--horizons", type=horizon_list, default=None,
                   help="comma-separated N_t set (default 1..N; with --backend c: what the library has)")
    p.add_argument("--ic-horizons", type=horizon_list, default=None, dest="ic_horizons",
                   help="horizon set of the initial-condition filter (default: --horizons); e.g. 1 to run "
                        "libraries with and without the DF horizons on the same x0 list")
    p.add_argument("--mode", choices=("oracle", "detector"), default="oracle",
                   help="resilient controller's omega: oracle (true omega of the coming period) or detector "
                        "(residual detector's omega_hat + margin; with --backend c the whole step is resmpc_control)")
    p.add_argument("--selection", choices=SELECTIONS, default=None,
                   help="--mode detector: the omega of the grid-point selection, paper (omega_hat + margin) or hold "
                        "(NOT IN THE PAPER: held after an alarm, slow decay; docs/GUIDE.md); default: the config's "
                        "[detector] selection")
    p.add_argument("--step-budget", default=None, dest="step_budget", metavar="ROUNDS,WORK",
                   help="--backend c --mode detector: the work budget of each resmpc_control step (DF rounds, "
                        "work; 0 = no limit), as an ECU build with RESMPC_BUDGET_ROUNDS/_WORK")
    p.add_argument("--jobs", type=positive_int, default=2, help="offline grid workers when --sets is not given")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_simulate)
