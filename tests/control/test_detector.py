"""Residual detector (paper §4, docs/FORMULATION.md §5): false alarms and detection of a long attack."""
import dataclasses

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.offline.model import discretize
from resmpc.runtime.control.detector import ResidualDetector, chi2_threshold, detection_quality, detector_params


def _setup():
    cfg = load_config("configs/acc.toml")
    return cfg, discretize(cfg)


def test_threshold_is_the_chi2_quantile():
    assert abs(chi2_threshold(0.01, 3) - 11.344866730144373) < 1e-9


def test_false_alarms_within_binomial_bound_on_gaussian_data():
    """Data drawn from the filter's own model: the flag rate is P(chi2_n > T) (statistical bound).

    T is the chi-square threshold acc.toml tuned (its `compare` table; the config runs kind "lag")."""
    cfg, m = _setup()
    p = dataclasses.replace(detector_params(cfg, m), kind="chi2", lag=0, threshold=cfg.detector.compare["chi2"])
    rng = np.random.default_rng(5)
    det = ResidualDetector(p, np.zeros(3))
    x = rng.multivariate_normal(np.zeros(3), p.P0)
    n_steps, flags = 4000, 0
    for _ in range(n_steps):
        u = np.array([np.sin(_ / 50.0)])
        x = p.As @ x + p.Bs @ u + rng.multivariate_normal(np.zeros(3), p.Qf)
        y = x + rng.multivariate_normal(np.zeros(3), p.Rf)
        flags += det.step(y, u).flag
    from scipy.stats import chi2
    alpha = float(chi2.sf(p.threshold, 3))
    assert 0.0 < alpha < 0.01
    bound = alpha * n_steps + 4 * np.sqrt(n_steps * alpha * (1 - alpha))
    assert flags <= bound, (flags, bound)


def test_residuals_match_a_hand_written_kalman_filter():
    cfg, m = _setup()
    p = dataclasses.replace(detector_params(cfg, m), kind="chi2", lag=0)
    det = ResidualDetector(p, np.zeros(3))
    x, P = np.zeros(3), p.P0.copy()
    rng = np.random.default_rng(1)
    for _ in range(50):
        u, y = rng.normal(size=1), rng.normal(size=3)
        x, P = p.As @ x + p.Bs @ u, p.As @ P @ p.As.T + p.Qf
        S = P + p.Rf
        r = y - x
        Kg = P @ np.linalg.inv(S)
        x, P = x + Kg @ r, (np.eye(3) - Kg) @ P
        st = det.step(y, u)
        np.testing.assert_allclose(st.residual, r, atol=1e-12)
        assert abs(st.statistic - r @ np.linalg.solve(S, r)) < 1e-9


def test_long_attack_detected_by_the_configured_detector():
    """The shipped [detector] (acc.toml) flags a blocked input of 15 within 3 sub-steps, on the ACC
    sensor noise (1 % multiplicative + 0.1 additive, uniform), and keeps flagging while it lasts."""
    cfg, m = _setup()
    p = detector_params(cfg, m)
    rng = np.random.default_rng(2)
    det = ResidualDetector(p, np.zeros(3))
    x = np.zeros(3)
    u = np.array([15.0])
    flags = []
    for j in range(300):
        applied = u if j < 100 else np.zeros(1)     # attack from sub-step 100 on
        x = m.As @ x + m.Bs @ applied
        y = x * (1 + rng.uniform(-0.01, 0.01, 3)) + rng.uniform(-0.1, 0.1, 3)
        flags.append(det.step(y, u).flag)
    flags = np.array(flags)
    first = int(np.argmax(flags[100:]))
    print(f"first alarm {first} sub-steps after the attack start; alarm rate during it {flags[100:].mean():.2f}, "
          f"before {flags[20:100].mean():.2f}")
    assert flags[100:].any() and first <= 3, first
    assert flags[100:].mean() >= 0.9 and flags[20:100].mean() <= 0.05


