"""Value table (issue 27, item 2): where the resilient MPC earns its place against the simple baselines.

    resmpc value --config configs/unstable_pendulum.toml --sets build/unstable_pendulum/sets.json
                 --lib build/c_unstable_pendulum/libresmpc.so --out out/unstable_pendulum/value
                 [--runs 100] [--t-final T] [--roa-grid 21] [--roa-t-final T] [--seed 0]

Controllers (one x0 list, the same seeds, attacks, noise and adversaries for all; the C library must have
both feedback kinds, `make codegen` with WITH_DF=1 WITH_FF=1):
- resilient_df: the resilient controller with the disturbance-feedback horizons (the paper's method), told the
  omega of the coming period (oracle: the guarantee's setting);
- resilient_df_detector: the same with omega_hat from the residual detector (the method as deployed);
- resilient_ff: the resilient controller with the fixed-feedback horizons (NOT IN THE PAPER), oracle;
- robust_fixed_q: non-adaptive, the most robust certified grid point of the ||y|| level (disturbance feedback);
- saturated: sat(K_q y) of that grid point, no optimisation;
- mpc: the nominal MPC (CasADi + Ipopt, runtime/sim/baseline_mpc.py).
Cells: the config's nominal and stress scenarios (random attacks, runtime/sim/closed_loop.scenario_attack) and
the worst-case adversaries of runtime/sim/adversary.py at the budget omega_budget (worstcase.default_budget),
NOT capped by the omega_q a controller used (every controller faces the same budget; for the oracle rows and the
fixed-q rows the cap would change nothing, for the detector row it is the honest test).
Per cell and controller: runs that left X (a control instant with the true state outside X), the one-sided
95 % Clopper-Pearson upper bound of that rate, mean and p95 of the closed-loop cost and its terms
(sum_k y_ki (Q y_k)_i per state i, sum_k u_k' R u_k; early = the first quarter of the periods).
Region of attraction under the adversary: a lattice of `roa_grid` points per axis over X; a lattice state is
kept by a controller when its closed loop against the first adversary (roa_t_final seconds) stays inside X;
the area (volume) is the kept fraction times the volume of X. "Earns its place": the lattice states the
resilient controller keeps and sat(K_q x) does not.
Initial states of the table: uniform in X scaled by ic_scale, kept when resilient_df is feasible at the budget.
Outputs: summary.json, VALUE.md (rendered from it, runtime/studies/report_md.render_value), value_roa.png.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.progress import progress_bar

from resmpc.runtime.sim.adversary import Adversary, excess, simulate_adversarial
from resmpc.runtime.sim.simulator import BaselineController, simulate
from resmpc.runtime.studies.campaign_records import clopper_pearson_upper
from resmpc.runtime.studies.report_md import render_value
from resmpc.runtime.studies.worstcase import (MostRobust, SaturatedGain, default_adversaries, default_budget,
                                              certified_and_feasible, feasible_initial_states,
                                              resilient_controller)

__all__ = ["CONTROLLERS", "SCENARIOS", "run_value", "cost_terms", "cell_stats", "explain_saturated",
           "earns_place", "attach_value"]

CONTROLLERS = ("resilient_df", "resilient_df_detector", "resilient_ff", "robust_fixed_q", "saturated", "mpc")
ORACLE = {"resilient_df": True, "resilient_df_detector": False, "resilient_ff": True, "robust_fixed_q": True,
          "saturated": False, "mpc": False}
SCENARIOS = ("nominal", "stress")
EARLY_FRACTION = 0.25


def cost_terms(cfg, y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per period k: [y_k1 (Q y_k)_1, ..., y_kn (Q y_k)_n, u_k' R u_k] (they sum to the stage cost), (K, n + 1)."""
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    Q = np.diag(Q) if Q.ndim == 1 else Q
    R = np.diag(R) if R.ndim == 1 else R
    y, u = np.asarray(y, float), np.asarray(u, float)
    return np.column_stack([y * (y @ Q.T), np.einsum("ki,ij,kj->k", u, R, u)])


