"""Closed loop (runtime/sim/simulator.py): runs, timing convention, violation counting, npz, summary."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.offline.model import discretize
from resmpc.runtime.sim.attack import AttackSchedule, n_periods_for, no_attack, nominal_attack
from resmpc.offline.gains import lqr
from resmpc.runtime.sim.baseline_mpc import BaselineMPC
from resmpc.runtime.sim.plant import make_plant
from resmpc.runtime.sim.simulator import (BaselineController, StepResult, initial_conditions,
                                      load_trace_npz, save_trace_npz, simulate, summarize_runs)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


class SatLQR:
    """u = sat(K y): a simple test controller; records what it was given."""

    def __init__(self, cfg, model):
        self.K = lqr(model.A, model.B, cfg.cost.Q, cfg.cost.R)[0]
        self.lo, self.hi = cfg.constraints.u_min, cfg.constraints.u_max
        self.calls = []

    def reset(self):
        self.calls = []

    def step(self, y, y_sub, u_prev, omega_next):
        self.calls.append((np.array(y), None if y_sub is None else np.array(y_sub),
                           np.array(u_prev), omega_next))
        return StepResult(u=np.clip(self.K @ y, self.lo, self.hi), status="ok")


class Scripted:
    """Returns pre-set inputs and statuses."""

    def __init__(self, us, statuses):
        self.us, self.statuses, self.k = us, statuses, 0

    def reset(self):
        self.k = 0

    def step(self, y, y_sub, u_prev, omega_next):
        k, self.k = self.k, self.k + 1
        return StepResult(u=np.atleast_1d(self.us[k]), status=self.statuses[k], n_t=1, q=k, cost=1.0,
                          omega_hat=0.5)


@pytest.fixture(scope="module", params=["acc", "double_integrator"])
def setup(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    model = discretize(cfg)
    return cfg, model, make_plant(cfg, model, np.random.default_rng(0))


def test_saturated_lqr_closed_loop(setup):
    cfg, model, plant = setup
    S, sim = plant.substeps, cfg.simulation
    K = n_periods_for(sim.t_final, cfg.model.tau)
    att = nominal_attack(K, S, cfg.model.tau, sim.attack_start, sim.omega_min, sim.omega_max,
                         np.random.default_rng(1))
    ctrl = SatLQR(cfg, model)
    x0 = 0.3 * cfg.constraints.x_min
    tr = simulate(cfg, model, plant, ctrl, att, x0, np.random.default_rng(2))
    n, m = cfg.n, cfg.m
    assert tr.x.shape == (K + 1, n) and tr.y.shape == (K, n) and tr.u_commanded.shape == (K, m)
    assert tr.x_sub.shape == (K * S + 1, n) and tr.y_sub.shape == (K * S, n)
    assert tr.u_applied_sub.shape == (K * S, m) and tr.blocked.shape == (K * S,)
    np.testing.assert_allclose(tr.t, np.arange(K + 1) * cfg.model.tau)
    np.testing.assert_array_equal(tr.x, tr.x_sub[::S])
    np.testing.assert_array_equal(tr.omega, att.omega)
    # timing: y_k is the last sub-step sample of period k-1; controller got it, previous u, omega
    np.testing.assert_array_equal(tr.y[1:], tr.y_sub[S - 1::S][:-1])
    assert ctrl.calls[0][1] is None and np.all(ctrl.calls[0][2] == 0)
    for k in (1, K // 2, K - 1):
        np.testing.assert_array_equal(ctrl.calls[k][1], tr.y_sub[(k - 1) * S:k * S])
        np.testing.assert_array_equal(ctrl.calls[k][2], tr.u_commanded[k - 1])
        assert ctrl.calls[k][3] == att.omega[k]
    # applied input = commanded except blocked; mean matches omega
    np.testing.assert_array_equal(tr.u_applied_sub[tr.blocked], 0.0)
    np.testing.assert_allclose(tr.u_applied_mean, tr.u_commanded * (1 - tr.omega)[:, None])
    # cost with the measured output and commanded input
    Q, R = cfg.cost.Q, cfg.cost.R
    c = sum(tr.y[k] @ Q @ tr.y[k] + tr.u_commanded[k] @ R @ tr.u_commanded[k] for k in range(K))
    assert tr.cost == pytest.approx(c, rel=1e-12)
    assert np.linalg.norm(tr.x[-1]) < 0.2 * np.linalg.norm(x0)     # it regulates
    assert tr.violations == 0 and tr.infeasible_steps == 0 and tr.fallback_steps == 0
    # seeded: same rngs, same run; oracle off passes None
    tr2 = simulate(cfg, model, plant, ctrl, att, x0, np.random.default_rng(2), oracle=False)
    np.testing.assert_array_equal(tr.x, tr2.x)
    assert all(call[3] is None for call in ctrl.calls)


def test_violation_and_status_counting():
    cfg = load_config(CONFIGS / "double_integrator.toml")
    model = discretize(cfg)
    plant = make_plant(cfg, model, np.random.default_rng(0))
    z = np.zeros(cfg.n)
    plant = dataclasses.replace(plant, eta=z, chi_bar=z, eps_bar=z, d_max=z)
    K, S = 10, plant.substeps
    # every sub-step blocked: the state drifts (x1 += 0.1 per step), independent of the input
    att = AttackSchedule(np.ones(K * S, bool), np.ones(K), S)
    us = [3.0 if k % 2 == 0 else 0.0 for k in range(K)]          # 5 inputs outside |u| <= 2
    statuses = ["ok", "fallback", "ok", "infeasible", "fallback", "ok", "ok", "solver_error", "ok", "ok"]
    x0 = np.array([4.85, 1.0])                                    # x1 = 4.95, 5.05, ... > 5 from k = 2
    tr = simulate(cfg, model, plant, Scripted(us, statuses), att, x0, np.random.default_rng(0))
    np.testing.assert_allclose(tr.x[:, 0], 4.85 + 0.1 * np.arange(K + 1), atol=1e-12)
    np.testing.assert_array_equal(tr.u_applied_sub, 0.0)
    assert tr.violations == 9 + 5
    assert tr.fallback_steps == 2
    assert tr.infeasible_steps == 4            # 2 fallback + infeasible + solver_error
    np.testing.assert_array_equal(tr.status, statuses)
    np.testing.assert_array_equal(tr.q, np.arange(K))
    np.testing.assert_array_equal(tr.n_t, 1)
    np.testing.assert_array_equal(tr.omega_hat, 0.5)


def test_npz_roundtrip_and_summary(setup, tmp_path):
    cfg, model, plant = setup
    ctrl = SatLQR(cfg, model)
    runs = []
    for i, x0 in enumerate(initial_conditions(cfg, 2, np.random.default_rng(3))):
        att = no_attack(8, plant.substeps)
        runs.append((x0, simulate(cfg, model, plant, ctrl, att, x0, np.random.default_rng(i))))
    path = tmp_path / "trace.npz"
    save_trace_npz(runs[0][1], path)
    back = load_trace_npz(path)
    for f in dataclasses.fields(back):
        a, b = getattr(runs[0][1], f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
            assert a.dtype.kind == b.dtype.kind
        else:
            assert a == b and type(a) is type(b)
    s = summarize_runs(runs)
    json.dumps(s)
    assert s["mean_cost"] == pytest.approx(np.mean([t.cost for _, t in runs]))
    assert len(s["runs"]) == 2 and s["runs"][1]["x0"] == runs[1][0].tolist()
    assert set(s) == {"mean_cost", "runs", "violations", "infeasible_steps", "fallback_steps"}
    assert set(s["runs"][0]) == {"x0", "cost", "violations", "infeasible_steps", "fallback_steps"}


def test_initial_conditions(setup):
    cfg, _, _ = setup
    c = cfg.constraints
    x = initial_conditions(cfg, 50, np.random.default_rng(4))
    assert x.shape == (50, cfg.n)
    assert np.all(x >= 0.5 * c.x_min) and np.all(x <= 0.5 * c.x_max)
    np.testing.assert_array_equal(x, initial_conditions(cfg, 50, np.random.default_rng(4)))
    keep = lambda v: v[0] > 0
    y = initial_conditions(cfg, 10, np.random.default_rng(4), feasible=keep, scale=0.2)
    assert np.all(y[:, 0] > 0) and np.all(y <= 0.2 * c.x_max)
    with pytest.raises(RuntimeError, match="feasible"):
        initial_conditions(cfg, 3, np.random.default_rng(0), feasible=lambda v: False, max_tries=50)


def test_baseline_controller_in_loop(setup):
    cfg, model, plant = setup
    ctrl = BaselineController(BaselineMPC(cfg, model))
    assert isinstance(BaselineController(cfg, model).mpc, BaselineMPC)
    sim = cfg.simulation
    att = nominal_attack(15, plant.substeps, cfg.model.tau, 0.0, sim.omega_min, sim.omega_max,
                         np.random.default_rng(5))
    x0 = 0.3 * cfg.constraints.x_min
    tr = simulate(cfg, model, plant, ctrl, att, x0, np.random.default_rng(6))
    assert np.all(tr.status == "ok") and np.all(tr.n_t == cfg.cost.N) and np.all(tr.q == -1)
    assert np.all(np.isnan(tr.omega_hat))
    tr2 = simulate(cfg, model, plant, ctrl, att, x0, np.random.default_rng(6))
    np.testing.assert_array_equal(tr.u_commanded, tr2.u_commanded)


def test_trace_npz_has_the_simulate_contract_names(tmp_path):
    """t, x, y, u_commanded, u_applied, omega, q, N_t are in every per-run trace file."""
    from resmpc.runtime.sim.simulator import Trace, save_trace_npz
    import dataclasses
    K, S, n, m = 2, 3, 2, 1
    z = lambda *sh: np.zeros(sh)  # noqa: E731
    tr = Trace(t=z(K + 1), x=z(K + 1, n), y=z(K, n), u_commanded=z(K, m), u_applied_mean=np.ones((K, m)),
               x_sub=z(K * S + 1, n), y_sub=z(K * S, n), u_applied_sub=z(K * S, m),
               blocked=np.zeros(K * S, bool), omega=z(K), omega_hat=z(K), q=np.zeros(K, int),
               n_t=np.array([1, 2]), status=np.array(["ok", "ok"]), cost=0.0, cost_per_step=z(K),
               violations=0, infeasible_steps=0, fallback_steps=0)
    assert {f.name for f in dataclasses.fields(Trace)} >= {"t", "x", "y", "u_commanded", "omega", "q"}
    save_trace_npz(tr, tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as d:
        for key in ("t", "x", "y", "u_commanded", "u_applied", "omega", "q", "N_t"):
            assert key in d.files, key
        np.testing.assert_array_equal(d["N_t"], [1, 2])
        np.testing.assert_array_equal(d["u_applied"], np.ones((K, m)))
