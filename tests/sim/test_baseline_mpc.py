"""Standard MPC baseline (runtime/sim/baseline_mpc.py): LQR reproduction, constraints, determinism."""
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from resmpc.offline.config import load_config
from resmpc.offline.model import discretize
from resmpc.offline.gains import lqr
from resmpc.runtime.sim.baseline_mpc import BaselineMPC

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module", params=["acc", "double_integrator"])
def setup(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    model = discretize(cfg)
    return cfg, model, BaselineMPC(cfg, model)


def test_lqr_gain_convention(setup):
    cfg, model, mpc = setup
    A, B, Q, R = model.A, model.B, cfg.cost.Q, cfg.cost.R
    K, P = lqr(A, B, Q, R)
    assert np.max(np.abs(np.linalg.eigvals(A + B @ K))) < 1
    # P satisfies the Riccati equation with that K: P = Q + K'RK + (A+BK)'P(A+BK)
    Acl = A + B @ K
    np.testing.assert_allclose(P, Q + K.T @ R @ K + Acl.T @ P @ Acl, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(P, sla.solve_discrete_are(A, B, Q, R), rtol=1e-9)


def test_reproduces_unconstrained_lqr(setup):
    cfg, model, mpc = setup
    rng = np.random.default_rng(0)
    c = cfg.constraints
    for _ in range(5):
        x0 = 0.01 * rng.uniform(c.x_min, c.x_max)
        u, status, cost = mpc.solve(x0)
        assert status == "ok"
        np.testing.assert_allclose(u, mpc.K @ x0, atol=1e-5)
        # unconstrained optimum of sum_{k<N} x'Qx + u'Ru + x_N'P x_N is x0' P x0
        np.testing.assert_allclose(cost, x0 @ mpc.P @ x0, rtol=1e-5, atol=1e-8)


def test_constraints_respected_and_infeasible_status(setup):
    cfg, model, mpc = setup
    c = cfg.constraints
    mpc.reset()
    x0 = 0.5 * c.x_min
    u, status, cost = mpc.solve(x0)
    assert status == "ok"
    assert np.all(u >= c.u_min - 1e-9) and np.all(u <= c.u_max + 1e-9)
    assert np.isfinite(cost) and cost >= x0 @ cfg.cost.Q @ x0
    # far outside X: no input sequence can bring x_1 into X
    u, status, cost = mpc.solve(5.0 * c.x_max)
    assert status in ("infeasible", "solver_error")
    assert np.all(np.isfinite(u)) and np.all(u >= c.u_min) and np.all(u <= c.u_max)
    assert np.isnan(cost)
    u, status, _ = mpc.solve(np.full(cfg.n, np.nan))
    assert status == "solver_error" and np.all(u == 0)


def test_deterministic(setup):
    cfg, model, _ = setup
    rng = np.random.default_rng(1)
    xs = [0.4 * rng.uniform(cfg.constraints.x_min, cfg.constraints.x_max) for _ in range(4)]
    a, b = BaselineMPC(cfg, model), BaselineMPC(cfg, model)
    ra = [a.solve(x) for x in xs]
    rb = [b.solve(x) for x in xs]
    a.reset()
    rc = [a.solve(x) for x in xs]
    for (ua, sa, ca), (ub, sb, cb), (uc, sc, cc) in zip(ra, rb, rc):
        np.testing.assert_array_equal(ua, ub)
        np.testing.assert_array_equal(ua, uc)
        assert sa == sb == sc
        assert ca == cb == cc or (np.isnan(ca) and np.isnan(cb) and np.isnan(cc))