def gain_ratio(sat, y: np.ndarray, u: np.ndarray) -> float:
    """Median over the periods of ||u_k|| / ||sat(K_q y_k)|| (K_q of the most robust grid point of the ||y|| level):
    how hard a controller pushes compared with the saturated gain at the states it visits (nan if none counts)."""
    r = []
    for yk, uk in zip(np.asarray(y, float), np.asarray(u, float)):
        ref = float(np.linalg.norm(sat.step(yk, None, None, None).u))
        if ref > 1e-6:
            r.append(float(np.linalg.norm(uk)) / ref)
    return float(np.median(r)) if r else float("nan")


def _run_record(cfg, tr, sat=None) -> dict:
    """What the table keeps of one run (sat: a SaturatedGain for the gain ratio, else none is computed)."""
    terms = cost_terms(cfg, tr.y, tr.u_commanded)
    k_early = max(1, int(np.ceil(EARLY_FRACTION * len(terms))))
    ex = excess(cfg, tr.x[1:])
    half = 0.5 * (np.asarray(cfg.constraints.x_max, float) - np.asarray(cfg.constraints.x_min, float))
    return {"cost": float(terms.sum()), "terms": terms.sum(axis=0).tolist(),
            "final_abs": (np.abs(tr.x[-1]) / half).tolist(),
            "gain_ratio": None if sat is None else gain_ratio(sat, tr.y, tr.u_commanded),
            "terms_early": terms[:k_early].sum(axis=0).tolist(), "violated": bool(np.any(ex > 1e-9)),
            "max_excess": float(ex.max(initial=0.0)), "fallback_steps": int(tr.fallback_steps)}


def cell_stats(records: list[dict], term_names: list[str]) -> dict:
    """Aggregate of one (cell, controller): violated runs, Clopper-Pearson bound, mean/p95 cost, mean cost terms."""
    n = len(records)
    k = sum(r["violated"] for r in records)
    c = np.array([r["cost"] for r in records])
    T = np.array([r["terms"] for r in records])
    E = np.array([r["terms_early"] for r in records])
    return {"runs": n, "runs_violated": int(k), "violation_rate": k / n,
            "violation_upper95": clopper_pearson_upper(int(k), n), "mean_cost": float(c.mean()),
            "p95_cost": float(np.percentile(c, 95)), "max_excess": float(max(r["max_excess"] for r in records)),
            "fallback_steps": int(sum(r["fallback_steps"] for r in records)),
            "mean_terms": dict(zip(term_names, T.mean(axis=0).tolist())),
            "mean_final_abs": np.mean([r["final_abs"] for r in records], axis=0).tolist(),
            "median_gain_ratio": _median_ratio(records),
            "mean_terms_early": dict(zip(term_names, E.mean(axis=0).tolist()))}


def _median_ratio(records) -> float | None:
    v = [r.get("gain_ratio") for r in records if r.get("gain_ratio") is not None and np.isfinite(r["gain_ratio"])]
    return float(np.median(v)) if v else None


def explain_saturated(per_run: dict, x0s: np.ndarray, half: np.ndarray, term_names: list[str],
                      cell: str, ref: str = "resilient_df") -> dict:
    """Why sat(K_q x) costs what it costs against `ref` in one cell: the mean difference ref - saturated, its
    share per cost term and in the first quarter of the run, and the share from the runs starting far out
    (max_i |x0_i| / half-width_i > 0.5) against those near the origin, and where each leaves the state at the end
    of the run (mean |x_K,i| / half-width_i)."""
    a, b = per_run[cell][ref], per_run[cell]["saturated"]
    d = np.array([ra["cost"] - rb["cost"] for ra, rb in zip(a, b)])
    dT = np.array([np.subtract(ra["terms"], rb["terms"]) for ra, rb in zip(a, b)])
    dE = np.array([np.subtract(ra["terms_early"], rb["terms_early"]) for ra, rb in zip(a, b)])
    far = np.max(np.abs(x0s) / half, axis=1) > 0.5
    tot = float(d.sum())
    share = (lambda v: float(v) / tot if tot != 0 else 0.0)
    return {"cell": cell, "ref": ref, "runs": int(len(d)), "mean_difference": float(d.mean()),
            "ref_mean_cost": float(np.mean([r["cost"] for r in a])),
            "saturated_mean_cost": float(np.mean([r["cost"] for r in b])),
            "runs_saturated_cheaper": int(np.sum(d > 0)),
            "mean_difference_terms": dict(zip(term_names, dT.mean(axis=0).tolist())),
            "share_terms": {t: share(v) for t, v in zip(term_names, dT.sum(axis=0))},
            "share_early": share(dE.sum()),
            "runs_far": int(far.sum()), "share_far": share(d[far].sum()),
            "final_abs_ref": np.mean([r["final_abs"] for r in a], axis=0).tolist(),
            "final_abs_saturated": np.mean([r["final_abs"] for r in b], axis=0).tolist(),
            "ref_gain_ratio": _median_ratio(a),
            "mean_difference_far": float(d[far].mean()) if far.any() else 0.0,
            "mean_difference_near": float(d[~far].mean()) if (~far).any() else 0.0}


