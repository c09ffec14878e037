"""The fixed-lag likelihood-ratio detector ([detector] kind = "lag", NOT IN THE PAPER) in the generated C equals
the Python one (runtime/control/detector.py).

The double-integrator sets with the detector switched to kind "lag" (lag 3; tighter Q_f, R_f so that a blocked
sub-step is visible) are generated and compiled (RESMPC_DET_LAG 3); a closed loop with the C controller
(resmpc_control) commanding a simulated plant whose input is blocked on random sub-steps, with a few non-finite
sub-step measurements, is replayed through runtime/control/detector.py in lock step: residuals, statistics (of the sub-step
decided, 3 sub-steps late) within 1e-9, alarms equal, omega_hat equal (and finite), both alarm outcomes present,
and the fingerprint differs from the chi-square library of the same sets.
"""
from __future__ import annotations


import numpy as np
import pytest

import cbuild
from resmpc.runtime.control.detector import ResidualDetector, detector_params_from_sets

pytestmark = [pytest.mark.c]

LAG = 3


@pytest.fixture(scope="module")
def lag_build(di_sets_path, tmp_path_factory):
    return cbuild.build_with_detector(di_sets_path, tmp_path_factory.mktemp("c_lag"), kind="lag", lag=LAG, threshold=2.0,
                                      Qf=(1e-8 * np.eye(2)).tolist(), Rf=(3e-5 * np.eye(2)).tolist(),
                                      P0=(1e-4 * np.eye(2)).tolist())


def test_lag_library_is_marked_and_fingerprinted(lag_build, di_sets_path):
    from resmpc.offline.fingerprint import sets_fingerprint
    from resmpc.offline.artifact import load_sets
    sets, b = lag_build
    assert f"#define RESMPC_DET_LAG {LAG}" in (b.gen / "resmpc_config.h").read_text()
    assert sets_fingerprint(sets) != sets_fingerprint(load_sets(di_sets_path))


def test_c_lag_detector_equals_python(lag_build):
    from resmpc.runtime.control.cbinding import CLibrary
    sets, b = lag_build
    clib = CLibrary(b.so)
    assert clib.lag == LAG
    params = detector_params_from_sets(sets)
    assert params.kind == "lag" and params.lag == LAG
    S, n = sets.substeps, sets.n
    rng = np.random.default_rng(11)
    x = np.array([3.0, -1.5])
    state = clib.new_controller()
    det = ResidualDetector(params)
    n_alarm = n_cmp = n_bad = 0
    worst_r = worst_s = 0.0
    y = x + rng.normal(0, 0.005, n)
    c = clib.control(state, y, None)
    det.reset(y)
    u = c.u
    for k in range(1, 60):
        x, ys, _ = cbuild.attacked_period(sets, x, u, rng, 0.4 if k > 10 else 0.0)
        if k % 7 == 3:                      # a sensor fault: one non-finite sub-step measurement
            ys[rng.integers(0, S - 1), 0] = np.nan
            n_bad += 1
        y = ys[-1]
        c = clib.control(state, y, ys)
        steps = det.run_period(ys, u)
        assert c.status in (0, 2), (k, c.name)
        assert len(c.statistic) == S
        for j, st in enumerate(steps):
            if np.all(np.isfinite(st.residual)):
                worst_r = max(worst_r, float(np.max(np.abs(c.residual[j] - st.residual))))
            worst_s = max(worst_s, abs(c.statistic[j] - st.statistic) / (1.0 + abs(st.statistic)))
            assert bool(c.alarm[j]) == st.flag, (k, j, c.statistic[j], st.statistic)
            assert st.decided == (k > 1 or j >= LAG)
            n_alarm += st.flag
            n_cmp += st.decided
        assert np.isfinite(c.omega_hat) and np.isfinite(det.omega_hat)
        assert c.omega_hat == pytest.approx(det.omega_hat, abs=1e-15)
        u = c.u
    print(f"C vs Python lag: {n_cmp} decisions, {n_alarm} alarms, {n_bad} faulty sub-steps, max |dr| {worst_r:.2e}, "
          f"rel dstat {worst_s:.2e}")
    assert n_bad > 0
    assert n_alarm >= 20 and n_cmp - n_alarm >= 20
    assert worst_r <= 1e-9 and worst_s <= 1e-9


def test_lag_nan_measurements_never_give_nan_omega(lag_build):
    """A run of non-finite measurements (whole periods): no alarm on them, omega_hat finite in C and Python."""
    from resmpc.runtime.control.cbinding import CLibrary
    sets, b = lag_build
    clib = CLibrary(b.so)
    params = detector_params_from_sets(sets)
    S, n = sets.substeps, sets.n
    state, det = clib.new_controller(), ResidualDetector(params)
    y = np.array([1.0, 0.0])
    c = clib.control(state, y, None)
    det.reset(y)
    for k in range(6):
        ys = np.full((S, n), np.nan if k in (1, 2) else 1.0)
        ys[:, 1] = 0.0 if k not in (1, 2) else np.inf
        u = c.u
        c = clib.control(state, y, ys)
        steps = det.run_period(ys, u)
        assert np.isfinite(c.omega_hat) and np.isfinite(det.omega_hat) and np.all(np.isfinite(c.u))
        assert c.omega_hat == pytest.approx(det.omega_hat, abs=1e-15)
        assert [bool(a) for a in c.alarm[:S]] == [s.flag for s in steps]
