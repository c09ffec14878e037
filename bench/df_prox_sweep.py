"""DF solver work per step for several proximal weights and horizon orders (docs/DF_SOLVER.md, "The
proximal weight and the order of the horizons").

Builds the controller library once per (RESMPC_DF_EPS_PROX, RESMPC_DF_EPS_PROX_FINAL) with -D overrides of the
generated defaults and runs, on the states `make bench` saved (build/bench/x0.bin: closed-loop states,
x0_boundary.bin: bisected near-boundary states), the DF horizons of one cold step in three orders, each horizon
with the step's cost bound: the library's (N_t = 1, then N, ..., 2 when N_t = 1 is feasible, else 2, ..., N), the
fixed order 1, N, ..., 2 it used before, and 1, 2, ..., N. It reports the
solver's own deterministic work count (resmpc_df_last_work), not time, so the comparison does not depend on
the load of the machine.

    python bench/df_prox_sweep.py [--states build/bench/x0.bin build/bench/x0_boundary.bin]
                                  [--out build/prox_sweep/df_prox_sweep.json]   (`make bench-prox`)
"""
from __future__ import annotations

import argparse
import ctypes
import json
from pathlib import Path

import numpy as np

from resmpc.capi.status import Status
from resmpc.codegen import build as codegen_build
from resmpc.runtime.control.cbinding import CLibrary
from resmpc.runtime.control.reference import COST_TIE_REL, tie_choice

ROOT = Path(__file__).resolve().parents[1]

BOUND_TOL = 1e-7      # RESMPC_BOUND_TOL: the margin of a horizon shorter than the chosen one
# (EPS_PROX, EPS_PROX_FINAL): the library's (first), the constant weights before and around it
VARIANTS = ((1.0, 1e-3), (1e-3, 1e-3), (0.1, 1e-3), (10.0, 1e-3), (1.0, 1e-2), (1.0, 1.0))
# the DF horizons of a cold step, given N and whether N_t = 1 is feasible
ORDERS = {"library": lambda N, clip_ok: list(range(N, 1, -1)) if clip_ok else list(range(2, N + 1)),
          "1,N,...,2": lambda N, clip_ok: list(range(N, 1, -1)),
          "1,2,...,N": lambda N, clip_ok: list(range(2, N + 1))}


def build(eps: float, final: float, out: Path) -> Path:
    """libresmpc.so with the two weights overridden (the committed generated_c/, Release)."""
    flags = f"-DRESMPC_DF_EPS_PROX={eps!r} -DRESMPC_DF_EPS_PROX_FINAL={final!r}"
    return codegen_build.build(ROOT / "generated_c", out, feedback="auto", tests=False, targets=("resmpc_shared",),
                               cmake_args=[f"-DCMAKE_C_FLAGS={flags}"]).shared


class DFCalls:
    """resmpc_df_solve_limited (no budget) with its work and rounds, on a loaded CLibrary (the binding has no
    call for a single DF horizon with a cost bound)."""

    def __init__(self, lib: CLibrary):
        D, I = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        self.lib, raw = lib, lib._lib
        raw.resmpc_df_solve_limited.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, D, ctypes.c_double,
                                                ctypes.c_int, ctypes.c_int, D, D, I]
        raw.resmpc_df_last_work.argtypes = [I]
        raw.resmpc_df_last_info.argtypes = [I, I, D]
        self.raw, self.D = raw, D
        self.u, self.c, self.it = (ctypes.c_double * lib.m)(), ctypes.c_double(), ctypes.c_int()
        self.w, self.r, self.k, self.f = ctypes.c_int(), ctypes.c_int(), ctypes.c_int(), ctypes.c_double()

    def solve(self, q: int, n_t: int, x: np.ndarray, bound: float) -> tuple[int, float, int, int]:
        """(status, cost, work, rounds) of one cold solve stopped at `bound`."""
        st = self.raw.resmpc_df_solve_limited(None, q, n_t, x.ctypes.data_as(self.D), bound, 0, 0, self.u,
                                              ctypes.byref(self.c), ctypes.byref(self.it))
        self.raw.resmpc_df_last_work(ctypes.byref(self.w))
        self.raw.resmpc_df_last_info(ctypes.byref(self.r), ctypes.byref(self.k), ctypes.byref(self.f))
        return st, self.c.value, self.w.value, self.r.value


def step_work(df: DFCalls, q: int, x0: np.ndarray, order: str) -> tuple[int, int, int | None, int]:
    """(work, largest rounds of one horizon, chosen horizon, horizons without a verdict: RESMPC_ERR_ITER or
    RESMPC_ERR_SOLVER) of the DF horizons of one cold step in `order` (a key of ORDERS), each with the bound
    resmpc_step gives it."""
    x = np.ascontiguousarray(x0, float)
    cost: dict[int, float] = {}
    s1 = df.lib.solve(q, 1, x, raise_errors=False)
    if s1.status == Status.OK:
        cost[1] = s1.cost
    work = rmax = errors = 0
    for h in ORDERS[order](df.lib.N, 1 in cost):
        bound = float("inf")
        if cost:
            kc, best = tie_choice(cost), min(cost.values())
            c = cost[kc]
            bound = (best + (COST_TIE_REL + BOUND_TOL) * (1 + abs(best)) if h < kc
                     else c - 0.5 * COST_TIE_REL * (1 + abs(c)))
        st, c, w, r = df.solve(q, h, x, bound)
        work += w
        rmax = max(rmax, r)
        errors += st in (Status.ERR_ITER, Status.ERR_SOLVER)
        if st == Status.OK:
            cost[h] = c
    return work, rmax, tie_choice(cost) if cost else None, errors


def summary(work: list[int]) -> dict:
    w = np.array(work, float)
    return {"sum": int(w.sum()), "median": int(np.median(w)), "p99": int(np.percentile(w, 99)), "max": int(w.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", nargs="+", default=["build/bench/x0.bin", "build/bench/x0_boundary.bin"])
    ap.add_argument("--build", default="build/prox_sweep")
    ap.add_argument("--out", default="build/prox_sweep/df_prox_sweep.json")
    a = ap.parse_args()
    files = [Path(s) for s in a.states]
    for f in files:
        if not f.exists():
            raise SystemExit(f"{f}: missing; `make bench` saves the bench's states there")
    res: dict = {"what": "DF work per cold step (resmpc_df_last_work summed over the horizons 2..N)",
                 "states": {}, "variants": []}
    ref_choice: dict[str, list] = {}
    for eps, final in VARIANTS:
        tag = f"e{eps:g}_f{final:g}"
        lib = CLibrary(build(eps, final, Path(a.build) / tag))
        df = DFCalls(lib)
        v = {"eps_prox": eps, "eps_prox_final": final, "results": {}}
        for f in files:
            recs = np.fromfile(f).reshape(-1, 1 + lib.n)
            res["states"][f.name] = len(recs)
            for name in ORDERS:
                out = [step_work(df, int(r[0]), r[1:], name) for r in recs]
                ch = [o[2] for o in out]
                key = f"{f.name} {name}"
                ref_choice.setdefault(key, ch)
                v["results"][key] = {"work": summary([o[0] for o in out]), "max_rounds": max(o[1] for o in out),
                                     "no_verdict": sum(o[3] for o in out),
                                     "choice_differs": sum(x != y for x, y in zip(ch, ref_choice[key]))}
                print(tag, key, v["results"][key], flush=True)
        res["variants"].append(v)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    print("wrote", a.out)


if __name__ == "__main__":
    main()
