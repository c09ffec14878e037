"""resmpc.offline.polytope on sets with known answers (vertices, facets, volume, Chebyshev ball)."""
import itertools
import math

import numpy as np
import pytest

from resmpc.offline import polytope as pt


def _same_points(V, W, tol=1e-9):
    V, W = np.atleast_2d(V), np.atleast_2d(W)
    assert V.shape == W.shape, f"{V.shape} vs {W.shape}"
    D = np.linalg.norm(V[:, None, :] - W[None, :, :], axis=2)
    assert D.min(axis=1).max() <= tol and D.min(axis=0).max() <= tol


def _same_rows(H, h, G, g, tol=1e-9):
    """Same set of (unit row, rhs) pairs, order-free."""
    A, B = np.column_stack([H, h]), np.column_stack([G, g])
    _same_points(A, B, tol)


def _corners(lo, hi):
    return np.array([np.where(np.array(s) == 1, hi, lo) for s in itertools.product((0, 1), repeat=len(lo))])


def _rot(t):
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


BOXES = [
    (np.array([-1.0, -3.0]), np.array([2.0, 5.0])),
    (np.array([-1.0, -2.0, -0.5]), np.array([1.0, 4.0, 0.5])),
    (np.array([-5e-4, -500.0]), np.array([5e-4, 500.0])),        # widths 1e-3 and 1e3
    (np.array([-100.0, -100.0, -100.0]), np.array([10.0, 100.0, 100.0])),   # ACC's X
]


@pytest.mark.parametrize("lo,hi", BOXES)
def test_box_vertices_volume_chebyshev(lo, hi):
    H, h = pt.box(lo, hi)
    n = len(lo)
    assert H.shape == (2 * n, n)
    V = pt.vertices(H, h)
    scale = max(1.0, np.abs(h).max())
    _same_points(V, _corners(lo, hi), tol=1e-9 * scale)
    assert pt.volume(V) == pytest.approx(np.prod(hi - lo), rel=1e-9)
    c, r = pt.chebyshev(H, h)
    assert r == pytest.approx(np.min(hi - lo) / 2, rel=1e-9)
    assert np.all(H @ c + r * np.linalg.norm(H, axis=1) <= h + 1e-9 * scale)
    V2, idx = pt.vertices_and_facets(H, h)
    _same_points(V2, _corners(lo, hi), tol=1e-9 * scale)
    assert sorted(idx.tolist()) == list(range(2 * n))
    for j in range(n):
        assert pt.support(H, h, np.eye(n)[j]) == pytest.approx(hi[j])
        assert pt.support(H, h, -np.eye(n)[j]) == pytest.approx(-lo[j])


@pytest.mark.parametrize("n", [2, 3, 4])
def test_unit_simplex(n):
    H = np.vstack([-np.eye(n), np.ones((1, n))])
    h = np.concatenate([np.zeros(n), [1.0]])
    V = pt.vertices(H, h)
    _same_points(V, np.vstack([np.zeros(n), np.eye(n)]))
    assert pt.volume(V) == pytest.approx(1.0 / math.factorial(n), rel=1e-9)
    # inscribed ball of {x >= 0, 1'x <= 1}: centre r*1, r*n + r*sqrt(n) = 1
    c, r = pt.chebyshev(H, h)
    assert r == pytest.approx(1.0 / (n + math.sqrt(n)), rel=1e-9)
    np.testing.assert_allclose(c, r * np.ones(n), atol=1e-9)
    _, idx = pt.vertices_and_facets(H, h)
    assert sorted(idx.tolist()) == list(range(n + 1))


def test_rotated_box():
    R = _rot(math.radians(30))
    lo, hi = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    Hb, hb = pt.box(lo, hi)
    H, h = Hb @ R.T, hb                  # {x : Hb R' x <= hb} = R * box
    V = pt.vertices(H, h)
    _same_points(V, _corners(lo, hi) @ R.T)
    assert pt.volume(V) == pytest.approx(8.0, rel=1e-9)
    assert pt.chebyshev(H, h)[1] == pytest.approx(1.0, rel=1e-9)
    # support in direction e1 of R*box: max over corners
    assert pt.support(H, h, [1.0, 0.0]) == pytest.approx((_corners(lo, hi) @ R.T)[:, 0].max())


