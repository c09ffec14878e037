"""The fixed-feedback horizons' generated data (NOT IN THE PAPER: docs/FORMULATION.md §4 option).

`ff_files` (the "fixed" emitter of resmpc.codegen.generate, byte-deterministic for the same sets) writes
the data only: resmpc_ff_config.h (sizes, DAQP settings), resmpc_ff_data.c (tables of resmpc.offline.ldp's
plan) and resmpc_ff_manifest.json. The glue around DAQP is fixed C (codegen/c/resmpc_ff.c, resmpc_ff.h,
resmpc_ff_tables.h); DAQP's C sources (third-party, never committed) come from its PyPI source distribution.
"""
from __future__ import annotations

import json

import numpy as np

from resmpc.offline.daqp_settings import DAQP_SETTINGS, DAQP_VERSION, INF
from resmpc.offline.ldp import FEAS_MARGIN, REDUNDANCY_TOL, plan

from .tables import c_double, pair_table, table_body

__all__ = ["ff_files"]


def _arr(name: str, vals, per_line: int = 4) -> tuple[str, int]:
    vals = [float(v) for v in np.asarray(vals, float).reshape(-1)]
    body = table_body([c_double(v) for v in vals], per_line, "  ")
    return f"static const resmpc_real {name}[{len(vals)}] = {{\n{body}\n}};\n", 8 * len(vals)


def _problem_c(it) -> tuple[str, str, dict]:
    """Tables and the resmpc_ff_problem initializer of one solvable (q, N_t); (text, struct name, sizes)."""
    q, h, cq, L = it["q"], it["n_t"], it["cq"], it["ldp"]
    nm = f"ff_q{q}_n{h}"
    nv, nr, n = cq.nv, len(it["rows"]), cq.n
    parts = [f"/* (q = {q}, N_t = {h}): {nv} variables, {nr} rows kept of {cq.nr} "
             f"({it['stats']['kept']} of {it['stats']['sides']} row sides) */\n"]
    nbytes = 0
    fields = {}

    def table(tag, vals, per_line=4):
        nonlocal nbytes
        text, b = _arr(f"{nm}_{tag}", vals, per_line)
        parts.append(text)
        nbytes += b
        fields[tag] = f"{nm}_{tag}"

    table("M", L["M"], nv)
    table("scaling", L["scaling"])
    table("du0", L["du0"])
    table("dl0", L["dl0"])
    table("Du", L["Du"], n)
    if L["shared_D"]:
        fields["Dl"] = fields["Du"]
    else:
        table("Dl", L["Dl"], n)
    table("Rinv", L["Rinv_packed"])
    table("V", L["V"], n)
    table("H", L["H"], nv)
    table("F", L["F"], n)
    table("Y", L["Y"], n)
    for tag in ("v0", "f0", "y1"):
        if np.any(np.asarray(L[tag]) != 0.0):
            table(tag, L[tag])
        else:
            fields[tag] = "0"
    init = (f"static const resmpc_ff_problem {nm} = {{\n  {nv}, {nr}, {c_double(L['c'])},\n"
            f"  {fields['M']}, {fields['scaling']},\n  {fields['du0']}, {fields['dl0']}, {fields['Du']}, {fields['Dl']},\n"
            f"  {fields['Rinv']}, {fields['V']}, {fields['v0']},\n"
            f"  {fields['H']}, {fields['F']}, {fields['f0']}, {fields['Y']}, {fields['y1']}\n}};\n")
    parts.append(init)
    return "".join(parts), nm, dict(nv=nv, nr=nr, table_bytes=nbytes)


