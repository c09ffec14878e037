"""Worst-case study (issue 14, item 2): every controller against the adversary of runtime/sim/adversary.py.

    resmpc worstcase --config configs/acc.toml --sets build/acc/sets.json --out out/acc/worstcase
                     [--runs 100] [--t-final T] [--seed 0] [--backend c|python] [--lib L]
                     [--feedback full|fixed] [--omega-budget W] [--ic-scale S] [--quick]

Controllers (same initial states, same seeds, same adversaries):
- mpc: the nominal MPC baseline (runtime/sim/baseline_mpc.py), no grid point: budget omega_budget;
- resilient_oracle: the resilient controller told the adversary's per-period bound;
- resilient_detector: the resilient controller with the residual detector (omega_hat + margin);
  the adversary is capped by omega_q of the grid point it used (the guarantee's premise), and
  its row "resilient_detector_uncapped" plays the full omega_budget (outside the guarantee
  whenever omega_budget > omega_q used); the detector rows use the paper's selection (omega_hat + margin);
- resilient_hold (and resilient_hold_uncapped): the same with the hold selection (NOT IN THE PAPER, [detector]
  selection = "hold" with the config's hold_boost, hold_decay);
- robust_fixed_q: non-adaptive, always the most robust certified grid point of the ||y|| level;
- saturated: sat(K_q y) of that grid point, no optimisation.
Initial states: uniform in the state box scaled by ic_scale (default 1: the whole of X), kept when
the resilient controller is feasible at omega_budget (the start of the guarantee).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.progress import progress_bar

from resmpc.offline.uncertainty import blocked_count

from resmpc.runtime.sim.adversary import Adversary, excess, simulate_adversarial
from resmpc.runtime.studies.report_md import render_worstcase
from resmpc.runtime.sim.simulator import BaselineController, StepResult, initial_conditions

__all__ = ["MostRobust", "SaturatedGain", "default_budget", "default_adversaries", "run_worstcase",
           "resilient_controller",
           "CONTROLLERS"]

CONTROLLERS = ("mpc", "resilient_oracle", "resilient_detector", "resilient_detector_uncapped",
               "resilient_hold", "resilient_hold_uncapped", "robust_fixed_q", "saturated")


class MostRobust:
    """Non-adaptive robust controller: the resilient step at the most robust certified q of the ||y|| level."""

    def __init__(self, inner):
        self.inner = inner

    def reset(self) -> None:
        self.inner.reset()

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        return self.inner.step(y, y_sub, u_prev, 2.0)   # above every omega_q: select_point takes the largest


class SaturatedGain:
    """sat(K_q y) of the most robust certified grid point of the ||y|| level (no optimisation)."""

    def __init__(self, sets):
        from resmpc.runtime.control.resilient import select_point
        self.sets, self._select = sets, select_point

    def reset(self) -> None:
        pass

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        from resmpc.runtime.control.reference import fallback_input
        y = np.nan_to_num(np.asarray(y, float))
        q, _ = self._select(self.sets, 2.0, float(np.linalg.norm(y)))
        p = self.sets.points[q] if q is not None else max(self.sets.certified, key=lambda p: (p.i_y, p.omega))
        return StepResult(u=fallback_input(self.sets, p, y), status="ok", n_t=0, q=p.q)


def default_budget(sets) -> float:
    """The largest omega_q certified at every ||y|| level (so the oracle is always inside the guarantee)."""
    levels = sorted({p.i_y for p in sets.points})
    per = [max((p.omega for p in sets.certified if p.i_y == i), default=0.0) for i in levels]
    return float(min(per))


def default_adversaries(cfg, budget: float) -> list[Adversary]:
    """Greedy one-step, open-loop drift (lookahead 5) and 'block only when |u| is large'."""
    umax = float(np.max(np.maximum(np.abs(cfg.constraints.u_min), np.abs(cfg.constraints.u_max))))
    return [Adversary("greedy", budget),
            Adversary("drift5", budget, lookahead=5),
            Adversary("large_u", budget, timing="large_u", u_threshold=0.1 * umax)]


def resilient_controller(sets, cfg, model, backend, lib_path, feedback, mode, horizons, step_budget=None,
                         selection=None):
    """The resilient controller on the C library (its own horizons; step_budget: resmpc_control's work budget,
    detector mode; selection: the grid-point selection of detector mode) or the Python reference."""
    if backend == "c":
        from resmpc.runtime.control.cbinding import CController
        kw = {}
        if mode == "detector":                  # the hold's boost and decay: the config's
            from resmpc.runtime.control.detector import detector_params
            kw = {"selection": selection or "paper"}
            if selection == "hold":
                kw["detector"] = detector_params(cfg, model)
        return CController(sets, mode=mode, lib_path=lib_path, feedback=feedback,
                           step_budget=step_budget if mode == "detector" else None, **kw)
    from resmpc.runtime.control.resilient import ResilientController
    kw = {}
    if mode == "detector":
        from resmpc.runtime.control.detector import detector_params
        kw = {"detector": detector_params(cfg, model), "margin": float(cfg.detector.margin),
              "selection": selection or "paper"}
    return ResilientController(sets, mode=mode, horizons=horizons, feedback=feedback or "full", **kw)


def _run_stats(cfg, sets, tr, choices) -> dict:
    """Per-run figures: violations (instants and size), sub-step excursions, budget respected."""
    ex = excess(cfg, tr.x[1:])
    ex_sub = excess(cfg, tr.x_sub[1:])
    # the certificate of q covers up to blocked_count(omega_q, S) = ceil(omega_q S) blocked sub-steps
    S = len(tr.blocked) // len(tr.omega)
    nblk = np.asarray(tr.blocked, bool).reshape(-1, S).sum(axis=1)
    over = 0
    for k, q in enumerate(tr.q):
        if int(q) >= 0 and sets.points[int(q)].certified:
            over += int(nblk[k] > blocked_count(sets.points[int(q)].omega, S))
    att = [c for c in choices if c.omega_cap > 0]
    blk_u = float(np.sum(np.max(np.abs(tr.u_commanded), axis=1) * tr.omega))     # max_a |u_a| (any m)
    return {"cost": float(tr.cost), "violations": int(tr.violations),
            "state_violation_instants": int(np.sum(ex > 1e-9)), "max_excess": float(ex.max(initial=0.0)),
            "substep_excursions": int(np.sum(ex_sub > 1e-9)), "max_excess_substep": float(ex_sub.max(initial=0.0)),
            "fallback_steps": int(tr.fallback_steps), "non_ok_steps": int(tr.infeasible_steps),
            "periods": int(len(tr.omega)), "omega_mean": float(np.mean(tr.omega)),
            "periods_attacked": int(np.sum(tr.omega > 0)), "periods_omega_above_omega_q": int(over),
            "cap_mean": float(np.mean([c.omega_cap for c in att])) if att else 0.0,
            "blocked_abs_u_sum": blk_u}


def _aggregate(runs: list[dict]) -> dict:
    n = len(runs)
    inst = sum(r["periods"] for r in runs)
    v_runs = sum(1 for r in runs if r["state_violation_instants"] > 0)
    ex = [r["max_excess"] for r in runs if r["state_violation_instants"] > 0]
    return {"runs": n, "runs_with_violation": v_runs, "violation_run_rate": v_runs / n if n else 0.0,
            "violation_instants": sum(r["state_violation_instants"] for r in runs),
            "violation_instant_rate": sum(r["state_violation_instants"] for r in runs) / inst if inst else 0.0,
            "input_violations": sum(r["violations"] - r["state_violation_instants"] for r in runs),
            "max_excess": max(ex) if ex else 0.0, "median_max_excess": float(np.median(ex)) if ex else 0.0,
            "substep_excursions": sum(r["substep_excursions"] for r in runs),
            "mean_cost": float(np.mean([r["cost"] for r in runs])),
            "median_cost": float(np.median([r["cost"] for r in runs])),
            "fallback_steps": sum(r["fallback_steps"] for r in runs),
            "non_ok_steps": sum(r["non_ok_steps"] for r in runs),
            "omega_mean": float(np.mean([r["omega_mean"] for r in runs])),
            "periods_attacked": sum(r["periods_attacked"] for r in runs),
            "periods_omega_above_omega_q": sum(r["periods_omega_above_omega_q"] for r in runs),
            "periods": inst}


def certified_and_feasible(sets, budget: float, solver):
    """The predicate x0 -> its grid point (by the budget and ||x0||) is certified and `solver` solves its problem."""
    from resmpc.runtime.control.resilient import select_point

    def feasible(x0) -> bool:
        q, _ = select_point(sets, budget, float(np.linalg.norm(x0)))
        return q is not None and solver.feasible(q, x0)
    return feasible


def feasible_initial_states(cfg, sets, budget: float, solver, runs: int, rng, ic_scale: float):
    """`runs` initial states of the config's distribution that pass certified_and_feasible: the states every
    controller of a study starts from."""
    return initial_conditions(cfg, int(runs), rng, feasible=certified_and_feasible(sets, budget, solver),
                              scale=ic_scale, max_tries=2000 * int(runs) + 1000)


def run_worstcase(cfg, sets, out, *, runs: int = 100, t_final: float | None = None, seed: int = 0,
                  backend: str = "c", lib_path=None, feedback: str | None = None, budget: float | None = None,
                  ic_scale: float = 1.0, adversaries=None, horizons=None, progress=True, step_budget=None) -> dict:
    """All controllers x adversaries on the same seeds; writes summary.json, table.md, figures into out.
    budget: the adversary's omega bound; step_budget: the C controller's work budget per step (detector)."""
    from resmpc.checks import run_args
    run_args(runs=runs, seed=seed, t_final=t_final)

    from resmpc.offline.artifact import write_atomic
    from resmpc.offline.model import discretize

    from resmpc.runtime.sim.attack import n_periods_for
    from resmpc.runtime.sim.plant import make_plant

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = discretize(cfg)
    W = default_budget(sets) if budget is None else float(budget)
    advs = default_adversaries(cfg, W) if adversaries is None else list(adversaries)
    T = float(cfg.simulation.t_final if t_final is None else t_final)
    K = n_periods_for(T, cfg.model.tau)
    ss_ic, ss_plant, *ss_runs = np.random.SeedSequence(int(seed)).spawn(2 + int(runs))
    oracle = resilient_controller(sets, cfg, model, backend, lib_path, feedback, "oracle", horizons)

    x0s = feasible_initial_states(cfg, sets, W, oracle.solver, runs, np.random.default_rng(ss_ic), ic_scale)
    plant = make_plant(cfg, model, np.random.default_rng(ss_plant))
    ctls = {"mpc": (BaselineController(cfg, model), False, False),
            "resilient_oracle": (oracle, True, True),
            "resilient_detector": (resilient_controller(sets, cfg, model, backend, lib_path, feedback, "detector", horizons,
                                              step_budget),
                                   False, True),
            "robust_fixed_q": (MostRobust(resilient_controller(sets, cfg, model, backend, lib_path, feedback, "oracle",
                                                     horizons)), True, True),
            "saturated": (SaturatedGain(sets), False, True)}
    ctls["resilient_detector_uncapped"] = (ctls["resilient_detector"][0], False, False)
    ctls["resilient_hold"] = (resilient_controller(sets, cfg, model, backend, lib_path, feedback, "detector",
                                                   horizons, step_budget, selection="hold"), False, True)
    ctls["resilient_hold_uncapped"] = (ctls["resilient_hold"][0], False, False)
    omega_of_q = lambda q: sets.points[q].omega  # noqa: E731
    res: dict = {}
    example: dict = {}
    bar = progress_bar(len(advs) * len(ctls) * int(runs), f"worst case {cfg.name}", sys.stderr if progress else None, unit="run")
    for adv in advs:
        res[adv.name] = {}
        for name in CONTROLLERS:
            ctl, orc, cap = ctls[name]
            a = adv if cap else Adversary(adv.name, adv.omega_budget, adv.timing, adv.u_threshold, adv.lookahead,
                                          False, adv.start, adv.deceive_sensor)
            stats = []
            for i, (x0, ss) in enumerate(zip(x0s, ss_runs)):
                tr, ch = simulate_adversarial(cfg, model, plant, ctl, a, x0, K, np.random.default_rng(ss),
                                              oracle=orc, omega_of_q=omega_of_q)
                stats.append(_run_stats(cfg, sets, tr, ch))
                if i == 0:
                    example.setdefault(adv.name, {})[name] = tr
                bar.update(1)
            res[adv.name][name] = {"aggregate": _aggregate(stats), "runs": stats}
    bar.close()
    summary = {
        "config": cfg.name, "omega_budget": W, "runs": int(runs), "t_final": T, "periods": K, "seed": int(seed),
        "ic_scale": float(ic_scale), "backend": backend,
        "step_budget": (None if getattr(ctls["resilient_detector"][0], "step_budget", None) is None
                        else list(ctls["resilient_detector"][0].step_budget)),
        "horizons": list(getattr(oracle, "horizons", None) or oracle.solver.horizons),
        "feedback": getattr(oracle.solver, "feedback", feedback),
        "adversaries": [{"name": a.name, "omega_budget": a.omega_budget, "timing": a.timing,
                         "u_threshold": a.u_threshold, "lookahead": a.lookahead, "start": a.start,
                         "deceive_sensor": a.deceive_sensor} for a in advs],
        "initial_conditions": np.asarray(x0s).tolist(),
        "results": {a: {c: v["aggregate"] for c, v in d.items()} for a, d in res.items()},
        "per_run": {a: {c: v["runs"] for c, v in d.items()} for a, d in res.items()},
    }
    _figures(out, cfg, summary, example)
    summary["table_md"] = table_md(summary)
    summary["wall_seconds"] = time.perf_counter() - t0
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=False) + "\n")
    write_atomic(out / "table.md", summary["table_md"])
    # WORSTCASE.md from the summary alone (runtime/studies/report_md.py)
    write_atomic(out / "WORSTCASE.md", render_worstcase(json.loads((out / "summary.json").read_text())))
    return summary


def table_md(s: dict) -> str:
    """Markdown table of the aggregate figures (every number from the summary)."""
    lines = [f"# Worst case inside the certified budget ({s['config']})", "",
             f"{s['runs']} seeded runs (seed {s['seed']}), {s['t_final']:g} s ({s['periods']} periods), "
             f"omega budget {s['omega_budget']:.3g}, initial states in X scaled by {s['ic_scale']:g} and feasible "
             f"for the resilient controller at the budget; backend {s['backend']}, horizons {s['horizons']}.", "",
             "| adversary | controller | runs with X violated | violated instants | max excess | sub-step "
             "excursions | mean cost | fallback steps | mean omega | periods omega > omega_q |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for a, d in s["results"].items():
        for c, r in d.items():
            lines.append(f"| {a} | {c} | {r['runs_with_violation']}/{r['runs']} | {r['violation_instants']}/"
                         f"{r['periods']} | {r['max_excess']:.3g} | {r['substep_excursions']} | {r['mean_cost']:.5g} | "
                         f"{r['fallback_steps']} | {r['omega_mean']:.3f} | {r['periods_omega_above_omega_q']} |")
    return "\n".join(lines) + "\n"


def _figures(out: Path, cfg, s: dict, example: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    advs = list(s["results"])
    ctls = list(next(iter(s["results"].values())))
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    w = 0.8 / len(ctls)
    for j, c in enumerate(ctls):
        ax[0].bar(np.arange(len(advs)) + j * w, [100 * s["results"][a][c]["violation_run_rate"] for a in advs], w,
                  label=c)
        ax[1].bar(np.arange(len(advs)) + j * w, [s["results"][a][c]["mean_cost"] for a in advs], w, label=c)
    for a_, t in zip(ax, ("runs with X violated [%]", "mean closed-loop cost")):
        a_.set_xticks(np.arange(len(advs)) + 0.4 - w / 2, advs)
        a_.set_title(t)
    ax[1].set_yscale("log")
    ax[0].legend(fontsize=7)
    fig.suptitle(f"{cfg.name}: worst case inside the budget omega <= {s['omega_budget']:.3g} ({s['runs']} runs)")
    fig.tight_layout()
    fig.savefig(out / "worstcase.png", dpi=110)
    plt.close(fig)
    a0 = advs[0]
    tr_ex = example[a0]
    n = cfg.n
    fig, ax = plt.subplots(n + 1, 1, figsize=(9, 2.0 * (n + 1)), sharex=True)
    lo, hi = np.asarray(cfg.constraints.x_min), np.asarray(cfg.constraints.x_max)
    for c in ("mpc", "resilient_oracle", "resilient_detector", "saturated"):
        tr = tr_ex[c]
        tsub = np.arange(len(tr.x_sub)) * (tr.t[1] - tr.t[0]) / (len(tr.x_sub) // len(tr.omega) or 1)
        for i in range(n):
            ax[i].plot(tsub, tr.x_sub[:, i], lw=1, label=c)
        for a in range(tr.u_commanded.shape[1]):
            ax[n].step(tr.t[:-1], tr.u_commanded[:, a], where="post", lw=1,
                       label=c if tr.u_commanded.shape[1] == 1 else f"{c} u{a + 1}")
    for i in range(n):
        for b in (lo[i], hi[i]):
            ax[i].axhline(b, color="k", ls=":", lw=0.8)
        ax[i].set_ylabel(f"x{i + 1}")
    ax[n].set_ylabel("u (commanded)")
    ax[n].set_xlabel("t [s]")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"run 0 against adversary '{a0}' (dotted: X)")
    fig.tight_layout()
    fig.savefig(out / "worstcase_run0.png", dpi=110)
    plt.close(fig)