def _with_redundant_rows():
    """The box [-1,1]^2 plus: a scaled duplicate, a looser parallel row, a far
    diagonal, a weakly redundant diagonal touching the corner (1,1), a row with zero normal."""
    H0, h0 = pt.box(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    extra_H = np.array([[2.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])
    extra_h = np.array([2.0, 3.0, 10.0, 2.0, 1.0])
    H = np.vstack([H0[:2], extra_H, H0[2:]])
    h = np.concatenate([h0[:2], extra_h, h0[2:]])
    return H, h, H0, h0


@pytest.mark.parametrize("remover", ["vertices", "lp"])
def test_remove_redundant_rows(remover):
    H, h, H0, h0 = _with_redundant_rows()
    if remover == "vertices":
        Hr, hr = pt.remove_redundant(H, h)
    else:
        Hr, hr = pt.remove_redundant_lp(H, h)
    _same_rows(Hr, hr, H0, h0)


def test_vertices_and_facets_finds_the_known_facets():
    H, h, H0, h0 = _with_redundant_rows()
    Hn, hn = pt.normalize(H, h)            # drops the zero row (index 6)
    V, idx = pt.vertices_and_facets(Hn, hn)
    _same_points(V, _corners(-np.ones(2), np.ones(2)))
    # one row per facet: the four box facets (x <= 1 may come from row 0 or its scaled
    # duplicate, row 2), none of the redundant rows 3 (y <= 3), 4, 5 (diagonals)
    _same_rows(Hn[idx], hn[idx], H0, h0)
    assert not ({3, 4, 5} & set(idx.tolist())), "a redundant row was reported as a facet"


def test_thin_box_with_redundant_rows():
    lo, hi = np.array([-5e-4, -500.0]), np.array([5e-4, 500.0])
    H0, h0 = pt.box(lo, hi)
    H = np.vstack([H0, [[1.0, 1e-6]], [[1.0, 0.0]]])     # both redundant: 1e-6*500 + 5e-4 < 2e-3
    h = np.concatenate([h0, [2e-3, 1e-3]])
    for Hr, hr in (pt.remove_redundant(H, h), pt.remove_redundant_lp(H, h)):
        _same_rows(Hr, hr, H0, h0, tol=1e-12)


def test_empty_polytope():
    H = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    h = np.array([-1.0, -1.0, 1.0, 1.0])           # x <= -1 and x >= 1
    c, r = pt.chebyshev(H, h)
    assert r < 0
    assert pt.vertices(H, h).shape == (0, 2)
    V, idx = pt.vertices_and_facets(H, h)
    assert V.shape == (0, 2) and idx.size == 0
    assert pt.support(H, h, [1.0, 0.0]) == -np.inf


def test_support_unbounded_and_volume_degenerate():
    H, h = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 1.0])
    assert pt.support(H, h, [-1.0, 0.0]) == np.inf
    assert pt.volume(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) == 0.0     # collinear
    assert pt.volume(np.array([[0.0, 0.0], [1.0, 0.0]])) == 0.0                  # too few points


def test_normalize():
    H = np.array([[3.0, 4.0], [0.0, 0.0], [0.0, -2.0]])
    h = np.array([10.0, 1.0, 4.0])
    Hn, hn = pt.normalize(H, h)
    np.testing.assert_allclose(Hn, [[0.6, 0.8], [0.0, -1.0]])
    np.testing.assert_allclose(hn, [2.0, 2.0])
    # a zero row that is infeasible (0 <= -1) makes the set empty: the marker row
    Hn, hn = pt.normalize(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([1.0, -1.0]))
    assert hn.min() < 0 and np.all(Hn == 0)
    assert pt.chebyshev(Hn, hn)[1] < 0


def test_unique_rows_keeps_tightest_parallel_row():
    H = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]])
    h = np.array([1.0, 5.0, 0.5, 3.0])
    Hu, hu = pt.unique_rows(H, h)
    _same_rows(Hu, hu, np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]), np.array([0.5, 5.0, 3.0]))
    # distinct but close normals (1e-3 apart) are both kept
    t = 1e-3
    H = np.array([[1.0, 0.0], [math.cos(t), math.sin(t)]])
    Hu, hu = pt.unique_rows(H, np.array([1.0, 1.0]))
    assert len(hu) == 2
    assert pt.unique_rows(np.zeros((0, 2)), np.zeros(0))[0].shape == (0, 2)


def test_unique_rows_merges_equal_normals_whatever_the_h_order():
    H = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    h = np.array([1.0, 1.5, 2.0])
    Hu, hu = pt.unique_rows(H, h)
    _same_rows(Hu, hu, np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 1.5]))


def test_unique_rows_never_enlarges_the_set():
    """Rows with normals 2e-6 apart are different constraints: merging them would move
    the support value by ~2e-6 * 1000 here (the builder's tolerance is 1e-7)."""
    t = 2e-6
    H = np.array([[1.0, 0.0], [math.cos(t), math.sin(t)], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    h = np.array([1.0, 1.0 - 1e-9, 3.0, 1000.0, 1000.0])
    Hu, hu = pt.unique_rows(H, h)
    assert pt.support(Hu, hu, [1.0, 0.0]) <= 1.0 + 1e-7


def test_facets_of_very_thin_box():
    lo, hi = np.array([-5e-7, -5e5]), np.array([5e-7, 5e5])
    H, h = pt.box(lo, hi)
    _, idx = pt.vertices_and_facets(H, h)
    assert sorted(idx.tolist()) == [0, 1, 2, 3]
