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


def test_hold_selection_c_equals_python(acc, clib, record):
    """Selection "hold" (NOT IN THE PAPER): resmpc_control's omega equals hold_omega of the Python detector's
    omega_hat bit for bit, and its q sequence equals select_point's; the hold changes q against the paper's."""
    from resmpc.offline.detection import hold_omega
    S, boost, decay = acc.substeps, 0.1, 0.002
    Y, Ys = record.y.copy(), record.y_sub.copy()
    rng = np.random.default_rng(3)
    spikes = rng.random(len(Ys)) < 0.03
    Ys[spikes] += rng.normal(0, 2.0, (spikes.sum(), acc.n))
    det = ResidualDetector(detector_params_from_sets(acc))
    state = clib.new_controller()
    state.selection, state.hold_boost, state.hold_decay, state.omega_held = 1, boost, decay, 0.5
    held, u_prev, q_c, q_py, q_paper = 0.5, None, [], [], []
    for k in range(len(Y)):
        c = clib.control(state, Y[k], None if k == 0 else Ys[(k - 1) * S:k * S])
        if k == 0:
            det.reset(Y[k])
        else:
            det.run_period(Ys[(k - 1) * S:k * S], u_prev)
        held = hold_omega(det.omega_hat, clib.margin, held, boost, decay)
        assert c.omega_hat == det.omega_hat and c.omega == held, (k, c.omega, held)     # the same bits
        assert state.omega_held == held
        ynorm = float(np.linalg.norm(Y[k]))
        q_c.append(c.q)
        q_py.append(select_point(acc, held, ynorm)[0])
        q_paper.append(select_point(acc, det.omega_hat + clib.margin, ynorm)[0])
        u_prev = c.u
    assert q_c == q_py
    assert sum(a != b for a, b in zip(q_py, q_paper)) >= 5          # the hold did select other grid points
    clib.controller_init(state)                                      # init: the compiled selection again
    assert (state.selection, state.omega_held) == (0, clib.hold_start)


def test_hold_selection_closed_loop_c_equals_python(acc, cacc, configs_dir, tmp_path):
    """Closed loop in detector mode with selection "hold": --backend c and --backend python give the same
    trajectories and the same omega (bit for bit) and grid points in every period."""
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    from resmpc.runtime.sim.simulator import load_trace_npz
    cfg = load_config(configs_dir / "acc.toml")
    for backend in ("python", "c"):
        run_simulation(cfg, acc, controller="resilient", scenario="nominal", runs=2, seed=4, out=tmp_path / backend,
                       t_final=10.0, horizons=[1], backend=backend, lib_path=cacc.so, progress=None, mode="detector",
                       selection="hold")
    cbuild.assert_same_traces(tmp_path / "python", tmp_path / "c", 2)
    for i in range(2):
        a = load_trace_npz(tmp_path / "python" / f"run_{i:03d}.npz")
        b = load_trace_npz(tmp_path / "c" / f"run_{i:03d}.npz")
        assert np.array_equal(b.omega_hat, a.omega_hat) and np.array_equal(b.q, a.q)
        assert np.any(np.diff(a.omega_hat) < 0) and np.all(np.diff(a.omega_hat) >= -0.002 - 1e-15)   # slow decay
