"""Offline infeasibility certificates of the DF problems (offline/df_certificates.py), checked independently.

For every certificate: its affine margin c0 + c'x0 equals the exact Farkas margin recomputed from its cuts
(offline/df_rows.cut + the box minimum of runtime/df_ref.farkas_margin); where it is positive the full standard-form
problem has no solution (LP margin of offline/df_rows.min_violation > 0, an LP on the auxiliary-variable form
that shares no code with the certificates); on every sampled feasible x0 it is <= 0 (the facet is a valid outer
bound); the stored float distance h0 + h'x0 has its sign. The set is complete: every sampled x0 that the LP
finds infeasible is beyond some stored facet. A pair whose region is empty gets one certificate positive on all
of X.
"""
from __future__ import annotations

import numpy as np
import pytest

from resmpc.codegen import df_tables
from resmpc.offline import df_certificates as dcert
from resmpc.offline import df_rows as dr
from resmpc.offline.qp import df_qp
from resmpc.runtime.control import df_reference as df_ref
from resmpc.runtime.control.df_reference import farkas_margin

PAIRS = [(0, 2), (0, 5), (10, 4), (16, 2), (16, 4)]
SAMPLES = 60
pytestmark = pytest.mark.slow


def _exact(rows, cert, x0):
    """Unscaled exact margin of the certificate's cuts at x0 (runtime/df_ref.stored_margin x its magnitude)."""
    D, e = cert.cuts(rows)
    rhs = e - rows.cx[cert.rows] @ x0
    mag = float(cert.y @ (1.0 + np.abs(rhs) + np.abs(D) @ np.maximum(np.abs(rows.lo), np.abs(rows.hi))))
    scaled = farkas_margin(D, rhs, cert.y, rows.lo, rows.hi)
    assert scaled == df_ref.stored_margin(rows, cert, x0)
    return scaled * mag


@pytest.fixture(scope="module")
def certs(acc):
    out = {}
    for q, T in PAIRS:
        rows = dr.df_rows(acc, acc.points[q], T)
        cs = dcert.certificates(rows, acc.x_min, acc.x_max, df_tables.SETTINGS["warm_cuts"])
        assert cs.complete and cs.lps <= dcert.MAX_LPS, (q, T)
        out[(q, T)] = rows, cs.certificates
    return out


def test_sign_mask_and_directions():
    assert dcert.sign_mask([1, -1, 1, -1]) == 0b1010
    d = dcert.directions(3, [-1, -2, -4], [1, 2, 4])
    assert d.shape == (14, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)


@pytest.mark.parametrize("q,n_t", PAIRS)
def test_certificates_are_valid(acc, certs, q, n_t):
    rows, cs = certs[(q, n_t)]
    assert cs, (q, n_t)
    for c in cs:
        assert 1 <= c.rows.size <= df_tables.SETTINGS["warm_cuts"] and np.all(c.y > 0) and np.all(np.isfinite(c.y))
    qp = df_qp(acc, acc.points[q], n_t, feedback="full", bound="paper")
    rng = np.random.default_rng(7 * q + n_t)
    lo, hi = np.asarray(acc.x_min, float), np.asarray(acc.x_max, float)
    xs = (lo + (hi - lo) * rng.random((SAMPLES, lo.size))) * rng.random((SAMPLES, 1)) ** 2
    n_cert = n_feas = 0
    for x0 in xs:
        vals = np.array([c.value(x0) for c in cs])
        dist = np.array([c.distance(x0) for c in cs])
        for c, v, d in zip(cs, vals, dist):                 # affine margin = exact margin of the cuts
            assert abs(v - _exact(rows, c, x0)) <= 1e-7 * (1.0 + abs(v)), (x0.tolist(), v)
            assert abs(v) <= 1e-6 or np.sign(d) == np.sign(v), (x0.tolist(), v, d)
        lp = dr.min_violation(qp, x0)
        if vals.max() > 1e-7:
            n_cert += 1
            assert lp > 0, (x0.tolist(), vals.max(), lp)     # certified => infeasible (independent LP)
        if lp < -1e-7:
            n_feas += 1
            assert vals.max() <= 1e-7, (x0.tolist(), vals.max())
        if lp > 1e-6:                                        # complete: every infeasible x0 is beyond a facet
            assert dist.max() > 0.0, (x0.tolist(), lp, dist.max())
    if len(cs) == 1 and n_feas == 0:                         # empty region: one certificate over all of X
        corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(lo.size, -1).T
        assert min(cs[0].value(x) for x in corners) > 0
    else:
        assert n_feas > 0 and n_cert > 0, (n_feas, n_cert)
    print(f"(q={q}, N_t={n_t}): {len(cs)} certificates, {n_cert} of {SAMPLES} x0 certified, {n_feas} feasible")



@pytest.mark.parametrize("q,n_t", [(0, 5), (16, 2)])
def test_python_solver_uses_certificates(acc, certs, q, n_t):
    """runtime/df_ref.solve(certificates=...) mirrors the C: beyond a stored facet the first relaxation (its
    cuts) is infeasible, with a checked Farkas margin; the verdict is the one without certificates (or that one
    is at tolerance level: solver_error), and so is u0."""
    rows, cs = certs[(q, n_t)]
    rng = np.random.default_rng(3)
    lo, hi = np.asarray(acc.x_min, float), np.asarray(acc.x_max, float)
    n_beyond = 0
    for x0 in lo + (hi - lo) * rng.random((15, lo.size)):
        a = df_ref.solve(rows, x0, certificates=cs)
        b = df_ref.solve(rows, x0)
        if max(c.distance(x0) for c in cs) > 1e-6:
            n_beyond += 1
            assert a.status == "infeasible" and a.rounds == 1 and a.farkas > df_ref.DEFAULTS.farkas_tol
            assert b.status in ("infeasible", "solver_error"), b.status
        else:
            assert a.status == b.status
            if a.status == "ok":
                assert np.allclose(a.v, b.v, rtol=0, atol=1e-8 * (1 + np.abs(b.v).max()))
    assert n_beyond > 0
