"""Regime map (issue 14, item 4): where the resilient controller pays off over the MPC.

    resmpc regime --config configs/acc.toml --sets build/acc/sets.json --out out/acc/regime
                  [--starts 0,1,2] [--ic-scales 0.25,0.5,1] [--intensities 0.2,0.4]
                  [--runs 3] [--t-final 4] [--seed 0] [--lib build/c/libresmpc.so] [--quick]

A grid of cells (attack start s x initial-state scale c x attack intensity w). In a cell, `runs`
seeded closed loops of t_final seconds are run with the resilient controller (generated C
library, detector mode: the method; oracle mode, told each period's omega, as the reference for
the guarantee) and the nominal MPC baseline (CasADi + Ipopt) on the same
initial states, attacks and noise. The attack is the config's periodic DoS with a constant
blocked fraction w per control period from t = s (runtime/attack.nominal_attack with
omega_min = omega_max = w). Initial states are uniform in X scaled by c, kept when the resilient
controller is feasible at omega = 0 (runtime/sim/closed_loop.feasible_at_start), drawn from the
seed (seed, c): the same initial states for every (s, w) of one c and whatever the other axes.
Per cell: improvement = (MPC mean cost - resilient mean cost) / MPC mean cost, and the fraction
of runs in which each controller left X or U (simulator.count_violations > 0).
Outputs: regime.json, REGIME.md (rendered from regime.json, runtime/report.render_regime),
regime.png (heat maps as small multiples: rows = metric, columns = intensity).
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.progress import progress_bar

from resmpc.offline.model import discretize

from resmpc.runtime.studies.report_md import render_regime
from resmpc.runtime.sim.simulator import BaselineController, initial_conditions, simulate

__all__ = ["run_regime", "default_axes", "parse_floats", "METRICS", "QUICK"]

METRICS = ("improvement_pct", "violation_rate_mpc", "violation_rate_resilient", "violation_rate_resilient_oracle")
QUICK = {"runs": 1, "t_final_periods": 8, "n_starts": 2, "ic_scales": (0.5, 1.0), "intensities": (0.4,)}


def parse_floats(text: str, what: str) -> tuple[float, ...]:
    """'0,1,2' -> (0.0, 1.0, 2.0); a clear ValueError for empty, non-numeric or non-finite entries."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if not parts:
        raise ValueError(f"{what}: empty list {text!r}")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{what}: not a comma-separated list of numbers: {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what}: non-finite value in {text!r}")
    return vals


def default_axes(cfg, t_final: float) -> dict:
    """Default grid: starts at 0, 1/4 and 1/2 of t_final (on the control grid), x0 scales 0.25/0.5/1, w 0.2/0.4."""
    tau = float(cfg.model.tau)
    starts = sorted({round(round(f * t_final / tau) * tau, 10) for f in (0.0, 0.25, 0.5)})
    return {"starts": tuple(starts), "ic_scales": (0.25, 0.5, 1.0), "intensities": (0.2, 0.4)}


def _check_axes(cfg, t_final: float, starts, ic_scales, intensities) -> None:
    """Clear errors for cells that cannot be run."""
    S = int(cfg.model.substeps)
    if not (t_final > 0 and math.isfinite(t_final)):
        raise ValueError(f"regime: t_final must be a positive number, got {t_final!r}")
    for s in starts:
        if not (0.0 <= s < t_final):
            raise ValueError(f"regime: attack start {s} s must be in [0, t_final = {t_final} s)")
    for c in ic_scales:
        if not (0.0 < c <= 1.0):
            raise ValueError(f"regime: initial-state scale {c} must be in (0, 1] (a fraction of X)")
    for w in intensities:
        if not (0.0 <= w <= 1.0) or abs(w * S - round(w * S)) > 1e-9:
            raise ValueError(f"regime: intensity {w} must be in [0, 1] and a multiple of 1/{S} "
                             f"(one sub-step of {cfg.model.substeps})")
    for name, ax in (("starts", starts), ("ic_scales", ic_scales), ("intensities", intensities)):
        if len(set(ax)) != len(ax):
            raise ValueError(f"regime: repeated value in {name}: {list(ax)}")


