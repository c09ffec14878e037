"""More than one input (m > 1) end to end, on configs/two_tank.toml (two pumps, n = 2, m = 2).

Config validation of the input dimension; the N_t = 1 vertex-QP tables (offline/vqp_tables.py) against
the unreduced vertex rows of offline/qp.py; the generated C (resmpc_vqp.c on DAQP for N_t = 1, the DF
solver for N_t >= 2) against Clarabel at 1e-14 on the full standard forms (same verdicts,
|du| <= 1e-8 (1 + |u|)); byte-deterministic codegen; closed loops with attack through the C library
(detector in the loop): every sub-step state in X, every input in U; the step's work budget
(resmpc_step_budget): a choice among the horizons it let finish, and safe closed loops within it.
"""
from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from resmpc.offline import qp as qpmod
from resmpc.offline.config import ConfigError, parse_config

UTOL = 1e-8
TIGHT = dict(tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13, tol_ktratio=1e-12, max_iter=400)
OK, INFEASIBLE, DOMINATED = 0, 1, 12
TIE = 1e-9             # resmpc_step's tie rule (RESMPC_COST_TIE_REL)


@pytest.fixture(scope="module")
def tt_raw(configs_dir):
    return tomllib.loads((configs_dir / "two_tank.toml").read_text())


@pytest.fixture(scope="module")
def tt_sets_path(tmp_path_factory):
    from conftest import build_sets
    return build_sets("two_tank", tmp_path_factory.mktemp("sets_two_tank"), jobs=1)


@pytest.fixture(scope="module")
def tt(tt_sets_path):
    from resmpc.offline.artifact import load_sets
    return load_sets(tt_sets_path)


@pytest.fixture(scope="module")
def ctt(tt_sets_path, tmp_path_factory):
    """The two-tank library with the DF horizons (and N_t = 1 by the vertex QP)."""
    import cbuild
    return cbuild.build(tt_sets_path, tmp_path_factory.mktemp("c_two_tank"), with_df="ON", feedback=("full",))


@pytest.fixture(scope="module")
def ttlib(ctt):
    from resmpc.runtime.control.cbinding import CLibrary
    return CLibrary(ctt.so)


# ----------------------------------------------------------------------------- config


@pytest.mark.parametrize("section, key, value, field", [
    ("model", "B", [[1.0, 0.0], [0.0]], "model.B"),                       # ragged rows
    ("model", "B", [[1.0, 0.0]], "model.B"),                              # one row for two states
    ("constraints", "u_min", [-0.3], "constraints.u_min"),               # 1 entry for m = 2
    ("constraints", "u_max", [0.3, 0.3, 0.3], "constraints.u_max"),      # 3 entries for m = 2
    ("cost", "R", [40.0], "cost.R"),                                      # 1x1 weight for m = 2
])
def test_bad_input_shapes_name_the_field(tt_raw, section, key, value, field):
    data = copy.deepcopy(tt_raw)
    data[section][key] = value
    with pytest.raises(ConfigError) as e:
        parse_config(data, "two_tank.toml")
    assert e.value.field == field
    assert field in str(e.value)


def test_given_gain_shape_is_m_by_n(tt_raw):
    data = copy.deepcopy(tt_raw)
    data["gain"] = {"design": "given", "K": [[-0.1, 0.0]]}               # 1 x 2 for m = 2, n = 2
    with pytest.raises(ConfigError) as e:
        parse_config(data, "two_tank.toml")
    assert e.value.field == "gain.K"
    cfg = parse_config(tt_raw, "two_tank.toml")
    assert (cfg.n, cfg.m) == (2, 2)


# ----------------------------------------------------------------------------- tables


