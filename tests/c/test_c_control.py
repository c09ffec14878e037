"""The whole online step in C (resmpc_control: detector + selection + step) against Python.

(a) Lock-step replay of a seeded closed-loop measurement record (with injected sensor
    spikes so that alarms occur): the C Kalman filter's residuals, statistics and alarms
    equal filterpy's (runtime/control/detector.py) within 1e-9, omega_hat equal, the grid point
    equal select_point, the input equal the Python reference (N_t = 1 library).
(b) Closed loop in detector mode, `--backend c` (resmpc_control) vs `--backend python`:
    the same trajectories.
(c) Faults through the binding: NaN sub-steps, NaN measurement, corrupted state, restart.
"""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

import cbuild
from resmpc.runtime.control.detector import ResidualDetector, detector_params_from_sets
from resmpc.runtime.control.reference import ReferenceSolver
from resmpc.runtime.control.resilient import select_point

pytestmark = [pytest.mark.c, pytest.mark.slow]


@pytest.fixture(scope="session")
def record(acc, configs_dir):
    """Measurements of a seeded stress-scenario closed loop (Python detector-mode controller, N_t = 1)."""
    from resmpc.offline.config import load_config
    from resmpc.offline.model import discretize
    from resmpc.runtime.sim.plant import make_plant
    from resmpc.runtime.control.resilient import ResilientController
    from resmpc.runtime.sim.closed_loop import scenario_attack
    from resmpc.runtime.sim.simulator import simulate
    cfg = load_config(configs_dir / "acc.toml")
    model = discretize(cfg)
    rng = np.random.default_rng(5)
    ctl = ResilientController(acc, mode="detector", detector=detector_params_from_sets(acc), horizons=[1])
    attack = scenario_attack(cfg, "stress", 40, rng)
    tr = simulate(cfg, model, make_plant(cfg, model, rng), ctl, attack, np.array([-30.0, 8.0, 1.0]), rng,
                  oracle=False)
    return tr


def _replay(acc, clib, Y, Ys, S):
    """Drive C and filterpy in lock step on the measurements; yield per-period comparisons."""
    params = detector_params_from_sets(acc)
    det = ResidualDetector(params)
    ref = ReferenceSolver(acc, horizons=[1])
    state = clib.new_controller()
    u_prev = None
    rows = []
    for k in range(len(Y)):
        y = Y[k]
        ysub = None if k == 0 else Ys[(k - 1) * S:k * S]
        c = clib.control(state, y, ysub)
        if k == 0:
            det.reset(y)
            steps = []
        else:
            steps = det.run_period(ysub, u_prev)
        rows.append((c, steps, det.omega_hat))
        u_prev = c.u
    return rows, ref


def test_c_detector_equals_filterpy(acc, clib, record):
    S = acc.substeps
    Y, Ys = record.y.copy(), record.y_sub.copy()
    rng = np.random.default_rng(3)
    spikes = rng.random(len(Ys)) < 0.03                     # sensor spikes: alarms must occur
    Ys[spikes] += rng.normal(0, 2.0, (spikes.sum(), acc.n))
    rows, ref = _replay(acc, clib, Y, Ys, S)
    n_alarm = n_cmp = 0
    worst_r = worst_s = 0.0
    for k, (c, steps, om) in enumerate(rows):
        assert c.status in (0, 2), (k, c.name)
        assert len(steps) == c.statistic.size == (0 if k == 0 else S)
        for j, st in enumerate(steps):
            worst_r = max(worst_r, float(np.max(np.abs(c.residual[j] - st.residual))))
            worst_s = max(worst_s, abs(c.statistic[j] - st.statistic) / (1.0 + st.statistic))
            assert bool(c.alarm[j]) == st.flag, (k, j, c.statistic[j], st.statistic)
            n_alarm += st.flag
            n_cmp += 1
        assert c.omega_hat == pytest.approx(om, abs=1e-15)
        q, _ = select_point(acc, c.omega, float(np.linalg.norm(Y[k])))
        assert c.q == q, k
        r = ref.solve(q, Y[k])
        np.testing.assert_allclose(c.u, r.u, rtol=0, atol=1e-6 * (1 + abs(float(r.u[0]))))
        assert c.n_t == r.n_t
    print(f"C vs filterpy: {n_cmp} sub-steps, {n_alarm} alarms, max |dr| {worst_r:.2e}, max rel dstat {worst_s:.2e}")
    assert n_alarm >= 20 and n_cmp - n_alarm >= 20
    assert worst_r <= 1e-9 and worst_s <= 1e-9


def test_closed_loop_detector_c_equals_python(acc, cacc, configs_dir, tmp_path):
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    cfg = load_config(configs_dir / "acc.toml")
    out = {}
    for backend in ("python", "c"):
        out[backend] = run_simulation(cfg, acc, controller="resilient", scenario="nominal", runs=2, seed=4,
                                      out=tmp_path / backend, t_final=10.0, horizons=[1], backend=backend,
                                      lib_path=cacc.so, progress=None, mode="detector")
    assert out["c"]["status_counts"] == out["python"]["status_counts"]
    cbuild.assert_same_traces(tmp_path / "python", tmp_path / "c", 2)
    from resmpc.runtime.sim.simulator import load_trace_npz
    for i in range(2):
        a = load_trace_npz(tmp_path / "python" / f"run_{i:03d}.npz")
        b = load_trace_npz(tmp_path / "c" / f"run_{i:03d}.npz")
        np.testing.assert_allclose(b.omega_hat, a.omega_hat, rtol=0, atol=1e-12)


def test_control_faults_through_binding(acc, clib):
    S = acc.substeps
    y = np.array([-5.0, 1.0, 0.0])
    ys = np.tile(y, (S, 1))
    st = clib.new_controller()
    c = clib.control(st, y, None)
    assert c.status == 0 and "det_first" in c.flag_words
    bad = ys.copy()
    bad[4, 2] = np.nan
    c = clib.control(st, y, bad)
    assert "det_nonfinite_measurement" in c.flag_words and np.all(np.isfinite(c.u))
    c = clib.control(st, np.array([np.nan, 0.0, 0.0]), ys)
    assert c.name == "RESMPC_ERR_NONFINITE" and np.isfinite(c.u).all() and acc.u_min[0] <= c.u[0] <= acc.u_max[0]
    c = clib.control(st, np.array([500.0, 0.0, 0.0]), ys)          # outside X: fallback K x saturated
    assert c.name == "RESMPC_ERR_OUTSIDE_X" and acc.u_min[0] <= c.u[0] <= acc.u_max[0]
    ctypes.memset(ctypes.byref(st), 0xFF, ctypes.sizeof(st))         # corrupted state
    c = clib.control(st, y, ys)
    assert c.name == "RESMPC_ERR_STATE" and "det_state_reset" in c.flag_words and np.isfinite(c.u).all()
    c = clib.control(st, y, ys)
    assert c.status == 0
    with pytest.raises(ValueError):
        clib.control(st, y[:2], ys)
    c = clib.control(st, y, np.tile(y, (S + 1, 1)))
    assert c.name == "RESMPC_ERR_ARG"
