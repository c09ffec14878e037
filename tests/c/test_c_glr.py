"""The likelihood-ratio detector ([detector] kind = "glr") in the generated C equals the Python one.

The double-integrator sets with the detector switched to kind "glr" (tighter Q_f, R_f so that a blocked
sub-step is visible) are generated and compiled (RESMPC_DET_GLR); a closed loop with the C controller
(resmpc_control) commanding a simulated plant whose input is blocked on random sub-steps is replayed
through runtime/control/detector.py in lock step: residuals (of the decided hypothesis), statistics and alarms
equal within 1e-9, omega_hat equal, both kinds of alarm outcome present, and the fingerprint differs
from the chi-square library of the same sets.
"""
from __future__ import annotations


import numpy as np
import pytest

import cbuild
from resmpc.runtime.control.detector import ResidualDetector, detector_params_from_sets

pytestmark = [pytest.mark.c]


@pytest.fixture(scope="module")
def glr_build(di_sets_path, tmp_path_factory):
    return cbuild.build_with_detector(di_sets_path, tmp_path_factory.mktemp("c_glr"), kind="glr", threshold=2.0,
                                      Qf=(1e-8 * np.eye(2)).tolist(), Rf=(3e-5 * np.eye(2)).tolist(),
                                      P0=(1e-4 * np.eye(2)).tolist())


def test_glr_library_is_marked_and_fingerprinted(glr_build, di_sets_path):
    from resmpc.offline.fingerprint import sets_fingerprint
    from resmpc.offline.artifact import load_sets
    sets, b = glr_build
    assert "#define RESMPC_DET_GLR 1" in (b.gen / "resmpc_config.h").read_text()
    assert sets_fingerprint(sets) != sets_fingerprint(load_sets(di_sets_path))


def test_c_glr_detector_equals_python(glr_build):
    from resmpc.runtime.control.cbinding import CLibrary
    sets, b = glr_build
    clib = CLibrary(b.so)
    params = detector_params_from_sets(sets)
    assert params.kind == "glr"
    S, n = sets.substeps, sets.n
    rng = np.random.default_rng(7)
    x = np.array([3.0, -1.5])
    state = clib.new_controller()
    det = ResidualDetector(params)
    n_alarm = n_cmp = 0
    worst_r = worst_s = 0.0
    y = x + rng.normal(0, 0.005, n)
    c = clib.control(state, y, None)
    det.reset(y)
    u = c.u
    for k in range(1, 60):
        x, ys, _ = cbuild.attacked_period(sets, x, u, rng, 0.4 if k > 10 else 0.0)
        y = ys[-1]
        c = clib.control(state, y, ys)
        steps = det.run_period(ys, u)
        assert c.status in (0, 2), (k, c.name)
        for j, st in enumerate(steps):
            worst_r = max(worst_r, float(np.max(np.abs(c.residual[j] - st.residual))))
            worst_s = max(worst_s, abs(c.statistic[j] - st.statistic) / (1.0 + abs(st.statistic)))
            assert bool(c.alarm[j]) == st.flag, (k, j, c.statistic[j], st.statistic)
            n_alarm += st.flag
            n_cmp += 1
        assert c.omega_hat == pytest.approx(det.omega_hat, abs=1e-15)
        u = c.u
    print(f"C vs Python GLR: {n_cmp} sub-steps, {n_alarm} alarms, max |dr| {worst_r:.2e}, rel dstat {worst_s:.2e}")
    assert n_alarm >= 20 and n_cmp - n_alarm >= 20
    assert worst_r <= 1e-9 and worst_s <= 1e-9