def test_vqp_tables_are_the_vertex_rows(tt):
    """The reduced rows G v <= c(x0) define the same feasible set in v as every (i, j, r) row of vertex_qp."""
    from resmpc.offline.vqp_tables import vqp_tables
    rng = np.random.default_rng(3)
    for p in tt.certified[::3]:
        t = vqp_tables(tt, p)
        vq = qpmod.vertex_qp(tt, p)
        rows = vq.group("vertex")
        Av = vq.A.tocsr()[rows][:, vq.idx_v[0]].toarray()
        for _ in range(20):
            x0 = rng.uniform(tt.x_min, tt.x_max)
            _, ub = qpmod.bounds(vq, x0)
            c = t.hc[:, -1] - np.max(np.einsum("rs,ist,t->ir", t.hc[:, :-1], t.Av, x0), axis=0)
            for v in rng.uniform(tt.u_min, tt.u_max, size=(30, tt.m)):
                full = np.all(Av @ v <= ub[rows] + 1e-12)
                red = np.all(t.G @ v <= c[t.grow] + 1e-12) and np.all(c[t.gzero == 1] >= 0)
                assert full == red
        # LDP rows: M = scaling * [I; G] Rinv, unit norm
        np.testing.assert_allclose(np.linalg.norm(t.M, axis=1), 1.0, rtol=1e-14)
        np.testing.assert_allclose(t.M / t.scaling[:, None], np.vstack([np.eye(tt.m), t.G]) @ t.Rinv,
                                   rtol=1e-12, atol=1e-14)


def test_codegen_is_deterministic_and_has_the_qp(tt_sets_path, tmp_path):
    from resmpc.codegen.generate import generate_c
    a = generate_c(tt_sets_path, tmp_path / "a", feedback=("full",))
    generate_c(tt_sets_path, tmp_path / "b", feedback=("full",))
    for name in a["files"]:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    cfg = (tmp_path / "a" / "resmpc_config.h").read_text()
    assert "#define RESMPC_HAVE_CLIP 0" in cfg and "#define RESMPC_NU 2" in cfg and "RESMPC_VQP_MAX_ROWS" in cfg
    assert a["m"] == 2 and not a["have_clip"] and all(v > 0 for v in a["vqp_rows"].values())


# ----------------------------------------------------------------------------- C against Clarabel


def _active_rows(tt, q, x0, v) -> tuple[bool, bool]:
    """(some U bound active, some terminal vertex row active) at the reference solution v."""
    vq = qpmod.vertex_qp(tt, tt.points[q])
    rows = vq.group("vertex")
    _, ub = qpmod.bounds(vq, x0)
    Av = vq.A.tocsr()[rows][:, vq.idx_v[0]].toarray()
    box = bool(np.any(np.minimum(v - tt.u_min, tt.u_max - v) < 1e-7))
    return box, bool(np.any(ub[rows] - Av @ v < 1e-7 * (1 + np.abs(ub[rows]))))


def _near_boundary(lib, q, xs, k) -> list:
    """2k states next to the boundary of the N_t = 1 feasible region (bisection on the C verdict between a
    feasible and an infeasible sample, then 1e-6 of the segment inside and outside): terminal rows are active
    at the inside ones, the outside ones need a Farkas certificate close to the boundary."""
    st = [lib.solve(q, 1, x, raise_errors=False).status for x in xs]
    good = [x for x, s in zip(xs, st) if s == OK]
    bad = [x for x, s in zip(xs, st) if s == INFEASIBLE]
    out = []
    for a, b in list(zip(good, bad))[:k]:
        lo, hi = 0.0, 1.0                               # a + t (b - a): feasible at lo, infeasible at hi
        for _ in range(24):
            t = 0.5 * (lo + hi)
            if lib.solve(q, 1, a + t * (b - a), raise_errors=False).status == OK:
                lo = t
            else:
                hi = t
        out.append(a + max(0.0, lo - 1e-6) * (b - a))
        out.append(a + min(1.0, hi + 1e-6) * (b - a))
    return out