def earns_place(points: np.ndarray, kept: dict, box_volume: float, ref: str = "resilient_df",
                examples: int = 5) -> dict:
    """Lattice states the resilient controller keeps inside X under the adversary and sat(K_q x) does not."""
    m = np.asarray(kept[ref], bool) & ~np.asarray(kept["saturated"], bool)
    rev = ~np.asarray(kept[ref], bool) & np.asarray(kept["saturated"], bool)
    n = len(points)
    return {"ref": ref, "count": int(m.sum()), "points": int(n), "volume": float(m.mean()) * box_volume,
            "examples": points[m][:examples].tolist(), "reverse_count": int(rev.sum()),
            "reverse_volume": float(rev.mean()) * box_volume}


def _controllers(cfg, sets, model, lib_path, backend, horizons):
    """The six controllers of the table (fresh instances: each keeps its own warm start and detector state)."""
    def res(feedback, mode):
        return resilient_controller(sets, cfg, model, backend, lib_path, feedback, mode, horizons)
    return {"resilient_df": res("full", "oracle"), "resilient_df_detector": res("full", "detector"),
            "resilient_ff": res("fixed", "oracle"), "robust_fixed_q": MostRobust(res("full", "oracle")),
            "saturated": SaturatedGain(sets), "mpc": BaselineController(cfg, model)}


def _horizons(ctl) -> list[int]:
    return list(getattr(ctl, "horizons", None) or ctl.solver.horizons)


def _lattice(sets, grid: int) -> np.ndarray:
    axes = [np.linspace(lo, hi, int(grid)) for lo, hi in zip(sets.x_min, sets.x_max)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, sets.n)


