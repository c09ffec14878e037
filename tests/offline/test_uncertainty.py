"""Equivalent uncertain model (docs/FORMULATION.md §1, §2, §5) against values computed by hand here.

Reference values are built in this file with numpy/scipy from the formulas of
docs/FORMULATION.md (own ZOH via the augmented matrix exponential, brute force over box
corners and over all 2^20 blocking patterns), never by calling the function
under test a second time.
"""
import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from resmpc.offline import uncertainty as unc
from resmpc.offline.config import load_config
from resmpc.offline.model import discretize

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

# ACC data of docs/FORMULATION.md §1, typed in again (not read from the config)
T_HW, T_ENG, K_ENG = 1.6, 0.46, 0.732
A_C = np.array([[0.0, 1.0, -T_HW], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0 / T_ENG]])
B_C = np.array([[0.0], [0.0], [-K_ENG / T_ENG]])
TAU, S = 0.2, 20
CHI = np.array([0.01, 0.01, 0.01])
EPS = np.array([0.1, 0.1, 0.1])
ETA = np.array([0.01, 0.01, 0.01])
D_EXT = np.array([0.01, 0.01, 0.01])
X_LO, X_HI = np.array([-100.0, -100.0, -100.0]), np.array([10.0, 100.0, 100.0])
U_LO, U_HI = np.array([-20.0]), np.array([20.0])


def my_zoh(A, B, dt):
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = sla.expm(M)
    return E[:n, :n], E[:n, n:]


def corners(lo, hi):
    return np.array([np.where(np.array(s) == 1, hi, lo) for s in itertools.product((0, 1), repeat=len(lo))])


def same_set(P, Q, tol=1e-12):
    P, Q = np.asarray(P).reshape(len(P), -1), np.asarray(Q).reshape(len(Q), -1)
    assert len(P) == len(Q), f"{len(P)} vs {len(Q)} points"
    D = np.abs(P[:, None, :] - Q[None, :, :]).max(axis=2)
    assert D.min(axis=1).max() <= tol and D.min(axis=0).max() <= tol


@pytest.fixture(scope="module")
def acc_cfg():
    return load_config(CONFIGS / "acc.toml")


@pytest.fixture(scope="module")
def acc_model(acc_cfg):
    return discretize(acc_cfg)


def _variant(cfg, discretization=None, attack_model=None):
    m = cfg.model if discretization is None else dataclasses.replace(cfg.model, discretization=discretization)
    u = cfg.uncertainty if attack_model is None else dataclasses.replace(cfg.uncertainty,
                                                                         attack_model=attack_model)
    return dataclasses.replace(cfg, model=m, uncertainty=u)


# ------------------------------------------------------------------ discretization

def test_config_is_method_acc(acc_cfg):
    np.testing.assert_allclose(acc_cfg.model.A, A_C, rtol=1e-15)
    np.testing.assert_allclose(acc_cfg.model.B, B_C, rtol=1e-15)
    assert acc_cfg.model.tau == TAU and acc_cfg.model.substeps == S


def test_zoh_model_and_zero_mismatch(acc_model):
    A, B = my_zoh(A_C, B_C, TAU)
    As, Bs = my_zoh(A_C, B_C, TAU / S)
    np.testing.assert_allclose(acc_model.A, A, atol=1e-14)
    np.testing.assert_allclose(acc_model.B, B, atol=1e-14)
    np.testing.assert_allclose(acc_model.As, As, atol=1e-14)
    np.testing.assert_allclose(acc_model.Bs, Bs, atol=1e-14)
    # sub-step truth over a period equals the ZOH at tau: mismatch is rounding only
    assert np.all(acc_model.mismatch < 1e-10)


