"""The centred-input / smaller-region bound (NOT IN THE PAPER; docs/FORMULATION.md §4 option).

Checked independently of offline/qp.py's prediction code: for feasible x0 the
returned policy (v, M) is rolled out on the true uncertain model
x+ = (A + dA) x + (B + dB) u + d (vertex models, d at the box corners); every
state k = 1..N_t-1 stays in R (the bounding box of X_N^q), every input in U and
x_{N_t} in X_N^q.
"""
import itertools

import numpy as np
import pytest

from resmpc.offline.qp import centred_model, df_qp
from resmpc.runtime.control.reference import ReferenceSolver

TOL = 1e-7


def _rollouts(sets, p, x0, v, M, rng, n_seq=8):
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=sets.n))) * p.delta
    Bc = sets.B * (1.0 - p.omega / 2.0)
    T = len(v)
    for dA, dB in itertools.product(p.dA, p.dB):
        for _ in range(n_seq):
            x, xs, us, ws = x0.copy(), [x0.copy()], [], []
            for k in range(T):
                u = v[k] + sum(M[k, j] @ ws[j] for j in range(k))
                xn = (sets.A + dA) @ x + (sets.B + dB) @ u + corners[rng.integers(len(corners))]
                ws.append(xn - sets.A @ x - Bc @ u)     # net disturbance of the centred model
                x = xn
                xs.append(x)
                us.append(u)
            yield np.array(xs), np.array(us)


@pytest.mark.parametrize("q", [0, 9])
def test_centred_solutions_are_robust(acc, q):
    p = acc.points[q]
    _, lo, hi, wbar_c = centred_model(acc, p)
    assert np.all(lo >= acc.x_min) and np.all(hi <= acc.x_max)
    assert np.all(wbar_c >= p.delta)
    solver = ReferenceSolver(acc, bound="centred")
    rng = np.random.default_rng(q)
    checked = 0
    for x0 in rng.uniform(0.2 * lo, 0.2 * hi, (40, acc.n)):
        for T in (2, 3, 5):
            sol = solver.solve_one(q, T, x0)
            if sol.status != "ok":
                continue
            checked += 1
            for xs, us in _rollouts(acc, p, x0, sol.v, sol.M, rng):
                assert np.all(us <= acc.u_max + TOL) and np.all(us >= acc.u_min - TOL)
                assert np.all(xs[1:T] <= hi + TOL) and np.all(xs[1:T] >= lo - TOL)
                assert np.all(p.H @ xs[T] <= p.h + TOL), (q, T, x0)
    assert checked >= 10, checked


def test_centred_needs_x0_in_region(acc):
    p = acc.points[0]
    _, lo, hi, _ = centred_model(acc, p)
    room = np.nonzero(hi < acc.x_max - 1e-3)[0]
    assert len(room), "R equals X: no state outside R to test with"
    s = int(room[0])
    x0 = np.zeros(acc.n)
    x0[s] = 0.5 * (hi[s] + acc.x_max[s])
    sol = ReferenceSolver(acc, bound="centred").solve_one(0, 2, x0)
    assert sol.status == "infeasible"


def test_centred_bound_is_tighter_than_paper(acc):
    """wbar_c over R x U is below wbar over X x U at every certified point (that is its purpose)."""
    for p in acc.certified:
        _, _, _, wc = centred_model(acc, p)
        assert np.all(wc <= p.wbar + 1e-12), (p.q, wc, p.wbar)
    qp = df_qp(acc, acc.points[0], 3, bound="centred")
    assert qp.kind == "df_centred"


def test_centred_closed_loop_cli(tmp_path, acc_sets_path):
    """`resmpc simulate --bound centred`: stress scenario, oracle omega, zero violations."""
    import json

    from resmpc.runtime.cli import main
    rc = main(["simulate", "--config", "configs/acc.toml", "--controller", "resilient", "--scenario", "stress",
               "--runs", "2", "--seed", "1", "--t-final", "4", "--sets", str(acc_sets_path),
               "--bound", "centred", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["bound"] == "centred" and s["violations"] == 0
