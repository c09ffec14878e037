"""`resmpc compile`: the CMake build of a generated folder (resmpc.codegen.build), and optionally its install
(find_package(resmpc)) or a self-contained export for another build system."""
from __future__ import annotations

from resmpc.codegen.build import build, export_project, install
from resmpc.runtime.cli.args import positive_int


def cmd_compile(args) -> int:
    r = build(args.gen, args.out, feedback=args.feedback, jobs=args.jobs, tests=args.tests, daqp_dir=args.daqp_dir,
              precision=args.precision)
    print(f"built {r.shared} and {r.static} ({r.precision} precision): feedback "
          f"{','.join(r.feedback) or 'none (N_t = 1 only)'}"
          f"{f', DAQP {r.daqp_dir}' if r.daqp_dir else ''} (configure {r.seconds['configure']:.1f} s, "
          f"build {r.seconds['build']:.1f} s)")
    if args.install:
        print(f"installed into {install(args.out, args.install)} (find_package(resmpc) with CMAKE_PREFIX_PATH)")
    if args.export:
        print(f"exported {export_project(args.gen, args.export, feedback=args.feedback, daqp_dir=args.daqp_dir, overwrite=True)}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("compile", help="CMake build of a generated folder -> lib<prefix>.so, .a (+ install, export)")
    p.add_argument("--gen", required=True, help="generated folder (resmpc codegen --out)")
    p.add_argument("--out", required=True, help="CMake build folder")
    p.add_argument("--feedback", default="auto", help="auto (every kind the folder has, default) or a comma list of "
                                                      "full,fixed ('' = N_t = 1 only); a kind that cannot be built is an error")
    p.add_argument("--jobs", type=positive_int, default=2)
    p.add_argument("--precision", default="double", choices=("double", "single"),
                   help="floating type of the controller (resmpc_real): double (default) or single (float on the FPU, "
                        "DAQP in single precision; GCC; docs/PRECISION.md)")
    p.add_argument("--tests", action="store_true", help="also the C unit tests (a checkout only)")
    p.add_argument("--daqp-dir", default=None, help="DAQP's sources (default: the package's, or build/daqp_sdist)")
    p.add_argument("--install", default=None, metavar="PREFIX", help="then cmake --install into PREFIX")
    p.add_argument("--export", default=None, metavar="DEST", help="then write a self-contained folder to DEST")
    p.set_defaults(func=cmd_compile)
