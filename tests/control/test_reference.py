"""Reference solver (runtime/control/reference.py) and resilient controller (runtime/control/resilient.py):
adaptive horizon choice, fallback, q selection, clear errors for bad input."""
import json

import numpy as np
import pytest

from resmpc.offline.artifact import ArtifactError, load_sets, parse_sets
from resmpc.runtime.control.reference import ReferenceSolver, StateOutsideX, check_state
from resmpc.runtime.control.resilient import ResilientController, select_point


def test_adaptive_picks_least_cost(acc):
    rs = ReferenceSolver(acc)
    rng = np.random.default_rng(0)
    n_multi = 0
    for q in (acc.certified[0].q, acc.certified[len(acc.certified) // 2].q):
        for _ in range(8):
            x0 = rng.uniform(0.2 * acc.x_min, 0.2 * acc.x_max)
            r = rs.solve(q, x0)
            ok = {h: s.cost for h, s in r.solutions.items() if s.status == "ok"}
            assert set(r.solutions) == set(range(1, acc.N + 1))
            if not ok:
                assert r.status == "fallback" and r.n_t == 0
                continue
            n_multi += len(ok) > 1
            assert r.status == "ok" and r.n_t in ok
            assert r.cost <= min(ok.values()) + 1e-9 * (1 + abs(r.cost))
            np.testing.assert_allclose(r.u, r.solutions[r.n_t].v[0])
            assert np.all(r.u >= acc.u_min - 1e-9) and np.all(r.u <= acc.u_max + 1e-9)
    assert n_multi > 0


def test_fallback_when_nothing_feasible(acc):
    rs = ReferenceSolver(acc)
    p = acc.certified[-1]
    x0 = np.array(acc.x_min) * 0.99           # far corner of X: nothing feasible
    r = rs.solve(p.q, x0)
    assert r.status == "fallback" and r.n_t == 0 and np.isnan(r.cost)
    assert all(s.status == "infeasible" for s in r.solutions.values())
    np.testing.assert_allclose(r.u, np.clip(p.K @ x0, acc.u_min, acc.u_max))


def test_bad_state_errors(acc):
    rs = ReferenceSolver(acc)
    q = acc.certified[0].q
    with pytest.raises(ValueError, match="shape"):
        rs.solve(q, np.zeros(acc.n + 1))
    with pytest.raises(ValueError, match="non-finite"):
        rs.solve(q, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="non-finite"):
        rs.solve(q, np.array([np.inf, 0.0, 0.0]))
    with pytest.raises(StateOutsideX, match=r"x0\[0\] = 20 not in \[-100, 10\]") as e:
        rs.solve(q, np.array([20.0, 0.0, -200.0]))
    assert e.value.components == [0, 2]
    with pytest.raises(ValueError, match="not certified"):
        rs.solve([p for p in acc.points if not p.certified][0].q, np.zeros(acc.n))
    np.testing.assert_array_equal(check_state(acc, [[1.0], [2.0], [3.0]]), [1.0, 2.0, 3.0])


def test_controller_outside_x_is_fallback(acc):
    c = ResilientController(acc)
    c.reset()
    y = np.array([20.0, 0.0, 0.0])
    r = c.step(y, None, np.zeros(1), 0.0)
    assert r.status == "fallback" and r.n_t == 0
    assert "state outside X" in c.last_info["reason"]
    p = acc.points[r.q]
    np.testing.assert_allclose(r.u, np.clip(p.K @ y, acc.u_min, acc.u_max))
    with pytest.raises(ValueError, match="omega_next"):
        c.step(np.zeros(acc.n), None, np.zeros(1), None)
    with pytest.raises(ValueError, match="mode"):
        ResilientController(acc, mode="detector")


def test_select_point(acc):
    ys, ws = acc.ynorms, acc.omegas
    cert = {(p.i_omega, p.i_y) for p in acc.certified}
    # exact levels map to themselves; just above a level goes to the next one
    q, flags = select_point(acc, 0.0, 0.0)
    assert acc.points[q].i_omega == 0 and acc.points[q].i_y == 0 and not flags
    q, flags = select_point(acc, ws[1] + 1e-6, ys[0] + 1e-6)
    assert (acc.points[q].i_omega, acc.points[q].i_y) == (2, 1) and not flags
    # omega above the largest certified level of that ||y|| level
    for iy in range(len(ys)):
        top = max(i for i, j in cert if j == iy)
        q, flags = select_point(acc, 0.99, ys[iy])
        assert (acc.points[q].i_omega, acc.points[q].i_y) == (top, iy)
        assert "omega_above_certified" in flags
    q, flags = select_point(acc, 0.0, 10 * ys[-1])
    assert acc.points[q].i_y == len(ys) - 1 and "ynorm_above_grid" in flags


def test_controller_step_info(acc):
    c = ResilientController(acc)
    c.reset()
    r = c.step(np.array([1.0, -1.0, 0.5]), None, np.zeros(1), 0.95)
    assert r.status == "ok" and r.n_t >= 1 and r.omega_hat == 0.95
    assert c.last_info["omega_flag"] == "omega_above_certified"
    assert set(c.last_info["statuses"]) == set(range(1, acc.N + 1))
    assert len(c.infos) == 1


# ------------------------------------------------------------------ artefact errors


def test_sets_schema_errors(di_sets_path, tmp_path):
    doc = json.loads(open(di_sets_path).read())
    bad = dict(doc, schema_version=99)
    p = tmp_path / "sets.json"
    p.write_text(json.dumps(bad))
    with pytest.raises(ArtifactError, match="schema_version 99"):
        load_sets(p)
    for drop in ("model", "points", "cost"):
        d = {k: v for k, v in doc.items() if k != drop}
        with pytest.raises(ArtifactError, match=f"missing field '{drop}'"):
            parse_sets(d, "x.json")
    d = json.loads(json.dumps(doc))
    del d["points"][0]["wbar"]
    with pytest.raises(ArtifactError, match=r"points\[0\]\.wbar"):
        parse_sets(d, "x.json")
    d = json.loads(json.dumps(doc))
    del d["points"][0]["terminal"]["H"]
    with pytest.raises(ArtifactError, match=r"points\[0\]\.terminal\.H"):
        parse_sets(d, "x.json")
    with pytest.raises(ArtifactError, match="cannot read"):
        load_sets(tmp_path / "nope.json")
    (tmp_path / "garbage.json").write_text("{not json")
    with pytest.raises(ArtifactError, match="not valid JSON"):
        load_sets(tmp_path / "garbage.json")


def test_cli_bad_sets(di_sets_path, tmp_path, configs_dir, capsys):
    from resmpc.runtime.cli import main
    doc = json.loads(open(di_sets_path).read())
    doc["schema_version"] = 0
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    rc = main(["simulate", "--config", str(configs_dir / "double_integrator.toml"), "--controller",
               "resilient", "--runs", "1", "--out", str(tmp_path / "o"), "--sets", str(p), "--quiet"])
    assert rc == 2
    assert "schema_version 0 is not supported" in capsys.readouterr().err
