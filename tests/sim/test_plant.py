"""Truth plant (runtime/sim/plant.py): period-level map, Delta's Lipschitz bound, noise bounds, ZOH."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from resmpc.offline.config import load_config
from resmpc.offline.model import discretize, zoh
from resmpc.runtime.sim.plant import (effective_input_matrix, make_plant, measure, plant_period,
                                  unmodeled)

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module", params=["acc", "double_integrator"])
def setup(request):
    cfg = load_config(CONFIGS / f"{request.param}.toml")
    model = discretize(cfg)
    return cfg, model, make_plant(cfg, model, np.random.default_rng(42))


def _box_sample(cfg, rng):
    c = cfg.constraints
    return rng.uniform(c.x_min, c.x_max), rng.uniform(c.u_min, c.u_max)


def test_period_map_is_paper_discrete_model(setup):
    cfg, model, plant = setup
    rng = np.random.default_rng(1)
    S = plant.substeps
    for _ in range(30):
        x, u = _box_sample(cfg, rng)
        mask = rng.random(S) < rng.random()
        d = rng.uniform(-plant.d_max, plant.d_max)
        x_sub, y_sub, u_app = plant_period(plant, x, u, mask, rng, d=d)
        B_eff = sum(np.linalg.matrix_power(model.As, S - 1 - j) @ model.Bs
                    for j in range(S) if not mask[j])
        B_eff = B_eff if np.ndim(B_eff) else np.zeros_like(model.Bs)
        expect = model.A_true @ x + B_eff @ u + plant.tau * unmodeled(plant, x) + d
        scale = 1.0 + np.abs(expect).max()
        np.testing.assert_allclose(x_sub[-1], expect, atol=1e-10 * scale, rtol=0)
        np.testing.assert_allclose(effective_input_matrix(plant, mask), B_eff, atol=1e-12)
        assert x_sub.shape == (S + 1, cfg.n) and y_sub.shape == (S, cfg.n)
        np.testing.assert_array_equal(x_sub[0], x)
        np.testing.assert_array_equal(u_app[mask], 0.0)
        np.testing.assert_array_equal(u_app[~mask], np.broadcast_to(u, u_app[~mask].shape))


def test_drawn_disturbance_within_bound(setup):
    cfg, model, plant = setup
    rng = np.random.default_rng(2)
    x, u = _box_sample(cfg, rng)
    mask = np.zeros(plant.substeps, bool)
    base = model.A_true @ x + model.B_true @ u + plant.tau * unmodeled(plant, x)
    ds = np.array([plant_period(plant, x, u, mask, rng)[0][-1] - base for _ in range(200)])
    assert np.all(np.abs(ds) <= plant.d_max * (1 + 1e-6) + 1e-9)
    assert np.all(ds.max(axis=0) > 0.5 * plant.d_max)   # actually spread over the box


def test_delta_lipschitz_and_growth_bound(setup):
    cfg, _, plant = setup
    rng = np.random.default_rng(3)
    np.testing.assert_allclose(np.linalg.norm(plant.V, axis=1), 1.0)
    np.testing.assert_array_equal(unmodeled(plant, np.zeros(cfg.n)), 0.0)
    worst = 0.0
    for _ in range(2000):
        x, _ = _box_sample(cfg, rng)
        y = x + rng.standard_normal(cfg.n) * rng.choice([1e-3, 1.0, 30.0])
        dd = np.abs(unmodeled(plant, x) - unmodeled(plant, y))
        ratio = dd / (plant.eta * np.linalg.norm(x - y))
        worst = max(worst, ratio.max())
        assert np.all(np.abs(unmodeled(plant, x)) <= plant.eta * np.linalg.norm(x) + 1e-15)
    assert worst <= 1.0 + 1e-9
    assert worst > 0.5      # the bound is not vacuous


def test_measurement_noise_within_bounds(setup):
    cfg, _, plant = setup
    rng = np.random.default_rng(4)
    x, u = _box_sample(cfg, rng)
    x_sub, y_sub, _ = plant_period(plant, x, u, np.zeros(plant.substeps, bool), rng)
    ys = np.array([measure(plant, x, rng) for _ in range(3000)])
    bound = plant.chi_bar * np.abs(x) + plant.eps_bar
    err = np.abs(ys - x)
    assert np.all(err <= bound + 1e-12)
    assert np.all(err.max(axis=0) > 0.8 * bound)
    assert np.all(np.abs(y_sub - x_sub[1:]) <= plant.chi_bar * np.abs(x_sub[1:]) + plant.eps_bar + 1e-12)
    # fresh noise per sub-step
    assert not np.allclose(ys[0], ys[1])


def test_noise_free_unattacked_plant_is_zoh(setup):
    cfg, model, plant = setup
    z = np.zeros(cfg.n)
    clean = dataclasses.replace(plant, eta=z, chi_bar=z, eps_bar=z, d_max=z)
    rng = np.random.default_rng(5)
    ts = cfg.model.tau / plant.substeps
    for _ in range(5):
        x, u = _box_sample(cfg, rng)
        x_sub, y_sub, _ = plant_period(clean, x, u, np.zeros(plant.substeps, bool), rng)
        for j in (1, plant.substeps // 2, plant.substeps):
            Aj, Bj = zoh(cfg.model.A, cfg.model.B, j * ts)
            np.testing.assert_allclose(x_sub[j], Aj @ x + Bj @ u, atol=1e-10 * (1 + np.abs(x).max()))
        np.testing.assert_allclose(x_sub[-1], model.A @ x + model.B @ u, atol=1e-9 * (1 + np.abs(x).max()))
        np.testing.assert_array_equal(y_sub, x_sub[1:])


def test_seeded_reproducible_and_polytopic_form(setup):
    cfg, model, plant = setup
    a = make_plant(cfg, model, np.random.default_rng(9))
    b = make_plant(cfg, model, np.random.default_rng(9))
    np.testing.assert_array_equal(a.V, b.V)
    x, u = np.ones(cfg.n), np.zeros(cfg.m)
    mask = np.zeros(a.substeps, bool)
    r1 = plant_period(a, x, u, mask, np.random.default_rng(0))
    r2 = plant_period(b, x, u, mask, np.random.default_rng(0))
    for p, q in zip(r1, r2):
        np.testing.assert_array_equal(p, q)
    with pytest.raises(ValueError, match="blocked_mask"):
        plant_period(a, x, u, np.zeros(a.substeps + 1, bool), np.random.default_rng(0))

    pc = load_config(CONFIGS / "bujarbaruah2021.toml")
    pm = discretize(pc)
    pp = make_plant(pc, pm, np.random.default_rng(0))
    assert pp.form == "polytopic"
    np.testing.assert_array_equal(pp.eta, 0.0)
    np.testing.assert_array_equal(pp.chi_bar, 0.0)
    np.testing.assert_array_equal(pp.d_max, pc.uncertainty.w_max)
    x = np.array([1.0, -2.0]); u = np.array([0.5])
    xs, ys, _ = plant_period(pp, x, u, np.zeros(1, bool), np.random.default_rng(0))
    w = xs[-1] - (pm.A @ x + pm.B @ u)
    assert np.all(np.abs(w) <= pc.uncertainty.w_max + 1e-12)
    np.testing.assert_array_equal(ys, xs[1:])


def test_singular_G_rejected(setup):
    cfg, model, _ = setup
    # a rotation by 2 pi / S has G = sum As^j = 0
    S = 4
    th = 2 * np.pi / S
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    fake = dataclasses.replace(model, As=rot, Bs=np.array([[0.0], [1.0]]), substeps=S)
    with pytest.raises(ValueError, match="singular"):
        make_plant(load_config(CONFIGS / "double_integrator.toml"), fake, np.random.default_rng(0))
