"""The core controller's generated data: its configuration header and its const tables.

`core_files(sets, banner)` returns ({file name: text}, info) with resmpc_config.h (dimensions and
switches of this controller) and resmpc_data.c (every table the fixed C of codegen/c/ reads);
deterministic (the same sets give byte-identical text: no timestamps, no paths, fixed loop order).
No C code is generated: the code is codegen/c/*.c, compiled against these files.
"""
from __future__ import annotations

import numpy as np

from resmpc.errors import CodegenError
from resmpc.offline.clip_tables import ClipTables, clip_tables
from resmpc.offline.daqp_settings import INF
from resmpc.offline.detection import SELECTIONS, detector_design
from resmpc.offline.df_settings import DF_SETTINGS
from resmpc.offline.fingerprint import sets_fingerprint
from resmpc.offline.vqp_tables import VQP_SETTINGS, vqp_tables

from .tables import c_double, double_array, int_array, nested_double, uchar_array

__all__ = ["CodegenError", "CORE_FILES", "core_files", "table_bytes"]

CORE_FILES = ("resmpc_config.h", "resmpc_data.c")




def _mat(decl: str, M, cols: int) -> str:
    """A 2-D const array, one matrix row per line."""
    M = np.asarray(M, float).reshape(-1, cols)
    body = ",\n".join("    {" + ", ".join(c_double(v) for v in row) + "}" for row in M)
    return f"{decl} = {{\n{body}\n}};\n"


def _flat(decl: str, M, cols: int) -> str:
    """A 1-D const array written one logical row (cols values) per line."""
    M = np.asarray(M, float).reshape(-1, cols)
    body = ",\n".join("    " + ", ".join(c_double(v) for v in row) for row in M)
    return f"{decl} = {{\n{body}\n}};\n"


def table_bytes(tables: dict[int, ClipTables]) -> dict:
    """Bytes of the N_t = 1 tables (rows + gzero + Av, Av deduplicated as emitted)."""
    rows = sum(t.rows.size * 8 for t in tables.values())
    gz = sum(t.gzero.size for t in tables.values() if t.gzero is not None)
    av = {t.Av.tobytes(): t.Av.size * 8 for t in tables.values()}
    return {"rows": rows, "gzero": gz, "Av": sum(av.values()), "total": rows + gz + sum(av.values())}


def _vqp_config(vqp: dict, m: int) -> list[tuple[str, object, str]]:
    """resmpc_config.h macros of the m > 1 N_t = 1 QP: sizes and DAQP settings (vqp_tables.VQP_SETTINGS)."""
    S = VQP_SETTINGS
    out = [("VQP_MAX_ROWS", max(m + t.n_g for t in vqp.values()), "most LDP rows of the N_t = 1 QP (U box + G)"),
           ("VQP_MAX_FACETS", max(t.n_rows for t in vqp.values()), "most terminal-set facets"),
           ("VQP_MAX_ITER", int(S["max_iter"]), "hard cap on DAQP iterations per N_t = 1 solve"),
           ("VQP_INF", c_double(INF), "DAQP_INF: no bound"),
           ("VQP_CHECK_TOL", c_double(S["check_tol"]), "acceptance test of DAQP's point, relative per row"),
           ("VQP_FARKAS_TOL", c_double(S["farkas_tol"]), "infeasible only with a Farkas margin above this")]
    out += [(f"VQP_{k.upper()}", c_double(S[k]) if isinstance(S[k], float) else int(S[k]), f"DAQPSettings.{k}")
            for k in ("primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol",
                      "fval_bound", "rho_soft", "sing_tol", "refactor_tol")]
    return out


