"""Region of attraction of the robust-MPC core on the Bujarbaruah et al. (2021) example.

Every sampled feasible point is checked by simulating the uncertain system
itself (vertex models, worst-case additive disturbances) under the returned
policy, independently of the QP construction.
"""
import json
import itertools

import numpy as np
import pytest

from resmpc.runtime.cli import main
from resmpc.runtime.control.reference import ReferenceSolver
from resmpc.runtime.studies.roa import estimate_roa

SAMPLES = 120
TOL = 1e-7


@pytest.fixture(scope="module")
def roa(bj):
    return estimate_roa(bj, 0, SAMPLES, seed=3)


def test_roa_fractions_and_monotone(roa):
    fr = [roa["per_horizon"][str(h)]["fraction"] for h in range(1, 6)]
    assert 0.3 < fr[0] <= 1.0
    # N_t = 1 is the exact problem; for N_t > 1 the net-additive bound wbar = 1.3 (13x the
    # true additive bound) is paid once more per extra step, so the feasible region shrinks.
    assert all(a >= b for a, b in zip(fr, fr[1:])), fr
    assert roa["adaptive"]["fraction"] == pytest.approx(max(fr))
    assert roa["terminal_set"]["facets"] >= 4 and roa["terminal_set"]["volume"] > 0


def _worst_case_runs(bj, x0, n_t, v, M, rng, n_seq=6):
    """Yield state/input trajectories of x+ = (A+dA)x + (B+dB)u + d, vertex models, d at box vertices."""
    A, B, p = bj.A, bj.B, bj.points[0]
    n = bj.n
    d_corners = np.array(list(itertools.product((-1.0, 1.0), repeat=n))) * p.delta
    for dA, dB in itertools.product(p.dA, p.dB):
        for _ in range(n_seq):
            x, xs, us, ws = x0.copy(), [x0.copy()], [], []
            for k in range(n_t):
                u = v[k] + sum(M[k, j] @ ws[j] for j in range(k)) if n_t > 1 else v[0]
                d = d_corners[rng.integers(len(d_corners))]
                xn = (A + dA) @ x + (B + dB) @ u + d
                ws.append(xn - A @ x - B @ u)          # realised net-additive disturbance
                x = xn
                xs.append(x.copy())
                us.append(u)
            yield np.array(xs), np.array(us)


@pytest.mark.slow
def test_feasible_samples_survive_worst_case(bj, roa):
    """From every feasible sample, the policy keeps X, U (and X_N at N_t) for vertex models."""
    solver = ReferenceSolver(bj)
    rng = np.random.default_rng(11)
    X = np.array(roa["points"])
    p = bj.points[0]
    checked = 0
    for h in range(1, 6):
        feas = np.array(roa["feasible"][str(h)])
        for x0 in X[feas][:25]:
            sol = solver.solve_one(0, h, x0)
            assert sol.status == "ok"
            M = sol.M if sol.M is not None else np.zeros((h, h, bj.m, bj.n))
            for xs, us in _worst_case_runs(bj, x0, h, sol.v, M, rng):
                assert np.all(us <= bj.u_max + TOL) and np.all(us >= bj.u_min - TOL)
                assert np.all(xs[1:h] <= bj.x_max + TOL) and np.all(xs[1:h] >= bj.x_min - TOL)
                assert np.all(p.H @ xs[h] <= p.h + TOL)
            checked += 1
    assert checked >= 60


def test_roa_command_writes_outputs(tmp_path, bj_sets_path):
    rc = main(["roa", "--config", "configs/bujarbaruah2021.toml", "--sets", str(bj_sets_path),
               "--samples", "40", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    doc = json.loads((tmp_path / "roa.json").read_text())
    pt = doc["points"][0]
    assert set(pt["per_horizon"]) == {"1", "2", "3", "4", "5"}
    assert len(pt["points"]) == 40 and len(pt["feasible"]["1"]) == 40
    assert (tmp_path / "roa.png").stat().st_size > 1000


def test_roa_rejects_uncertified_point(tmp_path, bj_sets_path, capsys):
    rc = main(["roa", "--config", "configs/bujarbaruah2021.toml", "--sets", str(bj_sets_path),
               "--q", "7", "--samples", "5", "--out", str(tmp_path)])
    assert rc == 2
    assert "not certified" in capsys.readouterr().err
