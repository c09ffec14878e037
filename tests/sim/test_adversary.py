"""The worst-case adversary (runtime/sim/adversary.py) and the worst-case study (runtime/studies/worstcase.py)."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.offline.model import discretize
from resmpc.offline.uncertainty import blocked_count
from resmpc.runtime.sim.adversary import Adversary, AdversaryChoice, adversarial_period, choose, excess
from resmpc.runtime.sim.plant import make_plant


@pytest.fixture(scope="module")
def pend(configs_dir, tmp_path_factory):
    from conftest import build_sets

    from resmpc.offline.artifact import load_sets
    path = build_sets("unstable_pendulum", tmp_path_factory.mktemp("sets_pend"), jobs=1)
    cfg = load_config(configs_dir / "unstable_pendulum.toml")
    return cfg, load_sets(path), path


def _value(cfg, x_next, i, sg):
    lo, hi = np.asarray(cfg.constraints.x_min), np.asarray(cfg.constraints.x_max)
    half = 0.5 * (hi - lo)
    return (sg * x_next[i] - (hi[i] if sg > 0 else -lo[i])) / half[i]


def test_choice_is_the_brute_force_maximum(pend):
    """One-step choice = max over every pattern with <= kmax blocked sub-steps and every Delta/d vertex."""
    cfg, _, _ = pend
    model = discretize(cfg)
    plant = make_plant(cfg, model, np.random.default_rng(1))
    rng = np.random.default_rng(7)
    adv = Adversary("t", 0.4)
    S, n = plant.substeps, plant.n
    kmax = blocked_count(0.4, S)
    for _ in range(5):
        x = rng.uniform(cfg.constraints.x_min, cfg.constraints.x_max) * 0.7
        u = rng.uniform(cfg.constraints.u_min, cfg.constraints.u_max)
        ch = choose(adv, cfg, plant, x, u, 0.4, True)
        assert ch.mask.sum() <= kmax
        best = -np.inf
        tD = plant.tau * plant.eta * np.linalg.norm(x)
        for k in range(kmax + 1):
            for pat in itertools.combinations(range(S), k):
                mask = np.zeros(S, bool)
                mask[list(pat)] = True
                beff = np.einsum("jab,bm->am", plant.powers[~mask], plant.Bs)
                xn0 = plant.A_true @ x + beff @ u
                for sD in itertools.product((-1, 1), repeat=n):
                    for sd in itertools.product((-1, 1), repeat=n):
                        xn = xn0 + np.array(sD) * tD + np.array(sd) * plant.d_max
                        best = max(best, max(_value(cfg, xn, i, sg) for i in range(n) for sg in (1, -1)))
        assert ch.value == pytest.approx(best, abs=1e-9)
        # the simulated period realises the predicted value exactly
        xs, ys, ua = adversarial_period(plant, x, u, ch, np.random.default_rng(0))
        assert _value(cfg, xs[-1], ch.row, ch.sign) == pytest.approx(ch.value, abs=1e-9)
        assert np.all(ua[ch.mask] == 0) and np.allclose(ua[~ch.mask], u)


def test_budget_zero_and_sensor_bounds(pend):
    """No block without budget; the deceiving measurement stays inside the sensor-noise bounds."""
    cfg, _, _ = pend
    plant = make_plant(cfg, discretize(cfg), np.random.default_rng(1))
    x, u = np.array([0.3, -0.5]), np.array([2.0])
    ch = choose(Adversary("t", 0.4), cfg, plant, x, u, 0.0, True)
    assert not ch.mask.any()
    ch = choose(Adversary("t", 0.4), cfg, plant, x, u, 0.4, False)
    assert not ch.mask.any() and ch.omega_cap == 0.0
    ch = choose(Adversary("t", 0.4), cfg, plant, x, u, 0.4, True)
    xs, ys, _ = adversarial_period(plant, x, u, ch, np.random.default_rng(0))
    bound = plant.chi_bar * np.abs(xs[1:]) + plant.eps_bar
    assert np.all(np.abs(ys - xs[1:]) <= bound + 1e-12)
    assert np.allclose(np.abs(ys[-1] - xs[-1]), bound[-1])            # a vertex
    assert np.all(np.abs(choose(Adversary("t", 0.4), cfg, plant, x, u, 0.4, True).d) <= plant.d_max)


def test_bad_adversary_rejected():
    with pytest.raises(ValueError, match="omega_budget"):
        Adversary("x", 1.5)
    with pytest.raises(ValueError, match="timing"):
        Adversary("x", 0.2, timing="sometimes")
    with pytest.raises(ValueError, match="lookahead"):
        Adversary("x", 0.2, lookahead=0)


def test_excess():
    cfg = load_config(__import__("pathlib").Path(__file__).resolve().parents[2] / "configs" / "unstable_pendulum.toml")
    assert excess(cfg, np.array([[0.0, 0.0], [0.6, 0.0], [0.0, -2.5]])).tolist() == pytest.approx([0.0, 0.1, 0.5])


@pytest.mark.slow
def test_worstcase_quick_resilient_keeps_x(pend, tmp_path):
    """Worst-case study, Python reference: the resilient controller (oracle, detector) never leaves X."""
    from resmpc.runtime.cli import main
    cfg, sets, path = pend
    out = tmp_path / "wc"
    rc = main(["worstcase", "--config", "configs/unstable_pendulum.toml", "--sets", str(path), "--out", str(out),
               "--quick", "--backend", "python", "--quiet", "--runs", "6", "--t-final", "2"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for name in ("worstcase.png", "worstcase_run0.png", "table.md"):
        assert (out / name).stat().st_size > 0
    for adv, d in s["results"].items():
        for ctl in ("resilient_oracle", "resilient_detector", "resilient_hold", "robust_fixed_q"):
            r = d[ctl]
            assert r["runs"] == 6 and r["violation_instants"] == 0, (adv, ctl, r)
            assert r["input_violations"] == 0, (adv, ctl, r)
            # the capped adversary stayed inside the certificate of the grid point used
            assert r["periods_omega_above_omega_q"] == 0, (adv, ctl, r)
        assert d["mpc"]["periods_attacked"] > 0
        # uncapped, the hold selection (default hold_start 0.5 >= the budget 0.48) keeps the premise in every
        # period, where the paper's selection does not
        assert d["resilient_hold_uncapped"]["periods_omega_above_omega_q"] == 0, (adv, d["resilient_hold_uncapped"])
        assert d["resilient_hold_uncapped"]["violation_instants"] == 0
        assert d["resilient_detector_uncapped"]["periods_omega_above_omega_q"] > 0, adv


@pytest.mark.slow
def test_paper_claim_quick(pend, tmp_path):
    """Baseline variants x protocols (C library of the pendulum sets): every cell has a labelled improvement."""
    import cbuild

    from resmpc.runtime.studies.paper_claim import VARIANTS, run_paper_claim
    cfg, sets, path = pend
    lib = cbuild.build(path, tmp_path / "c")
    s = run_paper_claim(cfg, sets, tmp_path / "pc", runs=2, t_final=1.0, lib_path=lib.so,
                        variants=["default", "no_terminal_cost"], progress=False)
    assert set(s["results"]) == {"default", "attack_t0_whole_X"}
    for p, d in s["results"].items():
        for v in ("default", "no_terminal_cost"):
            r = d["rows"][f"mpc_{v}"]
            m, rc = r["mean_cost"], d["rows"]["resilient_detector"]["mean_cost"]
            assert r["improvement_pct"] == pytest.approx(100 * (m - rc) / m)
    assert "no_terminal_cost" in (tmp_path / "pc" / "table.md").read_text()
    assert set(VARIANTS) >= {"default", "no_terminal_cost", "horizon_N2", "euler_model", "zero_on_failure"}


@pytest.mark.parametrize("name", ["acc", "unstable_pendulum"])
def test_baseline_terminal_none_variant(configs_dir, name):
    """terminal='none' (labelled variant for the paper-claim table) drops P only; a bad value is rejected."""
    from resmpc.runtime.sim.baseline_mpc import BaselineMPC
    cfg = load_config(configs_dir / f"{name}.toml")
    model = discretize(cfg)
    m0, m1 = BaselineMPC(cfg, model), BaselineMPC(cfg, model, terminal="none")
    assert np.all(m1.P == 0) and np.any(m0.P != 0)
    np.testing.assert_array_equal(m0.K, m1.K)
    x = 0.3 * np.asarray(cfg.constraints.x_max)
    assert m1.solve(x)[1] == "ok"
    with pytest.raises(ValueError, match="terminal"):
        BaselineMPC(cfg, model, terminal="maybe")


def test_worstcase_rejects_unknown_adversary(pend, tmp_path, capsys):
    from resmpc.runtime.cli import main
    _, _, path = pend
    rc = main(["worstcase", "--config", "configs/unstable_pendulum.toml", "--sets", str(path), "--out",
               str(tmp_path / "wc"), "--adversaries", "greedy,foo", "--quiet", "--backend", "python"])
    assert rc == 2 and "foo" in capsys.readouterr().err
