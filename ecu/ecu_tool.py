"""ECU build and emulated run of the generated controller (issue 6): the host side of `make ecu`.

    .venv/bin/python ecu/ecu_tool.py all [--profile ff|n1|df] [--only] [--config configs/acc.toml] [--sets build/acc/sets.json]
                                         [--gen generated_c] [--out build/ecu] [--host-build build/ecu_host]
                                         [--runs 3] [--seed 0] [--no-df] [--daqp-dir DIR]

ECU profiles (PROFILES; ecu/Makefile PROFILE=...):
  df  (default) the paper's method: N_t = 1 clip + the disturbance-feedback horizons (codegen/c/resmpc_df.c
      on DAQP, RESMPC_WITH_DF=1, RESMPC_WITH_FF=0); its replay takes ~2 min under QEMU (software double), so
      it is never run as the companion of another profile
  ff  N_t = 1 (exact interval clip) + the fixed-feedback horizons N_t = 2..N on DAQP
      (RESMPC_WITH_DF=0, RESMPC_WITH_FF=1; DAQP's daqp.c, auxiliary.c, factorization.c from `make daqp`)
  n1  N_t = 1 only (RESMPC_WITH_DF=0, RESMPC_WITH_FF=0)
--profile is the ECU profile (size.json "ecu_profile", the budget check); ff and n1 (those that are not
--profile) are built, run and compared as well (its own recording) unless --only. Per profile P: OUT/P/ (ECU build, recording,
firmware output, report) and HOST/P/ (host build); OUT/replay_report.json and OUT/size.json cover all.

Steps per profile (each writes into OUT/P):
 1. host reference: the same generated sources built by CMake with the profile's switches
    (RESMPC_WITH_DF=OFF, RESMPC_WITH_FF=ON|OFF) into HOST/P (HOST/P/libresmpc.so, the profile on the host).
 2. record: seeded closed loops of the resilient controller on that library (`resmpc simulate
    --backend c`, resmpc.runtime.sim.closed_loop.run_simulation): oracle mode, nominal and stress scenarios,
    gives the (q, x0) of every resmpc_step call; detector mode (when the library has resmpc_control)
    gives the (y, y_sub) of every resmpc_control call. The calls are rebuilt from the traces and
    checked against them (the host replay must reproduce every commanded input bit for bit).
    Plus edge inputs (NaN/Inf, outside X, tolerance edges, bad q, bad n_t, random x0 in X,
    an uninitialised controller, bad n_sub). -> replay.json, replay_data.c (ecu/replay.h format)
 3. cross build: `make -C ecu PROFILE=P` (arm-none-eabi-gcc, Cortex-M4F, -Os; our sources with the
    strict flags, DAQP's with -w) -> resmpc_ecu.elf
 4. run: qemu-system-arm -M mps2-an386, semihosting console into firmware_output.txt
 5. compare every output field of every call with the host library's -> replay_report.json
 6. sizes (arm-none-eabi-size per object, ELF sections by memory region, measured stack peak)
Then (OUT): the disturbance-feedback horizons compiled for ARM (size only) unless --no-df -> size.json.

Exit code 0 only when, for every profile run, the firmware ran to completion, every integer output
(statuses, n_t, q, flags, iterations, ...) agrees, max |du| <= 1e-9 and the image meets the flash/RAM budget.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.capi.status import ControlFlag, Status

REPO = Path(__file__).resolve().parents[1]
ECU_DIR = REPO / "ecu"
FLASH_LIMIT = 1024 * 1024       # ECU budget (ecu/ecu.ld declares the same)
RAM_LIMIT = 64 * 1024
DU_TARGET = 1e-9
FLASH_RANGE = (0x00000000, 0x00100000)
RAM_RANGE = (0x20000000, 0x20010000)
QEMU_MACHINE = "mps2-an386"
CROSS_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-ar", "arm-none-eabi-size", "arm-none-eabi-nm",
               "qemu-system-arm", "make", "cmake")
# symbols the library must never need (heap, stdio, printing); checked with nm -u on the objects
FORBIDDEN = ("malloc", "calloc", "realloc", "free", "_malloc_r", "_free_r", "_calloc_r", "_realloc_r",
             "_sbrk", "_sbrk_r", "sbrk", "printf", "fprintf", "sprintf", "snprintf", "vprintf", "vfprintf",
             "vsnprintf", "vsprintf", "puts", "fputs", "putchar", "fputc", "putc", "fwrite", "fread", "fopen",
             "fclose", "fflush", "stdout", "stderr", "stdin", "__sfp", "__swsetup_r", "_write", "_read",
             "_open", "_close", "_lseek", "abort", "exit", "__assert_func")
# what the library objects may leave undefined besides each other's symbols: libgcc's soft double
# (the M4F FPU is single precision), the memcpy/memset GCC emits for struct copies, libm's sqrt
ALLOWED_EXTERN = re.compile(r"^(__aeabi_\w+|memcpy|memset|memmove|sqrt)$")
# the single-precision profile (df_f32): no software double at all (no __aeabi_d*, no conversion to or from
# double), libm's sqrtf only where the VFP's vsqrt.f32 result needs errno (negative argument)
ALLOWED_EXTERN_F32 = re.compile(r"^(__aeabi_(?!d)(?!f2d)(?!i2d)(?!ui2d)(?!l2d)(?!ul2d)\w+|memcpy|memset|memmove|sqrtf)$")
# the ECU profiles: RESMPC_WITH_FF of our sources, whether DAQP is linked, the horizons resmpc_step has
PROFILES = {
    "ff": {"with_ff": True, "with_df": False,
           "description": "N_t = 1 (exact interval clip) + fixed-feedback horizons N_t = 2..N on "
                          "DAQP (RESMPC_WITH_DF=0, RESMPC_WITH_FF=1; NOT IN THE PAPER)"},
    "n1": {"with_ff": False, "with_df": False, "description": "N_t = 1 only, the exact interval clip (RESMPC_WITH_DF=0, "
                                                              "RESMPC_WITH_FF=0)"},
    "df": {"with_ff": False, "with_df": True,
           "description": "the paper's method: N_t = 1 (exact interval clip) + disturbance-feedback horizons "
                          "N_t = 2..N by constraint generation on DAQP (RESMPC_WITH_DF=1, RESMPC_WITH_FF=0), "
                          "within a work budget per step (RESMPC_BUDGET_WORK)",
           # the controllers' step budget (rounds, work): chosen so that no resmpc_control call of the replay
           # exceeds 10 M instructions (docs/ECU.md); (0, 0) with RESMPC_ECU_BUDGET=0,0 is the exact controller
           "budget": (0, 60000)},
    "df_f32": {"with_ff": False, "with_df": True, "precision": "single", "companion_of": "df",
               "description": "profile df in single precision on the FPU (RESMPC_SINGLE_PRECISION: resmpc_real = "
                              "float, DAQP_SINGLE_PRECISION; -mfpu=fpv4-sp-d16 -mfloat-abi=hard, no software "
                              "double), within a work budget per step (RESMPC_BUDGET_WORK)",
               "budget": (0, 60000)},
}
DEFAULT_PROFILE = "df"      # the paper's method; ff and n1 run as its companions


def profile_budget(profile: str) -> tuple[int, int]:
    """The step budget (DF rounds, work; 0 = no limit) the profile's controllers get at init: the
    profile's "budget", overridden by the environment variable RESMPC_ECU_BUDGET="ROUNDS,WORK"."""
    from resmpc.runtime.control.cbinding import parse_step_budget
    env = os.environ.get("RESMPC_ECU_BUDGET")
    if env:
        try:
            return parse_step_budget(env)
        except ValueError as e:
            raise ValueError(f"RESMPC_ECU_BUDGET: {e}") from None
    return tuple(PROFILES[profile].get("budget", (0, 0)))
