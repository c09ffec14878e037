"""The value table (runtime/studies/value.py): cost terms, Clopper-Pearson bounds, the sat(K_q x) explanation, the
region where the MPC earns its place, VALUE.md rendered from summary.json, bad input, and a tiny closed-loop run."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import binomtest

from resmpc.offline.config import load_config
from resmpc.runtime.studies.report_md import check_report, render_value, value_lines
from resmpc.runtime.studies.value import CONTROLLERS, cell_stats, cost_terms, earns_place, explain_saturated

TERMS = ["x1", "x2", "u"]


def _rec(cost_terms_, early, violated=False, final=(0.1, 0.2)):
    return {"cost": float(sum(cost_terms_)), "terms": list(cost_terms_), "terms_early": list(early),
            "violated": violated, "max_excess": 0.3 if violated else 0.0, "fallback_steps": 0,
            "final_abs": list(final)}


def synthetic_value(count: int = 0, coverage: bool = False) -> dict:
    """A value summary built by the study's own aggregation functions (for the renderers' tests)."""
    rng = np.random.default_rng(3)
    cells = ["nominal", "stress", "greedy"]
    per_run, table = {}, {}
    for c in cells:
        per_run[c] = {n: [_rec(rng.uniform(1, 5, 3), rng.uniform(0, 1, 3), bool(i == 0 and n == "mpc"))
                          for i in range(4)] for n in CONTROLLERS}
        table[c] = {n: cell_stats(per_run[c][n], TERMS) for n in CONTROLLERS}
        if coverage:
            table[c]["resilient_df"]["premise_coverage"] = 0.25
    x0s = rng.uniform(-1, 1, (4, 2))
    kept = {n: np.zeros(16, bool) for n in CONTROLLERS}
    kept["resilient_df"][:8] = True
    kept["saturated"][count:8] = True
    P = np.stack(np.meshgrid(np.linspace(-1, 1, 4), np.linspace(-2, 2, 4), indexing="ij"), -1).reshape(-1, 2)
    return {"config": "synthetic", "runs": 4, "t_final": 1.0, "periods": 10, "seed": 0, "omega_budget": 0.48,
            "ic_scale": 1.0, "controllers": list(CONTROLLERS), "cells": cells, "scenarios": ["nominal", "stress"],
            "adversaries": [{"name": "greedy", "timing": "always", "lookahead": 1, "omega_budget": 0.48,
                             "u_threshold": 0.0, "capped_by_omega_q": False}],
            "horizons": {"full": [1, 2], "fixed": [1, 2]}, "term_names": TERMS, "early_fraction": 0.25,
            "command": "test", "backend": "python", "table": table,
            "explain_saturated": [explain_saturated(per_run, x0s, np.array([1.0, 2.0]), TERMS, c) for c in cells],
            "roa": {"grid": 4, "points": 16, "t_final": 1.0, "periods": 10, "adversary": "greedy", "box_volume": 8.0,
                    "feasible_at_budget_fraction": 0.5,
                    "per_controller": {n: {"kept": int(kept[n].sum()), "fraction": float(kept[n].mean()),
                                           "volume": 8.0 * float(kept[n].mean())} for n in CONTROLLERS},
                    "earns_place": earns_place(P, kept, 8.0)},
            "wall_seconds": 1.0}


def test_cost_terms_sum_to_the_stage_cost(configs_dir):
    cfg = load_config(configs_dir / "unstable_pendulum.toml")
    rng = np.random.default_rng(0)
    y, u = rng.normal(size=(7, 2)), rng.normal(size=(7, 1))
    Q, R = np.asarray(cfg.cost.Q, float), np.asarray(cfg.cost.R, float)
    T = cost_terms(cfg, y, u)
    assert T.shape == (7, 3)
    np.testing.assert_allclose(T.sum(axis=1), np.einsum("ki,ij,kj->k", y, Q, y) + np.einsum("ki,ij,kj->k", u, R, u))
    np.testing.assert_allclose(T[:, 0], Q[0, 0] * y[:, 0] ** 2)      # diagonal Q: the state's own term


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (1, 100)])
def test_violation_bound_is_the_exact_one_sided_clopper_pearson(k, n):
    recs = [_rec([1, 1, 1], [0, 0, 0], violated=i < k) for i in range(n)]
    s = cell_stats(recs, TERMS)
    assert s["runs_violated"] == k and s["runs"] == n
    # one-sided 95 % upper bound = upper end of the two-sided exact 90 % interval (1 when every run violated)
    want = binomtest(k, n).proportion_ci(0.90, method="exact").high if k < n else 1.0
    assert s["violation_upper95"] == pytest.approx(want, rel=1e-9)


def test_cost_statistics_and_explanation_shares():
    recs = [_rec([i, 2 * i, 3], [0.5, 0.5, 0.5]) for i in range(1, 21)]
    s = cell_stats(recs, TERMS)
    costs = [r["cost"] for r in recs]
    assert s["mean_cost"] == pytest.approx(np.mean(costs)) and s["p95_cost"] == pytest.approx(np.percentile(costs, 95))
    assert s["mean_terms"]["x2"] == pytest.approx(21.0)
    # resilient dearer only through the input term, and only after the first quarter, only on far-out runs
    ref = [_rec([1, 1, 5 if far else 1], [1, 1, 1]) for far in (True, True, False, False)]
    sat = [_rec([1, 1, 1], [1, 1, 1]) for _ in range(4)]
    pr = {"c": {"resilient_df": ref, "saturated": sat}}
    x0s = np.array([[0.9, 0.0], [0.0, 1.9], [0.1, 0.1], [0.2, -0.3]])
    e = explain_saturated(pr, x0s, np.array([1.0, 2.0]), TERMS, "c")
    assert e["mean_difference"] == pytest.approx(2.0) and e["runs_saturated_cheaper"] == 2
    assert e["share_terms"] == pytest.approx({"x1": 0.0, "x2": 0.0, "u": 1.0})
    assert e["share_early"] == 0.0 and e["runs_far"] == 2 and e["share_far"] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def pend_sets(tmp_path_factory):
    from conftest import build_sets
    return build_sets("unstable_pendulum", tmp_path_factory.mktemp("value_pend") / "sets", jobs=1)


@pytest.mark.slow
def test_gain_ratio_of_the_saturated_gain_itself_is_one(pend_sets):
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.studies.value import gain_ratio
    from resmpc.runtime.studies.worstcase import SaturatedGain
    sat = SaturatedGain(load_sets(pend_sets))
    y = np.random.default_rng(1).uniform(-0.3, 0.3, (6, 2))
    u = np.array([sat.step(yk, None, None, None).u for yk in y])
    assert gain_ratio(sat, y, u) == pytest.approx(1.0)
    assert gain_ratio(sat, y, 0.5 * u) == pytest.approx(0.5)
    assert np.isnan(gain_ratio(sat, np.zeros((3, 2)), np.zeros((3, 1))))


def test_earns_place_is_the_set_difference():
    P = np.arange(10.0).reshape(5, 2)
    kept = {"resilient_df": np.array([1, 1, 1, 0, 0], bool), "saturated": np.array([1, 0, 0, 0, 1], bool)}
    e = earns_place(P, kept, 10.0)
    assert e["count"] == 2 and e["examples"] == [[2.0, 3.0], [4.0, 5.0]] and e["volume"] == pytest.approx(4.0)
    assert e["reverse_count"] == 1 and e["reverse_volume"] == pytest.approx(2.0)


def test_value_md_says_plainly_when_no_region_exists():
    none = render_value(synthetic_value(count=0))
    assert "No such region on this plant" in none and "Examples" not in none
    some = render_value(synthetic_value(count=3))
    assert "On 3 of 16 lattice states" in some and "No such region" not in some
    assert "| greedy | nominal MPC | 1/4 |" in some                        # the table's numbers are the summary's
    assert "premise coverage" not in some
    assert "| 0.250 |" in render_value(synthetic_value(coverage=True))    # a coverage column once it is measured


def test_value_md_checked_against_its_summary(tmp_path):
    s = synthetic_value(count=2)
    text = render_value(s)
    assert check_report(text, s, render_value) == []
    edited = text.replace("On 2 of 16", "On 5 of 16")
    assert check_report(edited, s, render_value)
    assert "### Value table" in value_lines(s, level="###")


def test_bad_controllers_and_adversaries_one_line(configs_dir, tmp_path, capsys):
    from resmpc.runtime.cli import main
    for flag, val in (("--controllers", "saturated,bogus"), ("--controllers", "mpc"), ("--adversaries", "nope")):
        rc = main(["value", "--config", str(configs_dir / "unstable_pendulum.toml"), "--out", str(tmp_path / "o"),
                   flag, val])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and flag in err, err
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def tiny(configs_dir, pend_sets, tmp_path_factory):
    """run_value on the pendulum, Python reference with N_t = 1: 2 runs of 0.3 s per cell, a 3 x 3 lattice."""
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.studies.value import run_value
    cfg = load_config(configs_dir / "unstable_pendulum.toml")
    out = tmp_path_factory.mktemp("value_out") / "value"
    s = run_value(cfg, load_sets(pend_sets), out, runs=2, t_final=0.3, roa_grid=3, backend="python", horizons=[1],
                  progress=False, command="test")
    return s, out


@pytest.mark.slow
def test_tiny_study_outputs(tiny):
    s, out = tiny
    on_disk = json.loads((out / "summary.json").read_text())
    assert check_report((out / "VALUE.md").read_text(), on_disk, render_value) == []
    assert (out / "value_roa.png").stat().st_size > 0
    assert on_disk["cells"] == ["nominal", "stress", "greedy", "drift5", "large_u"]
    assert on_disk["controllers"] == list(CONTROLLERS)
    for c in on_disk["cells"]:
        for n in CONTROLLERS:
            r = on_disk["table"][c][n]
            assert r["runs"] == 2 and 0 <= r["runs_violated"] <= 2
            assert r["mean_cost"] == pytest.approx(np.mean(on_disk["per_run_cost"][c][n]))
            assert sum(r["mean_terms"].values()) == pytest.approx(r["mean_cost"])
    # robust fixed q with the oracle told the budget: the same grid point as the oracle against the adversary
    for a in ("greedy", "drift5", "large_u"):
        assert on_disk["table"][a]["robust_fixed_q"]["mean_cost"] == pytest.approx(
            on_disk["table"][a]["resilient_df"]["mean_cost"])
    ro = on_disk["roa"]
    assert ro["points"] == 9 and all(len(v) == 9 for v in ro["lattice_kept"].values())
    kept_r = np.array(ro["lattice_kept"]["resilient_df"], bool)
    kept_s = np.array(ro["lattice_kept"]["saturated"], bool)
    assert ro["earns_place"]["count"] == int(np.sum(kept_r & ~kept_s))
    # the lattice corners (|theta| = 0.5, |theta_dot| = 2 pointing outwards) leave X under every controller
    assert not kept_r[0] and not kept_r[-1]
    # sat(K_q x) against itself: gain ratio 1 in every cell; the no-blocking rerun of the first adversary is there
    for c in on_disk["cells"]:
        assert on_disk["table"][c]["saturated"]["median_gain_ratio"] == pytest.approx(1.0)
    nb = on_disk["explain_no_blocking"]
    assert nb["cell"] == "greedy_no_blocking" and nb["runs"] == 2
    assert "greedy_no_blocking (the same adversary with omega budget 0" in (out / "VALUE.md").read_text()
