"""`resmpc` command line: offline sets, simulation, experiments."""
from __future__ import annotations

import os

# Small dense matrices only: multithreaded BLAS just oversubscribes the cores
# when grid points / campaign runs run in Dask worker processes (47 s vs 65 s for the ACC grid).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from resmpc.offline.artifact import ArtifactError, write_sets
from resmpc.offline.config import ConfigError, load_config
from resmpc.offline.grid import run_grid
from resmpc.offline.report import report_table


def cmd_offline(args) -> int:
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    model, results = run_grid(cfg, jobs=args.jobs, progress=None if args.quiet else sys.stderr,
                              scheduler=args.scheduler)
    wall = time.perf_counter() - t0
    path = write_sets(args.out, cfg, model, results)
    text = report_table(cfg.name, results, wall)
    (Path(args.out) / "report.txt").write_text(text + "\n")
    print(text)
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="resmpc", description="Resilient robust MPC against actuator DoS.")
    sub = p.add_subparsers(dest="command", required=True)
    o = sub.add_parser("offline", help="Algorithm 1: robust sets for every grid point -> DIR/sets.json")
    o.add_argument("--config", required=True)
    o.add_argument("--out", required=True)
    o.add_argument("--jobs", type=int, default=2,
                   help="worker processes of the embedded Dask cluster (1: in this process)")
    o.add_argument("--scheduler", default=None,
                   help="address of an existing Dask scheduler (e.g. tcp://host:8786) instead of the embedded one")
    o.add_argument("--quiet", action="store_true")
    o.set_defaults(func=cmd_offline)
    from resmpc.runtime import simulate_cmd
    simulate_cmd.add_parser(sub)
    from resmpc.runtime import roa
    roa.add_parser(sub)
    from resmpc.runtime import experiment
    experiment.add_parser(sub)
    from resmpc.runtime import faults
    faults.add_parser(sub)
    from resmpc.runtime import campaign_cmd
    campaign_cmd.add_parser(sub)
    from resmpc.runtime import worstcase
    worstcase.add_parser(sub)
    from resmpc.runtime import paper_claim
    paper_claim.add_parser(sub)
    from resmpc.runtime import regime
    regime.add_parser(sub)
    from resmpc.codegen import cli as codegen_cli
    codegen_cli.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ArtifactError) as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