# QEMU wall-time limit per profile: profile df replays the DF horizons in software double (~0.3 s per call
# under QEMU on the shared machine)
QEMU_TIMEOUT = {"df": 1800.0, "df_f32": 1800.0}


# ----------------------------------------------------------------------------- record kinds


def record_kinds(header: Path = ECU_DIR / "replay.h") -> dict[str, int]:
    """ECU_REC_* values from ecu/replay.h (the single definition)."""
    kinds = {m.group(1): int(m.group(2))
             for m in re.finditer(r"#define\s+ECU_REC_(\w+)\s+(\d+)", header.read_text())}
    if not kinds:
        raise RuntimeError(f"{header}: no ECU_REC_* definitions")
    return kinds


def slots(header: Path = ECU_DIR / "replay.h") -> int:
    return int(re.search(r"#define\s+ECU_SLOTS\s+(\d+)", header.read_text()).group(1))


def step_fields(nu: int, N: int) -> list:
    return [("u", "d", nu), ("n_t", "i", 1), ("status", "i", 1), ("q", "i", 1), ("cost", "d", 1),
            ("status_h", "i", N), ("cost_h", "d", N)]


def state_fields(nx: int, nu: int, window: int, N: int) -> list:
    """The printed controller state; of the DF warm start the cut count of each pool (horizons 2..N) and the
    horizon the last step chose."""
    return [("magic", "i", 1), ("started", "i", 1), ("n_flags", "i", 1), ("head", "i", 1), ("x", "d", nx),
            ("P", "d", nx * nx), ("u_prev", "d", nu), ("alarm", "i", window), ("warm_cuts", "i", max(N - 1, 1)),
            ("warm_n_t_last", "i", 1)]


def output_fields(kind: str, dims: dict) -> list:
    """Printed fields after the return value, per record kind (ecu/main.c prints them in this order).

    A field is (name, 'i' | 'd', count); a str count names an earlier integer field (clamped to
    0..SUBSTEPS) or 'n_sub*nx'."""
    nx, nu, N = dims["nx"], dims["nu"], dims["N"]
    if kind == "STEP":
        return step_fields(nu, N)
    if kind == "SOLVE":
        return [("u", "d", nu), ("cost", "d", 1), ("status", "i", 1), ("iterations", "i", 1)]
    if kind == "CONTROL_INIT":
        return state_fields(nx, nu, dims["window"], N)
    if kind == "CONTROL":
        return ([("u", "d", nu), ("status", "i", 1), ("n_t", "i", 1), ("q", "i", 1), ("flags", "i", 1),
                 ("cost", "d", 1), ("omega_hat", "d", 1), ("omega", "d", 1), ("ynorm", "d", 1),
                 ("n_sub", "i", 1), ("statistic", "d", "n_sub"), ("alarm", "i", "n_sub"),
                 ("residual", "d", "n_sub*nx")]
                + [("step." + n, t, c) for n, t, c in step_fields(nu, N)]
                + [("state." + n, t, c) for n, t, c in state_fields(nx, nu, dims["window"], N)])
    raise ValueError(f"unknown record kind {kind!r}")


def _count(c, vals: dict, dims: dict) -> int:
    if isinstance(c, int):
        return c
    ns = min(max(int(vals["n_sub"][0]), 0), dims["substeps"])
    return ns * dims["nx"] if c == "n_sub*nx" else ns


def d2h(v: float) -> str:
    return struct.pack(">d", float(v)).hex()


def h2d(s: str) -> float:
    return struct.unpack(">d", bytes.fromhex(s))[0]