@pytest.mark.c
@pytest.mark.slow
def test_c_vertex_qp_matches_clarabel(tt, ttlib):
    """N_t = 1 in C (DAQP) vs Clarabel at 1e-14 on the unreduced standard form: every certified q,
    seeded x0 (uniform in X, nearer the origin, and just inside the feasibility boundary); verdicts, u, cost;
    repeated calls bit-identical."""
    from resmpc.runtime.control.reference import ReferenceSolver
    ref = ReferenceSolver(tt, horizons=[1], exact_clip=False, settings=TIGHT)
    ref_std = ReferenceSolver(tt, horizons=[1], exact_clip=False)     # when 1e-14 stalls (next to the boundary)
    rng = np.random.default_rng(11)
    worst, counts = 0.0, dict(ok=0, infeasible=0, box=0, terminal=0)
    for p in tt.certified:
        xs = [rng.uniform(tt.x_min, tt.x_max) * (1.0 if k % 2 == 0 else 0.6) for k in range(50)]
        xs += _near_boundary(ttlib, p.q, xs, 10)
        for x0 in xs:
            c = ttlib.solve(p.q, 1, x0, raise_errors=False)
            c2 = ttlib.solve(p.q, 1, x0, raise_errors=False)
            assert c.status == c2.status and c.cost == c2.cost and np.array_equal(c.u, c2.u)
            r = ref.solve_one(p.q, 1, x0)
            if r.status == "solver_error":
                r = ref_std.solve_one(p.q, 1, x0)
                counts["ref_1e-10"] = counts.get("ref_1e-10", 0) + 1
            assert r.status in ("ok", "infeasible"), r.detail
            assert c.status == (OK if r.status == "ok" else INFEASIBLE), (p.q, x0, c.status, r.status)
            assert np.all(c.u >= tt.u_min) and np.all(c.u <= tt.u_max)
            if r.status == "ok":
                u = r.v[0]
                err = float(np.max(np.abs(c.u - u) / (1.0 + np.abs(u))))
                assert err <= UTOL, (p.q, x0, c.u, u)
                assert abs(c.cost - r.cost) <= UTOL * (1.0 + abs(r.cost))
                worst = max(worst, err)
                counts["ok"] += 1
                box, term = _active_rows(tt, p.q, x0, u)
                counts["box"] += box
                counts["terminal"] += term
            else:
                counts["infeasible"] += 1
                np.testing.assert_allclose(c.u, np.clip(np.asarray(p.K) @ x0, tt.u_min, tt.u_max), rtol=0, atol=1e-15)
    # the samples reach every case: feasible, infeasible, an active U bound, an active terminal row
    assert min(counts[k] for k in ("ok", "infeasible", "box", "terminal")) > 0, counts
    print(f"N_t = 1 (m = 2): {counts}, worst |du| / (1 + |u|) = {worst:.3g}")


@pytest.mark.c
@pytest.mark.slow
def test_c_vertex_qp_at_the_boundary(tt, ttlib):
    """On the boundary of the N_t = 1 feasible region (bisection to 1e-12 of the segment) the verdict is at
    tolerance level: OK (a point within DAQP's tolerance, accepted by the row check), INFEASIBLE (a Farkas
    margin > 1e-12 checked in C) or ERR_SOLVER (no certificate that close); never ERR_ITER, u always in U."""
    rng = np.random.default_rng(17)
    seen = set()
    for p in tt.certified[::2]:
        xs = [rng.uniform(tt.x_min, tt.x_max) for _ in range(40)]
        st = [ttlib.solve(p.q, 1, x, raise_errors=False).status for x in xs]
        pairs = list(zip([x for x, s in zip(xs, st) if s == OK], [x for x, s in zip(xs, st) if s != OK]))[:5]
        for a, b in pairs:
            lo, hi = 0.0, 1.0
            for _ in range(40):
                t = 0.5 * (lo + hi)
                if ttlib.solve(p.q, 1, a + t * (b - a), raise_errors=False).status == OK:
                    lo = t
                else:
                    hi = t
            for t in (lo, hi):
                c = ttlib.solve(p.q, 1, a + t * (b - a), raise_errors=False)
                assert c.status in (OK, INFEASIBLE, 8), c.status          # 8 = RESMPC_ERR_SOLVER
                assert np.all(np.isfinite(c.u)) and np.all(c.u >= tt.u_min) and np.all(c.u <= tt.u_max)
                seen.add(c.status)
    assert OK in seen