def test_euler_model_and_hand_checked_mismatch(acc_cfg):
    model = discretize(_variant(acc_cfg, discretization="euler"))
    np.testing.assert_array_equal(model.A, np.eye(3) + A_C * TAU)
    np.testing.assert_array_equal(model.B, B_C * TAU)
    A_true, B_true = my_zoh(A_C, B_C, TAU)
    M = np.hstack([A_true - model.A, B_true - model.B])
    # brute force over the 16 corners of X x U (|M z| is convex: max at a corner)
    Z = corners(np.concatenate([X_LO, U_LO]), np.concatenate([X_HI, U_HI]))
    brute = np.abs(Z @ M.T).max(axis=0)
    np.testing.assert_allclose(model.mismatch, brute, rtol=1e-9, atol=1e-12)
    # hand check of one entry: acceleration row, worst corner a = -100 (or 100), u = +-20
    e = M[2]
    assert model.mismatch[2] == pytest.approx(100 * abs(e[2]) + 20 * abs(e[3]) + 100 * abs(e[1])
                                              + max(10, 100) * abs(e[0]), rel=1e-12)
    assert model.mismatch[2] > 1.0          # "several m/s^2 per step" (docs/FORMULATION.md §1)
    assert np.all(model.mismatch > 0)


# ------------------------------------------------------------------ Pi_A, delta, levels

def test_pi_A_vertices(acc_model, acc_cfg):
    A = my_zoh(A_C, B_C, TAU)[0]
    hand = [np.diag(np.array(s) * CHI) @ A for s in itertools.product((-1, 1), repeat=3)]
    got = unc.pi_A(acc_model, acc_cfg.uncertainty)
    assert got.shape == (8, 3, 3)
    same_set(got, np.array(hand))


def test_ynorm_levels_and_omega_levels(acc_cfg):
    sup = math.sqrt(3) * (1.01 * 100 + 0.1)          # |x_i| <= 100, y = 1.01 x + 0.1
    assert sup == pytest.approx(175.11, abs=0.005)
    assert unc.ynorm_sup(acc_cfg) == pytest.approx(sup, rel=1e-14)
    om, ys = unc.grid_levels(acc_cfg)
    np.testing.assert_allclose(om, np.arange(10) * 0.1, atol=1e-15)
    np.testing.assert_allclose(ys, [sup / 3, 2 * sup / 3, sup], rtol=1e-14)
    assert ys[0] == pytest.approx(58.37, abs=0.005)


def _hand_delta(y, d_bar):
    return 1.01 * TAU / 0.99 * (y + np.linalg.norm(EPS)) * ETA + 1.01 * d_bar + EPS


def test_delta_q_numbers(acc_cfg, acc_model):
    d_bar = unc.d_bar(acc_cfg, acc_model)
    np.testing.assert_allclose(d_bar, D_EXT, atol=1e-10)     # zoh: mismatch ~ 0
    # ||y||_q = 58.37 with d_bar = 0.01: 1.01*0.2/0.99*(58.37+0.1732)*0.01 + 0.0101 + 0.1
    y = 58.37
    want = 1.01 * 0.2 / 0.99 * (58.37 + math.sqrt(0.03)) * 0.01 + 1.01 * 0.01 + 0.1
    assert want == pytest.approx(0.22955, abs=2e-5)
    np.testing.assert_allclose(unc.delta_q(acc_cfg.uncertainty, TAU, y, D_EXT), [want] * 3, rtol=1e-13)
    # every grid point of the ACC grid
    sup = math.sqrt(3) * 101.1
    for g in unc.grid_uncertainties(acc_cfg, acc_model):
        assert g.q == g.i_omega * 3 + g.i_y
        assert g.ynorm == pytest.approx(sup * (g.i_y + 1) / 3, rel=1e-13)
        assert g.omega == pytest.approx(0.1 * g.i_omega, abs=1e-15)
        np.testing.assert_allclose(g.delta, _hand_delta(g.ynorm, D_EXT), rtol=1e-9)


def test_delta_q_uses_the_inverse_norm_with_unequal_chi(acc_cfg):
    u = dataclasses.replace(acc_cfg.uncertainty, chi_bar=np.array([0.01, 0.02, 0.05]))
    # ||(I - chi)^-1||_2 = 1 / (1 - 0.05); |(I + chi) tau| componentwise
    want = (1 + u.chi_bar) * TAU / 0.95 * (10.0 + np.linalg.norm(EPS)) * ETA + (1 + u.chi_bar) * D_EXT + EPS
    np.testing.assert_allclose(unc.delta_q(u, TAU, 10.0, D_EXT), want, rtol=1e-13)


# ------------------------------------------------------------------ Pi_B

