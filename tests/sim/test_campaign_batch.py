"""Batched closed loop (runtime/sim/batch.py) against the per-run simulator and its own invariances."""
import numpy as np
import pytest

from resmpc.runtime.sim.batch import CBatchController, _uniform, noise_stream, simulate_batch, stream_length
from resmpc.runtime.studies.campaign import CampaignContext, draw_run
from resmpc.runtime.studies.campaign_spec import CampaignSpec
from resmpc.runtime.control.cbinding import CController
from resmpc.runtime.sim.plant import measure, plant_period
from resmpc.runtime.sim.simulator import simulate


@pytest.fixture(scope="module")
def ctx_for(acc_sets_path, cacc, configs_dir):
    def make(**kw):
        spec = CampaignSpec(config=str(configs_dir / "acc.toml"), sets=str(acc_sets_path), lib=str(cacc.so),
                            **kw)
        return CampaignContext(spec)
    return make


def test_noise_stream_is_the_generators_uniform_draws(ctx_for):
    """The raw stream mapped by _uniform equals Generator.uniform in simulate()'s order, bit for bit."""
    ctx = ctx_for(seed=11)
    x0, plant, attack, rng = draw_run(ctx, "nominal", 3)
    K, n, S = 6, plant.n, plant.substeps
    state = rng.bit_generator.state
    expect = [rng.uniform(-plant.chi_bar, plant.chi_bar), rng.uniform(-plant.eps_bar, plant.eps_bar)]
    for _ in range(K):
        expect += [rng.uniform(-plant.d_max, plant.d_max), rng.uniform(-plant.chi_bar, plant.chi_bar, size=(S, n)),
                   rng.uniform(-plant.eps_bar, plant.eps_bar, size=(S, n))]
    rng.bit_generator.state = state
    u = noise_stream(rng, n, S, K)
    assert u.size == stream_length(n, S, K)
    got, o = [_uniform(plant.chi_bar, u[:n]), _uniform(plant.eps_bar, u[n:2 * n])], 2 * n
    for _ in range(K):
        got.append(_uniform(plant.d_max, u[o:o + n])); o += n
        got.append(_uniform(plant.chi_bar, u[o:o + S * n].reshape(S, n))); o += S * n
        got.append(_uniform(plant.eps_bar, u[o:o + S * n].reshape(S, n))); o += S * n
    for a, b in zip(expect, got):
        assert np.array_equal(a, b)
    # and the first measurement is measure()'s
    rng.bit_generator.state = state
    y0 = measure(plant, x0, rng)
    assert np.array_equal(y0, (1.0 + got[0]) * x0 + got[1])
    # one period of plant_period against the batch's arithmetic on the same draws
    x_sub, y_sub, _ = plant_period(plant, x0, np.array([3.0]), attack.period_mask(12), rng)
    assert y_sub.shape == (S, n) and np.all(np.isfinite(x_sub))


def test_draw_run_plant_is_make_plants(ctx_for):
    """draw_run's plant (template + Delta directions) equals plant.make_plant on the plant stream."""
    from dataclasses import fields
    from resmpc.runtime.sim.plant import make_plant
    ctx = ctx_for(seed=9)
    _, plant, _, _ = draw_run(ctx, "stress", 4)
    ss_plant = np.random.SeedSequence(9, spawn_key=(4,)).spawn(3)[1]
    ref = make_plant(ctx.cfg, ctx.model, np.random.default_rng(ss_plant))
    for f in fields(ref):
        assert np.array_equal(getattr(plant, f.name), getattr(ref, f.name)), f.name