def _config_h(sets, banner: str, maxd: dict) -> str:
    """resmpc_ff_config.h: sizes and DAQP settings of the fixed glue codegen/c/resmpc_ff.c."""
    S, g = DAQP_SETTINGS, c_double
    macros = [("NQ", len(sets.points), "grid points"), ("N", int(sets.N), "longest horizon"),
              ("NX", int(sets.n), "states"), ("NU", int(sets.m), "inputs"),
              ("MAX_NV", maxd["nv"], "most variables of a (q, N_t)"), ("MAX_NR", maxd["nr"], "most rows"),
              ("INF", g(INF), "DAQP_INF: |bound| >= this is no bound"),
              ("CHECK_TOL", g(S["check_tol"]), "acceptance test of DAQP's point, relative per row")]
    macros += [(k.upper(), g(S[k]) if isinstance(S[k], float) else int(S[k]), f"DAQPSettings.{k}")
               for k in ("primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol",
                         "fval_bound", "rho_soft", "sing_tol", "refactor_tol")]
    out = [banner, "#ifndef RESMPC_FF_CONFIG_H", "#define RESMPC_FF_CONFIG_H", "",
           f"#define RESMPC_FF_DAQP_VERSION \"{DAQP_VERSION}\"   /* the DAQP release the glue is written for */"]
    out += [f"#define RESMPC_FF_{k} {v}   /* {doc} */" for k, v, doc in macros]
    out += ["#ifndef RESMPC_FF_MAX_ITER",
            f"#define RESMPC_FF_MAX_ITER {int(S['max_iter'])}   /* hard cap on DAQP iterations per solve */",
            "#endif", "", "#endif /* RESMPC_FF_CONFIG_H */", ""]
    return "\n".join(out)


def ff_files(sets, banner, only=None, items=None, progress=None) -> tuple[dict[str, str], dict]:
    """({name: text}, manifest) of the fixed-feedback data: resmpc_ff_config.h, resmpc_ff_data.c and
    resmpc_ff_manifest.json. banner(name) gives each C file's first line."""
    items = plan(sets, only, progress=progress) if items is None else items
    nq, N = len(sets.points), int(sets.N)
    solvable, never, probs, sizes = [], [], [], {}
    maxd = dict(nv=1, nr=1)
    for it in items:
        key = (it["q"], it["n_t"])
        if it["never"]:
            never.append(key)
            continue
        text, _, d = _problem_c(it)
        probs.append(text)
        solvable.append(key)
        maxd["nv"], maxd["nr"] = max(maxd["nv"], d["nv"]), max(maxd["nr"], d["nr"])
        sizes[f"{key[0]},{key[1]}"] = dict(nv=d["nv"], rows=d["nr"], rows_before=it["rows0"],
                                           sides=it["stats"]["sides"], sides_kept=it["stats"]["kept"],
                                           lp=it["stats"]["lp"], restored=it["stats"]["restored"],
                                           table_bytes=d["table_bytes"])
    tbl = pair_table(nq, N, solvable, never, lambda q, h: f"{{&ff_q{q}_n{h}, 1}}", "{0, 2}", "{0, 0}")
    cert = [1 if p.certified else 0 for p in sets.points]
    data = [banner("resmpc_ff_data.c"), '#include "resmpc_ff_tables.h"', "", *probs,
            "const resmpc_ff_entry resmpc_ff_table[RESMPC_FF_NQ * RESMPC_FF_N] = {", ",\n".join(tbl), "};", "",
            "const unsigned char resmpc_ff_certified[RESMPC_FF_NQ] = { " + ", ".join(str(c) for c in cert) + " };", ""]
    total = sum(s["table_bytes"] for s in sizes.values())
    manifest = dict(daqp_version=DAQP_VERSION, settings=DAQP_SETTINGS, feas_margin=FEAS_MARGIN,
                    redundancy_tol=REDUNDANCY_TOL, solvable=solvable, never=never,
                    tmin={f"{it['q']},{it['n_t']}": it["tmin"] for it in items}, problems=sizes,
                    max=maxd, table_bytes_total=total)
    files = {"resmpc_ff_config.h": _config_h(sets, banner("resmpc_ff_config.h"), maxd),
             "resmpc_ff_data.c": "\n".join(data),
             "resmpc_ff_manifest.json": json.dumps(manifest, indent=1, sort_keys=True) + "\n"}
    return files, manifest
