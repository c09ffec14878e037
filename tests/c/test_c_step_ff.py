"""resmpc_step / resmpc_control with the fixed-feedback horizons (the ECU-sized library: clip + FF).

Library built with RESMPC_WITH_DF=OFF, RESMPC_WITH_FF=ON: its default feedback is "fixed", so
resmpc_step and resmpc_control solve N_t = 1..N with N_t >= 2 on DAQP.
(a) resmpc_step = ReferenceSolver(feedback="fixed").solve on seeded x0 per certified q.
(b) closed loop --backend c vs --backend python with --feedback fixed, oracle and detector mode.
"""
from __future__ import annotations

import numpy as np
import pytest

import cbuild
from resmpc.runtime.control.reference import ReferenceSolver

pytestmark = [pytest.mark.c, pytest.mark.slow]

REPO = cbuild.REPO


@pytest.fixture(scope="session")
def cff(acc, acc_sets_path, tmp_path_factory):
    cbuild.need_toolchain()
    daqp = sorted((REPO / "build" / "daqp_sdist").glob("daqp-*/csrc/src/daqp.c"))
    if not daqp:
        pytest.fail("DAQP sources missing: run `make setup` (make daqp downloads the sdist into build/daqp_sdist)")
    from resmpc.codegen.generate import generate_c
    work = tmp_path_factory.mktemp("c_ff_step")
    gen, bdir = work / "generated_c", work / "build"
    generate_c(acc_sets_path, gen, feedback="fixed")
    from resmpc.codegen import build
    build.build(gen, bdir, feedback=("fixed",), tests=False)      # DF OFF, FF ON, no C unit tests
    from resmpc.runtime.control.cbinding import CLibrary
    lib = CLibrary(bdir / "libresmpc.so")
    assert lib.has_ff and not lib.has_df and lib.default_feedback == "fixed"
    return lib


def test_step_fixed_equals_reference(acc, cff):
    ref = ReferenceSolver(acc, feedback="fixed")
    rng = np.random.default_rng(8)
    lo, hi = acc.x_min, acc.x_max
    n_cmp = n_multi = 0
    worst = 0.0
    for p in acc.certified:
        xs = np.vstack([0.15 * (lo + (hi - lo) * rng.random((25, acc.n))), lo + (hi - lo) * rng.random((15, acc.n))])
        for x in xs:
            c = cff.step(p.q, x, raise_errors=False)
            r = ref.solve(p.q, x)
            assert (c.status == 2) == (r.status == "fallback"), (p.q, x, c, r.status)
            if r.status == "fallback":
                continue
            n_cmp += 1
            n_multi += r.n_t > 1
            err = abs(c.u[0] - r.u[0]) / (1 + abs(r.u[0]))
            worst = max(worst, err)
            assert err <= 1e-6, (p.q, x, c.u, r.u)
            assert abs(c.cost - r.cost) <= 1e-6 * abs(r.cost)
            if c.n_t != r.n_t:    # only a near-tie between horizons may pick another N_t
                assert abs(c.cost_h[r.n_t - 1] - c.cost) <= 1e-8 * (1 + abs(c.cost)), (p.q, x, c, r.n_t)
    print(f"FF step vs reference: {n_cmp} feasible steps ({n_multi} with N_t > 1 chosen), max |du| rel {worst:.2e}")
    assert n_cmp >= 100


@pytest.mark.parametrize("mode", ["oracle", "detector"])
def test_closed_loop_fixed_c_equals_python(mode, acc, cff, configs_dir, tmp_path):
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    cfg = load_config(configs_dir / "acc.toml")
    out = {}
    for backend in ("python", "c"):
        out[backend] = run_simulation(cfg, acc, controller="resilient", scenario="nominal", runs=2, seed=6,
                                      out=tmp_path / backend, t_final=6.0, feedback="fixed", backend=backend,
                                      lib_path=cff.path, progress=None, mode=mode)
    assert out["c"]["horizons"] == [1, 2, 3, 4, 5]
    assert out["c"]["n_t_histogram"] == out["python"]["n_t_histogram"]
    cbuild.assert_same_traces(tmp_path / "python", tmp_path / "c", 2)
