"""Independent verification of every certified terminal set X_N^q in sets.json.

The checker (tests/offline/invariance_check.py) does not use the builder's polytope,
terminal-set or gain code: it rebuilds the vertex closed loops from the
artefact's A, B, K, dA_vertices, dB_vertices, enumerates vertices with
pycddlib (the builder uses Qhull) and, separately, solves one HiGHS LP per
(facet, vertex pair). Tolerance: invariance_check.TOL = 1e-6 in x units (rows
unit-normalized), see the comment there.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import invariance_check as ic  # noqa: E402

TOL = ic.TOL
AGREE = 1e-7          # |LP max - vertex max| per (facet, pair), relative to max(1, |h|)


def _art(path) -> ic.Artefact:
    return ic.load(path)


@pytest.fixture(scope="module")
def acc(acc_sets_path):
    return _art(acc_sets_path)


@pytest.fixture(scope="module")
def di(di_sets_path):
    return _art(di_sets_path)


@pytest.fixture(scope="module")
def bj(bj_sets_path):
    return _art(bj_sets_path)


@pytest.fixture(scope="module")
def vertex_reports(acc, di, bj):
    """(a) exact vertex-based check of every certified q of the three configs."""
    return {name: {p.q: ic.check_vertices(art, p) for p in art.certified}
            for name, art in (("acc", acc), ("di", di), ("bj", bj))}


@pytest.fixture(params=["acc", "di", "bj"])
def name_art(request, acc, di, bj):
    return request.param, {"acc": acc, "di": di, "bj": bj}[request.param]


# ---------------------------------------------------------------- the checker itself

def _toy(Acl_scale, delta, rot=0.0):
    """A 1-point artefact: x+ = s R(rot) x + d on the box [-1, 1]^2 (K = 0)."""
    c, s = np.cos(rot), np.sin(rot)
    A = Acl_scale * np.array([[c, -s], [s, c]])
    H = np.vstack([np.eye(2), -np.eye(2)])
    p = ic.PointData(0, 0.0, 0.0, True, np.zeros((1, 2)), np.asarray(delta, float),
                     np.zeros((1, 2, 2)), np.zeros((1, 2, 1)), H, np.ones(4), None, None)
    art = ic.Artefact(A, np.zeros((2, 1)), -2 * np.ones(2), 2 * np.ones(2), -np.ones(1), np.ones(1),
                      [p], {})
    return art, p


@pytest.mark.parametrize("check", [ic.check_vertices, ic.check_lp])
def test_checker_known_answers(check):
    # 0.5 x + d with |d| <= 0.5 maps [-1,1]^2 into itself exactly (residual 0) ...
    art, p = _toy(0.5, [0.5, 0.5])
    r = check(art, p)
    assert r.violations() == [] and abs(r.worst_invariance) < 1e-12
    # ... and not for |d| <= 0.5 + 1e-5 (residual exactly 1e-5)
    art, p = _toy(0.5, [0.5 + 1e-5, 0.5])
    r = check(art, p)
    assert r.worst_invariance == pytest.approx(1e-5, abs=1e-10) and r.violations()
    # a contraction by 0.9 rotated by 45 deg is not invariant on a box: 0.9*sqrt(2) > 1
    art, p = _toy(0.9, [0.0, 0.0], rot=np.pi / 4)
    r = check(art, p)
    assert r.worst_invariance == pytest.approx(0.9 * np.sqrt(2) - 1, abs=1e-9)
    assert any("not robustly invariant" in v for v in r.violations())


def test_checker_closed_loop_order():
    A, B, K = np.eye(2), np.array([[0.0], [1.0]]), np.array([[-1.0, -2.0]])
    dA = np.array([np.zeros((2, 2)), 0.1 * np.eye(2)])
    dB = np.array([np.zeros((2, 1)), np.array([[0.5], [0.0]]), np.array([[0.0], [0.2]])])
    M = ic.closed_loops(A, B, K, dA, dB)
    assert M.shape == (6, 2, 2)
    np.testing.assert_allclose(M[1 * 3 + 2], A + 0.1 * np.eye(2) + (B + [[0.0], [0.2]]) @ K)
    np.testing.assert_allclose(M[0], A + B @ K)


def test_cdd_rejects_unbounded():
    with pytest.raises(AssertionError, match="unbounded"):
        ic.cdd_vertices(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 1.0]))


# ---------------------------------------------------------------- artefact sets

def test_certified_points_exist_and_rows_unit(name_art):
    name, art = name_art
    assert art.certified, f"{name}: no certified grid point"
    for p in art.certified:
        assert p.H.shape[0] == len(p.h) >= art.A.shape[0] + 1
        np.testing.assert_allclose(np.linalg.norm(p.H, axis=1), 1.0, atol=1e-9,
                                   err_msg=f"{name} q={p.q}: rows of H are not unit-normalized")
        assert p.builder_tol is not None and 0 < p.builder_tol <= 1e-6
        assert len(p.delta) == art.A.shape[0] and np.all(p.delta >= 0)


def test_vertex_check_every_certified_set(name_art, vertex_reports):
    """(a) invariance for every facet x every vertex pair, and containment in {x in X: Kx in U}."""
    name, art = name_art
    reps = vertex_reports[name]
    assert len(reps) == len(art.certified)
    bad = [v for r in reps.values() for v in r.violations()]
    worst = max(r.worst_invariance for r in reps.values())
    print(f"{name}: {len(reps)} certified sets, worst invariance residual {worst:.3g}, "
          f"worst containment residual {max(r.worst_containment for r in reps.values()):.3g}")
    assert not bad, "\n".join(bad)
    for p in art.certified:
        assert reps[p.q].invariance.shape == (len(p.h), len(p.dA) * len(p.dB))


def test_cdd_vertices_agree_with_builder_vertices(name_art):
    """conv(vertices shipped in the artefact) = {H x <= h}: Hausdorff distance via support functions.

    Point-to-point matching is the wrong metric: near-degenerate vertices (4+ rows
    almost through one point, e.g. ACC q = 13) move by ~1e-4 under 1e-8 changes of h.
    The Hausdorff distance of two convex bodies is max over unit c of the difference of
    their support functions; we evaluate it on every row of H and 500 random directions.
    """
    name, art = name_art
    rng = np.random.default_rng(7)
    n = art.A.shape[0]
    for p in art.certified:
        V = ic.cdd_vertices(p.H, p.h)
        W = p.builder_vertices
        assert W is not None and len(W) >= n + 1
        scale = max(1.0, float(np.max(np.abs(p.h))))
        # every shipped vertex lies in {H x <= h}
        assert (W @ p.H.T - p.h).max() <= 1e-7 * scale
        C = rng.normal(size=(500, n))
        C = np.vstack([p.H, C / np.linalg.norm(C, axis=1, keepdims=True)])
        gap = np.abs((V @ C.T).max(axis=0) - (W @ C.T).max(axis=0)).max()
        assert gap <= 1e-6 * scale, f"{name} q={p.q}: Hausdorff distance >= {gap:.3g}"


def _lp_vs_vertex(art, p, rep_v, facets):
    rep_l = ic.check_lp(art, p, facets=facets)
    assert not rep_l.violations(), "\n".join(rep_l.violations())
    scale = np.maximum(1.0, np.abs(p.h[facets]))[:, None]
    diff = np.abs(rep_l.invariance - rep_v.invariance[facets]) / scale
    assert diff.max() <= AGREE, f"q={p.q}: LP and vertex maxima disagree by {diff.max():.3g}"
    np.testing.assert_allclose(rep_l.containment, rep_v.containment, atol=AGREE * 100)
    return rep_l


@pytest.mark.parametrize("name", ["di", "bj"])
def test_lp_check_all_facets_two_state(name, di, bj, vertex_reports):
    """(b)+(c): one LP per facet x vertex pair on the 2-state configs; agrees with (a)."""
    art = {"di": di, "bj": bj}[name]
    n_lp = 0
    for p in art.certified:
        _lp_vs_vertex(art, p, vertex_reports[name][p.q], np.arange(len(p.h)))
        n_lp += len(p.h) * len(p.dA) * len(p.dB)
    print(f"{name}: {n_lp} invariance LPs")


def test_lp_check_acc_subset(acc, vertex_reports):
    """(b)+(c) on ACC: 3 grid points (incl. the one with most facets), 40 seeded facets each."""
    rng = np.random.default_rng(20240607)
    cert = acc.certified
    biggest = max(cert, key=lambda p: len(p.h))
    others = [p for p in cert if p.q != biggest.q]
    chosen = [biggest] + [others[i] for i in rng.choice(len(others), size=min(2, len(others)),
                                                         replace=False)]
    for p in chosen:
        facets = np.sort(rng.choice(len(p.h), size=min(40, len(p.h)), replace=False))
        _lp_vs_vertex(acc, p, vertex_reports["acc"][p.q], facets)


def test_lp_containment_every_certified_set(name_art, vertex_reports):
    """X_N^q inside {x in X : K_q x in U} by LP over {H x <= h} (no vertices)."""
    name, art = name_art
    for p in art.certified:
        G, g = ic.box_rows(art, p.K)
        res = np.array([ic.lp_max(p.H, p.h, G[j]) - g[j] for j in range(len(g))])
        assert res.max() <= TOL, f"{name} q={p.q}: leaves the constraint set by {res.max():.3g}"
        np.testing.assert_allclose(res, vertex_reports[name][p.q].containment, atol=1e-6)


def test_origin_interior_bounded_nonempty(name_art):
    name, art = name_art
    n = art.A.shape[0]
    for p in art.certified:
        # origin in the interior: with unit rows, min h is the radius of the largest
        # ball centred at 0 inside the set; demand a margin far above the tolerances
        assert p.h.min() > 1e-3 * max(1.0, p.h.max()), f"{name} q={p.q}: min h = {p.h.min():.3g}"
        assert np.all(p.H @ np.zeros(n) < p.h)
        r = ic.chebyshev_radius(p.H, p.h)
        assert 0 < r < np.inf and r >= p.h.min() - 1e-9
        # bounded: every coordinate bounded in both directions by LP over {Hx <= h} alone
        for j in range(n):
            e = np.eye(n)[j]
            assert np.isfinite(ic.lp_max(p.H, p.h, e)) and np.isfinite(ic.lp_max(p.H, p.h, -e))
        V = ic.cdd_vertices(p.H, p.h)
        assert len(V) >= n + 1 and np.linalg.matrix_rank(V[1:] - V[0]) == n


# ---------------------------------------------------------------- negative tests

def _enlargement_by_dropping(p, i):
    keep = np.arange(len(p.h)) != i
    return ic.lp_max(p.H[keep], p.h[keep], p.H[i]) - p.h[i], keep


@pytest.mark.parametrize("name", ["acc", "di"])
def test_checker_detects_enlarged_set(name, acc, di):
    """A strict enlargement of a maximal RPI set must be caught (it leaves the
    constraint set or is not invariant, since the MRPI contains every RPI subset)."""
    art = {"acc": acc, "di": di}[name]
    p = max(art.certified, key=lambda p: len(p.h))
    # (1) scale h by 1.05
    rv = ic.check_vertices(art, p, h=1.05 * p.h)
    assert rv.violations(), "enlarged set passed the vertex check"
    rl = ic.check_lp(art, p, facets=np.argsort(rv.invariance.max(axis=1))[-5:], h=1.05 * p.h)
    assert rl.violations(), "enlarged set passed the LP check"
    # (2) drop the facet whose removal enlarges the set most
    grow = [_enlargement_by_dropping(p, i)[0] for i in range(len(p.h))]
    i = int(np.argmax(grow))
    assert grow[i] > 1e-3
    keep = _enlargement_by_dropping(p, i)[1]
    rv = ic.check_vertices(art, p, H=p.H[keep], h=p.h[keep])
    assert rv.violations(), f"set with facet {i} dropped passed the vertex check"


@pytest.mark.slow
def test_checker_detects_larger_disturbance(di):
    """Invariance itself (not containment) fails when delta is inflated."""
    p = max(di.certified, key=lambda p: len(p.h))
    r = ic.check_vertices(di, p, delta=3.0 * p.delta)
    assert r.worst_invariance > 10 * TOL
    r2 = ic.check_lp(di, p, delta=3.0 * p.delta)
    assert r2.worst_invariance == pytest.approx(r.worst_invariance, abs=1e-7)
    # and so does a 3x larger input-matrix uncertainty Pi_B
    q = max(di.certified, key=lambda p: len(p.h))
    dB = q.dB * 3.0
    pp = ic.PointData(q.q, q.omega, q.ynorm, True, q.K, q.delta, q.dA, dB, q.H, q.h, None, None)
    assert ic.check_vertices(di, pp).worst_invariance > TOL
