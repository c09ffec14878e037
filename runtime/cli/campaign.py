"""`resmpc campaign`: seeded Monte-Carlo closed loops on Dask -> DIR/records.parquet, summary.json.

    resmpc campaign --config configs/acc.toml --sets build/acc/sets.json --runs 10000 \
        --scenarios nominal,stress --modes oracle,detector --seed 0 --out build/campaign \
        [--lib build/c/libresmpc.so] [--workers N | --scheduler tcp://host:8786] [--resume]
    resmpc campaign ... --replay J --out DIR      # run (seed, j) of the one given cell alone, write its trace

--campaign-file FILE.toml takes the same settings from its [campaign] table (flags override).
See docs/CAMPAIGNS.md.
"""
from __future__ import annotations

from resmpc.runtime.cli.args import nonneg_int, positive_float, positive_int

import json
import sys
from pathlib import Path

from resmpc.runtime.studies.campaign_spec import CampaignError, CampaignSpec, spec_from_file

__all__ = ["add_parser", "cmd_campaign", "spec_from_args"]


def _names(text):
    return None if text is None else tuple(t.strip() for t in str(text).split(",") if t.strip())


def spec_from_args(args) -> CampaignSpec:
    """CampaignSpec from the parsed flags (and --campaign-file); CampaignError on bad arguments."""
    kw = {"config": args.config, "sets": args.sets, "seed": args.seed, "runs": args.runs,
          "scenarios": _names(args.scenarios), "modes": _names(args.modes),
          "faults": _names(args.faults), "controller": args.controller,
          "backend": args.backend, "lib": args.lib, "engine": args.engine, "t_final": args.t_final,
          "ic_scale": args.ic_scale, "ic_max_tries": args.ic_max_tries, "chunk": args.chunk,
          "ic_filter": False if args.no_ic_filter else None}
    if args.campaign_file:
        return spec_from_file(args.campaign_file, **kw)
    missing = [f"--{k}" for k in ("config", "sets") if not kw[k]]
    if missing:
        raise CampaignError(f"campaign: {' and '.join(missing)} required (or --campaign-file)")
    return CampaignSpec(**{k: v for k, v in kw.items() if v is not None})


def cmd_campaign(args) -> int:
    try:
        spec = spec_from_args(args)
        if args.workers is not None and args.workers < 1:
            raise CampaignError(f"campaign: --workers must be a positive integer, got {args.workers!r}")
        if args.workers is not None and args.scheduler:
            raise CampaignError("campaign: --workers sizes the embedded cluster; with --scheduler the "
                                "cluster's own workers run the tasks (give one of them)")
        if args.replay is not None:
            return _replay(spec, args)
        from resmpc.runtime.studies.campaign import CampaignInterrupted, run_campaign
        try:
            s = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                             progress=None if args.quiet else sys.stderr)
        except (CampaignInterrupted, KeyboardInterrupt):
            return 130
    except CampaignError as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2
    print((Path(args.out) / "summary.txt").read_text(), end="")
    print(f"wrote {Path(args.out) / 'records.parquet'}, {Path(args.out) / 'summary.json'}")
    return 0 if all(c["errors"] == 0 for c in s["cells"]) else 1


def _replay(spec: CampaignSpec, args) -> int:
    """One run (seed, cell, j) with simulator.simulate; its trace (npz) and record (json) into --out."""
    from resmpc.runtime.studies.campaign import CampaignContext, run_one
    if len(spec.cells) != 1:
        raise CampaignError("campaign: --replay needs exactly one cell (one --scenarios, --modes and --faults value)")
    j = int(args.replay)
    if not 0 <= j:
        raise CampaignError(f"campaign: --replay must be a replicate index >= 0, got {j}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = run_one(CampaignContext(spec.with_(engine="loop", runs=max(spec.runs, j + 1))), 0, j, trace_out=out / "trace.npz")
    (out / "record.json").write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n")
    print(json.dumps(rec, indent=1, sort_keys=True))
    print(f"wrote {out / 'trace.npz'}, {out / 'record.json'}", file=sys.stderr)
    return 0 if not rec["error"] else 1


def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="seeded Monte-Carlo closed loops on Dask -> DIR/records.parquet, summary")
    p.add_argument("--config", default=None)
    p.add_argument("--sets", default=None, help="sets.json of the offline run (the C library's sets)")
    p.add_argument("--campaign-file", default=None, dest="campaign_file",
                   help="TOML file with a [campaign] table (keys as these flags, with _ for -)")
    p.add_argument("--out", required=True)
    p.add_argument("--runs", type=positive_int, default=None, help="replicates per cell (default 100)")
    p.add_argument("--seed", type=nonneg_int, default=None, help="campaign seed (default 0)")
    p.add_argument("--scenarios", default=None, help="comma-separated: nominal,stress,none (default nominal)")
    p.add_argument("--modes", default=None, help="comma-separated: oracle,detector (default detector)")
    p.add_argument("--faults", default=None, help="comma-separated fault families from 4 s to 10 s: none, "
                   "long_attack, blind_detector (default none)")
    p.add_argument("--controller", default=None, help="resilient (default) or mpc")
    p.add_argument("--backend", default=None, help="c (default) or python")
    p.add_argument("--engine", default=None, help="batch (default: runs stepped together) or loop (simulate per run)")
    p.add_argument("--lib", default=None, help="C library (default build/c/libresmpc.so)")
    p.add_argument("--t-final", type=positive_float, default=None, dest="t_final")
    p.add_argument("--ic-scale", type=positive_float, default=None, dest="ic_scale",
                   help="initial states uniform in this fraction of the state box (default 0.5)")
    p.add_argument("--ic-max-tries", type=positive_int, default=None, dest="ic_max_tries",
                   help="initial-state candidates per run before the run fails (default 1000)")
    p.add_argument("--no-ic-filter", action="store_true", dest="no_ic_filter",
                   help="keep every drawn initial state (default: only those feasible at t = 0)")
    p.add_argument("--chunk", type=positive_int, default=None, help="runs per Dask task (default 100)")
    p.add_argument("--workers", type=positive_int, default=None, help="worker processes of the embedded cluster "
                   "(default: one per core)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:8786)")
    p.add_argument("--resume", action="store_true", help="finish an interrupted campaign in --out")
    p.add_argument("--replay", type=nonneg_int, default=None, help="run replicate J of the (single) cell alone")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_campaign)
