"""The DoS layer is one producer of the user-given (polytopic) uncertainty form.

Feeding a DoS grid point's own Pi_A, Pi_B(q), delta_q and wbar_q back through
`uncertainty.form = "polytopic"` must give the same gain, terminal set and
online problems: the offline engine, the QPs and the runtime run unchanged on
both forms (issue 7).
"""
import dataclasses

import numpy as np
import pytest

from resmpc.offline.artifact import parse_sets
from resmpc.offline.compute import sets_document
from resmpc.offline.config import PolytopicUncertaintyConfig, load_config
from resmpc.offline.grid import run_grid
from resmpc.offline.qp import df_qp
from resmpc.runtime.control.reference import ReferenceSolver


@pytest.mark.slow
@pytest.mark.parametrize("q", [0, 4])
def test_dos_point_equals_its_polytopic_form(q):
    cfg = load_config("configs/double_integrator.toml")
    model, res = run_grid(cfg, jobs=1, progress=None)
    r = res[q]
    assert r.certified
    poly = PolytopicUncertaintyConfig(r.unc.dA, r.unc.dB, r.unc.delta, r.unc.wbar)
    # the polytopic point has omega = 0, so design the same LQR gain by giving it explicitly
    gain = dataclasses.replace(cfg.gain, design="given", K=r.gain.K)
    pcfg = dataclasses.replace(cfg, uncertainty=poly, gain=gain)
    pmodel, pres = run_grid(pcfg, jobs=1, progress=None)
    assert len(pres) == 1 and pres[0].certified
    t, pt = r.terminal, pres[0].terminal
    np.testing.assert_array_equal(pt.H, t.H)
    np.testing.assert_array_equal(pt.h, t.h)
    np.testing.assert_array_equal(pres[0].gain.QN, r.gain.QN)

    dos = parse_sets(sets_document(cfg, model, res))
    pol = parse_sets(sets_document(pcfg, pmodel, pres))
    for n_t in (2, 3):
        a, b = df_qp(dos, dos.points[q], n_t), df_qp(pol, pol.points[0], n_t)
        assert (a.A != b.A).nnz == 0 and (a.P != b.P).nnz == 0
        np.testing.assert_array_equal(a.u0, b.u0)
    sa, sb = ReferenceSolver(dos), ReferenceSolver(pol)
    oks = 0
    for x0 in np.random.default_rng(q).uniform(0.3 * dos.x_min, 0.3 * dos.x_max, (15, dos.n)):
        ra, rb = sa.solve(q, x0), sb.solve(0, x0)
        assert ra.status == rb.status and ra.n_t == rb.n_t
        np.testing.assert_allclose(ra.u, rb.u, rtol=1e-9, atol=1e-12)
        oks += ra.status == "ok"
    assert oks >= 3
