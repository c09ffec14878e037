"""The paper's 38 %: baseline variants x protocols, each labelled (issue 14, item 1).

    resmpc paperclaim --config configs/acc.toml --sets build/acc/sets.json --out out/acc/paper_claim
                      [--runs 10] [--t-final 20] [--seed 0] [--lib build/c/libresmpc.so]

For every protocol the resilient controller (generated C library, detector mode: the method;
oracle mode: a reference) runs once, and every baseline variant runs on the same initial states,
attacks and noise. Improvement = (MPC variant - resilient) / MPC variant. Variants (none of them
is the default baseline except "default"; none was tuned toward the paper's number):
- default: nominal exact-ZOH model, LQR terminal cost, N of the config, Ipopt's last iterate
  clipped to U when it fails;
- no_terminal_cost: the same without the terminal cost;
- horizon_N2: N = 2;
- euler_model: the paper's Euler model A = I + A_c tau, B = B_c tau (the plant stays exact);
- zero_on_failure: u = 0 when Ipopt does not succeed (e.g. hard state constraints infeasible);
- paper_like: Euler model, no terminal cost, zero on failure together.
Protocols: "default" (the config's attack start, initial states in X scaled by 0.5) and
"attack_t0_whole_X" (attack from t = 0, initial states over the whole of X); both keep the
initial states at which the resilient controller is feasible at t = 0 (omega = 0).
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.progress import progress_bar

from resmpc.offline.model import discretize

from resmpc.runtime.sim.simulator import BaselineController, StepResult, initial_conditions, simulate

__all__ = ["VARIANTS", "PROTOCOLS", "run_paper_claim"]

VARIANTS = {
    "default": {},
    "no_terminal_cost": {"terminal": "none"},
    "horizon_N2": {"N": 2},
    "euler_model": {"euler": True},
    "zero_on_failure": {"on_fail": "zero"},
    "paper_like": {"euler": True, "terminal": "none", "on_fail": "zero"},
}
PROTOCOLS = {"default": {"ic_scale": 0.5, "attack_start": None},
             "attack_t0_whole_X": {"ic_scale": 1.0, "attack_start": 0.0}}


class _ZeroOnFailure:
    """Baseline adapter that applies u = 0 when Ipopt does not succeed (a labelled variant)."""

    def __init__(self, inner: BaselineController):
        self.inner = inner

    def reset(self):
        self.inner.reset()

    def step(self, y, y_sub, u_prev, omega_next) -> StepResult:
        r = self.inner.step(y, y_sub, u_prev, omega_next)
        return r if r.status == "ok" else StepResult(u=np.zeros_like(r.u), status=r.status, n_t=r.n_t, q=-1)


def _baseline(cfg, spec: dict):
    from resmpc.runtime.sim.baseline_mpc import BaselineMPC
    c = cfg
    if "N" in spec:
        c = dataclasses.replace(c, cost=dataclasses.replace(c.cost, N=int(spec["N"])))
    if spec.get("euler"):
        c = dataclasses.replace(c, model=dataclasses.replace(c.model, discretization="euler"))
    ctl = BaselineController(BaselineMPC(c, discretize(c), terminal=spec.get("terminal", "lqr")))
    return _ZeroOnFailure(ctl) if spec.get("on_fail") == "zero" else ctl


def run_paper_claim(cfg, sets, out, *, runs: int = 10, t_final: float | None = None, seed: int = 0,
                    lib_path=None, variants=None, protocols=None, progress=True) -> dict:
    """Every (variant, protocol) against the resilient controller on the same seeds -> summary.json, table.md."""
    from resmpc.checks import run_args
    run_args(runs=runs, seed=seed, t_final=t_final)

    from resmpc.offline.artifact import write_atomic

    from resmpc.runtime.sim.attack import n_periods_for
    from resmpc.runtime.control.cbinding import CController
    from resmpc.runtime.sim.plant import make_plant
    from resmpc.runtime.sim.closed_loop import feasible_at_start, scenario_attack

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = discretize(cfg)
    vs = dict(VARIANTS if variants is None else {k: VARIANTS[k] for k in variants})
    ps = dict(PROTOCOLS if protocols is None else {k: PROTOCOLS[k] for k in protocols})
    T = float(cfg.simulation.t_final if t_final is None else t_final)
    K = n_periods_for(T, cfg.model.tau)
    det = CController(sets, mode="detector", lib_path=lib_path)
    orc = CController(sets, mode="oracle", lib_path=lib_path)
    base = {name: _baseline(cfg, spec) for name, spec in vs.items()}
    bar = progress_bar(len(ps) * (len(vs) + 2) * int(runs), f"paper claim {cfg.name}", sys.stderr if progress else None, unit="run")
    res: dict = {}
    for pname, prot in ps.items():
        c = cfg
        if prot["attack_start"] is not None:
            c = dataclasses.replace(c, simulation=dataclasses.replace(c.simulation, attack_start=prot["attack_start"]))
        ss_ic, ss_plant, *ss_runs = np.random.SeedSequence(int(seed)).spawn(2 + int(runs))
        x0s = initial_conditions(c, int(runs), np.random.default_rng(ss_ic), feasible=feasible_at_start(orc),
                                 scale=prot["ic_scale"], max_tries=2000 * int(runs) + 1000)
        plant = make_plant(c, model, np.random.default_rng(ss_plant))
        rows = {}
        for name, ctl, oracle in ([("resilient_detector", det, False), ("resilient_oracle", orc, True)]
                                  + [(f"mpc_{v}", b, False) for v, b in base.items()]):
            costs, viol, fails, xend = [], 0, 0, []
            for x0, ss in zip(x0s, ss_runs):
                rng = np.random.default_rng(ss)
                att = scenario_attack(c, "nominal", K, rng)
                tr = simulate(c, model, plant, ctl, att, x0, rng, oracle=oracle)
                costs.append(tr.cost)
                viol += tr.violations
                fails += tr.infeasible_steps if name.startswith("mpc") else tr.fallback_steps
                xend.append(float(np.linalg.norm(tr.x[-1])))
                bar.update(1)
            rows[name] = {"mean_cost": float(np.mean(costs)), "violations": int(viol), "failed_steps": int(fails),
                          "final_state_norm_mean": float(np.mean(xend)), "costs": [float(x) for x in costs]}
        rc = rows["resilient_detector"]["mean_cost"]
        for v in vs:
            m = rows[f"mpc_{v}"]["mean_cost"]
            rows[f"mpc_{v}"]["improvement_pct"] = 100.0 * (m - rc) / m if m else 0.0
            rows[f"mpc_{v}"]["improvement_pct_oracle"] = (100.0 * (m - rows["resilient_oracle"]["mean_cost"]) / m
                                                         if m else 0.0)
        res[pname] = {"rows": rows, "ic_scale": prot["ic_scale"],
                      "attack_start": float(c.simulation.attack_start), "initial_conditions": x0s.tolist()}
    bar.close()
    from resmpc.runtime.studies.experiment import PAPER
    cells = [(p, v, res[p]["rows"][f"mpc_{v}"]) for p in res for v in vs]
    closest = min(cells, key=lambda t: abs(t[2]["improvement_pct"] - PAPER["improvement_pct"]))
    match = [(p, v) for p, v, r in cells if abs(r["improvement_pct"] - PAPER["improvement_pct"]) <= 5.0
             and 0.5 <= r["mean_cost"] / PAPER["mpc_mean_cost"] <= 2.0]
    summary = {"config": cfg.name, "runs": int(runs), "t_final": T, "seed": int(seed), "paper": PAPER,
               "variants": vs, "protocols": {p: {"ic_scale": res[p]["ic_scale"], "attack_start": res[p]["attack_start"]}
                                             for p in res},
               "results": res, "closest": {"protocol": closest[0], "variant": closest[1],
                                           "improvement_pct": closest[2]["improvement_pct"],
                                           "mpc_mean_cost": closest[2]["mean_cost"]},
               "matches": [{"protocol": p, "variant": v} for p, v in match],
               "match_rule": "improvement within 5 points of 38 % and MPC mean cost within a factor 2 of 9.2163e5"}
    summary["table_md"] = table_md(summary)
    summary["wall_seconds"] = time.perf_counter() - t0
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True, allow_nan=False) + "\n")
    write_atomic(out / "table.md", summary["table_md"])
    return summary


def table_md(s: dict) -> str:
    """Variants x protocols: MPC cost, improvement of the resilient controller (detector; oracle), failures."""
    lines = [f"# The paper's 38 % ({s['config']}): baseline variants x protocols", "",
             f"{s['runs']} seeded runs (seed {s['seed']}) of {s['t_final']:g} s per cell; paper: MPC "
             f"{s['paper']['mpc_mean_cost']:.5g}, resilient {s['paper']['resilient_mean_cost']:.4g}, "
             f"{s['paper']['improvement_pct']:.0f} %.", "",
             "| protocol | baseline variant | MPC mean cost | resilient (detector) | improvement | improvement "
             "(oracle) | MPC failed steps | MPC violations | MPC mean ‖x_K‖ |", "|---|---|---|---|---|---|---|---|---|"]
    for p, d in s["results"].items():
        rows = d["rows"]
        for v in s["variants"]:
            r = rows[f"mpc_{v}"]
            lines.append(f"| {p} (start {d['attack_start']:g} s, x0 scale {d['ic_scale']:g}) | {v} | "
                         f"{r['mean_cost']:.5g} | {rows['resilient_detector']['mean_cost']:.5g} | "
                         f"{r['improvement_pct']:+.1f} % | {r['improvement_pct_oracle']:+.1f} % | {r['failed_steps']} | "
                         f"{r['violations']} | {r['final_state_norm_mean']:.3g} |")
    c = s["closest"]
    lines += ["", f"Closest to the paper's 38 %: protocol {c['protocol']}, variant {c['variant']}: "
              f"{c['improvement_pct']:+.1f} % (MPC {c['mpc_mean_cost']:.4g}). "
              + (f"Cells matching ({s['match_rule']}): " + ", ".join(f"{m['protocol']}/{m['variant']}"
                                                                      for m in s["matches"])
                 if s["matches"] else f"No cell matches ({s['match_rule']})."), ""]
    return "\n".join(lines)