def run_value(cfg, sets, out, *, runs: int = 100, t_final: float | None = None, seed: int = 0, lib_path=None,
              roa_grid: int = 21, roa_t_final: float | None = None, ic_scale: float = 1.0, adversaries=None,
              budget: float | None = None, controllers=CONTROLLERS, progress=True, command: str = "",
              backend: str = "c", horizons=None) -> dict:
    """The value table, the cost explanation and the regions of attraction -> summary.json, VALUE.md, value_roa.png.
    backend "c" (the generated library, both feedback kinds) or "python" (the reference; horizons e.g. [1])."""
    from resmpc.checks import run_args
    run_args(runs=runs, seed=seed, t_final=t_final)
    if int(roa_grid) < 2:
        raise ValueError(f"value: roa_grid must be >= 2, got {roa_grid!r}")
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown or not controllers:
        raise ValueError(f"value: unknown controllers {unknown or list(controllers)}; choose from {list(CONTROLLERS)}")
    from resmpc.offline.artifact import write_atomic
    from resmpc.offline.model import discretize
    from resmpc.runtime.sim.attack import n_periods_for
    from resmpc.runtime.sim.closed_loop import scenario_attack
    from resmpc.runtime.sim.plant import make_plant

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = discretize(cfg)
    W = default_budget(sets) if budget is None else float(budget)
    advs = [Adversary(a.name, a.omega_budget, a.timing, a.u_threshold, a.lookahead, False, a.start, a.deceive_sensor)
            for a in (default_adversaries(cfg, W) if adversaries is None else adversaries)]
    T = float(cfg.simulation.t_final if t_final is None else t_final)
    T_roa = float(T if roa_t_final is None else roa_t_final)
    K, K_roa = n_periods_for(T, cfg.model.tau), n_periods_for(T_roa, cfg.model.tau)
    ss_ic, ss_plant, ss_roa, *ss_runs = np.random.SeedSequence(int(seed)).spawn(3 + int(runs))
    if backend not in ("c", "python"):
        raise ValueError(f"value: backend must be 'c' or 'python', got {backend!r}")
    ctls = {k: v for k, v in _controllers(cfg, sets, model, lib_path, backend, horizons).items()
            if k in controllers or k == "resilient_df"}
    ref = ctls["resilient_df"]

    feasible = certified_and_feasible(sets, W, ref.solver)
    x0s = feasible_initial_states(cfg, sets, W, ref.solver, runs, np.random.default_rng(ss_ic), ic_scale)
    plant = make_plant(cfg, model, np.random.default_rng(ss_plant))
    names = [c for c in CONTROLLERS if c in ctls]
    term_names = [f"x{i + 1}" for i in range(cfg.n)] + ["u"]
    cells = list(SCENARIOS) + [a.name for a in advs]
    P = _lattice(sets, roa_grid)
    gain_ref = SaturatedGain(sets)
    bar = progress_bar((len(cells) * len(names) + 2) * int(runs) + len(names) * len(P), f"value {cfg.name}",
                       sys.stderr if progress else None, unit="run")
    per_run: dict = {c: {} for c in cells}
    for cell in cells:
        adv = next((a for a in advs if a.name == cell), None)
        for name in names:
            ctl, recs = ctls[name], []
            for x0, ss in zip(x0s, ss_runs):
                rng = np.random.default_rng(ss)
                if adv is None:
                    tr = simulate(cfg, model, plant, ctl, scenario_attack(cfg, cell, K, rng), x0, rng,
                                  oracle=ORACLE[name])
                else:
                    tr, _ = simulate_adversarial(cfg, model, plant, ctl, adv, x0, K, rng, oracle=ORACLE[name])
                recs.append(_run_record(cfg, tr, gain_ref))
                bar.update(1)
            per_run[cell][name] = recs
    # the first adversary without blocking (omega budget 0: worst-case model error, disturbance and sensor error
    # only), for the resilient controller and sat(K_q x): how much of their gap the blocked sub-steps make
    nb = None
    if "saturated" in names:
        a0 = advs[0]
        nb_adv = Adversary(a0.name + "_no_blocking", 0.0, a0.timing, a0.u_threshold, a0.lookahead, False, a0.start,
                           a0.deceive_sensor)
        nb = {nb_adv.name: {}}
        for name in ("resilient_df", "saturated"):
            recs = []
            for x0, ss in zip(x0s, ss_runs):
                tr, _ = simulate_adversarial(cfg, model, plant, ctls[name], nb_adv, x0, K, np.random.default_rng(ss),
                                             oracle=ORACLE[name])
                recs.append(_run_record(cfg, tr, gain_ref))
                bar.update(1)
            nb[nb_adv.name][name] = recs
    # region of attraction under the first adversary, on the lattice
    adv0 = advs[0]
    ss_pts = ss_roa.spawn(len(P))
    kept = {}
    for name in names:
        k = np.zeros(len(P), bool)
        for i, (x0, ss) in enumerate(zip(P, ss_pts)):
            tr, _ = simulate_adversarial(cfg, model, plant, ctls[name], adv0, x0, K_roa, np.random.default_rng(ss),
                                         oracle=ORACLE[name])
            k[i] = not np.any(excess(cfg, tr.x[1:]) > 1e-9)
            bar.update(1)
        kept[name] = k
    bar.close()
    box = float(np.prod(np.asarray(sets.x_max) - np.asarray(sets.x_min)))
    feas0 = np.array([feasible(x) for x in P])
    half = 0.5 * (np.asarray(sets.x_max) - np.asarray(sets.x_min))
    summary = {
        "config": cfg.name, "runs": int(runs), "t_final": T, "periods": K, "seed": int(seed), "omega_budget": W,
        "ic_scale": float(ic_scale), "controllers": names, "cells": cells, "scenarios": list(SCENARIOS),
        "adversaries": [{"name": a.name, "omega_budget": a.omega_budget, "timing": a.timing,
                         "u_threshold": a.u_threshold, "lookahead": a.lookahead, "capped_by_omega_q": False}
                        for a in advs],
        "backend": backend,
        "horizons": {"full": _horizons(ref), "fixed": _horizons(ctls["resilient_ff"]) if "resilient_ff" in ctls
                     else None},
        "term_names": term_names, "early_fraction": EARLY_FRACTION, "command": command,
        "table": {c: {n: cell_stats(per_run[c][n], term_names) for n in names} for c in cells},
        "explain_saturated": [explain_saturated(per_run, x0s, half, term_names, c) for c in cells
                              if "saturated" in names],
        "explain_no_blocking": (None if nb is None else
                                explain_saturated(nb, x0s, half, term_names, next(iter(nb)))),
        "roa": {"grid": int(roa_grid), "points": int(len(P)), "t_final": T_roa, "periods": K_roa,
                "adversary": adv0.name, "box_volume": box,
                "feasible_at_budget_fraction": float(feas0.mean()),
                "per_controller": {n: {"kept": int(kept[n].sum()), "fraction": float(kept[n].mean()),
                                       "volume": float(kept[n].mean()) * box} for n in names},
                "earns_place": (earns_place(P, kept, box) if "saturated" in names else None),
                "lattice_kept": {n: kept[n].astype(int).tolist() for n in names}},
        "initial_conditions": np.asarray(x0s).tolist(),
        "per_run_cost": {c: {n: [r["cost"] for r in per_run[c][n]] for n in names} for c in cells},
    }
    _figure(out / "value_roa.png", cfg, summary, P, kept, feas0)
    summary["wall_seconds"] = time.perf_counter() - t0
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=False) + "\n")
    write_atomic(out / "VALUE.md", render_value(json.loads((out / "summary.json").read_text())))
    return summary