@pytest.mark.c
@pytest.mark.slow
def test_c_df_horizons_match_clarabel(tt, ttlib):
    """DF horizons N_t = 2..N in C vs Clarabel at 1e-14 and the Python constraint-generation solver."""
    from resmpc.offline import df_rows as dr
    from resmpc.runtime.control import df_reference as df_ref
    from resmpc.runtime.control.reference import ReferenceSolver
    assert ttlib.has_df
    ref = ReferenceSolver(tt, exact_clip=False, settings=TIGHT)
    rng = np.random.default_rng(5)
    worst, verdicts = 0.0, {OK: 0, INFEASIBLE: 0}
    for q in (tt.certified[0].q, tt.certified[-1].q):
        for h in range(2, tt.N + 1):
            rows = dr.df_rows(tt, tt.points[q], h)
            for k in range(8):
                x0 = rng.uniform(tt.x_min, tt.x_max) * (1.0 if k % 2 == 0 else 0.5)
                c = ttlib.solve(q, h, x0, raise_errors=False, feedback="full")
                r = ref.solve_one(q, h, x0)
                py = df_ref.solve(rows, x0)
                assert c.status in (OK, INFEASIBLE), (q, h, x0, c.status)
                assert c.status == (OK if r.status == "ok" else INFEASIBLE), (q, h, x0, c.status, r.status)
                assert (py.status == "ok") == (c.status == OK)
                verdicts[c.status] += 1
                if c.status == OK:
                    u = r.v[0]
                    err = float(np.max(np.abs(c.u - u) / (1.0 + np.abs(u))))
                    assert err <= UTOL, (q, h, x0, c.u, u)
                    assert np.max(np.abs(c.u - py.v[0]) / (1.0 + np.abs(u))) <= UTOL
                    worst = max(worst, err)
    assert verdicts[OK] > 0
    print(f"DF (m = 2): verdicts {verdicts}, worst |du| / (1 + |u|) = {worst:.3g}")


def _tie_choice(statuses, costs) -> int:
    """The documented rule: least cost, ties within 1e-9 (1 + |best|) to the smaller N_t; 0 if none is OK."""
    ok = [(c, h) for h, (s, c) in enumerate(zip(statuses, costs), 1) if s == OK]
    if not ok:
        return 0
    best = min(c for c, _ in ok)
    return min(h for c, h in ok if c <= best + TIE * (1 + abs(best)))


