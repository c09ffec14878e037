"""`resmpc codegen --sets SETS --out DIR`: the C controller for an offline artefact.

Registered in runtime/cli.py through `add_parser(sub)`. Exit status 2 with a
message (and DIR untouched) when no grid point is certified or the sets cannot
be read.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from resmpc.offline.artifact import load_sets

from .emit import CodegenError, generate, write_files

__all__ = ["add_parser", "cmd_codegen", "codegen"]


def codegen(sets_path: str | Path, out_dir: str | Path) -> dict:
    """Generate the C sources for sets_path into out_dir; returns the generator's info."""
    p = Path(sets_path)
    if p.is_dir():
        p = p / "sets.json"
    sets = load_sets(p)
    sha = hashlib.sha256(p.read_bytes()).hexdigest()
    files, info = generate(sets, sha)
    write_files(files, out_dir)
    info["files"] = {k: len(v.encode()) for k, v in files.items()}
    return info


def cmd_codegen(args) -> int:
    try:
        info = codegen(args.sets, args.out)
    except CodegenError as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2
    tb = info["table_bytes"]
    if not args.quiet:
        print(f"generated {len(info['files'])} files into {args.out}: n = {info['n']}, m = {info['m']}, "
              f"{info['nq']} grid points ({len(info['certified'])} certified), N = {info['N']}")
        if info["have_clip"]:
            print(f"N_t = 1 clip tables: {sum(info['rows'].values())} facet rows, {tb['total']} bytes "
                  f"(rows {tb['rows']}, dA vertex matrices {tb['Av']}, zero-row flags {tb['gzero']})")
        else:
            print("more than one input: no N_t = 1 clip (resmpc_solve returns RESMPC_ERR_BAD_HORIZON for "
                  "n_t = 1); resmpc_step uses the fallback unless the disturbance-feedback solvers are built")
    return 0


def add_parser(sub) -> None:
    """Register `codegen` on the CLI's subparsers."""
    p = sub.add_parser("codegen", help="generated C controller (resmpc.h, tables, N_t = 1 clip) -> DIR")
    p.add_argument("--sets", required=True, help="sets.json of `resmpc offline` (or its directory)")
    p.add_argument("--out", required=True, help="output directory, e.g. generated_c")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_codegen)
