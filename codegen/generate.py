"""`generate_c`: everything the C build of one controller needs, from one OfflineSets artefact.

The one entry point of code generation (`resmpc codegen`, `make codegen`, `resmpc.generate_c`). It runs
the emitters of EMITTERS -- each returns {file name: text} of generated *data* (configuration headers,
const tables, manifests); the C code itself is the fixed sources of codegen/c/ -- and hands all files
to the one writer (writer.write_files: atomic, unchanged files keep their mtime, sha256 manifest).

Emitters: "core" (always: resmpc_config.h, resmpc_data.c), "fixed" (fixed-feedback horizons on DAQP:
resmpc_ff_config.h, resmpc_ff_data.c, resmpc_ff_manifest.json) and "full" (disturbance-feedback
horizons: resmpc_df_config.h, resmpc_df_data.c, resmpc_df_manifest.json). A new solver's data emitter plugs in as one more entry of EMITTERS: a function
(ctx: EmitContext) -> (files, info), selected by its --feedback word.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from resmpc.checks import out_dir as check_out_dir
from resmpc.errors import UsageError
from resmpc.offline.artifact import load_sets, validate_sets

from .core_tables import CodegenError, core_files
from resmpc.capi.status import FEEDBACK_KINDS, split_feedback
from resmpc.capi.symbols import DEFAULT_PREFIX, check_prefix

from .common import banner_for, common_files
from .writer import write_files

__all__ = ["EmitContext", "EMITTERS", "FEEDBACK_KINDS", "generate_c", "parse_feedback", "banner_for", "common_files",
           "fixed_c_dir", "FIXED_SOURCES", "FF_FIXED_SOURCES",
           "VQP_FIXED_SOURCES"]

# the fixed C of the core library and of the fixed-feedback module (codegen/c/, package data)
FIXED_SOURCES = ("resmpc_clip.c", "resmpc_step.c", "resmpc_control.c", "resmpc_detector.c", "resmpc_layout.c")
FF_FIXED_SOURCES = ("resmpc_ff.c",)
# the N_t = 1 vertex QP of controllers with m > 1 inputs (on DAQP; cmake/vqp.cmake)
VQP_FIXED_SOURCES = ("resmpc_vqp.c",)


def fixed_c_dir() -> Path:
    """Directory of the fixed C sources and headers (codegen/c/ in the repository and in the package)."""
    return Path(__file__).resolve().parent / "c"


@dataclass(frozen=True)
class EmitContext:
    sets: object                 # OfflineSets
    sets_sha256: str | None      # of the sets.json the files come from (in every banner)
    prefix: str                  # symbol prefix (symbols.py)
    ff_items: list | None = None  # precomputed resmpc.offline.ldp.plan(sets) (tests reuse one plan)
    only: frozenset | None = None  # the (q, N_t >= 2) pairs to emit (None: all; tests build partial data)
    progress: object = None        # stream of the progress bars (None: silent)

    def banner(self, name: str) -> str:
        return banner_for(self.sets, self.sets_sha256)(name)


def _emit_core(ctx: EmitContext):
    return core_files(ctx.sets, ctx.banner)


def _emit_fixed(ctx: EmitContext):
    from .ff_tables import ff_files
    files, manifest = ff_files(ctx.sets, ctx.banner, only=ctx.only, items=ctx.ff_items, progress=ctx.progress)
    return files, {"ff": {"solvable": len(manifest["solvable"]), "never": len(manifest["never"]),
                          "table_bytes": manifest["table_bytes_total"]}, "ff_manifest": manifest,
                   "config_macros": [f"RESMPC_FF_{k}" for k in ("NQ", "N", "NX", "NU", "MAX_ITER")]}


def _emit_full(ctx: EmitContext):
    """Disturbance-feedback horizons: the tables of the constraint-generation solver (codegen/c/resmpc_df.c)."""
    from .df_tables import DF_CONFIG_MACROS, df_files
    files, manifest = df_files(ctx.sets, only=ctx.only, progress=ctx.progress)
    return files, {"df": {"solvable": len(manifest["pairs"]), "data_bytes": manifest["data_bytes"]},
                   "df_manifest": manifest,
                   "config_macros": list(DF_CONFIG_MACROS)}


# name -> emitter; "core" always runs, the others when their word is in --feedback
EMITTERS: dict[str, Callable[[EmitContext], tuple[dict[str, str], dict]]] = {
    "core": _emit_core, "fixed": _emit_fixed, "full": _emit_full}


def parse_feedback(feedback) -> tuple[str, ...]:
    """The N_t >= 2 kinds of a --feedback value; CodegenError naming unknown words."""
    kinds, bad = split_feedback(feedback)
    if bad:
        raise CodegenError(f"--feedback takes a comma list of {', '.join(FEEDBACK_KINDS)}; got {bad}")
    return kinds


def generate_c(sets, out_dir, *, feedback=("full",), prefix: str = DEFAULT_PREFIX,
               ff_items=None, only=None, progress=None) -> dict:
    """Generate the data of one C controller into out_dir (see the module docstring); returns info.

    sets: an OfflineSets or the path of a sets.json (or of its directory). feedback: which N_t >= 2
    solvers to emit ("full" = disturbance feedback, the paper's method and the default; "fixed"; a comma
    string; or () for N_t = 1 only). prefix: the C symbol
    prefix (default "resmpc"). only: the (q, N_t) pairs whose N_t >= 2 data to emit (None: every pair).
    progress: a stream (stderr) for the bars of the slow emitters, or None.
    CodegenError (out_dir untouched) when nothing can be generated."""
    sha = None
    if not hasattr(sets, "points"):
        p = Path(sets)
        if p.is_dir():
            p = p / "sets.json"
        sets = load_sets(p)                 # ArtifactError naming the file (missing, edited, broken certificates)
        sha = hashlib.sha256(p.read_bytes()).hexdigest()
    else:
        validate_sets(sets)                 # an OfflineSets built in memory gets the checks load_sets makes
    try:
        check_out_dir(out_dir)
    except UsageError as e:
        raise CodegenError(str(e)) from None
    try:
        prefix = check_prefix(prefix)
    except ValueError as e:
        raise CodegenError(str(e)) from None
    kinds = parse_feedback(feedback)
    ctx = EmitContext(sets, sha, prefix, ff_items, None if only is None else frozenset(only), progress)
    files: dict[str, str] = {}
    info: dict = {"prefix": prefix, "feedback": list(kinds)}
    macros: list[str] = []
    for name in ("core", *kinds):
        f, i = EMITTERS[name](ctx)
        clash = sorted(set(f) & set(files))
        if clash:
            raise CodegenError(f"emitter {name!r} writes {clash}, already written by another emitter")
        files.update(f)
        macros += i.pop("config_macros", [])
        info.update(i)
    files.update(common_files(ctx.banner, prefix, macros))
    meta = {"generator": "resmpc codegen", "sets": sets.name, "sets_sha256": sha, "prefix": prefix,
            "feedback": list(kinds)}
    write_files(files, out_dir, meta=meta)
    info["files"] = {k: len(v.encode()) for k, v in sorted(files.items())}
    return info