def _figure(path: Path, cfg, s: dict, P: np.ndarray, kept: dict, feas0: np.ndarray) -> None:
    """Lattice outcome under the adversary: kept by both, by the resilient controller only, by sat only, by neither
    (n = 2: the plane; n > 2: the first two coordinate planes, every lattice state projected)."""
    import itertools

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = kept["resilient_df"]
    sat = kept.get("saturated", np.zeros_like(r))
    pairs = [(0, 1)] if cfg.n == 2 else list(itertools.combinations(range(cfg.n), 2))[:3]
    fig, axs = plt.subplots(1, len(pairs), figsize=(5.5 * len(pairs), 4.8), squeeze=False)
    groups = (("kept by both", r & sat, "tab:green", 10), ("resilient only (the MPC earns its place)", r & ~sat,
                                                            "tab:blue", 26),
              ("sat(K_q x) only", ~r & sat, "tab:orange", 26), ("neither", ~r & ~sat, "lightgray", 6))
    for ax, (i, j) in zip(axs[0], pairs):
        for lab, m, col, size in groups:
            ax.scatter(P[m, i], P[m, j], s=size, color=col, label=f"{lab} ({int(m.sum())})")
        ax.scatter(P[feas0, i], P[feas0, j], s=2, color="k", label="resilient feasible at the budget")
        ax.set_xlabel(f"x{i + 1}")
        ax.set_ylabel(f"x{j + 1}")
        ax.grid(alpha=0.3)
    axs[0][0].legend(fontsize=7, loc="upper right")
    ro = s["roa"]
    fig.suptitle(f"{s['config']}: initial states kept inside X against adversary '{ro['adversary']}'\n"
                 f"(omega <= {s['omega_budget']:.3g}, {ro['t_final']:g} s, {ro['grid']} per axis)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def attach_value(report_dir, value: dict) -> Path:
    """Put the value study (without its per-state lists) into report_dir/summary.json of `resmpc experiment` under
    "value" and re-render report_dir/REPORT.md from it, so the report's value table is rendered from its summary."""
    from resmpc.errors import ArtifactError
    from resmpc.offline.artifact import write_atomic
    from resmpc.runtime.studies.report_md import render_experiment
    p = Path(report_dir) / "summary.json"
    try:
        s = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise ArtifactError(f"{p}: not the summary.json of `resmpc experiment` ({e})") from None
    if "scenarios" not in s or "detection" not in s:
        raise ArtifactError(f"{p}: not the summary.json of `resmpc experiment` (no scenarios/detection)")
    trimmed = {k: v for k, v in value.items() if k not in ("initial_conditions", "per_run_cost")}
    trimmed["roa"] = {k: v for k, v in value["roa"].items() if k != "lattice_kept"}
    s["value"] = trimmed
    write_atomic(p, json.dumps(s, indent=1, sort_keys=True) + "\n")
    write_atomic(Path(report_dir) / "REPORT.md", render_experiment(s))
    return p