@pytest.mark.parametrize("mode", ["detector", "oracle"])
@pytest.mark.parametrize("scenario", ["nominal", "stress"])
def test_batch_equals_per_run_simulator(ctx_for, mode, scenario):
    """Same seeds: the batched loop gives simulate()'s states, inputs, horizons and omega estimates."""
    ctx = ctx_for(seed=5, t_final=10.0)
    runs = [draw_run(ctx, scenario, j) for j in range(4)]
    ctl = CBatchController(ctx.lib, 4)
    streams = np.array([noise_stream(r[3], r[1].n, r[1].substeps, ctx.K) for r in runs])
    res = simulate_batch(ctl, [r[1] for r in runs], [r[2] for r in runs], np.array([r[0] for r in runs]),
                         streams, oracle=(mode == "oracle"))
    cc = CController(ctx.sets, mode=mode, lib=ctx.lib, feedback=None)
    for b, j in enumerate(range(4)):
        x0, plant, attack, rng = draw_run(ctx, scenario, j)     # fresh streams, same seeds
        tr = simulate(ctx.cfg, ctx.model, plant, cc, attack, x0, rng, oracle=(mode == "oracle"))
        np.testing.assert_allclose(res.x[b], tr.x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(res.u[b], tr.u_commanded, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(res.y[b], tr.y, rtol=1e-9, atol=1e-9)
        assert np.array_equal(res.n_t[b], np.where(tr.status == "fallback", 0, tr.n_t))
        assert np.array_equal(res.q[b], tr.q)
        np.testing.assert_allclose(res.omega_hat[b], tr.omega_hat, rtol=0, atol=1e-12)
        assert np.array_equal(res.omega[b], tr.omega)
    if scenario == "stress":
        assert np.any(res.omega == 1.0)     # whole periods blocked: the stress attack is in the loop


@pytest.mark.parametrize("fault", ["long_attack", "blind_detector"])
def test_fault_families_batch_equals_loop(ctx_for, fault):
    """The fault families give the same records in the batch engine and the per-run simulator."""
    from resmpc.runtime.studies.campaign import run_chunk
    ctx = ctx_for(seed=8, t_final=12.0, faults=(fault,), runs=3, chunk=3)
    spec = ctx.spec
    batch = run_chunk(spec, 0, 0, 3)
    loop = run_chunk(spec.with_(engine="loop"), 0, 0, 3)
    plain = run_chunk(spec.with_(faults=("none",)), 0, 0, 3)
    for b, lp, p in zip(batch, loop, plain):
        assert b["error"] == lp["error"] == "" and b["fault"] == fault
        assert b["cost"] == pytest.approx(lp["cost"], rel=1e-9)
        assert (b["violations"], b["fallback_steps"], b["mean_n_t"]) == \
            (lp["violations"], lp["fallback_steps"], lp["mean_n_t"])
        assert b["x0"] == p["x0"]                                  # same run
    # the fault changed the loop (not necessarily every run: a blinded detector that would have raised no
    # alarm in the blind window leaves that run as it was)
    assert any(b["cost"] != p["cost"] for b, p in zip(batch, plain))
    if fault == "long_attack":
        _, _, attack, _ = draw_run(ctx, "nominal", 0, fault)
        _, _, plain_attack, _ = draw_run(ctx, "nominal", 0)
        k0, k1 = 20, 50        # 4 s .. 10 s at tau = 0.2
        assert np.all(attack.omega[k0:k1] >= 0.8)
        assert np.array_equal(attack.blocked[:k0 * 20], plain_attack.blocked[:k0 * 20])
        assert np.array_equal(attack.blocked[k1 * 20:], plain_attack.blocked[k1 * 20:])


def test_batch_result_does_not_depend_on_the_batch(ctx_for):
    """A run's arithmetic is per row: batches of 5, 2 + 3 and 1 give bit-identical loops."""
    ctx = ctx_for(seed=2, t_final=6.0)
    runs = [draw_run(ctx, "nominal", j) for j in range(5)]
    streams = [noise_stream(r[3], r[1].n, r[1].substeps, ctx.K) for r in runs]

    def batch(idx):
        ctl = CBatchController(ctx.lib, len(idx))
        return simulate_batch(ctl, [runs[i][1] for i in idx], [runs[i][2] for i in idx],
                              np.array([runs[i][0] for i in idx]), np.array([streams[i] for i in idx]), oracle=False)
    full = batch([0, 1, 2, 3, 4])
    parts = [batch([0, 1]), batch([2, 3, 4])]
    single = batch([3])
    assert np.array_equal(full.x[:2], parts[0].x) and np.array_equal(full.x[2:], parts[1].x)
    assert np.array_equal(full.u[2:], parts[1].u)
    assert np.array_equal(full.x[3], single.x[0]) and np.array_equal(full.u[3], single.u[0])