def test_averaged_euler_pi_B_is_a_segment(acc_cfg):
    cfg = _variant(acc_cfg, discretization="euler", attack_model="averaged")
    model = discretize(cfg)
    b = B_C * TAU
    for w in [0.0, 0.1, 0.5, 0.9]:
        V = unc.pi_B(model, cfg.uncertainty, w)
        assert V.shape == (2, 3, 1), f"omega={w}: {len(V)} vertices"
        # (chi - (1+chi) omega) b over chi = +-0.01, omega in {0, w}: extremes 0.01 and -0.01 - 0.99 w
        same_set(V, np.array([0.01 * b, (-0.01 - 0.99 * w) * b]))


_PATTERNS = {}


def _all_patterns(As, Bs, S_):
    """B_eff (flattened) for ALL 2^S blocking patterns and their blocked counts (cached)."""
    key = (S_, As.tobytes(), Bs.tobytes())
    if key not in _PATTERNS:
        c = np.array([np.linalg.matrix_power(As, S_ - 1 - j) @ Bs for j in range(S_)]).reshape(S_, -1)
        pats = ((np.arange(2 ** S_)[:, None] >> np.arange(S_)) & 1).astype(np.float64)   # 1 = blocked
        _PATTERNS[key] = ((1.0 - pats) @ c, pats.sum(axis=1), c)
    return _PATTERNS[key]


def _exact_box(As, Bs, chi, B_tau, k, S_):
    """Brute force: B_eff = sum_{unblocked j} As^(S-1-j) Bs over ALL 2^S blocking patterns
    with <= k blocked sub-steps, then the box hull of (I + chi) B_eff - B_tau over |chi| <= chi_bar."""
    n, m = Bs.shape
    Beff, count, c = _all_patterns(As, Bs, S_)
    Beff = Beff[count <= k]
    lo, hi = Beff.min(axis=0).reshape(n, m), Beff.max(axis=0).reshape(n, m)
    ch = chi[:, None]
    cand = np.stack([(1 - ch) * lo, (1 - ch) * hi, (1 + ch) * lo, (1 + ch) * hi])
    return cand.min(axis=0) - B_tau, cand.max(axis=0) - B_tau, c


@pytest.mark.parametrize("cfgname,S_", [("acc", 20), ("double_integrator", 10)])
def test_exact_pi_B_is_the_box_hull_of_all_patterns(cfgname, S_):
    cfg = load_config(CONFIGS / f"{cfgname}.toml")
    model = discretize(cfg)
    assert model.substeps == S_
    A_c, B_c = cfg.model.A, cfg.model.B
    As, Bs = my_zoh(A_c, B_c, cfg.model.tau / S_)
    B_tau = my_zoh(A_c, B_c, cfg.model.tau)[1]
    chi = cfg.uncertainty.chi_bar
    rng = np.random.default_rng(3)
    for w in unc.grid_levels(cfg)[0]:
        k = math.ceil(w * S_ - 1e-9)        # omega_q * S is an integer up to rounding here
        lo, hi, c = _exact_box(As, Bs, chi, B_tau, k, S_)
        V = unc.pi_B(model, cfg.uncertainty, float(w))
        # the vertex box equals the brute-force box hull (tight and sound)
        np.testing.assert_allclose(V.min(axis=0), lo, atol=1e-13)
        np.testing.assert_allclose(V.max(axis=0), hi, atol=1e-13)
        assert len(V) == 2 ** int(np.sum(hi - lo > 1e-15))
        # random patterns with <= k blocked sub-steps, random chi: inside the vertex box
        for _ in range(200):
            nb = rng.integers(0, k + 1)
            blocked = rng.choice(S_, size=nb, replace=False)
            keep = np.setdiff1d(np.arange(S_), blocked)
            Beff = c[keep].sum(axis=0).reshape(Bs.shape)
            chi_draw = rng.uniform(-chi, chi)
            dB = (1 + chi_draw)[:, None] * Beff - B_tau
            assert np.all(dB >= V.min(axis=0) - 1e-14) and np.all(dB <= V.max(axis=0) + 1e-14)


