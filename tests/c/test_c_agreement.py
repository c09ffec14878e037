"""The generated C controller against the Python reference (ACC, N_t = 1).

(a) resmpc_solve(q, 1, x0) vs offline/qp.py clip_solve for every certified q on >= 200
    seeded x0 in X (near the origin, uniform in X, the corners): same verdict,
    |u_C - u_ref| <= 1e-6 (1 + |u_ref|), cost within 1e-6 relative.
(b) resmpc_step (library built without the DF solvers) = ReferenceSolver(horizons=[1]).solve,
    including the fallback and the input errors.
(g) closed loop `--backend c` vs `--backend python` (horizons [1]): same trajectories.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cbuild
from resmpc.offline import qp as qpmod
from resmpc.runtime.control.reference import ReferenceSolver, StateOutsideX

pytestmark = [pytest.mark.c, pytest.mark.slow]


def _states(sets, rng, n_each=100):
    lo, hi = sets.x_min, sets.x_max
    near = 0.1 * (lo + (hi - lo) * rng.random((n_each, sets.n)))
    box = lo + (hi - lo) * rng.random((n_each, sets.n))
    corners = np.array([[hi[s] if (i >> s) & 1 else lo[s] for s in range(sets.n)] for i in range(2 ** sets.n)])
    return np.vstack([near, box, corners])


def test_library_matches_sets(acc, clib, di):
    assert (clib.n, clib.m, clib.nq, clib.N) == (acc.n, acc.m, len(acc.points), acc.N)
    assert clib.has_df is False and clib.horizons == [1]
    assert clib.certified.tolist() == [p.certified for p in acc.points]
    np.testing.assert_array_equal(clib.x_min, acc.x_min)
    np.testing.assert_array_equal(clib.u_max, acc.u_max)
    clib.check_sets(acc)
    with pytest.raises(ValueError, match="other sets"):
        clib.check_sets(di)


def test_clip_agrees_with_reference(acc, clib):
    rng = np.random.default_rng(20240601)
    n_ok = n_inf = 0
    for p in acc.certified:
        vc = qpmod.vertex_clip(acc, p)
        X = _states(acc, rng)
        assert len(X) >= 200
        for x in X:
            ref = qpmod.clip_solve(vc, x)
            c = clib.solve(p.q, 1, x)
            assert (c.status == 0) == ref.feasible, (p.q, x, c, ref)
            if ref.feasible:
                n_ok += 1
                assert abs(c.u[0] - ref.v) <= 1e-6 * (1 + abs(ref.v)), (p.q, x, c.u, ref.v)
                assert abs(c.cost - ref.cost) <= 1e-6 * max(1.0, abs(ref.cost)), (p.q, x, c.cost, ref.cost)
                assert c.iterations == 0
            else:
                n_inf += 1
                assert c.status == 1 and c.cost == 0.0
                u_fb = np.clip(p.K @ x, acc.u_min, acc.u_max)
                np.testing.assert_allclose(c.u, u_fb, rtol=1e-12, atol=1e-12)
    assert n_ok > 500 and n_inf > 500, (n_ok, n_inf)


def test_step_equals_reference_n1(acc, clib):
    ref = ReferenceSolver(acc, horizons=[1])
    rng = np.random.default_rng(5)
    kinds = set()
    for p in acc.certified:
        for x in _states(acc, rng, n_each=30):
            r = ref.solve(p.q, x)
            c = clib.step(p.q, x)
            kinds.add(r.status)
            assert c.name == ("RESMPC_OK" if r.status == "ok" else "RESMPC_FALLBACK"), (p.q, x, r.status, c)
            assert c.n_t == r.n_t and c.q == p.q
            np.testing.assert_allclose(c.u, r.u, rtol=1e-6, atol=1e-6)
            if r.status == "ok":
                assert abs(c.cost - r.cost) <= 1e-6 * max(1.0, abs(r.cost))
            assert c.status_h[1:] == (6,) * (acc.N - 1)       # N_t >= 2 not built: RESMPC_ERR_BAD_HORIZON
    assert kinds == {"ok", "fallback"}


def test_input_errors_match_reference(acc, clib):
    from resmpc.runtime.control.cbinding import ResmpcError
    ref = ReferenceSolver(acc, horizons=[1])
    q = acc.certified[-1].q
    x_out = acc.x_max + np.array([1.0, 0.0, 0.0])
    with pytest.raises(StateOutsideX):
        ref.solve(q, x_out)
    with pytest.raises(ResmpcError) as e:
        clib.step(q, x_out)
    assert e.value.status == 4 and e.value.name == "RESMPC_ERR_OUTSIDE_X"
    np.testing.assert_allclose(e.value.u, np.clip(acc.points[q].K @ x_out, acc.u_min, acc.u_max))
    for bad in (np.nan, np.inf, -np.inf):
        x = np.array([0.0, bad, 0.0])
        with pytest.raises(ValueError):
            ref.solve(q, x)
        with pytest.raises(ResmpcError) as e:
            clib.step(q, x)
        assert e.value.status == 3 and np.all(np.isfinite(e.value.u))
        assert np.all((e.value.u >= acc.u_min) & (e.value.u <= acc.u_max))
    uncert = next(p.q for p in acc.points if not p.certified)
    for qq in (-1, len(acc.points), uncert):
        with pytest.raises(ResmpcError) as e:
            clib.step(qq, np.zeros(3))
        assert e.value.status == 5
    with pytest.raises(ResmpcError) as e:
        clib.solve(q, 2, np.zeros(3))
    assert e.value.name == "RESMPC_ERR_BAD_HORIZON"
    r = clib.solve(q, 2, np.zeros(3), raise_errors=False)
    assert r.status == 6 and r.name == "RESMPC_ERR_BAD_HORIZON"
    with pytest.raises(ValueError):
        clib.step(q, np.zeros(4))
    # a non-contiguous / non-float64 x0 is converted; a C-contiguous float64 one is passed as is
    x = np.zeros((3, 2))[:, 0]
    assert clib.step(q, x).status == 0 and clib.step(q, [0, 0, 0]).status == 0


def test_controller_rejects_missing_horizons(acc, cacc):
    from resmpc.runtime.control.cbinding import CController
    with pytest.raises(ValueError, match="RESMPC_WITH_DF"):
        CController(acc, horizons=[1, 2], lib_path=cacc.so)
    assert CController(acc, lib_path=cacc.so).horizons == [1]


def test_closed_loop_c_equals_python(acc, cacc, configs_dir, tmp_path):
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    from resmpc.runtime.sim.simulator import load_trace_npz
    cfg = load_config(configs_dir / "acc.toml")
    out = {}
    for backend in ("python", "c"):
        out[backend] = run_simulation(cfg, acc, controller="resilient", scenario="stress", runs=3, seed=11,
                                      out=tmp_path / backend, t_final=20.0, horizons=[1], backend=backend,
                                      lib_path=cacc.so, progress=None)
    assert out["c"]["backend"] == "c" and out["c"]["horizons"] == [1]
    assert out["c"]["n_t_histogram"] == out["python"]["n_t_histogram"]
    assert out["c"]["status_counts"] == out["python"]["status_counts"]
    cbuild.assert_same_traces(tmp_path / "python", tmp_path / "c", 3)
    for i in range(3):
        a, b = load_trace_npz(tmp_path / "python" / f"run_{i:03d}.npz"), load_trace_npz(tmp_path / "c" / f"run_{i:03d}.npz")
        np.testing.assert_array_equal(b.n_t, a.n_t)
        assert list(b.status) == list(a.status)
    assert abs(out["c"]["mean_cost"] - out["python"]["mean_cost"]) <= 1e-6 * abs(out["python"]["mean_cost"])


def test_simulate_cli_backend_c(acc_sets_path, cacc, configs_dir, tmp_path):
    r = subprocess.run([sys.executable, "-m", "resmpc.runtime.cli", "simulate", "--config", str(configs_dir / "acc.toml"),
                        "--controller", "resilient", "--sets", str(acc_sets_path), "--runs", "1", "--seed", "2",
                        "--t-final", "5", "--out", str(tmp_path / "sim"), "--backend", "c", "--lib", str(cacc.so),
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    import json
    s = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert s["backend"] == "c" and s["horizons"] == [1]