def run_regime(cfg, sets, out, *, starts=None, ic_scales=None, intensities=None, runs: int = 3,
               t_final: float = 4.0, seed: int = 0, lib_path=None, command: str = "", progress=True) -> dict:
    """Every (start, scale, intensity) cell: resilient (detector, C) vs MPC -> regime.json, REGIME.md, regime.png."""
    from resmpc.checks import run_args
    run_args(runs=runs, seed=seed, t_final=t_final)

    from resmpc.offline.artifact import write_atomic

    from resmpc.runtime.sim.attack import n_periods_for, nominal_attack
    from resmpc.runtime.sim.baseline_mpc import BaselineMPC
    from resmpc.runtime.control.cbinding import CController
    from resmpc.runtime.sim.plant import make_plant
    from resmpc.runtime.sim.closed_loop import feasible_at_start

    if int(runs) < 1:
        raise ValueError(f"regime: runs must be >= 1, got {runs!r}")
    t_final = float(t_final)
    d = default_axes(cfg, t_final)
    starts = tuple(d["starts"] if starts is None else starts)
    ic_scales = tuple(d["ic_scales"] if ic_scales is None else ic_scales)
    intensities = tuple(d["intensities"] if intensities is None else intensities)
    _check_axes(cfg, t_final, starts, ic_scales, intensities)
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = discretize(cfg)
    K = n_periods_for(t_final, cfg.model.tau)
    m = cfg.model
    det = CController(sets, mode="detector", lib_path=lib_path)
    orc = CController(sets, mode="oracle", lib_path=lib_path)
    mpc = BaselineController(BaselineMPC(cfg, model))
    shape = (len(starts), len(ic_scales), len(intensities))
    maps = {k: np.zeros(shape) for k in METRICS + ("mean_cost_mpc", "mean_cost_resilient",
                                                   "mean_cost_resilient_oracle")}
    bar = progress_bar(int(np.prod(shape)) * 3 * int(runs), f"regime {cfg.name}", sys.stderr if progress else None, unit="run")
    _, ss_plant, *ss_runs = np.random.SeedSequence(int(seed)).spawn(2 + int(runs))
    # x0 of a scale from (seed, scale) only: the same initial states whatever the other scales of the grid
    ss_scales = [np.random.SeedSequence((int(seed), int(round(c * 1e6)))) for c in ic_scales]
    x0_by_scale = {}
    for j, c in enumerate(ic_scales):
        x0s = initial_conditions(cfg, int(runs), np.random.default_rng(ss_scales[j]),
                                 feasible=feasible_at_start(orc), scale=c, max_tries=2000 * int(runs) + 1000)
        x0_by_scale[c] = x0s
        for i, s in enumerate(starts):
            for l, w in enumerate(intensities):
                cost = {"mpc": [], "resilient": [], "resilient_oracle": []}
                viol = {"mpc": 0, "resilient": 0, "resilient_oracle": 0}
                for x0, ss in zip(x0s, ss_runs):
                    for name, ctl, oracle in (("resilient", det, False), ("mpc", mpc, False),
                                              ("resilient_oracle", orc, True)):
                        rng = np.random.default_rng(ss)          # same attack draws and noise for both
                        plant = make_plant(cfg, model, np.random.default_rng(ss_plant))
                        att = nominal_attack(K, m.substeps, m.tau, s, w, w, rng)
                        tr = simulate(cfg, model, plant, ctl, att, x0, rng, oracle=oracle)
                        cost[name].append(tr.cost)
                        viol[name] += int(tr.violations > 0)
                        bar.update(1)
                cm, cr = float(np.mean(cost["mpc"])), float(np.mean(cost["resilient"]))
                maps["mean_cost_mpc"][i, j, l], maps["mean_cost_resilient"][i, j, l] = cm, cr
                maps["improvement_pct"][i, j, l] = 100.0 * (cm - cr) / cm if cm > 0 else 0.0
                maps["violation_rate_mpc"][i, j, l] = viol["mpc"] / int(runs)
                maps["violation_rate_resilient"][i, j, l] = viol["resilient"] / int(runs)
                maps["violation_rate_resilient_oracle"][i, j, l] = viol["resilient_oracle"] / int(runs)
                maps["mean_cost_resilient_oracle"][i, j, l] = float(np.mean(cost["resilient_oracle"]))
    bar.close()
    for k, v in maps.items():
        if not np.all(np.isfinite(v)):
            raise RuntimeError(f"regime: non-finite {k} in the map: {v.tolist()}")
    imp = maps["improvement_pct"]
    best = np.unravel_index(int(np.argmax(imp)), shape)
    summary = {
        "config": cfg.name, "runs": int(runs), "t_final": t_final, "seed": int(seed), "command": command,
        "feedback": det.solver.feedback, "horizons": list(det.horizons),
        "axes": {"attack_start_s": list(starts), "ic_scale": list(ic_scales), "intensity_omega": list(intensities)},
        "shape": list(shape), "axis_order": ["attack_start_s", "ic_scale", "intensity_omega"],
        "maps": {k: v.tolist() for k, v in maps.items()},
        "initial_conditions": {str(c): x0_by_scale[c].tolist() for c in ic_scales},
        "best_cell": {"attack_start_s": starts[best[0]], "ic_scale": ic_scales[best[1]],
                      "intensity_omega": intensities[best[2]], "improvement_pct": float(imp[best])},
        "improvement_pct_min": float(imp.min()), "improvement_pct_max": float(imp.max()),
        "cells_resilient_cheaper": int(np.sum(imp > 0)), "cells": int(np.prod(shape)),
        "cells_mpc_violates": int(np.sum(maps["violation_rate_mpc"] > 0)),
        "cells_resilient_violates": int(np.sum(maps["violation_rate_resilient"] > 0)),
        "cells_resilient_oracle_violates": int(np.sum(maps["violation_rate_resilient_oracle"] > 0)),
    }
    summary["wall_seconds"] = time.perf_counter() - t0
    _figure(out / "regime.png", summary)
    write_atomic(out / "regime.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=False) + "\n")
    write_atomic(out / "REGIME.md", render_regime(summary))
    return summary


def _figure(path: Path, s: dict) -> None:
    """Heat maps (attack start x x0 scale), rows = metric, columns = intensity; caption with seeds and command."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ax_ = s["axes"]
    starts, scales, ws = ax_["attack_start_s"], ax_["ic_scale"], ax_["intensity_omega"]
    titles = {"improvement_pct": "improvement of resilient over MPC [%]",
              "violation_rate_mpc": "MPC: runs leaving X or U [fraction]",
              "violation_rate_resilient": "resilient (detector): runs leaving X or U",
              "violation_rate_resilient_oracle": "resilient (oracle omega): runs leaving X or U"}
    imp = np.asarray(s["maps"]["improvement_pct"])
    lim = max(1.0, float(np.max(np.abs(imp))))
    fig, axs = plt.subplots(len(METRICS), len(ws), figsize=(3.4 * len(ws) + 1.2, 2.6 * len(METRICS) + 1.0),
                            squeeze=False, constrained_layout=True)
    for r, key in enumerate(METRICS):
        v = np.asarray(s["maps"][key])
        kw = dict(cmap="RdBu", vmin=-lim, vmax=lim) if key == "improvement_pct" else dict(cmap="Reds", vmin=0, vmax=1)
        for c, w in enumerate(ws):
            a = axs[r, c]
            im = a.imshow(v[:, :, c], origin="lower", aspect="auto", **kw)
            for i in range(len(starts)):
                for j in range(len(scales)):
                    a.text(j, i, f"{v[i, j, c]:.1f}" if key == "improvement_pct" else f"{v[i, j, c]:.2f}",
                           ha="center", va="center", fontsize=8)
            a.set_xticks(range(len(scales)), [f"{x:g}" for x in scales])
            a.set_yticks(range(len(starts)), [f"{x:g}" for x in starts])
            if r == len(METRICS) - 1:
                a.set_xlabel("x0 scale (fraction of X)")
            if c == 0:
                a.set_ylabel("attack start [s]")
            a.set_title(f"{titles[key]}\nomega = {w:g}", fontsize=8)
        fig.colorbar(im, ax=list(axs[r, :]), shrink=0.8)
    fig.suptitle(f"{s['config']}: regime map ({s['runs']} run(s) per cell, {s['t_final']:g} s, seed {s['seed']}; "
                 f"resilient: feedback {s.get('feedback')}, N_t {s.get('horizons')})")
    import textwrap
    cap = (f"seeds: numpy SeedSequence({s['seed']}) (same x0, attack and noise for both controllers); "
           f"command: {s['command']}")
    fig.supxlabel(textwrap.fill(cap, 40 + 45 * len(ws)), fontsize=6)
    fig.savefig(path, dpi=110)
    plt.close(fig)
