"""`resmpc codegen`: parse the options, call resmpc.codegen.generate, print."""
from __future__ import annotations

import sys

from resmpc.codegen.generate import FEEDBACK_KINDS, generate_c
from resmpc.capi.symbols import DEFAULT_PREFIX


def cmd_codegen(args) -> int:
    info = generate_c(args.sets, args.out, feedback=args.feedback, prefix=args.prefix,
                      progress=None if args.quiet else sys.stderr)
    tb = info["table_bytes"]
    if not args.quiet:
        print(f"generated {len(info['files'])} files into {args.out}: n = {info['n']}, m = {info['m']}, "
              f"{info['nq']} grid points ({len(info['certified'])} certified), N = {info['N']}, "
              f"prefix {info['prefix']}, feedback {','.join(info['feedback']) or 'none (N_t = 1 only)'}")
        if info["have_clip"]:
            print(f"N_t = 1 clip tables: {sum(info['rows'].values())} facet rows, {tb['total']} bytes "
                  f"(rows {tb['rows']}, dA vertex matrices {tb['Av']}, zero-row flags {tb['gzero']})")
        else:
            print(f"m = {info['m']} inputs: N_t = 1 by the vertex QP on DAQP (codegen/c/resmpc_vqp.c), "
                  f"{sum(info['vqp_rows'].values())} reduced rows over {len(info['vqp_rows'])} grid points")
        if "ff" in info:
            never = info["ff_manifest"]["never"]
            print(f"fixed feedback (DAQP): {info['ff']['solvable']} solvable (q, N_t), {info['ff']['never']} "
                  f"never feasible" + (f" ({', '.join(f'q={q} N_t={h}' for q, h in never)})" if never else "")
                  + f", tables {info['ff']['table_bytes']} bytes")
        if "df" in info:
            print(f"disturbance feedback: {info['df']['solvable']} (q, N_t) pairs, data {info['df']['data_bytes']} bytes")
    return 0


def add_parser(sub) -> None:
    """Register `codegen` on the CLI's subparsers."""
    p = sub.add_parser("codegen", help="generated data of the C controller (config headers, tables) -> DIR")
    p.add_argument("--sets", required=True, help="sets.json of `resmpc offline` (or its directory)")
    p.add_argument("--out", required=True, help="output directory, e.g. generated_c")
    p.add_argument("--feedback", default="full",
                   help="comma list of the N_t >= 2 solvers to emit: full (disturbance feedback, the paper's method, "
                        f"the default), fixed (fixed feedback on DAQP, not in the paper); '' = N_t = 1 only "
                        f"(words: {', '.join(FEEDBACK_KINDS)})")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="C symbol prefix (default resmpc): NAME_solve, NAME_NX")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_codegen)
