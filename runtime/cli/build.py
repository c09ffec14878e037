"""`resmpc build`: config -> offline sets (when stale) -> generated data -> compiled library -> load check, in DIR."""
from __future__ import annotations

import sys

from resmpc.pipeline import build_all
from resmpc.runtime.cli.args import positive_int


def cmd_build(args) -> int:
    b = build_all(args.config, args.out, feedback=args.feedback, prefix=args.prefix, jobs=args.jobs,
                  progress=None if args.quiet else sys.stderr)
    s = b.seconds
    print(f"sets {b.sets_path} ({'computed' if b.offline_ran else 'up to date, reused'}, {s['offline']:.1f} s); "
          f"generated data {b.gen_dir} ({s['codegen']:.1f} s); built in {s['build']:.1f} s")
    print(f"controller {b.library} (static: {b.static_library}): horizons N_t = {b.horizons}, "
          f"feedback {', '.join(b.feedback) or 'none (N_t = 1 only)'}; loaded and checked against the sets")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("build", help="config -> sets -> generated C -> compiled, checked controller in DIR (one call)")
    p.add_argument("--config", required=True, help="the problem (TOML), or a sets.json to build from")
    p.add_argument("--out", required=True, help="output folder: DIR/sets.json, DIR/gen/, DIR/c/lib<prefix>.so, .a")
    p.add_argument("--feedback", default="full",
                   help="N_t >= 2 solvers: full (disturbance feedback, the paper's method, default), fixed "
                        "(fixed feedback, not in the paper), full,fixed, or '' (N_t = 1 only)")
    p.add_argument("--prefix", default="resmpc", help="C symbol prefix (default resmpc): NAME_control, libNAME.so")
    p.add_argument("--jobs", type=positive_int, default=1, help="offline worker processes (1: in this process)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_build)
