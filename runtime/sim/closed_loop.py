"""The closed-loop runner: seeded runs of the resilient controller or the MPC baseline (`resmpc simulate`).

    resmpc simulate --config configs/acc.toml --controller resilient|mpc \
        --scenario nominal|stress --runs K --seed S --out DIR [--sets build/acc/sets.json] [--t-final T]
        [--backend python|c] [--lib build/c/libresmpc.so] [--horizons 1,2,...] [--mode oracle|detector]

Protocol (docs/FORMULATION.md §6):
- Seeds: SeedSequence(S) is split into (initial conditions, plant, one per run). The
  plant realisation (Delta directions), the attack schedule and the noise of run i
  depend only on S and i, never on the controller, so `--controller mpc` and
  `--controller resilient` with the same seed see the same x0 list, attacks and noise.
- Initial conditions: simulator.initial_conditions (uniform in the scaled state box,
  scale 0.5), kept when the resilient controller is feasible at t = 0: some N_t
  feasible for the grid point of omega = 0 and the ||y|| level of x0. Both controllers
  use this list (the sets are needed for the MPC run too, for the same reason).
- Resilient controller in oracle mode (omega of the coming period known); run_simulation(mode=
  'detector') uses the residual detector's omega_hat + margin instead (resmpc experiment).
- --backend c: the per-step optimisation runs in the generated C library
  (runtime/control/cbinding.py CController, same q selection); default python (reference).
  Horizons default to those the C library has (1..N, or [1] when it was built
  without the disturbance-feedback solvers); the initial-condition filter uses the
  Python reference on the same horizons, so both backends see the same x0 list.
- Sets: --sets, else computed by the offline grid into DIR/sets.
Writes DIR/summary.json (simulator.summarize_runs plus n_t_histogram, status counts,
timing, protocol) and DIR/run_XXX.npz (simulator.save_trace_npz: every Trace field,
among them t, x, y, u_commanded, u_applied_mean / u_applied_sub, omega, q, n_t).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from resmpc.offline.artifact import write_atomic
from resmpc.offline.model import discretize

from resmpc.runtime.sim.diagnostics import detector_blind_warning, initial_draw_warning
from resmpc.runtime.sim.attack import n_periods_for, nominal_attack, stress_attack
from resmpc.runtime.sim.plant import make_plant
from resmpc.runtime.sim.simulator import BaselineController, initial_conditions, save_trace_npz, simulate, summarize_runs

__all__ = ["run_simulation", "IC_SCALE"]

IC_SCALE = 0.5


class _Timed:
    """Wraps a controller and records the wall time of every step()."""

    def __init__(self, inner):
        self.inner, self.times = inner, []

    def reset(self):
        self.inner.reset()

    def step(self, *a):
        t0 = time.perf_counter()
        r = self.inner.step(*a)
        self.times.append(time.perf_counter() - t0)
        return r


def scenario_attack(cfg, scenario: str, n_periods: int, rng):
    """The attack schedule of a scenario ("nominal" | "stress", docs/FORMULATION.md §6) for n_periods periods."""
    s, m = cfg.simulation, cfg.model
    if scenario == "nominal":
        return nominal_attack(n_periods, m.substeps, m.tau, s.attack_start, s.omega_min, s.omega_max, rng)
    return stress_attack(n_periods, m.substeps, m.tau, s.attack_start, s.stress_period, s.stress_min,
                         s.stress_max, rng)


def feasible_at_start(controller):
    """Callback for initial_conditions: some N_t feasible for the q of omega = 0 at x0."""
    from resmpc.runtime.control.resilient import select_point

    def ok(x0):
        q, _ = select_point(controller.sets, 0.0, float(np.linalg.norm(x0)))
        return q is not None and controller.solver.feasible(q, x0)
    return ok


def _check_arguments(sets, *, controller, scenario, runs, seed, out, t_final, backend, mode, bound, step_budget):
    """UsageError / ArtifactError / ValueError for arguments run_simulation cannot run with."""
    from resmpc.checks import out_dir, run_args
    from resmpc.errors import ArtifactError
    from resmpc.runtime.control.resilient import MODES
    run_args(runs=runs, seed=seed, t_final=t_final)
    out_dir(out)
    if not sets.certified:
        raise ArtifactError(f"{getattr(sets, 'source', 'the sets')}: no grid point is certified: nothing to simulate "
                            "(see the offline report.txt; change the config and re-run `resmpc offline`)")
    for name, value, allowed in (("mode", mode, MODES), ("controller", controller, ("resilient", "mpc")),
                                 ("scenario", scenario, ("nominal", "stress")), ("backend", backend, ("python", "c"))):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")
    if backend == "c" and bound != "paper":
        raise ValueError("the generated C library implements bound='paper' only; use --backend python")
    if step_budget is not None and (backend != "c" or mode != "detector" or controller != "resilient"):
        raise ValueError("a step budget applies to the C controller (resmpc_control): --backend c --mode detector")


def _warnings(cfg, detector, traces, draws) -> list[str]:
    """The diagnostics lines of a set of runs (detector: the resilient controller's, None otherwise)."""
    warns = [initial_draw_warning(*draws)]
    if detector is not None:
        from resmpc.runtime.control.detector import visibility_level
        level = float(cfg.detector.visibility_level if cfg.detector.visibility_level is not None
                      else visibility_level(detector))
        warns.append(detector_blind_warning(traces, level))
    return [w for w in warns if w]


def run_simulation(cfg, sets, *, controller: str, scenario: str, runs: int, seed: int, out: Path,
                   t_final: float | None = None, feedback: str | None = "full", horizons=None,
                   progress=sys.stderr, backend: str = "python", lib_path=None, mode: str = "oracle",
                   margin: float | None = None, on_run=None, bound: str = "paper", ic_horizons=None,
                   step_budget=None, selection: str | None = None) -> dict:
    """Run `runs` closed loops and write summary.json + run_XXX.npz into out; return the summary.

    mode: "oracle" (default, omega of the coming period known) or "detector" (the resilient
    controller picks q from the residual detector's omega_hat + margin; margin defaults to
    the config's [detector] margin). step_budget: (rounds, work) of each resmpc_control step (backend c,
    mode detector; docs/C_API.md resmpc_budget). selection: the grid-point selection of mode detector, "paper" or
    "hold" (NOT IN THE PAPER; None: the config's [detector] selection). on_run(i, x0, trace, controller, step_seconds), if given,
    is called after every run (controller: the resilient controller or the baseline adapter,
    step_seconds: that run's wall time per controller step).
    """
    from resmpc.runtime.control.resilient import ResilientController
    _check_arguments(sets, controller=controller, scenario=scenario, runs=runs, seed=seed, out=out, t_final=t_final,
                     backend=backend, mode=mode, bound=bound, step_budget=step_budget)
    if selection is not None and (mode != "detector" or controller != "resilient"):
        raise ValueError(f"a grid-point selection ({selection!r}) applies to the resilient controller in mode "
                         "'detector' (--mode detector)")
    model = discretize(cfg)
    det_kw = {}
    if mode == "detector":
        from resmpc.runtime.control.detector import detector_params
        det_kw = {"mode": "detector", "detector": detector_params(cfg, model),
                  "margin": float(cfg.detector.margin if margin is None else margin),
                  "selection": selection or cfg.detector.selection}
    cctl = None
    if backend == "c" and controller == "resilient":
        from resmpc.runtime.control.cbinding import CController
        cctl = CController(sets, horizons=horizons, lib_path=lib_path, feedback=feedback, step_budget=step_budget,
                           **det_kw)
        horizons = cctl.horizons
        feedback = cctl.solver.feedback       # None asked: the library's own default kind
    feedback = feedback or "full"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    T = float(cfg.simulation.t_final if t_final is None else t_final)
    K = n_periods_for(T, cfg.model.tau)
    ss_ic, ss_plant, *ss_runs = np.random.SeedSequence(int(seed)).spawn(2 + int(runs))
    res = ResilientController(sets, feedback=feedback, horizons=horizons, bound=bound)
    # ic_horizons: filter the initial conditions on another horizon set (e.g. [1], to compare a
    # library without the DF horizons with one that has them on the same x0 list)
    ic_res = res if ic_horizons is None else ResilientController(sets, feedback=feedback, horizons=ic_horizons,
                                                                 bound=bound)
    ok_at_start, draws = feasible_at_start(ic_res), [0, 0]

    def counted(x0):                      # how many candidates were drawn and kept (initial_draw_warning)
        good = ok_at_start(x0)
        draws[0] += 1
        draws[1] += bool(good)
        return good
    x0s = initial_conditions(cfg, int(runs), np.random.default_rng(ss_ic), feasible=counted, scale=IC_SCALE)
    plant = make_plant(cfg, model, np.random.default_rng(ss_plant))
    if det_kw and cctl is None:
        # reuse the IC filter's solver: its problems are already built
        res = ResilientController(sets, solver=res.solver, **det_kw)
    ctl = _Timed((cctl or res) if controller == "resilient" else BaselineController(cfg, model))
    traces = []
    hist = np.zeros(int(sets.N) + 1, dtype=int)
    status_counts: dict[str, int] = {}
    omega_above = budget_steps = 0
    t0 = time.perf_counter()
    for i, (x0, ss) in enumerate(zip(x0s, ss_runs)):
        rng = np.random.default_rng(ss)
        attack = scenario_attack(cfg, scenario, K, rng)
        n_before = len(ctl.times)
        tr = simulate(cfg, model, plant, ctl, attack, x0, rng, oracle=(mode == "oracle"))
        save_trace_npz(tr, out / f"run_{i:03d}.npz")
        traces.append((x0, tr))
        if controller == "resilient":
            for nt in tr.n_t:
                hist[int(nt)] += 1
            omega_above += sum(1 for inf in (cctl or res).infos if inf.get("omega_flag") == "omega_above_certified")
            budget_steps += sum(1 for inf in (cctl or res).infos if "step_budget" in inf.get("c_flags", ()))
        for st in tr.status:
            status_counts[str(st)] = status_counts.get(str(st), 0) + 1
        if on_run is not None:
            on_run(i, x0, tr, ctl.inner, list(ctl.times[n_before:]))
        if progress is not None:
            progress.write(f"  run {i + 1}/{runs}: cost {tr.cost:.6g}, violations {tr.violations}, "
                           f"non-ok steps {tr.infeasible_steps}, fallback {tr.fallback_steps}\n")
            progress.flush()
    summary = summarize_runs(traces)
    times = np.array(ctl.times)
    summary.update({
        "controller": controller, "scenario": scenario, "seed": int(seed), "t_final": T,
        "n_periods": K, "config": cfg.name, "oracle_omega": mode == "oracle",
        "mode": mode if controller == "resilient" else None,
        "margin": det_kw.get("margin") if controller == "resilient" else None,
        "feedback": feedback if controller == "resilient" else None,
        "bound": bound if controller == "resilient" else None,
        "backend": backend if controller == "resilient" else None,
        "horizons": res.solver.horizons if controller == "resilient" else None,
        # n_t_histogram[k] = steps that applied N_t = k (index 0: fallback / not applicable)
        "n_t_histogram": hist.tolist() if controller == "resilient" else None,
        "status_counts": status_counts,
        "omega_above_certified_steps": omega_above if controller == "resilient" else None,
        # resmpc_control's work budget (None: the library's compiled default) and the steps it stopped a horizon in
        "step_budget": list(cctl.step_budget) if cctl is not None and cctl.step_budget is not None else None,
        "step_budget_limited_steps": budget_steps if cctl is not None else None,
        "step_seconds": {"mean": float(times.mean()), "median": float(np.median(times)),
                         "p95": float(np.percentile(times, 95)), "max": float(times.max())},
        "wall_seconds": time.perf_counter() - t0,
        "initial_condition_scale": IC_SCALE,
        "initial_draws": {"drawn": draws[0], "kept": draws[1]},
    })
    summary["warnings"] = _warnings(cfg, det_kw.get("detector") if controller == "resilient" else None,
                                    [tr for _, tr in traces], draws)
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return summary
