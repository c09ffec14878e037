"""Symbol prefix: the one list of names the C controller exports, and the header that renames them.

The fixed C (codegen/c/) is written with the default prefix `resmpc`. `resmpc codegen --prefix NAME`
renders resmpc_prefix.h (included first by every fixed source, through resmpc_status.h) with

    #define resmpc_solve NAME_solve        (every function, table and type below)
    #define NAME_NX RESMPC_NX              (every public macro, under the prefixed name)

so the objects of one controller define and reference only NAME_* link symbols, and two controllers
generated from different configs link into one image. Adding a module's symbols (e.g. the
disturbance-feedback solver's) is one tuple here: append it to MODULE_SYMBOLS; the nm test of
tests/c/test_c_prefix.py fails for any defined global symbol the map misses.
"""
from __future__ import annotations

import re

from resmpc.capi.status import ControlFlag, Feedback, Status

__all__ = ["DEFAULT_PREFIX", "CORE_SYMBOLS", "FF_SYMBOLS", "DF_SYMBOLS", "MODULE_SYMBOLS", "PUBLIC_MACROS",
           "exported_symbols", "check_prefix", "render_prefix_header"]

DEFAULT_PREFIX = "resmpc"

# functions, const tables and types of the core (resmpc.h, resmpc_data.h, resmpc_layout.c)
CORE_SYMBOLS = (
    "resmpc_solve", "resmpc_step", "resmpc_solve_with", "resmpc_step_with", "resmpc_step_ws", "resmpc_step_budget", "resmpc_warm_reset",
    "resmpc_default_feedback",
    "resmpc_fallback_input", "resmpc_controller_init", "resmpc_control", "resmpc_select", "resmpc_status_name",
    "resmpc_has_df", "resmpc_has_ff", "resmpc_clip_solve", "resmpc_layout", "resmpc_layout_count", "resmpc_real_bytes",
    "resmpc_points", "resmpc_A", "resmpc_B", "resmpc_Q", "resmpc_R", "resmpc_x_min", "resmpc_x_max",
    "resmpc_u_min", "resmpc_u_max", "resmpc_omega_levels", "resmpc_ynorm_levels", "resmpc_dimensions",
    "resmpc_certified", "resmpc_sets_fingerprint", "resmpc_det_As", "resmpc_det_Bs", "resmpc_det_Qf",
    "resmpc_det_Rf", "resmpc_det_P0", "resmpc_det_threshold", "resmpc_det_margin", "resmpc_det_lag",
    "resmpc_det_selection", "resmpc_det_hold_boost", "resmpc_det_hold_decay", "resmpc_det_hold_start",
    "resmpc_solution", "resmpc_step_result", "resmpc_controller", "resmpc_control_result", "resmpc_point",
    "resmpc_layout_entry", "resmpc_warm", "resmpc_df_warm", "resmpc_budget",
    "resmpc_vqp_solve", "resmpc_vqp_points", "resmpc_vqp",     # m > 1 only (resmpc_vqp.c)
)
# the fixed-feedback horizons (codegen/c/resmpc_ff.c, resmpc_ff_data.c)
FF_SYMBOLS = ("resmpc_ff_solve", "resmpc_ff_available", "resmpc_ff_table", "resmpc_ff_certified",
              "resmpc_ff_problem", "resmpc_ff_entry")
# the disturbance-feedback horizons (codegen/c/resmpc_df.c, resmpc_df_data.c)
DF_SYMBOLS = ("resmpc_df_solve", "resmpc_df_solve_ws", "resmpc_df_solve_below", "resmpc_df_solve_limited", "resmpc_df_last_work", "resmpc_df_warm_reset",
              "resmpc_df_available", "resmpc_df_last_info", "resmpc_df_point", "resmpc_df_pair", "resmpc_df_points",
              "resmpc_df_pairs", "resmpc_df_A", "resmpc_df_B", "resmpc_df_x_min", "resmpc_df_x_max",
              "resmpc_df_u_min", "resmpc_df_u_max")
MODULE_SYMBOLS = {"core": CORE_SYMBOLS, "fixed": FF_SYMBOLS, "full": DF_SYMBOLS}

# public macros of the fixed headers (the generated ones come from status.py and the config renderers)
PUBLIC_MACROS = ("RESMPC_CONTROLLER_MAGIC", "RESMPC_WARM_POOLS", "RESMPC_BUDGET_ROUNDS", "RESMPC_BUDGET_WORK")


def exported_symbols() -> tuple[str, ...]:
    """Every name the prefix map renames, in a fixed order."""
    return tuple(s for mod in ("core", "fixed", "full") for s in MODULE_SYMBOLS[mod])


def check_prefix(prefix: str) -> str:
    """The prefix if it is a valid lower-case C identifier start (ValueError otherwise)."""
    if not re.fullmatch(r"[a-z][a-z0-9_]{0,30}", prefix or "") or prefix.endswith("_"):
        raise ValueError(f"--prefix must be a lower-case C identifier (letters, digits, '_', not ending in '_'), "
                         f"got {prefix!r}")
    return prefix


def _status_macros() -> list[str]:
    return ([f"RESMPC_{s.name}" for s in Status] + [f"RESMPC_{f.name}" for f in ControlFlag]
            + [f"RESMPC_FEEDBACK_{f.name}" for f in Feedback])


def render_prefix_header(banner: str, prefix: str, config_macros=()) -> str:
    """resmpc_prefix.h for prefix (empty map for the default prefix). config_macros: the RESMPC_* macros
    of the generated configuration headers, aliased under the prefix as well."""
    prefix = check_prefix(prefix)
    out = [banner, "#ifndef RESMPC_PREFIX_H", "#define RESMPC_PREFIX_H", "",
           f"/* symbol prefix of this controller: {prefix} (resmpc.capi.symbols) */",
           f"#define RESMPC_PREFIX_NAME \"{prefix}\""]
    if prefix != DEFAULT_PREFIX:
        up = prefix.upper()
        out += ["", "/* link-level names: every exported function, table and type */"]
        out += [f"#define {s} {prefix}{s[len(DEFAULT_PREFIX):]}" for s in exported_symbols()]
        out += ["", "/* public macros under the prefixed name */"]
        macros = list(dict.fromkeys(list(config_macros) + _status_macros() + list(PUBLIC_MACROS)))
        out += [f"#define {up}{m[len('RESMPC'):]} {m}" for m in macros]
    out += ["", "#endif /* RESMPC_PREFIX_H */", ""]
    return "\n".join(out)
