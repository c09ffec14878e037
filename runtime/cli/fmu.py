"""`resmpc fmu`: one generated controller as an FMI 2.0 co-simulation FMU (resmpc.codegen.fmu.package_fmu)."""
from __future__ import annotations

from resmpc.codegen.fmu import package_fmu
from resmpc.runtime.cli.args import positive_int


def cmd_fmu(args) -> int:
    r = package_fmu(args.sets, args.out, gen_dir=args.gen, build_dir=args.build, feedback=args.feedback,
                    name=args.name, fmi_headers=args.fmi_headers, jobs=args.jobs, daqp_dir=args.daqp_dir)
    print(f"wrote {r.path}: FMI 2.0 co-simulation FMU {r.model_identifier} (binaries/{r.platform}), feedback "
          f"{','.join(r.feedback) or 'none (N_t = 1 only)'}; {r.n_inputs} inputs (y, y_sub, n_sub), {r.n_outputs} "
          f"outputs (u, omega_hat, cost, q, n_t, status, flags); communication step = control period {r.tau:g} s")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("fmu", help="package one generated controller as an FMI 2.0 co-simulation FMU (.fmu)")
    p.add_argument("--sets", required=True, help="the controller's sets.json (resmpc offline)")
    p.add_argument("--out", required=True, help="the FMU file to write (NAME.fmu)")
    p.add_argument("--gen", default=None, help="a generated folder of these sets (default: generate into the "
                                               "build folder)")
    p.add_argument("--feedback", default=None, help="without --gen: the N_t >= 2 kinds to generate (default full); "
                                                    "with --gen: auto (default) or a comma list to compile")
    p.add_argument("--name", default=None, help="model identifier (default <prefix>_<sets name>, e.g. resmpc_acc)")
    p.add_argument("--build", default=None, help="CMake build folder (default: next to --out, NAME_build/)")
    p.add_argument("--fmi-headers", default=None, help="folder of fmi2Functions.h & co. (default: the installed "
                                                       "fmpy package's c-code/, or $RESMPC_FMI2_HEADERS)")
    p.add_argument("--jobs", type=positive_int, default=2)
    p.add_argument("--daqp-dir", default=None, help="DAQP's sources (default: the package's, or build/daqp_sdist)")
    p.set_defaults(func=cmd_fmu)