def _vqp_data(sets, vqp: dict, n: int, m: int) -> list[str]:
    """resmpc_data.c tables of the m > 1 N_t = 1 QP and the resmpc_vqp_points records."""
    out = ["/* N_t = 1 for m > 1: the vertex QP on DAQP (resmpc.offline.vqp_tables, codegen/c/resmpc_vqp.c) */"]
    recs = []
    for p in sets.points:
        t = vqp.get(p.q)
        if t is None:
            recs.append(f"    /* q = {p.q}: not certified */\n    {{0, 0, 0, 0, 0, 0, 0, 0, 0, 0, "
                        f"{{{', '.join(['0.0'] * (m * (m + 1) // 2))}}}, {nested_double(np.zeros((m, n)), n)}}}")
            continue
        nm = f"resmpc_vqp{p.q}"
        out.append(f"/* q = {p.q}: {t.n_rows} facets, {t.n_a} dA vertices, {t.n_g} reduced rows */")
        out.append(_flat(f"static const resmpc_real {nm}_hc[{t.n_rows} * (RESMPC_NX + 1)]", t.hc, n + 1))
        if t.gzero.any():
            out.append(uchar_array(f"static const unsigned char {nm}_gzero[{t.n_rows}]", t.gzero))
        out.append(_flat(f"static const resmpc_real {nm}_Av[{t.n_a} * RESMPC_NX * RESMPC_NX]", t.Av.reshape(-1, n), n))
        if t.n_g:
            out.append(int_array(f"static const int {nm}_grow[{t.n_g}]", t.grow))
            out.append(_flat(f"static const resmpc_real {nm}_G[{t.n_g} * RESMPC_NU]", t.G, m))
        out.append(_flat(f"static const resmpc_real {nm}_M[{m + t.n_g} * RESMPC_NU]", t.M, m))
        out.append(double_array(f"static const resmpc_real {nm}_scaling[{m + t.n_g}]", t.scaling))
        g = lambda tag, ok: f"{nm}_{tag}" if ok else "0"  # noqa: E731
        recs.append(f"    /* q = {p.q} */\n    {{{t.n_rows}, {t.n_a}, {t.n_g}, {nm}_hc, {g('gzero', t.gzero.any())}, "
                    f"{nm}_Av, {g('grow', t.n_g)}, {g('G', t.n_g)}, {nm}_M, {nm}_scaling,\n"
                    f"     {{{', '.join(c_double(v) for v in t.Rinv_packed)}}},\n     {nested_double(t.V, n)}}}")
    out.append("const resmpc_vqp resmpc_vqp_points[RESMPC_NQ] = {\n" + ",\n".join(recs) + "\n};\n")
    return out