def test_step_cost_bound_keeps_the_choice(tt, ttlib):
    """resmpc_step stops a DF horizon once its cost is proved too high to be chosen (RESMPC_DOMINATED): the step
    equals solving every horizon to the end (resmpc_solve) and applying the tie rule, bitwise; a stopped horizon's
    bound is below its full cost (or it is infeasible)."""
    rng = np.random.default_rng(3)
    n_dom = 0
    for q in (tt.certified[0].q, tt.certified[len(tt.certified) // 2].q, tt.certified[-1].q):
        for k in range(30):
            x0 = rng.uniform(tt.x_min, tt.x_max) * (1.0 if k % 3 == 0 else 0.3)
            step = ttlib.step(q, x0, raise_errors=False, feedback="full")
            full = [ttlib.solve(q, h, x0, raise_errors=False, feedback="full") for h in range(1, tt.N + 1)]
            want = _tie_choice([f.status for f in full], [f.cost for f in full])
            assert step.n_t == want, (q, x0, step, [(f.status, f.cost) for f in full])
            if want:
                assert step.u.tobytes() == full[want - 1].u.tobytes() and step.cost == full[want - 1].cost
            for h, (s, c, f) in enumerate(zip(step.status_h, step.cost_h, full), 1):
                if s == DOMINATED:
                    n_dom += 1
                    # no solution (infeasible; or a solver failure that the bound spared) or a cost above the bound
                    assert f.status != OK or c <= f.cost + 1e-9 * (1 + abs(f.cost)), (q, x0, h, c, f)
                else:
                    assert s == f.status and c == f.cost, (q, x0, h, s, c, f)
    print(f"{n_dom} horizons stopped by their cost bound")
    assert n_dom > 0


def test_warm_step_equals_cold_step(tt, ttlib):
    """resmpc_step_ws along a closed-loop-like walk (warm cut pools, reused certificates) = resmpc_step cold:
    the same status per horizon, the same chosen horizon, u within the DF tolerance; a copy of the pool
    gives bit-identical results."""
    import ctypes
    rng = np.random.default_rng(11)
    q = tt.certified[-1].q
    warm = ttlib.new_warm()
    x = rng.uniform(tt.x_min, tt.x_max)
    seen = set()
    for _ in range(40):
        x = np.clip(0.95 * x + 0.1 * (tt.x_max - tt.x_min) * rng.standard_normal(tt.n), tt.x_min, tt.x_max)
        cold = ttlib.step(q, x, raise_errors=False, feedback="full")
        twin = ttlib.WarmState.from_buffer_copy(warm)
        hot = ttlib.step(q, x, raise_errors=False, feedback="full", warm=warm)
        again = ttlib.step(q, x, raise_errors=False, feedback="full", warm=twin)
        assert hot.n_t == cold.n_t, (x, cold, hot)
        # a horizon stopped by its cost bound may stop in another round from another pool: DOMINATED in either
        assert all(a == b or DOMINATED in (a, b) for a, b in zip(hot.status_h, cold.status_h)), (x, cold, hot)
        assert np.max(np.abs(hot.u - cold.u) / (1.0 + np.abs(cold.u))) <= UTOL
        assert again.u.tobytes() == hot.u.tobytes() and again.status_h == hot.status_h
        assert bytes(twin) == bytes(warm)
        seen |= set(cold.status_h)
    assert {OK, INFEASIBLE} <= seen, seen
    assert ctypes.sizeof(warm) > 0


BUDGET = 13            # RESMPC_BUDGET


def test_step_budget_chooses_among_finished_horizons(tt, ttlib):
    """resmpc_step_budget: with no limit it is resmpc_step, bitwise; within a budget every horizon it reports
    solved is the full solve's bits (the budget only stops horizons, it never changes one), the choice is the
    tie rule over the horizons it did not stop, and a step the budget never bit is the unlimited step."""
    rng = np.random.default_rng(5)
    bit = unbit = 0
    for q in (tt.certified[0].q, tt.certified[-1].q):
        for k in range(25):
            x0 = rng.uniform(tt.x_min, tt.x_max) * (1.0 if k % 3 == 0 else 0.3)
            exact = ttlib.step(q, x0, raise_errors=False, feedback="full")
            free = ttlib.step(q, x0, raise_errors=False, feedback="full", budget=(0, 0))
            assert (free.u.tobytes(), free.n_t, free.status_h, free.cost_h) == \
                   (exact.u.tobytes(), exact.n_t, exact.status_h, exact.cost_h)
            full = [ttlib.solve(q, h, x0, raise_errors=False, feedback="full") for h in range(1, tt.N + 1)]
            for budget in ((2, 0), (3, 0), (0, 1500), (0, 5000)):
                b = ttlib.step(q, x0, raise_errors=False, feedback="full", budget=budget)
                for h, (s, c, f) in enumerate(zip(b.status_h, b.cost_h, full), 1):
                    if s == OK:
                        assert f.status == OK and c == f.cost, (q, x0, budget, h, c, f)
                    else:
                        assert s in (BUDGET, DOMINATED, f.status), (q, x0, budget, h, s, f)
                finished = [f.status if s != BUDGET else BUDGET for s, f in zip(b.status_h, full)]
                want = _tie_choice(finished, [f.cost for f in full])
                assert b.n_t == want, (q, x0, budget, b, [(f.status, f.cost) for f in full])
                if want:
                    assert b.u.tobytes() == full[want - 1].u.tobytes()
                if BUDGET in b.status_h:
                    bit += 1
                else:
                    unbit += 1
                    assert (b.u.tobytes(), b.n_t, b.cost) == (exact.u.tobytes(), exact.n_t, exact.cost)
    print(f"budget stopped a horizon in {bit} steps, in {unbit} it did not")
    assert bit > 20 and unbit > 20


def test_step_budget_rejects_negative_fields(tt, ttlib):
    """A negative budget field is a bad argument: RESMPC_ERR_ARG with the fallback input (in U), no horizon run."""
    from resmpc.runtime.control.cbinding import parse_step_budget
    q = tt.certified[-1].q
    x0 = 0.3 * np.asarray(tt.x_max, float)
    for budget in ((-1, 0), (0, -5)):
        b = ttlib.step(q, x0, raise_errors=False, feedback="full", budget=budget)
        assert b.status == 10 and b.n_t == 0, b                  # RESMPC_ERR_ARG
        assert np.all(b.u >= tt.u_min) and np.all(b.u <= tt.u_max)
    assert parse_step_budget("4, 70000") == (4, 70000) and parse_step_budget(None) is None
    for bad in ("4", "a,b", "-1,0", (1, 2, 3)):
        with pytest.raises(ValueError, match="ROUNDS,WORK"):
            parse_step_budget(bad)


@pytest.mark.c
@pytest.mark.slow
def test_closed_loop_within_a_step_budget(tt_sets_path, ctt, tmp_path, configs_dir):
    """Closed loops under the stress attack with a step budget that stops horizons in many steps
    (resmpc_control, detector in the loop): every sub-step state in X, every input in U, and the budget
    really bit; and the worst-case adversaries inside the certified omega bound with the same budget leave
    the budgeted controller inside X in every run."""
    from resmpc.offline.artifact import load_sets
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    from resmpc.runtime.studies.worstcase import run_worstcase
    cfg = load_config(configs_dir / "two_tank.toml")
    sets = load_sets(tt_sets_path)
    s = run_simulation(cfg, sets, controller="resilient", scenario="stress", runs=3, seed=4, out=tmp_path / "sim",
                       t_final=15.0, backend="c", lib_path=ctt.so, mode="detector", progress=None,
                       step_budget=(0, 1500))
    assert s["violations"] == 0 and s["step_budget"] == [0, 1500]
    assert s["step_budget_limited_steps"] > 10, s["step_budget_limited_steps"]
    with pytest.raises(ValueError, match="step budget"):
        run_simulation(cfg, sets, controller="resilient", scenario="stress", runs=1, seed=4, out=tmp_path / "x",
                       backend="python", progress=None, step_budget=(0, 1500))
    w = run_worstcase(cfg, sets, tmp_path / "wc", runs=3, t_final=15.0, backend="c", lib_path=ctt.so,
                      progress=False, step_budget=(0, 1500))
    assert w["step_budget"] == [0, 1500]
    for adv, d in w["results"].items():
        r = d["resilient_detector"]
        assert r["violation_instants"] == 0 and r["input_violations"] == 0, (adv, r)


@pytest.mark.c
@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["nominal", "stress"])
def test_closed_loop_with_attack_satisfies_constraints(tt_sets_path, ctt, tmp_path, configs_dir, scenario):
    """Closed loops under DoS with the C library (detector in the loop, all horizons): every sub-step
    state in X and every applied input in U; in the nominal scenario no step falls back."""
    from resmpc.offline.artifact import load_sets
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    from resmpc.runtime.sim.simulator import load_trace_npz
    cfg = load_config(configs_dir / "two_tank.toml")
    sets = load_sets(tt_sets_path)
    s = run_simulation(cfg, sets, controller="resilient", scenario=scenario, runs=3, seed=2, out=tmp_path,
                       t_final=15.0, backend="c", lib_path=ctt.so, mode="detector", progress=None)
    assert s["violations"] == 0
    if scenario == "nominal":
        assert s["fallback_steps"] == 0
    blocked = 0
    for i in range(3):
        tr = load_trace_npz(tmp_path / f"run_{i:03d}.npz")
        assert np.all(tr.x_sub >= sets.x_min - 1e-9) and np.all(tr.x_sub <= sets.x_max + 1e-9)
        u = np.asarray(tr.u_commanded)
        assert u.shape[-1] == 2 and np.all(u >= sets.u_min - 1e-12) and np.all(u <= sets.u_max + 1e-12)
        blocked += int(np.sum(tr.blocked))
    assert blocked > 0                                   # the attack really blocked sub-steps


def test_visibility_level_covers_every_input_direction(configs_dir):
    """m > 1: blocking any u with max_a |u_a| <= level moves the measurement by at most one innovation
    standard deviation, with equality at a vertex of that box (the level is not conservative)."""
    import scipy.linalg as sla
    from resmpc.offline.config import load_config
    from resmpc.offline.model import discretize
    from resmpc.runtime.control.detector import detector_params
    from resmpc.runtime.control.detector import visibility_level
    cfg = load_config(configs_dir / "two_tank.toml")
    params = detector_params(cfg, discretize(cfg))
    L = visibility_level(params)
    P = sla.solve_discrete_are(params.As.T, np.eye(cfg.n), params.Qf, params.Rf)
    S = P + params.Rf
    norms = [float(np.sqrt((params.Bs @ u) @ np.linalg.solve(S, params.Bs @ u)))
             for u in L * np.random.default_rng(0).uniform(-1, 1, size=(500, cfg.m))]
    corners = [float(np.sqrt((params.Bs @ (L * np.array(s))) @ np.linalg.solve(S, params.Bs @ (L * np.array(s)))))
               for s in ((1, 1), (1, -1))]
    assert max(norms) <= 1.0 + 1e-12 and abs(max(corners) - 1.0) <= 1e-12


@pytest.mark.c
def test_cppcheck_two_tank(tt_sets_path, tmp_path):
    """cppcheck (the checks of tests/c/test_static_analysis.py) over the fixed C for the m = 2 data: the vertex QP
    (resmpc_vqp.c) and the DF solver included."""
    from test_static_analysis import REPO, _cppcheck
    from resmpc.codegen.generate import generate_c
    daqp = sorted((REPO / "build" / "daqp_sdist").glob("daqp-*/csrc/include"))
    if not daqp:
        pytest.fail("DAQP sources missing: run `make setup` (make daqp)")
    gen = tmp_path / "gen"
    generate_c(tt_sets_path, gen, feedback=("full",))
    r = _cppcheck(gen, ["-DRESMPC_WITH_DF=1", "-DRESMPC_WITH_FF=0"], [daqp[0]])
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr[-4000:]


@pytest.mark.c
@pytest.mark.slow
def test_closed_loop_python_and_c_agree(tt_sets_path, ctt, tmp_path, configs_dir):
    """The same seeded closed loop (oracle omega, all horizons) with the Python reference (Clarabel) and the C
    library: states, inputs and grid points agree within 1e-8."""
    import cbuild
    from resmpc.offline.artifact import load_sets
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    cfg = load_config(configs_dir / "two_tank.toml")
    sets = load_sets(tt_sets_path)
    for backend in ("python", "c"):
        run_simulation(cfg, sets, controller="resilient", scenario="nominal", runs=1, seed=4, out=tmp_path / backend,
                       t_final=8.0, backend=backend, lib_path=ctt.so if backend == "c" else None, progress=None)
    cbuild.assert_same_traces(tmp_path / "python", tmp_path / "c", runs=1, atol=1e-8)