def bits(v: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", float(v)))[0]


# ----------------------------------------------------------------------------- helpers


def run(cmd, *, cwd=None, timeout=900, env=None) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    return p


def missing_tools() -> list[str]:
    return [t for t in CROSS_TOOLS if shutil.which(t) is None]


def has_control(gen: Path) -> bool:
    """resmpc_control is part of every controller since the fixed C moved to codegen/c (kept for callers)."""
    return (Path(gen) / "resmpc_config.h").is_file()


# ----------------------------------------------------------------------------- 1. host reference


def daqp_dir(gen: Path, given: Path | None = None) -> Path:
    """DAQP's unpacked sdist (csrc/) for profile ff: given, else build/daqp_sdist/daqp-<version of the
    generated glue>; a RuntimeError naming `make daqp` when it (or resmpc_ff_data.c) is missing."""
    gen = Path(gen)
    if not (gen / "resmpc_ff_data.c").exists() and not (gen / "resmpc_df_data.c").exists():
        raise RuntimeError(f"profile ff: {gen / 'resmpc_ff_data.c'} is missing (`make codegen` with WITH_FF=1 emits it); "
                           "use --profile n1 --only for the N_t = 1 profile")
    if given is None:
        man = gen / "resmpc_ff_manifest.json"
        ver = json.loads(man.read_text()).get("daqp_version", "0.11.0") if man.exists() else "0.11.0"
        given = REPO / "build" / "daqp_sdist" / f"daqp-{ver}"
    d = Path(given).resolve()
    need = [d / "csrc" / "src" / f for f in ("daqp.c", "auxiliary.c", "factorization.c")] + [d / "csrc" / "include" / "daqp.h"]
    miss = [str(f) for f in need if not f.exists()]
    if miss:
        raise RuntimeError(f"profile ff: DAQP's C sources are missing ({', '.join(miss)}): run `make daqp` "
                           "(pinned, hash-checked PyPI sdist into build/daqp_sdist/), or pass --daqp-dir")
    return d


def host_build(gen: Path, host: Path, profile: str = DEFAULT_PROFILE, jobs: int = 2, daqp: Path | None = None,
               budget: tuple[int, int] = (0, 0)) -> Path:
    """A profile built for the host (CMake, RESMPC_WITH_DF=OFF, RESMPC_WITH_FF=ON for ff / OFF for n1; budget:
    the controllers' step budget, rounds and work): returns libresmpc.so."""
    from resmpc.codegen import build
    ff, df = PROFILES[profile]["with_ff"], PROFILES[profile]["with_df"]
    kinds = (("full",) if df else ()) + (("fixed",) if ff else ())
    build.build(gen, host, feedback=kinds, jobs=jobs, tests=False, daqp_dir=daqp if ff or df else None,
                budget_rounds=int(budget[0]), budget_work=int(budget[1]), cmake_args=["--no-warn-unused-cli"],
                targets=("resmpc_shared",), precision=PROFILES[profile].get("precision", "double"))
    so = Path(host) / "libresmpc.so"
    if not so.exists():
        raise RuntimeError(f"{so} was not built")
    return so


# ----------------------------------------------------------------------------- 2. record


def _rec(kind, i0=0, i1=0, args=()):
    return {"kind": kind, "i0": int(i0), "i1": int(i1), "args": [float(a) for a in args]}


def record_closed_loop(cfg, sets, so: Path, runs: int, seed: int, work: Path, control: bool, feedback: str | None = None):
    """Closed loops on the host library; the library calls they made, rebuilt from the traces.

    feedback: the library's default ("fixed" for profile ff; None = whatever the library has, N_t = 1 only for
    profile n1: asking a library for a kind it lacks is refused).

    Returns (records, checks, meta): checks = [(record index, commanded u, trace status)] for the
    loop-consistency test, meta = one summary per (mode, scenario)."""
    from resmpc.runtime.sim.closed_loop import run_simulation
    records, checks, meta = [], [], []
    plan = [("oracle", "nominal"), ("oracle", "stress")]
    if control:
        plan += [("detector", "nominal"), ("detector", "stress")]
    for mode, scenario in plan:
        got = []

        def on_run(i, x0, tr, ctl, secs, got=got):
            got.append((tr, [dict(q=inf.get("q")) for inf in ctl.infos]))

        s = run_simulation(cfg, sets, controller="resilient", scenario=scenario, runs=runs, seed=seed,
                           out=work / f"sim_{mode}_{scenario}", backend="c", lib_path=so, mode=mode,
                           feedback=feedback, progress=None, on_run=on_run)
        n0 = len(records)
        for tr, infos in got:
            K = len(tr.n_t)
            S = tr.y_sub.shape[0] // K
            if mode == "detector":
                records.append(_rec("CONTROL_INIT", 0))          # CController.reset: resmpc_controller_init
            for k in range(K):
                if mode == "oracle":
                    if infos[k]["q"] is None:                    # no C call (no certified point at the level)
                        continue
                    records.append(_rec("STEP", infos[k]["q"], 0, tr.y[k]))
                    checks.append((len(records) - 1, tr.u_commanded[k], str(tr.status[k])))
                else:
                    ysub = tr.y_sub[(k - 1) * S:k * S] if k > 0 else np.zeros((0, tr.y.shape[1]))
                    records.append(_rec("CONTROL", 0, len(ysub), np.concatenate([tr.y[k], ysub.reshape(-1)])))
                    checks.append((len(records) - 1, tr.u_commanded[k], "control"))
        meta.append({"mode": mode, "scenario": scenario, "runs": runs, "seed": seed, "calls": len(records) - n0,
                     "mean_cost": s["mean_cost"], "violations": s["violations"],
                     "status_counts": s["status_counts"]})
    return records, checks, meta


def edge_records(lib, sets, seed: int, control: bool, substeps: int) -> list:
    """Edge and random inputs: every validation path of resmpc_step / resmpc_solve (/ resmpc_control)."""
    rng = np.random.default_rng(seed + 1000)
    nx = lib.n
    lo, hi = np.asarray(lib.x_min, float), np.asarray(lib.x_max, float)
    cert = [int(q) for q in np.nonzero(lib.certified)[0]]
    uncert = [int(q) for q in np.nonzero(~lib.certified)[0]]
    big = max(cert, key=lambda q: len(sets.points[q].h))        # most facets
    nan_payload = struct.unpack("<d", struct.pack("<Q", 0x7FF8000000000123))[0]
    snan = struct.unpack("<d", struct.pack("<Q", 0x7FF0000000000001))[0]
    z = np.zeros(nx)
    recs = []
    for q in sorted({cert[0], big}):
        for j in range(nx):
            for bad in (np.nan, np.inf, -np.inf, nan_payload, snan):
                x = z.copy(); x[j] = bad
                recs.append(_rec("STEP", q, 0, x))
            for v in (hi[j] + 1.0, lo[j] - 1.0, hi[j] + 2e-9, lo[j] - 2e-9, hi[j] + 5e-10, lo[j] - 5e-10,
                      hi[j], lo[j], 1e308, -1e308):
                x = 0.1 * (lo + hi); x[j] = v
                recs.append(_rec("STEP", q, 0, x))
        for x in (z, -z, np.full(nx, 5e-324), np.full(nx, -2.2250738585072014e-308), lo, hi, 0.5 * lo, 0.5 * hi):
            recs.append(_rec("STEP", q, 0, x))
    for q in [-1, lib.nq, 2 ** 31 - 1, -2 ** 31] + uncert[:3]:
        recs.append(_rec("STEP", q, 0, z))
        recs.append(_rec("STEP", q, 0, [np.nan] * nx))              # bad q takes precedence
        recs.append(_rec("SOLVE", q, 1, z))
    for q in cert:                                                   # random states: feasible, infeasible, fallback
        for _ in range(6):
            recs.append(_rec("STEP", q, 0, rng.uniform(lo, hi)))
        for _ in range(3):
            recs.append(_rec("STEP", q, 0, rng.uniform(0.3 * lo, 0.3 * hi)))
    x_small = 0.05 * (lo + hi)
    for n_t in (-1, 0, 1, 2, lib.N, lib.N + 1):
        recs.append(_rec("SOLVE", cert[0], n_t, x_small))
    for q in cert[:6]:
        recs.append(_rec("SOLVE", q, 1, rng.uniform(0.3 * lo, 0.3 * hi)))
    for q in cert:                      # every N_t >= 2 (FF on DAQP in profile ff, BAD_HORIZON in n1)
        for n_t in range(2, lib.N + 1):
            for sc in (0.3, 0.8):
                recs.append(_rec("SOLVE", q, n_t, rng.uniform(sc * lo, sc * hi)))
    recs.append(_rec("SOLVE", cert[0], 1, [np.inf] + [0.0] * (nx - 1)))
    recs.append(_rec("SOLVE", cert[0], 1, hi + 1.0))
    if control:
        y = 0.1 * (lo + hi)
        ysub = np.tile(y, (substeps, 1))
        recs.append(_rec("CONTROL", 1, 0, y))                        # never initialised: ERR_STATE, reset at y
        recs.append(_rec("CONTROL", 1, substeps, np.concatenate([y, ysub.reshape(-1)])))
        recs.append(_rec("CONTROL_INIT", 0))          # slot 0 again (its closed loops are done): 2 slots suffice
        recs.append(_rec("CONTROL", 0, 0, [np.nan] + [0.0] * (nx - 1)))   # first step at a NaN measurement
        bad = ysub.copy(); bad[3, 0] = np.nan; bad[7, 1] = np.inf
        recs.append(_rec("CONTROL", 0, substeps, np.concatenate([y, bad.reshape(-1)])))
        recs.append(_rec("CONTROL", 0, substeps + 1, np.concatenate([y, np.tile(y, substeps + 1)])))  # ERR_ARG
        spike = ysub.copy(); spike[5] = hi * 0.9
        recs.append(_rec("CONTROL", 0, substeps, np.concatenate([y, spike.reshape(-1)])))
        recs.append(_rec("CONTROL", 0, substeps, np.concatenate([hi + 1.0, np.tile(hi + 1.0, substeps)])))
        recs.append(_rec("CONTROL", 0, 5, np.concatenate([y, np.tile(1e308, 5 * nx)])))
        recs.append(_rec("CONTROL_INIT", 0))
        for _ in range(5):
            yy = rng.uniform(0.5 * lo, 0.5 * hi)
            recs.append(_rec("CONTROL", 0, substeps, np.concatenate([yy, rng.uniform(0.5 * lo, 0.5 * hi, (substeps, nx)).reshape(-1)])))
    return recs


def write_replay_c(records: list, kinds: dict, fingerprint: str, path: Path) -> None:
    """replay_data.c in the ecu/replay.h format (doubles as their 64-bit patterns)."""
    def i32(v: int) -> str:
        if not -2 ** 31 <= v < 2 ** 31:
            raise ValueError(f"integer argument {v} does not fit int32_t")
        return str(v) if v > -2 ** 31 else "(-2147483647 - 1)"

    rows, words = [], []
    for r in records:
        if r["kind"] not in kinds:
            raise ValueError(f"record kind {r['kind']} is not in ecu/replay.h")
        rows.append(f"    {{ECU_REC_{r['kind']}, {i32(r['i0'])}, {i32(r['i1'])}, {len(words)}u, {len(r['args'])}u}},")
        words.extend(bits(a) for a in r["args"])
    w = [f"UINT64_C(0x{v:016x})" for v in words] or ["UINT64_C(0)"]
    arg_lines = ["    " + ", ".join(w[i:i + 4]) + "," for i in range(0, len(w), 4)]
    text = ("/* replay_data.c -- written by ecu/ecu_tool.py (recorded calls for the ECU harness). */\n"
            '#include "replay.h"\n\n'
            f"const ecu_record ecu_records[{len(records)}] ECU_REPLAY_SECTION = {{\n" + "\n".join(rows) + "\n};\n"
            f"const uint32_t ecu_n_records = {len(records)}u;\n\n"
            f"const uint64_t ecu_args[{len(w)}] ECU_REPLAY_SECTION = {{\n" + "\n".join(arg_lines) + "\n};\n"
            f"const uint32_t ecu_n_args = {len(words)}u;\n\n"
            f'const char ecu_replay_fingerprint[65] = "{fingerprint}";\n')
    path.write_text(text)


# ----------------------------------------------------------------------------- host outputs


def host_outputs(lib, records: list, nslots: int) -> list:
    """The host library's outputs for every record, as {field: [values]} (same fields as the firmware)."""
    states = [lib.ControllerState() for _ in range(nslots)] if hasattr(lib, "ControllerState") else []
    out = []
    for r in records:
        k, x = r["kind"], np.array(r["args"], float)
        if k == "STEP":
            s = lib.step(r["i0"], x, raise_errors=False)
            o = _step_vals(s)
            o["ret"] = [s.status]
        elif k == "SOLVE":
            s = lib.solve(r["i0"], r["i1"], x, raise_errors=False)
            o = {"ret": [s.status], "u": list(s.u), "cost": [s.cost], "status": [s.status],
                 "iterations": [s.iterations]}
        elif k == "CONTROL_INIT":
            lib.controller_init(states[r["i0"]])        # raises unless RESMPC_OK
            o = {"ret": [0], **_state_vals(lib, states[r["i0"]])}
        elif k == "CONTROL":
            n = lib.n
            ysub = x[n:].reshape(-1, n) if r["i1"] > 0 else None
            c = lib.control(states[r["i0"]], x[:n], ysub)
            o = {"ret": [c.status], "u": list(c.u), "status": [c.status], "n_t": [c.n_t], "q": [c.q],
                 "flags": [c.flags], "cost": [c.cost], "omega_hat": [c.omega_hat], "omega": [c.omega],
                 "ynorm": [c.ynorm], "n_sub": [len(c.statistic)], "statistic": list(c.statistic),
                 "alarm": [int(a) for a in c.alarm], "residual": list(np.asarray(c.residual).reshape(-1))}
            o.update({"step." + kk: v for kk, v in _step_vals(c.step).items()})
            o.update({"state." + kk: v for kk, v in _state_vals(lib, states[r["i0"]]).items()})
        else:
            raise ValueError(k)
        out.append(o)
    return out


def _step_vals(s) -> dict:
    return {"u": list(s.u), "n_t": [s.n_t], "status": [s.status], "q": [s.q], "cost": [s.cost],
            "status_h": list(s.status_h), "cost_h": list(s.cost_h)}


def _state_vals(lib, st) -> dict:
    return {"magic": [int(st.magic)], "started": [int(st.started)], "n_flags": [int(st.n_flags)],
            "head": [int(st.head)], "x": list(st.x), "P": list(st.P), "u_prev": list(st.u_prev),
            "alarm": [int(a) for a in st.alarm], "warm_cuts": [int(h.n_cuts) for h in st.warm.h],
            "warm_n_t_last": [int(st.warm.n_t_last)]}


# ----------------------------------------------------------------------------- 3. cross build, 4. run


def cross_build(gen: Path, out: Path, replay_c: Path, profile: str = DEFAULT_PROFILE, jobs: int = 2,
                daqp: Path | None = None, budget: tuple[int, int] = (0, 0)) -> float:
    t0 = time.perf_counter()
    extra = [f"DAQP={daqp}"] if daqp is not None else []
    extra += [f"BUDGET_ROUNDS={int(budget[0])}", f"BUDGET_WORK={int(budget[1])}"]
    p = run(["make", "-C", ECU_DIR, f"-j{jobs}", f"PROFILE={profile}", f"GEN={Path(gen).resolve()}",
             f"BUILD={out.resolve()}", f"REPLAY={replay_c.resolve()}", *extra, "all"])
    usage = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\s*(FLASH|RAM|REPLAY):\s+(\d+) B", p.stdout, re.M)}
    if usage:                          # only when the ELF was (re)linked
        (out / "linker_memory_usage.json").write_text(json.dumps(usage) + "\n")
    return time.perf_counter() - t0


def qemu_command(elf: Path, out_txt: Path) -> list:
    # -icount shift=0: virtual time advances 1 ns per guest instruction (deterministic), so the harness's
    # SysTick ticks count instructions (calibrated by its C line); QEMU does not model cycles
    return ["qemu-system-arm", "-M", QEMU_MACHINE, "-cpu", "cortex-m4", "-icount", "shift=0", "-display", "none",
            "-monitor", "none", "-serial", "none", "-chardev", f"file,id=sh,path={out_txt}",
            "-semihosting-config", "enable=on,target=native,chardev=sh", "-kernel", str(elf)]


def run_firmware(elf: Path, out_txt: Path, timeout: float = 120.0) -> tuple[float, int]:
    if out_txt.exists():
        out_txt.unlink()
    t0 = time.perf_counter()
    try:
        p = subprocess.run(qemu_command(elf, out_txt), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise RuntimeError(f"qemu-system-arm did not finish within {timeout} s (firmware hung?)") from e
    dt = time.perf_counter() - t0
    if p.stderr.strip():
        sys.stderr.write(p.stderr)
    return dt, p.returncode


def parse_firmware(text: str, kinds: dict, dims: dict) -> dict:
    """Lines of ecu/main.c -> {'fingerprint', 'replay_fingerprint', 'dims', 'results': {index: fields}, ...}."""
    names = {v: k for k, v in kinds.items()}
    res = {"results": {}, "errors": [], "end": None, "stack": None, "ticks": {}, "calibration": None}
    for line in text.splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] == "F":
            res["fingerprint"], res["replay_fingerprint"] = t[1], (t[2] if len(t) > 2 else "")
        elif t[0] == "D":
            res["dims"] = [int(v) for v in t[1:]]
        elif t[0] == "R":
            idx, kind = int(t[1]), names[int(t[2])]
            vals = {"ret": [int(t[3])]}
            pos = 4
            for name, typ, cnt in output_fields(kind, dims):
                n = _count(cnt, vals, dims)
                raw = t[pos:pos + n]
                if len(raw) != n:
                    raise ValueError(f"record {idx}: line ends before field {name}: {line[:200]}")
                vals[name] = [h2d(v) for v in raw] if typ == "d" else [int(v) for v in raw]
                pos += n
            if pos != len(t):
                raise ValueError(f"record {idx}: {len(t) - pos} extra tokens")
            res["results"][idx] = vals
        elif t[0] == "C":
            res["calibration"] = {"instructions": int(t[1]), "ticks": int(t[2])}
        elif t[0] == "T":
            res["ticks"][int(t[1])] = int(t[2])
        elif t[0] == "M":
            res["stack"] = {"peak": int(t[1]), "reserved": int(t[2]), "peak_by_kind": {}}
        elif t[0] == "K" and res["stack"] is not None:
            res["stack"]["peak_by_kind"][names.get(int(t[1]), t[1])] = int(t[2])
        elif t[0] == "END":
            res["end"] = {"records": int(t[1]), "errors": int(t[2])}
        elif t[0] == "E":
            res["errors"].append(line)
    return res


# ----------------------------------------------------------------------------- 5. compare


def compare(records: list, host: list, fw: dict, dims: dict) -> dict:
    per_kind: dict[str, dict] = {}
    mism = []
    max_du = max_dcost = max_dother = 0.0
    n_double = n_double_diff = 0
    for i, (r, h) in enumerate(zip(records, host)):
        k = r["kind"]
        pk = per_kind.setdefault(k, {"records": 0, "mismatched_records": 0})
        pk["records"] += 1
        f = fw["results"].get(i)
        if f is None:
            mism.append({"record": i, "kind": k, "field": "*", "why": "no firmware output"})
            pk["mismatched_records"] += 1
            continue
        bad = False
        fields = [("ret", "i", 1)] + output_fields(k, dims)
        for name, typ, _ in fields:
            hv, fv = h.get(name), f.get(name)
            if hv is None or len(hv) != len(fv):
                mism.append({"record": i, "kind": k, "field": name, "host": hv, "firmware": fv})
                bad = True
                continue
            if typ == "i":
                if list(map(int, hv)) != list(map(int, fv)):
                    mism.append({"record": i, "kind": k, "field": name, "host": hv, "firmware": fv})
                    bad = True
                continue
            for a, b in zip(hv, fv):
                n_double += 1
                if bits(a) == bits(b):
                    continue
                n_double_diff += 1
                d = abs(a - b) if np.isfinite(a) and np.isfinite(b) else float("inf")
                if name.split(".")[-1] == "u":
                    max_du = max(max_du, d)
                elif "cost" in name:
                    max_dcost = max(max_dcost, d / (1.0 + abs(a)))
                else:
                    max_dother = max(max_dother, d / (1.0 + abs(a)))
                if d > DU_TARGET * (1.0 + abs(a)):
                    mism.append({"record": i, "kind": k, "field": name, "host": a, "firmware": b})
                    bad = True
        if bad:
            pk["mismatched_records"] += 1
    return {"per_kind": per_kind, "max_abs_du": max_du, "max_rel_dcost": max_dcost, "max_rel_dother": max_dother,
            "doubles_compared": n_double, "doubles_not_bit_identical": n_double_diff,
            "mismatches": len(mism), "first_mismatches": mism[:20]}


def _stats(v: list) -> dict:
    if not v:
        return {"n": 0}
    a = np.sort(np.asarray(v, float))
    return {"n": int(a.size), "min": float(a[0]), "median": float(np.median(a)), "p90": float(np.quantile(a, 0.9)),
            "max": float(a[-1]), "mean": float(a.mean())}


def instruction_counts(records: list, fw: dict, n_loop: int) -> dict:
    """Guest instructions per library call (SysTick ticks under -icount shift=0 x the calibrated
    instructions per tick): per record kind, the closed-loop calls, resmpc_solve per n_t."""
    cal = fw.get("calibration") or {}
    if not cal.get("ticks") or not fw.get("ticks"):
        return {"measured": False, "why": "no calibration / tick lines in the firmware output"}
    ipt = cal["instructions"] / cal["ticks"]
    ins = {i: t * ipt for i, t in fw["ticks"].items()}
    by_kind, loop, solve = {}, {}, {}
    for i, r in enumerate(records):
        if i not in ins:
            continue
        by_kind.setdefault(r["kind"], []).append(ins[i])
        if i < n_loop:
            loop.setdefault(r["kind"], []).append(ins[i])
        if r["kind"] == "SOLVE" and 1 <= r["i1"]:
            solve.setdefault(str(r["i1"]), []).append(ins[i])
    return {"measured": True, "instructions_per_tick": ipt, "resolution_instructions": ipt,
            "note": ("guest instructions (qemu -icount shift=0), not cycles: QEMU has no timing model; a Cortex-M4 "
                     "needs at least one cycle per instruction (loads, taken branches, divides more), so "
                     "instructions / f_clk is a lower bound on the time; includes libgcc's software double"),
            "by_kind": {k: _stats(v) for k, v in by_kind.items()},
            "closed_loop_by_kind": {k: _stats(v) for k, v in loop.items()},
            "solve_by_n_t": {k: _stats(v) for k, v in sorted(solve.items())}}


def loop_consistency(records: list, host: list, checks: list) -> dict:
    """The host replay of the rebuilt calls reproduces the closed loop's commanded inputs."""
    worst, n = 0.0, 0
    for idx, u_cmd, _ in checks:
        if records[idx]["kind"] == "STEP" and host[idx]["ret"][0] >= 3:
            continue                    # an error status: the Python controller applied its own fallback
        d = float(np.max(np.abs(np.asarray(host[idx]["u"], float) - np.asarray(u_cmd, float))))
        worst = max(worst, d)
        n += 1
    return {"checked_steps": n, "max_abs_du_vs_trace": worst}


# ----------------------------------------------------------------------------- 6. sizes


def _berkeley(paths: list[Path]) -> dict:
    if not paths:
        return {}
    p = run(["arm-none-eabi-size", "-B", *paths])
    out = {}
    for line in p.stdout.splitlines()[1:]:
        t = line.split()
        if len(t) >= 6:
            text, data, bss = int(t[0]), int(t[1]), int(t[2])
            out[Path(t[5]).name] = {"text": text, "data": data, "bss": bss, "flash": text + data, "ram": data + bss}
    return out


def _total(objs: dict) -> dict:
    t = {k: sum(o[k] for o in objs.values()) for k in ("text", "data", "bss", "flash", "ram")}
    t["objects"] = len(objs)
    return t


def elf_regions(elf: Path) -> dict:
    """Sections of the linked ELF by memory region (ecu/ecu.ld): flash = everything loaded in FLASH
    (incl. the .data initialisers), ram = .data + .bss + .stack; the .replay test vectors separately."""
    p = run(["arm-none-eabi-size", "-A", "-d", elf])
    secs = {}
    for line in p.stdout.splitlines():
        t = line.split()
        if len(t) == 3 and t[1].isdigit() and t[2].isdigit() and t[0].startswith("."):
            secs[t[0]] = {"size": int(t[1]), "addr": int(t[2])}
    secs = {k: v for k, v in secs.items() if not k.startswith((".debug", ".comment", ".ARM.attributes"))}
    flash = ram = replay = 0
    for name, s in secs.items():
        a = s["addr"]
        if name == ".data":
            flash += s["size"]; ram += s["size"]
        elif name == ".replay":
            replay += s["size"]
        elif FLASH_RANGE[0] <= a < FLASH_RANGE[1]:
            flash += s["size"]
        elif RAM_RANGE[0] <= a < RAM_RANGE[1]:
            ram += s["size"]
    return {"sections": secs, "flash": flash, "ram": ram, "replay_vectors_outside_budget": replay}


def nm_undefined(paths: list[Path]) -> dict[str, list[str]]:
    out = {}
    for p in paths:
        r = run(["arm-none-eabi-nm", "-u", p])
        out[Path(p).name] = sorted({line.split()[-1] for line in r.stdout.splitlines() if line.strip()})
    return out


def nm_defined(paths: list[Path]) -> set[str]:
    names = set()
    for p in paths:
        r = run(["arm-none-eabi-nm", "--defined-only", p])
        names |= {line.split()[-1] for line in r.stdout.splitlines() if len(line.split()) >= 3}
    return names


def symbol_check(lib_objs: list[Path], elf: Path | None = None, allowed=ALLOWED_EXTERN) -> dict:
    """Forbidden (heap/stdio) and unexpected external symbols of the library objects, and of the ELF."""
    und = nm_undefined(lib_objs)
    own = nm_defined(lib_objs)
    forbidden = {o: [s for s in syms if s in FORBIDDEN] for o, syms in und.items()}
    unexpected = {o: [s for s in syms if s not in own and not allowed.match(s)] for o, syms in und.items()}
    res = {"undefined": und, "forbidden": {o: v for o, v in forbidden.items() if v},
           "unexpected": {o: v for o, v in unexpected.items() if v}}
    if elf is not None:
        res["elf_forbidden_defined"] = sorted(nm_defined([elf]) & set(FORBIDDEN))
    return res


def su_frames(dirs: list[Path]) -> dict:
    """-fstack-usage: bytes per function (static frames) of the library."""
    out = {}
    for d in dirs:
        for su in sorted(Path(d).glob("*.su")):
            for line in su.read_text().splitlines():
                t = line.split("\t")
                if len(t) >= 3:
                    loc = t[0].split(":")
                    out[f"{Path(loc[0]).name}:{loc[-1]}"] = {"bytes": int(t[1]), "kind": t[2]}
    return out


def df_sizes(gen: Path, sets_path: Path, out: Path, jobs: int = 2, profile_objs: dict | None = None) -> dict:
    """The DF horizons (codegen/c/resmpc_df.c + resmpc_df_data.c + DAQP's core) compiled for the Cortex-M4F,
    compile only."""
    man = Path(gen) / "resmpc_df_manifest.json"
    if not man.exists():
        return {"measured": False, "why": f"{man} missing: generated_c has no disturbance-feedback solvers"}
    mk = ["make", "-C", ECU_DIR, f"-j{jobs}", "PROFILE=n1", f"GEN={Path(gen).resolve()}", f"BUILD={out.resolve()}", "df"]
    timing = out / "df_compile.json"            # the last compile of every DF object
    t_wall = time.time()
    t0 = time.perf_counter()
    run(mk, timeout=3600)
    t_cc = time.perf_counter() - t0
    objs = list((out / "df").glob("*/*.o"))
    n_new = sum(1 for o in objs if o.stat().st_mtime >= t_wall - 1.0)
    this_run = {"compile_seconds": round(t_cc, 2), "objects_compiled": n_new, "objects": len(objs), "jobs": jobs}
    if n_new == len(objs) or not timing.exists():
        timing.write_text(json.dumps(this_run) + "\n")
    last = json.loads(timing.read_text())
    gen_objs = _berkeley(sorted((out / "df" / "gen").glob("*.o")))
    daqp_objs = _berkeley(sorted((out / "df" / "daqp").glob("*.o")))
    all_objs = {"gen/" + k: v for k, v in gen_objs.items()} | {"daqp/" + k: v for k, v in daqp_objs.items()}
    # the whole library with the DF horizons: the N_t = 1 profile's objects, resmpc_step.o replaced by its DF build
    lib = {"lib/" + k: v for k, v in (profile_objs or {}).items() if k not in ("resmpc_step.o", "resmpc_ff.o")}
    tot = _total(lib | all_objs)
    und = nm_undefined(sorted((out / "df").glob("*/*.o")))
    forb = sorted({s for syms in und.values() for s in syms if s in FORBIDDEN})
    return {"measured": True, "objects": lib | all_objs,
            "total_generated_resmpc_df": _total(gen_objs), "total_daqp": _total(daqp_objs), "total": tot,
            "note": ("total = the library with the DF horizons: profile n1's objects (resmpc_step.c compiled "
                     "with RESMPC_WITH_DF=1) + codegen/c/resmpc_df.c, resmpc_df_data.c and DAQP's core; compiled "
                     "for the Cortex-M4F (-Os), not linked; the solver's one static workspace is .bss (RAM), sized "
                     "by RESMPC_DF_MAX_CUTS and the largest (q, N_t)"),
            "fits_flash": tot["flash"] <= FLASH_LIMIT, "fits_ram": tot["ram"] <= RAM_LIMIT,
            "forbidden_symbols_referenced": forb,
            "compile_seconds": last["compile_seconds"], "full_compile": last, "this_run": this_run}


def profile_sizes(out: Path, profile: str, fw: dict) -> dict:
    """One profile's sizes (OUT/P): library objects (ours, DAQP's), totals, the linked ELF, stack."""
    lib = _berkeley(sorted((out / "lib").glob("*.o")))
    daqp = _berkeley(sorted((out / "daqp").glob("*.o")))
    fwo = _berkeley(sorted((out / "fw").glob("*.o")))
    elf = out / "resmpc_ecu.elf"
    img = elf_regions(elf)
    stack = fw.get("stack") or {}
    lmu = out / "linker_memory_usage.json"
    image = {"elf": str(elf), "flash": img["flash"], "ram": img["ram"],
             "linker_memory_usage": json.loads(lmu.read_text()) if lmu.exists() else None,
             "ram_static": img["ram"] - stack.get("reserved", 0),
             "stack_reserved": stack.get("reserved"), "stack_peak_measured": stack.get("peak"),
             "stack_peak_by_kind": stack.get("peak_by_kind"),
             "ram_static_plus_stack_peak": (img["ram"] - stack["reserved"] + stack["peak"]) if stack else None,
             "sections": img["sections"], "replay_vectors_outside_budget": img["replay_vectors_outside_budget"],
             "meets_flash": img["flash"] <= FLASH_LIMIT, "meets_ram": img["ram"] <= RAM_LIMIT}
    objs = {"lib/" + k: v for k, v in lib.items()} | {"daqp/" + k: v for k, v in daqp.items()}
    return {
        "profile": profile, "description": PROFILES[profile]["description"],
        "objects": objs, "total": _total(objs), "total_ours": _total(lib), "total_daqp": _total(daqp),
        "firmware_objects": fwo, "firmware_total": _total(fwo),
        "stack_frames": su_frames([out / "lib", out / "daqp"]),
        "image": image,
        "meets_targets": bool(image["meets_flash"] and image["meets_ram"]),
    }


def size_report(profiles: dict, ecu_profile: str, df: dict | None) -> dict:
    cc = run(["arm-none-eabi-gcc", "--version"]).stdout.splitlines()[0]
    return {
        "target": {"cpu": "cortex-m4", "machine": f"qemu-system-arm -M {QEMU_MACHINE}", "compiler": cc,
                   "flags": "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffp-contract=off -Os -std=c99 -pedantic "
                            "-Wall -Wextra -Werror -ffunction-sections -fdata-sections (ours); DAQP: the same "
                            "without -pedantic -Wall -Wextra -Werror, with -w; link --gc-sections, newlib-nano",
                   "double": "software (libgcc __aeabi_d*): the FPv4-SP FPU is single precision; profile df_f32 "
                             "computes in float on the FPU (no software double)"},
        "limits": {"flash": FLASH_LIMIT, "ram": RAM_LIMIT},
        "units": ("bytes; text includes .rodata (arm-none-eabi-size -B); flash = text + data, ram = data + bss; "
                  "image: the linked firmware ELF (library + startup + replay harness; the replay vectors are "
                  "outside the budget), ram includes the reserved stack"),
        "ecu_profile_name": ecu_profile,
        "ecu_profile": profiles.get(ecu_profile),
        "profiles": profiles,
        "with_df": df if df is not None else {"measured": False, "why": "skipped (--no-df)"},
    }


# ----------------------------------------------------------------------------- all


def run_profile(profile: str, sets, gen: Path, out: Path, host: Path, cfg, *, runs: int, seed: int,
                jobs: int, daqp: Path | None, log=sys.stderr) -> tuple[dict, dict]:
    """Steps 1-6 for one profile in out (OUT/P) with the host build in host (HOST/P): (report, sizes)."""
    from resmpc.runtime.control.cbinding import CLibrary
    ff, df = PROFILES[profile]["with_ff"], PROFILES[profile]["with_df"]
    fb = "fixed" if ff else ("full" if df else None)
    budget = profile_budget(profile)
    out.mkdir(parents=True, exist_ok=True)
    times = {}
    t = time.perf_counter()
    so = host_build(gen, host, profile, jobs, daqp, budget)
    times["host_build"] = time.perf_counter() - t
    lib = CLibrary(so)
    lib.check_sets(sets)
    want = list(range(1, lib.N + 1)) if ff or df else [1]
    if lib.has_df != df or lib.has_ff != ff or lib.default_feedback != fb or (not df and lib.horizons != want):
        raise RuntimeError(f"{so}: horizons {lib.horizons}, has_df {lib.has_df}, has_ff {lib.has_ff}, default feedback "
                           f"{lib.default_feedback!r}; profile {profile} needs horizons {want}, DF {df}")
    control = has_control(gen) and hasattr(lib, "control")
    kinds = record_kinds()
    dims = {"nx": lib.n, "nu": lib.m, "N": lib.N, "nq": lib.nq,
            "substeps": getattr(lib, "substeps", 0), "window": getattr(lib, "window", 0)}

    t = time.perf_counter()
    log.write(f"ecu[{profile}]: recording closed loops on the host library\n")
    loop, checks, sim_meta = record_closed_loop(cfg, sets, so, runs, seed, out, control,
                                                feedback=fb)
    edges = edge_records(lib, sets, seed, control, dims["substeps"])
    records = loop + edges
    times["record"] = time.perf_counter() - t
    t = time.perf_counter()
    host_out = host_outputs(lib, records, slots())
    times["host_replay"] = time.perf_counter() - t
    consistency = loop_consistency(records, host_out, checks)
    (out / "replay.json").write_text(json.dumps({"profile": profile, "records": records, "host": host_out, "dims": dims,
                                                 "closed_loop_records": len(loop)}, default=float) + "\n")
    write_replay_c(records, kinds, lib.fingerprint, out / "replay_data.c")

    log.write(f"ecu[{profile}]: cross-compiling (make -C ecu PROFILE={profile})\n")
    times["cross_build"] = cross_build(gen, out, out / "replay_data.c", profile, jobs, daqp if ff or df else None,
                                       budget)
    log.write(f"ecu[{profile}]: running the firmware under qemu-system-arm\n")
    times["qemu_run"], qrc = run_firmware(out / "resmpc_ecu.elf", out / "firmware_output.txt",
                                          timeout=QEMU_TIMEOUT.get(profile, 120.0))
    fw = parse_firmware((out / "firmware_output.txt").read_text(), kinds, dims)
    cmp = compare(records, host_out, fw, dims)
    size = profile_sizes(out, profile, fw)
    insns = instruction_counts(records, fw, len(loop))
    lib_objs = sorted((out / "lib").glob("*.o")) + sorted((out / "daqp").glob("*.o"))
    syms = symbol_check(lib_objs, out / "resmpc_ecu.elf",
                        ALLOWED_EXTERN_F32 if PROFILES[profile].get("precision") == "single" else ALLOWED_EXTERN)

    count = {k: sum(1 for r in records if r["kind"] == k) for k in kinds if any(r["kind"] == k for r in records)}
    n_t_used = {}
    for h in host_out:
        if "n_t" in h:
            n_t_used[str(h["n_t"][0])] = n_t_used.get(str(h["n_t"][0]), 0) + 1
    # results of the horizons N_t >= 2 (resmpc_step's status_h, resmpc_control's step.status_h, resmpc_solve)
    st_hi: dict[str, int] = {}
    for r, h in zip(records, host_out):
        sts = h.get("status_h", h.get("step.status_h", []))[1:]
        if r["kind"] == "CONTROL" and h["ret"][0] == Status.ERR_ARG:      # no step was computed
            sts = []
        if r["kind"] == "SOLVE" and r["i1"] >= 2:
            sts = h["ret"]
        for st in sts:
            st_hi[str(st)] = st_hi.get(str(st), 0) + 1
    fw_dims = fw.get("dims") or []
    # resmpc_control calls in which the step budget stopped a horizon (flag RESMPC_SEL_BUDGET)
    limited = sum(1 for r, h in zip(records, host_out)
                  if r["kind"] == "CONTROL" and int(h["flags"][0]) & int(ControlFlag.SEL_BUDGET))
    report = {
        "profile": profile, "description": PROFILES[profile]["description"], "horizons": lib.horizons,
        "records": len(records), "closed_loop_records": len(loop), "edge_records": len(edges), "by_kind": count,
        "chosen_n_t": dict(sorted(n_t_used.items())), "status_n_t_ge_2": dict(sorted(st_hi.items())),
        "step_budget": {"rounds": budget[0], "work": budget[1], "control_calls_limited": limited},
        "simulations": sim_meta, "replayed_entry_points": sorted(count),
        "firmware": {"qemu_exit": qrc, "end": fw["end"], "harness_errors": fw["errors"], "stack": fw["stack"],
                     "fingerprint": fw.get("fingerprint"), "dims": fw_dims},
        "library_fingerprint": lib.fingerprint,
        "comparison": cmp, "loop_consistency": consistency, "instructions": insns,
        "symbols": {"forbidden": syms["forbidden"], "unexpected": syms["unexpected"],
                    "elf_forbidden_defined": syms["elf_forbidden_defined"]},
        "image": {"flash": size["image"]["flash"], "ram": size["image"]["ram"],
                  "stack_peak": size["image"]["stack_peak_measured"], "meets_targets": size["meets_targets"]},
        "seconds": {k: round(v, 2) for k, v in times.items()},
    }
    problems = []
    if qrc != 0 or not fw["end"] or fw["end"]["errors"] or fw["end"]["records"] != len(records):
        problems.append(f"firmware did not complete cleanly (qemu exit {qrc}, end {fw['end']}, {fw['errors'][:3]})")
    if fw.get("fingerprint") != lib.fingerprint:
        problems.append("firmware fingerprint differs from the host library's")
    # D line: NX NU NQ N has_df has_ff default_feedback has_control records
    if len(fw_dims) < 7 or fw_dims[4] != int(df) or fw_dims[5] != int(ff) or fw_dims[6] != (2 if ff else (1 if df else 0)):
        problems.append(f"firmware build switches {fw_dims[4:7]} (has_df, has_ff, default feedback) are not "
                        f"profile {profile}'s")
    if cmp["mismatches"]:
        problems.append(f"{cmp['mismatches']} mismatching output fields (first: {cmp['first_mismatches'][:2]})")
    if cmp["max_abs_du"] > DU_TARGET:
        problems.append(f"max |du| {cmp['max_abs_du']:.3g} > {DU_TARGET}")
    if consistency["max_abs_du_vs_trace"] != 0.0:
        problems.append(f"host replay differs from the closed-loop trace by {consistency['max_abs_du_vs_trace']}")
    if syms["forbidden"] or syms["unexpected"] or syms["elf_forbidden_defined"]:
        problems.append(f"symbols: {report['symbols']}")
    if not size["meets_targets"]:
        problems.append("ECU image exceeds the flash/RAM budget")
    report["problems"] = problems
    report["ok"] = not problems
    (out / "replay_report.json").write_text(json.dumps(report, indent=1, sort_keys=True, default=float) + "\n")
    if insns.get("measured"):                  # cycles per instruction from the static mix (ecu/m4_cycles.py)
        sys.path.insert(0, str(ECU_DIR))
        import m4_cycles
        report["cycles_estimate"] = {k: v for k, v in m4_cycles.estimate(out.parent, profile).items() if k != "how"}
        (out / "replay_report.json").write_text(json.dumps(report, indent=1, sort_keys=True, default=float) + "\n")
    return report, size


def run_all(sets_path: Path, gen: Path, out: Path, host: Path, *, config: Path = REPO / "configs" / "acc.toml",
            runs: int = 3, seed: int = 0, profile: str = DEFAULT_PROFILE, only: bool = False,
            with_df: bool = True, jobs: int = 2, daqp: Path | None = None, keep_others: bool = False,
            log=sys.stderr) -> dict:
    """Every profile (profile first; only: that one) and the DF sizing; OUT/replay_report.json, OUT/size.json.
    keep_others: the combined reports keep the entries of the profiles of an earlier run in OUT not run now."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {sorted(PROFILES)}, got {profile!r}")
    miss = missing_tools()
    if miss:
        raise RuntimeError(f"missing tools: {', '.join(miss)} (make setup installs gcc-arm-none-eabi, "
                           "libnewlib-arm-none-eabi, qemu-system-arm, cmake)")
    from resmpc.offline.artifact import load_sets
    from resmpc.offline.config import load_config

    out, host, gen = Path(out), Path(host), Path(gen)
    # the companions run with --profile: ff and n1 (profile df, slow under QEMU, only when asked for)
    # (df_f32, the single-precision df, runs beside profile df)
    order = [profile] + ([] if only else [p for p in PROFILES if p != profile and
                                          (not PROFILES[p]["with_df"] or PROFILES[p].get("companion_of") == profile)])
    dq = daqp_dir(gen, daqp) if any(PROFILES[p]["with_ff"] or PROFILES[p]["with_df"] for p in order) else None
    out.mkdir(parents=True, exist_ok=True)
    sets = load_sets(sets_path)
    cfg = load_config(config)
    if sets.name and sets.name != cfg.name:
        raise RuntimeError(f"{sets_path} is for '{sets.name}', {config} is '{cfg.name}'")
    t_all = time.perf_counter()
    reports, sizes = {}, {}
    for p in order:
        reports[p], sizes[p] = run_profile(p, sets, gen, out / p, host / p, cfg, runs=runs, seed=seed,
                                           jobs=jobs, daqp=dq, log=log)
    kept = []
    if keep_others and (out / "replay_report.json").is_file() and (out / "size.json").is_file():
        old_rep, old_size = json.loads((out / "replay_report.json").read_text()), json.loads((out / "size.json").read_text())
        for p, r in old_rep.get("profiles", {}).items():
            if p not in reports and p in old_size.get("profiles", {}):
                reports[p], sizes[p] = r, old_size["profiles"][p]
                kept.append(p)
        if kept and old_rep.get("ecu_profile") in reports:
            profile = old_rep["ecu_profile"]
    df = None
    t_df = None
    if with_df and "df" not in order and "df" not in kept:          # the df profile itself links and measures them
        log.write("ecu: compiling the disturbance-feedback horizons for ARM (size only)\n")
        t = time.perf_counter()
        n1_objs = _berkeley(sorted((out / "n1" / "lib").glob("*.o"))) if "n1" in sizes else \
            _berkeley(sorted((out / order[0] / "lib").glob("*.o")))
        df = df_sizes(gen, sets_path, out, jobs, n1_objs)
        t_df = time.perf_counter() - t
    size = size_report(sizes, profile, df)
    (out / "size.json").write_text(json.dumps(size, indent=1, sort_keys=True) + "\n")
    problems = [f"{p}: {x}" for p in order + kept for x in reports[p]["problems"]]
    rep = {"ecu_profile": profile, "profiles_run": order + kept, "profiles": reports,
           **({"profiles_kept_from_an_earlier_run": kept} if kept else {}),
           "seconds": {"total": round(time.perf_counter() - t_all, 2),
                       **({"df_size": round(t_df, 2)} if t_df is not None else {})},
           "problems": problems, "ok": not problems}
    (out / "replay_report.json").write_text(json.dumps(rep, indent=1, sort_keys=True, default=float) + "\n")
    return rep


def summary_lines(rep: dict, size: dict) -> list[str]:
    lines = []
    for p in rep["profiles_run"]:
        r = rep["profiles"][p]
        c = r["comparison"]
        sz = size["profiles"][p]
        img = sz["image"]
        tag = f"ecu[{p}]" + (" (ECU profile)" if p == rep["ecu_profile"] else "")
        ins = r["instructions"].get("by_kind", {}).get("CONTROL")
        b = r.get("step_budget") or {}
        if ins:
            lines.append(f"{tag}: resmpc_control instructions median {ins['median'] / 1e6:.2f} M, max "
                         f"{ins['max'] / 1e6:.2f} M; step budget rounds {b.get('rounds')}, work {b.get('work')} "
                         f"(0 = no limit): it stopped a horizon in {b.get('control_calls_limited')} of "
                         f"{r['by_kind'].get('CONTROL', 0)} calls")
        lines += [f"{tag}: {r['records']} calls replayed on the Cortex-M4F ({r['closed_loop_records']} from closed loops, "
                  f"{r['edge_records']} edge/random; {r['by_kind']}; chosen N_t {r['chosen_n_t']})",
                  f"{tag}: max |du| firmware vs host = {c['max_abs_du']:.3g} (target {DU_TARGET}); doubles not "
                  f"bit-identical: {c['doubles_not_bit_identical']} of {c['doubles_compared']}; mismatching fields: "
                  f"{c['mismatches']}",
                  f"{tag}: image flash {img['flash']} B of {FLASH_LIMIT}, RAM {img['ram']} B of {RAM_LIMIT} "
                  f"(stack {img['stack_reserved']} reserved, peak {img['stack_peak_measured']}); library "
                  f"{sz['total']['flash']} B flash, {sz['total']['ram']} B RAM (DAQP {sz['total_daqp']['flash']} B flash)"]
    df = size["with_df"]
    if df.get("measured"):
        lines.append(f"ecu: with the DF horizons: flash {df['total']['flash']} B, RAM {df['total']['ram']} B "
                     f"(does not fit; compiled in {df['compile_seconds']} s)")
    lines.append("ecu: " + ("OK" if rep["ok"] else "FAILED: " + "; ".join(rep["problems"])))
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ecu_tool.py", description=__doc__.split("\n")[0])
    ap.add_argument("command", choices=["all"])
    ap.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE,
                    help="the ECU profile (ff: clip + fixed-feedback horizons on DAQP; n1: N_t = 1 only)")
    ap.add_argument("--only", action="store_true", help="build and replay only --profile (not the other one too)")
    ap.add_argument("--config", default=str(REPO / "configs" / "acc.toml"), help="config of the closed loops")
    ap.add_argument("--sets", default=str(REPO / "build" / "acc" / "sets.json"))
    ap.add_argument("--gen", default=str(REPO / "generated_c"))
    ap.add_argument("--out", default=str(REPO / "build" / "ecu"))
    ap.add_argument("--host-build", default=str(REPO / "build" / "ecu_host"))
    ap.add_argument("--daqp-dir", default=None, help="DAQP's unpacked sdist (default build/daqp_sdist/daqp-<version>)")
    ap.add_argument("--runs", type=int, default=3, help="closed-loop runs per (mode, scenario)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-df", action="store_true", help="skip the ARM compile of the DF horizons (size.json)")
    ap.add_argument("--keep-others", action="store_true",
                    help="keep the other profiles' entries of an earlier run in --out (re-run one profile)")
    a = ap.parse_args(argv)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        rep = run_all(Path(a.sets), Path(a.gen), Path(a.out), Path(a.host_build), config=Path(a.config),
                      runs=a.runs, seed=a.seed, profile=a.profile, only=a.only,
                      with_df=not a.no_df, jobs=a.jobs, daqp=Path(a.daqp_dir) if a.daqp_dir else None,
                      keep_others=a.keep_others)
    except (RuntimeError, ValueError, FileNotFoundError) as e:
        print(f"ecu: error: {e}", file=sys.stderr)
        return 2
    size = json.loads((Path(a.out) / "size.json").read_text())
    for line in summary_lines(rep, size):
        print(line)
    print(f"ecu: wrote {Path(a.out) / 'replay_report.json'}, {Path(a.out) / 'size.json'}")
    return 0 if rep["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