def core_files(sets, banner) -> tuple[dict[str, str], dict]:
    """({file name: text}, info) for the artefact; CodegenError if nothing is certified.
    banner(name) gives each file's first line; info['config_macros'] lists the RESMPC_* macros defined."""
    if not sets.certified:
        raise CodegenError("no grid point of these sets is certified; there is no controller to generate "
                           "(check the offline report, e.g. a smaller uncertainty grid)")
    n, m, nq, N = int(sets.n), int(sets.m), len(sets.points), int(sets.N)
    for i, p in enumerate(sets.points):
        if p.q != i:
            raise CodegenError(f"sets.points is not in q order (index {i} holds q={p.q})")
    have_clip = m == 1
    tables = {p.q: clip_tables(sets, p) for p in sets.certified} if have_clip else {}
    vqp = {} if have_clip else {p.q: vqp_tables(sets, p) for p in sets.certified}   # m > 1: the N_t = 1 QP
    na_max = max([t.n_a for t in (*tables.values(), *vqp.values())], default=1)
    B = banner

    det = detector_design(sets.config["detector"], n)
    if det.window < 1:
        raise CodegenError(f"detector window must be >= 1 sub-step, got {det.window}")
    config = [("NX", n, "states"), ("NU", m, "inputs"), ("NQ", nq, "grid points"), ("N", N, "longest horizon"),
              ("SUBSTEPS", int(sets.substeps), "detector sub-steps per control period"),
              ("DET_WINDOW", det.window, "moving-average window of the alarms [sub-steps]"),
              ("N_OMEGA", len(sets.omegas), "omega levels"),
              ("N_Y", len(sets.ynorms), "||y|| levels; q = i_omega * RESMPC_N_Y + i_y"),
              ("HAVE_CLIP", 1 if have_clip else 0, "1: single input, N_t = 1 by the interval clip"),
              ("NA_MAX", na_max, "most dA vertices of a certified point"),
              # the DF module's value, also without it: resmpc_controller's layout does not depend on --feedback
              ("DF_WARM_CUTS", int(DF_SETTINGS.warm_cuts), "cuts per horizon of the DF warm start (resmpc_warm)")]
    if vqp:
        config += _vqp_config(vqp, m)
    if det.kind == "glr":                       # absent: the chi-square test (resmpc_control.c)
        config.append(("DET_GLR", 1, "detector test: input-blocked vs input-applied likelihood ratio"))
    if det.kind == "lag":                       # NOT IN THE PAPER: fixed-lag likelihood ratio
        config.append(("DET_LAG", det.lag, "detector test: fixed-lag likelihood ratio, decisions this many sub-steps late"))
    config_h = "\n".join([B("resmpc_config.h"), "#ifndef RESMPC_CONFIG_H", "#define RESMPC_CONFIG_H", "",
                          f"/* controller generated from sets '{sets.name}' */"]
                         + [f"#define RESMPC_{k} {v}   /* {doc} */" for k, v, doc in config]
                         + ["", "#endif /* RESMPC_CONFIG_H */", ""])

    # ---------------------------------------------------------------- resmpc_data.c
    out = [B("resmpc_data.c"), "", '#include "resmpc_data.h"', ""]
    out.append(_mat("const resmpc_real resmpc_A[RESMPC_NX][RESMPC_NX]", sets.A, n))
    out.append(_mat("const resmpc_real resmpc_B[RESMPC_NX][RESMPC_NU]", sets.B, m))
    out.append(_mat("const resmpc_real resmpc_Q[RESMPC_NX][RESMPC_NX]", sets.Q, n))
    out.append(_mat("const resmpc_real resmpc_R[RESMPC_NU][RESMPC_NU]", sets.R, m))
    out.append(double_array("const resmpc_real resmpc_x_min[RESMPC_NX]", sets.x_min))
    out.append(double_array("const resmpc_real resmpc_x_max[RESMPC_NX]", sets.x_max))
    out.append(double_array("const resmpc_real resmpc_u_min[RESMPC_NU]", sets.u_min))
    out.append(double_array("const resmpc_real resmpc_u_max[RESMPC_NU]", sets.u_max))
    out.append("const int resmpc_dimensions[8] = {RESMPC_NX, RESMPC_NU, RESMPC_NQ, RESMPC_N, "
               "RESMPC_N_OMEGA, RESMPC_N_Y, RESMPC_SUBSTEPS, RESMPC_DET_WINDOW};\n")
    out.append(f'const char resmpc_sets_fingerprint[65] = "{sets_fingerprint(sets)}";\n')
    out.append(uchar_array("const unsigned char resmpc_certified[RESMPC_NQ]",
                           [1 if p.certified else 0 for p in sets.points]))
    out.append(double_array("const resmpc_real resmpc_omega_levels[RESMPC_N_OMEGA]", sets.omegas))
    out.append(double_array("const resmpc_real resmpc_ynorm_levels[RESMPC_N_Y]", sets.ynorms))
    out.append("/* detector (docs/FORMULATION.md section 5, offline/detection.py): sub-step model and filter */")
    out.append(_mat("const resmpc_real resmpc_det_As[RESMPC_NX][RESMPC_NX]", sets.As, n))
    out.append(_mat("const resmpc_real resmpc_det_Bs[RESMPC_NX][RESMPC_NU]", sets.Bs, m))
    out.append(_mat("const resmpc_real resmpc_det_Qf[RESMPC_NX][RESMPC_NX]", det.Qf, n))
    out.append(_mat("const resmpc_real resmpc_det_Rf[RESMPC_NX][RESMPC_NX]", det.Rf, n))
    out.append(_mat("const resmpc_real resmpc_det_P0[RESMPC_NX][RESMPC_NX]", det.P0, n))
    out.append(f"const resmpc_real resmpc_det_threshold = {c_double(det.threshold)};\n")
    out.append(f"const resmpc_real resmpc_det_margin = {c_double(det.margin)};\n")
    out.append(f"const int resmpc_det_lag = {int(det.lag)};\n")
    out.append("/* grid-point selection ([detector] selection: 0 paper, 1 hold; NOT IN THE PAPER: the hold) */")
    out.append(f"const int resmpc_det_selection = {SELECTIONS.index(det.selection)};\n")
    out.append(f"const resmpc_real resmpc_det_hold_boost = {c_double(det.hold_boost)};\n")
    out.append(f"const resmpc_real resmpc_det_hold_decay = {c_double(det.hold_decay)};\n")
    out.append(f"const resmpc_real resmpc_det_hold_start = {c_double(det.hold_start)};\n")
    av_names: dict[bytes, str] = {}
    for q in sorted(tables):
        t = tables[q]
        key = t.Av.tobytes()
        if key not in av_names:
            name = f"resmpc_Av_{len(av_names)}"
            av_names[key] = name
            out.append(f"/* A + dA_i, {t.n_a} dA vertices (first used by q = {q}) */")
            out.append(_flat(f"static const resmpc_real {name}[{t.n_a} * RESMPC_NX * RESMPC_NX]",
                            t.Av.reshape(-1, n), n))
        out.append(f"/* q = {q}: {t.n_rows} facet rows: H_r, c0_r, gp_max, gp_min, gn_max, gn_min */")
        out.append(_flat(f"static const resmpc_real resmpc_q{q}_rows[{t.n_rows} * RESMPC_ROW_STRIDE]",
                        t.rows, t.rows.shape[1]))
        if t.gzero is not None:
            out.append(uchar_array(f"static const unsigned char resmpc_q{q}_gzero[{t.n_rows}]", t.gzero))
    recs = []
    zero_K = np.zeros((m, n))
    for p in sets.points:
        cert = bool(p.certified)
        K = np.asarray(p.K, float).reshape(m, n) if cert else zero_K
        QN = np.asarray(p.QN, float).reshape(n, n) if cert else np.zeros((n, n))
        t = tables.get(p.q)
        if t is not None:
            clip = (f"{t.n_rows}, {t.n_a}, resmpc_q{p.q}_rows, "
                    + (f"resmpc_q{p.q}_gzero" if t.gzero is not None else "0")
                    + f", {av_names[t.Av.tobytes()]}, {nested_double(t.kv, n)[1:-1]}")
        else:
            clip = "0, 0, 0, 0, 0, {" + ", ".join(["0.0"] * n) + "}"
        note = "" if cert else f" -- not certified: {p.reason}"
        recs.append(f"    /* q = {p.q}: omega {p.omega:.6g}, ||y|| {p.ynorm:.6g}{note} */\n"
                    f"    {{{1 if cert else 0}, {p.i_omega}, {p.i_y}, {c_double(p.omega)}, {c_double(p.ynorm)},\n"
                    f"     {nested_double(K, n)},\n"
                    f"     {nested_double(QN, n)},\n"
                    f"     {clip}}}")
    out.append("const resmpc_point resmpc_points[RESMPC_NQ] = {\n" + ",\n".join(recs) + "\n};\n")
    if vqp:
        out += _vqp_data(sets, vqp, n, m)
    data_c = "\n".join(out)

    files = {"resmpc_config.h": config_h, "resmpc_data.c": data_c if data_c.endswith("\n") else data_c + "\n"}
    info = {"n": n, "m": m, "nq": nq, "N": N, "certified": [p.q for p in sets.certified],
            "have_clip": have_clip, "rows": {q: t.n_rows for q, t in tables.items()},
            "vqp_rows": {q: t.n_g for q, t in vqp.items()},
            "table_bytes": table_bytes(tables), "config_macros": [f"RESMPC_{k}" for k, _, _ in config]}
    return files, info
