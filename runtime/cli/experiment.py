"""`resmpc experiment`: parse the options, call resmpc.runtime.studies.experiment, print."""
from __future__ import annotations

from resmpc.runtime.cli.args import nonneg_int, positive_float, positive_int

import sys
from pathlib import Path
from resmpc.runtime.control.cbinding import library_usable
from resmpc.runtime.studies.experiment import QUICK, SCENARIOS, run_experiment


def cmd_experiment(args) -> int:
    from resmpc.offline.artifact import load_sets
    from resmpc.offline.compute import sets_for
    from resmpc.offline.config import load_config
    from resmpc.runtime.control.detector import check_evaluation_seed
    cfg = load_config(args.config)
    try:
        check_evaluation_seed(args.seed, cfg.detector.tuning_seeds)
    except ValueError as e:
        print(f"resmpc: error: --seed: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    quiet = args.quiet
    sets_path = args.sets
    if sets_path is None:
        cand = Path("build") / Path(args.config).stem / "sets.json"
        if cand.exists() and load_sets(cand).name == cfg.name:
            sets_path = cand
            print(f"resmpc experiment: using {cand} (pass --sets to choose another)", file=sys.stderr)
    sets = sets_for(cfg, sets_path, out, jobs=args.jobs, progress=None if quiet else sys.stderr)
    runs = args.runs if args.runs is not None else (QUICK["runs"] if args.quick else 10)
    t_final = args.t_final if args.t_final is not None else (QUICK["t_final"] if args.quick else None)
    horizons = QUICK["horizons"] if args.quick else None
    backend = args.backend
    ok, why = library_usable(sets, args.lib)
    if backend is None:
        backend = "c" if ok else "python"
        if not ok:
            print(f"resmpc experiment: note: C library not usable ({why}); using the Python reference "
                  "(--backend python)", file=sys.stderr)
    elif backend == "c" and not ok:
        print(f"resmpc: error: --backend c: {why}", file=sys.stderr)
        return 2
    if backend == "c":
        horizons = None       # the detector runs resmpc_control, i.e. every horizon the library has
    if horizons is not None:
        horizons = [h for h in horizons if h <= int(sets.N)]
    s = run_experiment(cfg, sets, out, runs=runs, t_final=t_final, seed=args.seed, backend=backend,
                       lib_path=args.lib, horizons=horizons, visibility=args.visibility_level,
                       progress=None if quiet else sys.stderr, feedback=args.feedback)
    sc = s["scenarios"]
    for scen in SCENARIOS:
        print(f"{scen:8s} MPC {sc[scen]['mpc']['mean_cost']:.5g}  resilient {sc[scen]['resilient']['mean_cost']:.5g}"
              f"  improvement {sc[scen]['improvement_pct']:+.1f} %  violations {sc[scen]['mpc']['violations']}/"
              f"{sc[scen]['resilient']['violations']}  fallback (resilient) {sc[scen]['resilient']['fallback_steps']}")
    d = s["detection"]
    print(f"detection: FPR {d['fpr']:.4f} TPR {d['tpr']:.4f} TPR|u|>={d['visibility_level']:.3g} "
          f"{d['tpr_conditioned']:.4f} omega MAE {d['omega_mae']:.4f}; omega > omega_q in "
          f"{d['periods_omega_above_omega_q']}/{d['periods']} periods")
    r = s["runtime_us"]
    print(f"runtime median [us]: MPC {r['mpc']:.1f}, resilient N=1 {r['resilient_N1']:.1f}, "
          f"N={max(s['horizons'])} {r['resilient_N5']:.1f} ({backend})")
    for w in s["warnings"]:
        print(f"resmpc: warning: {w}", file=sys.stderr)
    print(f"wrote {out}/: detection.png closed_loop.png mpc_vs_resilient.png cost.png runtime.png roc.png "
          f"table.md table.csv summary.json REPORT.md  ({s['wall_seconds']:.0f} s)")
    return 0


def add_parser(sub) -> None:
    """Register `experiment` on the CLI's subparsers."""
    p = sub.add_parser("experiment", help="paper §5 experiments (detector in the loop, MPC baseline) -> figures, "
                                          "table, summary.json, REPORT.md")
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sets", default=None,
                   help="sets.json (default: build/<config stem>/sets.json if it is for this config, "
                        "else computed into OUT/sets)")
    p.add_argument("--runs", type=positive_int, default=None, help="initial conditions per scenario (default 10; quick 2)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final",
                   help="run length [s] (default: config [simulation] t_final; quick 3)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument("--backend", choices=("c", "python"), default=None,
                   help="resilient per-step solve (default c when build/c/libresmpc.so fits the sets, else python)")
    p.add_argument("--lib", default=None, help="C library (default build/c/libresmpc.so or $RESMPC_LIB)")
    p.add_argument("--quick", action="store_true", help="smoke setting: 2 runs, 3 s, horizons [1, 2]")
    p.add_argument("--visibility-level", type=positive_float, default=None, dest="visibility_level",
                   help="|u| level for the conditioned TPR (default: unit-SNR level of one blocked sub-step)")
    p.add_argument("--jobs", type=positive_int, default=2, help="offline grid workers when the sets are computed")
    p.add_argument("--feedback", choices=("full", "fixed"), default=None,
                   help="N_t >= 2 kind: full disturbance feedback (paper) or fixed from K_q (NOT IN THE PAPER); "
                        "default: the C library's default kind, full for --backend python")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_experiment)
