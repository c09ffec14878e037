"""The `resmpc` command line: one thin module per subcommand (parse, call one library function, print).

Every module of this package registers its subcommand with `add_parser(sub)`; nothing outside the
command line imports it. A resmpc.Error becomes one line on stderr and exit status 2.
"""
from __future__ import annotations

import os

# Small dense matrices only: multithreaded BLAS just oversubscribes the cores
# when grid points / campaign runs run in Dask worker processes (47 s vs 65 s for the ACC grid).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402

from resmpc.errors import Error  # noqa: E402

# the subcommands, in the order `resmpc --help` lists them (module resmpc.runtime.cli.<name>)
SUBCOMMANDS = ("build", "offline", "codegen", "compile", "simulate", "experiment", "worstcase", "paperclaim", "regime", "campaign",
               "faults", "roa", "value", "report")


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error convention: `resmpc: error: <command>: <message>`, exit 2."""

    def error(self, message):
        where = self.prog.removeprefix("resmpc").strip()
        self.exit(2, f"resmpc: error: {where + ': ' if where else ''}{message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from resmpc import __version__
    p = _Parser(prog="resmpc", description="Resilient robust MPC against actuator DoS.")
    p.add_argument("--version", action="version", version=f"resmpc {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except Error as e:
        print(f"resmpc: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:           # a file the command reads or writes (permissions, full disk, ...): one line
        where = f"{e.filename}: " if e.filename else ""
        print(f"resmpc: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
