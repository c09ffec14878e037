"""Closed loop of the resilient controller (runtime/control/resilient.py) through runtime/sim/simulator.py.

Budget choice: ACC, nominal scenario (periodic DoS from t = 2 s, omega in [0, 0.4]),
oracle omega, 20 seeded runs with t_final = 6 s (30 control steps each, all horizons
N_t = 1..5). Measured Clarabel cost of one step (all N_t): about 0.03-0.05 s mean, so
the run is ~25-40 s on this 2-core machine. Asserted: no state or input violation,
no solver error; recursive-feasibility losses (fallback steps) are counted and printed.
"""
import json

import numpy as np
import pytest

from resmpc.offline.artifact import load_sets
from resmpc.offline.config import load_config
from resmpc.runtime.sim.closed_loop import run_simulation
from resmpc.runtime.sim.simulator import load_trace_npz

RUNS, T_FINAL = 20, 6.0


def test_closed_loop_nominal_acc(acc_sets_path, configs_dir, tmp_path):
    cfg = load_config(configs_dir / "acc.toml")
    sets = load_sets(acc_sets_path)
    s = run_simulation(cfg, sets, controller="resilient", scenario="nominal", runs=RUNS, seed=123,
                       out=tmp_path, t_final=T_FINAL, progress=None)
    steps = RUNS * s["n_periods"]
    print(f"\nclosed loop ACC nominal: {RUNS} runs x {s['n_periods']} steps; violations {s['violations']}, "
          f"fallback (recursive-feasibility losses) {s['fallback_steps']}, "
          f"non-ok {s['infeasible_steps']}, N_t histogram {s['n_t_histogram']}, "
          f"step time mean {s['step_seconds']['mean'] * 1e3:.1f} ms, max {s['step_seconds']['max'] * 1e3:.1f} ms")
    assert len(s["runs"]) == RUNS
    assert s["violations"] == 0
    assert s["status_counts"].get("solver_error", 0) == 0
    assert sum(s["n_t_histogram"]) == steps
    assert s["n_t_histogram"][0] == s["fallback_steps"]
    # trace files: one per run, loadable, consistent with the summary
    tr = load_trace_npz(tmp_path / "run_000.npz")
    assert tr.x.shape == (s["n_periods"] + 1, sets.n) and tr.violations == s["runs"][0]["violations"]
    assert np.all(tr.q >= 0) and set(tr.status.tolist()) <= {"ok", "fallback"}
    assert json.loads((tmp_path / "summary.json").read_text())["mean_cost"] == pytest.approx(s["mean_cost"])


def test_simulate_cli_same_initial_conditions(di_sets_path, configs_dir, tmp_path):
    """`resmpc simulate` for both controllers (double integrator, short): same x0 list per seed."""
    from resmpc.runtime.cli import main
    out = {}
    for c in ("resilient", "mpc"):
        rc = main(["simulate", "--config", str(configs_dir / "double_integrator.toml"), "--controller", c,
                   "--scenario", "stress", "--runs", "3", "--seed", "7", "--t-final", "1.5",
                   "--out", str(tmp_path / c), "--sets", str(di_sets_path), "--quiet"])
        assert rc == 0
        out[c] = json.loads((tmp_path / c / "summary.json").read_text())
        assert len(list((tmp_path / c).glob("run_*.npz"))) == 3
    x_r = [r["x0"] for r in out["resilient"]["runs"]]
    x_m = [r["x0"] for r in out["mpc"]["runs"]]
    assert x_r == x_m
    assert out["resilient"]["n_t_histogram"] is not None and out["mpc"]["n_t_histogram"] is None
    assert out["resilient"]["violations"] == 0
