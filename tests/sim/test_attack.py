"""Attack schedules (runtime/sim/attack.py): omega = blocked fraction, ranges, conventions."""
import numpy as np
import pytest

from resmpc.runtime.sim.attack import (AttackSchedule, n_periods_for, no_attack, nominal_attack,
                                   stress_attack)


def test_nominal_omega_is_blocked_fraction_and_in_range():
    rng = np.random.default_rng(0)
    K, S, tau = 100, 20, 0.2
    att = nominal_attack(K, S, tau, 2.0, 0.05, 0.4, rng)
    assert att.blocked.shape == (K * S,) and att.blocked.dtype == bool
    assert att.omega.shape == (K,)
    frac = att.blocked.reshape(K, S).mean(axis=1)
    np.testing.assert_array_equal(att.omega, frac)
    start_k = 10
    assert np.all(att.omega[:start_k] == 0)
    assert not att.blocked[:start_k * S].any()
    om = att.omega[start_k:]
    assert np.all(om >= 0.05 - 1e-12) and np.all(om <= 0.4 + 1e-12)
    assert len(np.unique(om)) > 3          # the active length varies
    # blocked sub-steps are the first k of each period
    for k in range(start_k, K):
        p = att.period_mask(k)
        nb = int(p.sum())
        assert p[:nb].all() and not p[nb:].any()


def test_nominal_seeded_and_rounding_range():
    a = nominal_attack(50, 20, 0.2, 2.0, 0.0, 0.4, np.random.default_rng(3))
    b = nominal_attack(50, 20, 0.2, 2.0, 0.0, 0.4, np.random.default_rng(3))
    np.testing.assert_array_equal(a.blocked, b.blocked)
    # rounding would leave the range (0.4125*100 -> 41 < 41.2): lengths are clipped into it
    c = nominal_attack(300, 100, 0.2, 0.0, 0.412, 0.438, np.random.default_rng(1))
    assert np.all((c.omega >= 0.412) & (c.omega <= 0.438))
    assert set(np.unique(c.omega)) == {0.42, 0.43}
    with pytest.raises(ValueError, match="no multiple"):
        nominal_attack(10, 20, 0.2, 0.0, 0.41, 0.44, np.random.default_rng(1))


def test_nominal_unaligned_start():
    # start at 0.25 s = 25 sub-steps: attack periods straddle control periods
    att = nominal_attack(20, 20, 0.2, 0.25, 0.2, 0.2, np.random.default_rng(0))
    assert not att.blocked[:25].any()
    assert att.blocked[25:29].all() and not att.blocked[29:45].any()
    np.testing.assert_array_equal(att.omega, att.blocked.reshape(20, 20).mean(axis=1))
    assert abs(att.blocked.mean() - 0.2 * (400 - 25) / 400) < 0.02


def test_stress_whole_steps_blocked():
    rng = np.random.default_rng(7)
    K, S, tau = 100, 20, 0.2
    att = stress_attack(K, S, tau, 2.0, 1.0, 0.2, 0.6, rng)
    np.testing.assert_array_equal(att.omega, att.blocked.reshape(K, S).mean(axis=1))
    assert not att.blocked[:10 * S].any()
    P = 100
    for i in range((K * S - 200) // P):
        seg = att.blocked[200 + i * P:200 + (i + 1) * P]
        nb = int(seg.sum())
        assert 20 <= nb <= 60
        assert seg[:nb].all() and not seg[nb:].any()
    assert np.sum(att.omega == 1.0) >= 16      # at least one whole step per attack period
    assert att.omega.max() == 1.0


def test_no_attack_and_schedule_validation():
    att = no_attack(7, 5)
    assert att.blocked.shape == (35,) and not att.blocked.any()
    np.testing.assert_array_equal(att.omega, np.zeros(7))
    assert att.n_periods == 7
    with pytest.raises(ValueError):
        AttackSchedule(np.zeros(10, bool), np.zeros(3), 5)
    with pytest.raises(ValueError):   # frozen arrays
        att.blocked[0] = True
    assert n_periods_for(20.0, 0.2) == 100