def test_long_attack_detected_within_bound():
    """A blocked input of 15 (all sub-steps from t0) is flagged within 5 sub-steps.

    Uses Q_f = 1e-6 I: with the paper's Q_f = 0.01 I the filter attributes the
    missing input (B_s u = 0.24 m/s^2 per sub-step) to process noise and the
    statistic stays below the 1 % threshold (measured ~3.4 < 11.3).
    """
    cfg, m = _setup()
    p = dataclasses.replace(detector_params(cfg, m), Qf=1e-6 * np.eye(3))
    rng = np.random.default_rng(2)
    det = ResidualDetector(p, np.zeros(3))
    x = np.zeros(3)
    u = np.array([15.0])
    first = None
    for j in range(200):
        applied = u if j < 100 else np.zeros(1)     # attack from sub-step 100 on
        x = m.As @ x + m.Bs @ applied
        y = x + rng.uniform(-0.01, 0.01, 3)
        if det.step(y, u).flag and j >= 100 and first is None:
            first = j - 100
    assert first is not None and first <= 5, first


def test_detection_quality_rates():
    flags = np.array([1, 0, 1, 0, 0, 1], bool)
    blocked = np.array([1, 1, 0, 0, 1, 1], bool)
    u = np.array([5.0, 5.0, 5.0, 5.0, 0.0, 5.0])
    q = detection_quality(flags, blocked, u, 1.0)
    assert q["tpr"] == 0.5 and q["fpr"] == 0.5 and abs(q["tpr_conditioned"] - 2 / 3) < 1e-12



# ----------------------------------------------------------------------------- GLR test (issue 14, item 5)

def _glr_params(threshold=2.33):
    cfg, m = _setup()
    return dataclasses.replace(detector_params(cfg, m), kind="glr", threshold=threshold)