def test_acc_artefact_carries_the_method_uncertainty(acc_sets_path):
    """The sets.json the controller (and tests/offline/invariance_check.py) uses carries the hand
    values: A_tau, B_tau, Pi_A, the brute-force Pi_B(q) and delta_q (no extra offline run)."""
    import json
    doc = json.loads(Path(acc_sets_path).read_text())
    A, B_tau = my_zoh(A_C, B_C, TAU)
    np.testing.assert_allclose(doc["model"]["A"], A, atol=1e-14)
    np.testing.assert_allclose(doc["model"]["B"], B_tau, atol=1e-14)
    pi_A = np.array([np.diag(np.array(s) * CHI) @ A for s in itertools.product((-1, 1), repeat=3)])
    As, Bs = my_zoh(A_C, B_C, TAU / S)
    cache = {}
    for p in doc["points"]:
        same_set(np.array(p["dA_vertices"]), pi_A, tol=1e-14)
        np.testing.assert_allclose(p["delta"], _hand_delta(p["ynorm"], D_EXT), rtol=1e-9)
        k = math.ceil(p["omega"] * S - 1e-9)
        if k not in cache:
            cache[k] = _exact_box(As, Bs, CHI, B_tau, k, S)[:2]
        lo, hi = cache[k]
        V = np.array(p["dB_vertices"])
        np.testing.assert_allclose(V.min(axis=0), lo, atol=1e-13)
        np.testing.assert_allclose(V.max(axis=0), hi, atol=1e-13)


def test_blocked_count():
    assert unc.blocked_count(0.0, 20) == 0
    assert unc.blocked_count(0.1 * 3, 20) == 6          # 0.30000000000000004 * 20
    assert unc.blocked_count(0.05, 20) == 1
    assert unc.blocked_count(0.051, 20) == 2             # ceil: a partly blocked sub-step counts
    assert unc.blocked_count(1.0, 20) == 20


# ------------------------------------------------------------------ wbar, extreme points

def test_wbar_brute_force_at_omega_zero(acc_cfg, acc_model):
    A, B_tau = my_zoh(A_C, B_C, TAU)
    dA = [np.diag(np.array(s) * CHI) @ A for s in itertools.product((-1, 1), repeat=3)]
    # omega = 0: B_eff = B_true = B_tau, Pi_B = box hull of chi B_tau
    lo, hi = np.minimum(-CHI[:, None] * B_tau, CHI[:, None] * B_tau), np.maximum(-CHI[:, None] * B_tau,
                                                                                  CHI[:, None] * B_tau)
    dB = [np.where(np.array(s).reshape(3, 1) == 1, hi, lo) for s in itertools.product((0, 1), repeat=3)]
    Z = corners(np.concatenate([X_LO, U_LO]), np.concatenate([X_HI, U_HI]))
    worst = np.zeros(3)
    for a in dA:
        for b in dB:
            worst = np.maximum(worst, np.abs(Z @ np.hstack([a, b]).T).max(axis=0))
    grid = unc.grid_uncertainties(acc_cfg, acc_model)
    for g in grid[:3]:                                    # omega = 0, the three ||y|| levels
        assert g.omega == 0.0
        np.testing.assert_allclose(g.wbar, worst + _hand_delta(g.ynorm, D_EXT), rtol=1e-9)
    # wbar grows with omega (Pi_B(q) grows), delta fixed per ||y|| level
    for j in range(3):
        w = np.array([g.wbar for g in grid if g.i_y == j])
        assert np.all(np.diff(w, axis=0) >= -1e-12)


def test_extreme_points_drops_duplicates_and_interior_points():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    P = np.vstack([sq, [[0.5, 0.5], [0.5, 0.0], [1.0, 0.25]], sq[[1, 3]], sq[[2]] + 1e-13])
    same_set(unc.extreme_points(P), sq)
    # a segment in R^9 (like Pi_B with Euler): only its two ends survive
    d = np.arange(1.0, 10.0)
    seg = np.array([t * d for t in (-0.3, 0.1, 0.7, 0.2, 1.0, -0.3, 0.5)])
    same_set(unc.extreme_points(seg), np.array([-0.3 * d, 1.0 * d]))
    # a single point and a pair of distinct points are kept
    assert unc.extreme_points(np.array([[1.0, 2.0]])).shape == (1, 2)
    same_set(unc.extreme_points(np.array([[0.0, 0.0], [1e-6, 0.0]])), np.array([[0.0, 0.0], [1e-6, 0.0]]),
             tol=0)