def test_glr_statistic_is_standard_normal_when_applied_and_shifted_when_blocked():
    """Gaussian data from the filter's own model: z ~ N(0, 1) with the input applied; with every sub-step
    blocked (filter re-centred on the truth each sub-step, P as the filter's) z is shifted by sqrt(b'S^-1 b)."""
    p = _glr_params(threshold=1e9)           # never flags: no decision feedback, the plain filter
    rng = np.random.default_rng(11)
    for blocked in (False, True):
        det = ResidualDetector(p, np.zeros(3))
        x = np.zeros(3)
        zs, shift = [], []
        for k in range(3000):
            u = np.array([40.0 if (k // 7) % 2 else -40.0])
            if blocked:                      # the prior error is the filter's own: x^+ ~ N(x, P)
                det.kf.x = rng.multivariate_normal(x, det.kf.P).reshape(-1, 1)
            S = p.As @ det.kf.P @ p.As.T + p.Qf + p.Rf
            b = p.Bs @ u
            x = p.As @ x + (0.0 if blocked else 1.0) * b + rng.multivariate_normal(np.zeros(3), p.Qf)
            y = x + rng.multivariate_normal(np.zeros(3), p.Rf)
            zs.append(det.step(y, u).statistic)
            shift.append(float(np.sqrt(b @ np.linalg.solve(S, b))))
        zs = np.asarray(zs)
        mean = float(np.mean(shift)) if blocked else 0.0
        assert abs(zs.mean() - mean) < 0.1 and abs(zs.std() - 1.0) < 0.1, (blocked, zs.mean(), mean, zs.std())


def test_glr_zero_input_gives_zero_statistic_and_no_alarm():
    p = _glr_params(threshold=0.0)
    det = ResidualDetector(p, np.zeros(3))
    st = det.step(np.array([0.3, -0.2, 0.1]), np.array([0.0]))
    assert st.statistic == 0.0 and not st.flag


def test_glr_decision_feedback_updates_from_the_blocked_prediction():
    """On an alarm the filter updates from x^- - B_s u (the blocked hypothesis), as a hand-written Kalman step."""
    p = _glr_params(threshold=1.0)
    x0 = np.array([-20.0, 3.0, 0.5])
    det = ResidualDetector(p, x0)
    u = np.array([40.0])
    y = p.As @ x0 + np.array([0.0, 0.0, 0.001])      # the input did not arrive: blocked
    P = p.As @ p.P0 @ p.As.T + p.Qf
    S = P + p.Rf
    b = p.Bs @ u
    r = y - (p.As @ x0 + b)
    z = -(np.linalg.solve(S, b) @ r) / np.sqrt(b @ np.linalg.solve(S, b))
    st = det.step(y, u)
    assert st.flag and st.statistic == pytest.approx(z, rel=1e-12)
    K = P @ np.linalg.inv(S)
    x_blocked = p.As @ x0 + K @ (y - p.As @ x0)
    np.testing.assert_allclose(det.kf.x.ravel(), x_blocked, rtol=0, atol=1e-12)
    np.testing.assert_allclose(st.residual, y - p.As @ x0, rtol=0, atol=1e-12)


def test_detector_kind_and_tuning_seeds_are_validated(tmp_path):
    from resmpc.offline.config import ConfigError
    from resmpc.runtime.control.detector import TUNING_SEED_BASE, check_evaluation_seed
    src = open("configs/double_integrator.toml").read()
    for bad in ('kind = "cusum"', "tuning_seeds = [5, 5]", "tuning_seeds = [1, 2, 3]", 'tuning_seeds = "0..9"'):
        f = tmp_path / "c.toml"
        f.write_text(src + f"\n[detector]\n{bad}\n")
        with pytest.raises(ConfigError):
            load_config(f)
    f.write_text(src + '\n[detector]\nkind = "glr"\ntuning_seeds = [10000, 10040]\n')
    cfg = load_config(f)
    assert cfg.detector.kind == "glr" and cfg.detector.tuning_seeds == (10000, 10040)
    from resmpc.offline.detection import detector_design, glr_threshold
    assert detector_design(cfg.detector, 2).threshold == glr_threshold(cfg.detector.false_alarm)
    check_evaluation_seed(0, cfg.detector.tuning_seeds)
    for s in (TUNING_SEED_BASE, 10039, 123456):
        with pytest.raises(ValueError):
            check_evaluation_seed(s, cfg.detector.tuning_seeds)
    with pytest.raises(ValueError):
        check_evaluation_seed(3, (0, 10))


def _lag_params(lag=2, threshold=1.0):
    cfg, m = _setup()
    return dataclasses.replace(detector_params(cfg, m), kind="lag", lag=lag, threshold=threshold), m


def test_lag_decides_lag_substeps_late_and_nan_never_gives_nan_omega():
    """kind "lag": the first `lag` sub-steps decide nothing; a non-finite measurement is never an alarm and
    omega_hat stays finite (also with NaN and Inf over a whole period)."""
    p, m = _lag_params(lag=3)
    det = ResidualDetector(p, np.zeros(3))
    u = np.array([15.0])
    x = np.zeros(3)
    decided = []
    for k in range(60):
        x = p.As @ x + (0.0 if 20 <= k < 26 else 1.0) * (p.Bs @ u)
        y = x.copy() if not 30 <= k < 50 else np.array([np.nan, np.inf, -np.inf])
        st = det.step(y, u)
        decided.append(st.decided)
        assert np.isfinite(det.omega_hat) and np.isfinite(st.statistic)
        if 30 + 3 <= k < 50 + 3:              # decisions about the non-finite sub-steps
            assert not st.flag
    assert decided[:3] == [False] * 3 and all(decided[3:])


def test_lag_detects_a_block_the_single_substep_test_misses():
    """A blocked sub-step whose own shift is below the threshold is found from the later innovations (noise-free
    data: the statistic of the blocked sub-step is D/2; after its alarm the decision feedback leaves the later
    applied ones at -D/2, no alarm). The applied sub-step just before it also leans to "blocked" (its signature
    overlaps): the threshold must sit between the two, the weakness of a sequential fixed-lag decision."""
    p, m = _lag_params(lag=5, threshold=2.0)
    from resmpc.runtime.control.detector import replay
    J = 80
    u = np.tile([8.0], (J, 1))
    x, ys = np.zeros(3), []
    blocked = np.zeros(J, bool)
    blocked[40] = True
    for j in range(J):
        x = p.As @ x + (0.0 if blocked[j] else 1.0) * (p.Bs @ u[j])
        ys.append(x.copy())
    stat, flag = replay(p, np.zeros(3), np.array(ys), u)
    assert len(stat) == J - 5
    assert flag[40] and flag.sum() == 1
    assert 0.0 < stat[39] < 2.0 < stat[40] and np.all(stat[41:] < 0.0)
    p0 = dataclasses.replace(p, lag=0)
    assert stat[40] > 2.0 > replay(p0, np.zeros(3), np.array(ys), u)[0][40]
