"""`resmpc experiment` (runtime/studies/experiment.py) and the detector-in-the-loop controller (docs/FORMULATION.md §5, §6)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from resmpc.runtime.cli import main

OUTPUTS = ("detection.png", "closed_loop.png", "mpc_vs_resilient.png", "cost.png", "runtime.png", "roc.png",
           "table.md", "table.csv", "summary.json", "REPORT.md")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@pytest.fixture(scope="module")
def di_quick(di_sets_path, configs_dir, tmp_path_factory):
    """`resmpc experiment --quick` on the double integrator, Python backend: its output folder."""
    out = tmp_path_factory.mktemp("exp_di") / "exp"
    rc = main(["experiment", "--config", str(configs_dir / "double_integrator.toml"), "--sets", str(di_sets_path),
               "--out", str(out), "--quick", "--backend", "python", "--quiet"])
    assert rc == 0
    return out


@pytest.mark.slow
def test_experiment_smoke_double_integrator(di_quick):
    """--quick on the double integrator, Python backend (2 runs, 3 s, horizons [1, 2]): every output, finite keys."""
    out = di_quick
    for name in OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    for scen in ("nominal", "stress"):
        for ctl in ("mpc", "resilient"):
            r = s["scenarios"][scen][ctl]
            for key in ("mean_cost", "violations", "infeasible_steps", "fallback_steps"):
                assert _finite(r[key]), (scen, ctl, key, r[key])
    d = s["detection"]
    for key in ("tpr", "tpr_conditioned", "fpr", "omega_mae", "visibility_level", "periods_omega_above_omega_q"):
        assert _finite(d[key]), (key, d[key])
    assert len(d["roc"]) > 2 and all(_finite(p["fpr"]) and _finite(p["tpr_conditioned"]) for p in d["roc"])
    for key in ("mpc", "resilient_N1", "resilient_N5"):
        assert _finite(s["runtime_us"][key]) and s["runtime_us"][key] > 0, key
    assert s["horizons"] == [1, 2] and s["runs"] == 2
    table = (out / "table.csv").read_text().splitlines()
    assert table[0].startswith("scenario,controller,mean_cost") and len(table) >= 5
    assert "9.2163e+05" not in (out / "table.md").read_text()      # the paper's ACC numbers only beside acc
    assert s["paper"] is None and isinstance(s["warnings"], list)


def test_detector_mode_closed_loop_acc_no_violations(acc, tmp_path):
    """ResilientController(mode='detector') on ACC, nominal scenario, 20 seeded runs: no X or U violation.

    Kept under a minute by short runs (t_final = 8 s: 2 s before the attack starts, 6 s under
    attack) and the N_t = 1 horizon only (exact clip, Python backend); the detector (filterpy,
    docs/FORMULATION.md §5 settings) runs on every sub-step. Fallback and infeasible-step counts are reported.
    """
    from resmpc.offline.config import load_config
    from resmpc.runtime.sim.closed_loop import run_simulation
    from pathlib import Path

    cfg = load_config(Path(__file__).resolve().parents[2] / "configs" / "acc.toml")
    infos_seen = []

    def on_run(i, x0, tr, ctl, secs):
        assert ctl.mode == "detector"
        infos_seen.append(sum(len(inf["det_statistic"]) for inf in ctl.infos))

    s = run_simulation(cfg, acc, controller="resilient", scenario="nominal", runs=20, seed=5, out=tmp_path,
                       t_final=8.0, horizons=[1], progress=None, mode="detector", on_run=on_run)
    print(f"detector mode, 20 runs x 8 s: fallback steps {s['fallback_steps']}, non-ok steps "
          f"{s['infeasible_steps']}, omega above certified {s['omega_above_certified_steps']}, "
          f"status {s['status_counts']}")
    assert s["mode"] == "detector" and s["oracle_omega"] is False
    assert s["violations"] == 0, s["runs"]
    assert len(s["runs"]) == 20
    # the detector ran on every sub-step of periods 0..K-2
    K, S = s["n_periods"], cfg.model.substeps
    assert infos_seen == [(K - 1) * S] * 20
    assert np.isfinite(s["mean_cost"])


@pytest.mark.slow
def test_report_is_computed_from_its_summary(di_quick, tmp_path):
    """REPORT.md = render(summary.json); a planted contradiction or a stale number in a copy is caught."""
    from resmpc.runtime.studies.report_md import check_report, comparison_errors, render_experiment
    s = json.loads((di_quick / "summary.json").read_text())
    text = (di_quick / "REPORT.md").read_text()
    assert check_report(text, s, render_experiment) == []
    # the comparison word follows the numbers
    d = s["detection"]
    word = "above" if d["statistic_median_blocked_visible"] > d["threshold"] else "below"
    assert f"which is {word} T = " in text or d["statistic_median_blocked_visible"] == d["threshold"]
    # 1. flip the comparison in a copy: caught twice (differs from the summary, and contradicts its own numbers)
    flipped = text.replace(f"which is {word} T", "which is " + ("below" if word == "above" else "above") + " T")
    assert flipped != text
    probs = check_report(flipped, s, render_experiment)
    assert any(p.startswith("contradiction") for p in probs) and any(p.startswith("line differs") for p in probs)
    # 2. a number edited by hand
    fpr = f"FPR {d['fpr']:.4f}"
    assert fpr in text
    edited = text.replace(fpr, f"FPR {d['fpr'] + 0.5:.4f}")
    assert any("line differs" in p and "FPR" in p for p in check_report(edited, s, render_experiment))
    # 3. the report left stale after the summary changed
    s2 = json.loads(json.dumps(s))
    s2["scenarios"]["nominal"]["mpc"]["mean_cost"] *= 2
    assert check_report(text, s2, render_experiment)
    # the sentence of the old REPORT.md that contradicted itself is flagged by the numeric check alone
    assert comparison_errors("its median on them (59.2) is below T = 7.6.")
    assert not comparison_errors("its median on them (59.2) is above T = 7.6.")
    # 4. the detection-on-unseen-seeds section: both seed sets stated, the verdict word computed from the numbers
    u = s["detection_unseen"]
    assert "Evaluation seeds: seed 0" in text and "Tuning seeds: " in text and u["rows"][0]["fpr"] == d["fpr"]
    row = u["rows"][0]
    verdict = "met" if row["meets_target"] else "not met"
    assert row["meets_target"] == (row["fpr"] <= 0.01 and row["tpr_conditioned"] >= 0.9 and row["n_blocked_visible"] > 0)
    planted = text.replace(f"| {verdict} |", "| " + ("not met" if verdict == "met" else "met") + " |")
    assert planted != text and any("line differs" in p for p in check_report(planted, s, render_experiment))
    s3 = json.loads(json.dumps(s))
    s3["detection_unseen"]["rows"][0].update(fpr=0.02, tpr_conditioned=0.95, n_blocked_visible=10, meets_target=False)
    r3 = render_experiment(s3)
    assert "FPR 0.0200 is above 0.01" in r3 and not comparison_errors(r3)
    # the CLI check exits 1 on the planted copy, 0 on the original
    from resmpc.runtime.cli import main as cli_main

    def report_main(argv):
        return cli_main(["report", *argv])
    bad = tmp_path / "REPORT.md"
    bad.write_text(flipped)
    assert report_main(["check", "--summary", str(di_quick / "summary.json"), "--report", str(bad)]) == 1
    assert report_main(["check", "--summary", str(di_quick / "summary.json"), "--report", str(di_quick / "REPORT.md")]) == 0


def test_value_table_rendered_into_the_report(di_quick, tmp_path):
    """attach_value puts the value study into summary.json and REPORT.md is re-rendered from it (checkable)."""
    import shutil

    from test_value import synthetic_value

    from resmpc.errors import ArtifactError
    from resmpc.runtime.studies.report_md import check_report, render_experiment
    from resmpc.runtime.studies.value import attach_value
    d = tmp_path / "exp"
    shutil.copytree(di_quick, d)
    v = synthetic_value(count=2)
    v["roa"]["lattice_kept"] = {"resilient_df": [1] * 16}
    v["per_run_cost"], v["initial_conditions"] = {}, []
    attach_value(d, v)
    s = json.loads((d / "summary.json").read_text())
    assert "lattice_kept" not in s["value"]["roa"] and "per_run_cost" not in s["value"]
    text = (d / "REPORT.md").read_text()
    assert check_report(text, s, render_experiment) == []
    assert "## Value against the simple baselines" in text and "On 2 of 16 lattice states" in text
    assert text.startswith((di_quick / "REPORT.md").read_text().rstrip("\n"))       # the experiment's part unchanged
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "summary.json").write_text("{}")
    with pytest.raises(ArtifactError, match="not the summary.json of `resmpc experiment`"):
        attach_value(tmp_path / "other", v)


def test_experiment_refuses_tuning_seeds(configs_dir, tmp_path, capsys):
    """Detection is evaluated only on seeds no detector tuning used (>= 10000 are tuning seeds)."""
    rc = main(["experiment", "--config", str(configs_dir / "double_integrator.toml"), "--out", str(tmp_path / "x"),
               "--seed", "10000", "--quick", "--backend", "python", "--quiet"])
    assert rc == 2 and "reserved for detector tuning" in capsys.readouterr().err


@pytest.mark.slow
def test_premise_coverage_of_both_selections(di_quick, di_sets_path):
    """summary.json: detection.premise_coverage (the paper's selection) and detection_conservative.premise_coverage
    (the hold, its own closed loops) = the share of the blocked input (blocked sub-steps x |u|) in periods with
    true omega <= omega_q of the grid point used, recomputed here from the recorded traces; REPORT.md shows both."""
    from resmpc.offline.artifact import load_sets
    from resmpc.runtime.sim.simulator import load_trace_npz
    sets = load_sets(di_sets_path)
    s = json.loads((di_quick / "summary.json").read_text())

    def coverage(folder):
        cov = tot = 0.0
        for f in sorted((di_quick / "runs" / folder).glob("run_*.npz")):
            tr = load_trace_npz(f)
            S = len(tr.blocked) // len(tr.omega)
            w = np.asarray(tr.blocked, bool).reshape(-1, S).sum(axis=1) * np.abs(tr.u_commanded).max(axis=1)
            ok = np.array([q >= 0 and om <= sets.points[int(q)].omega + 1e-12 for q, om in zip(tr.q, tr.omega)])
            used = np.asarray(tr.q) >= 0
            cov, tot = cov + float(w[used & ok].sum()), tot + float(w[used].sum())
        return cov / tot if tot > 0 else 1.0
    d, c = s["detection"], s["detection_conservative"]
    assert d["premise_coverage"] == pytest.approx(coverage("nominal_resilient"), abs=1e-12)
    assert c["premise_coverage"] == pytest.approx(coverage("nominal_resilient_hold"), abs=1e-12)
    assert c["stress"]["premise_coverage"] == pytest.approx(coverage("stress_resilient_hold"), abs=1e-12)
    assert c["premise_coverage_paper"] == d["premise_coverage"]
    assert c["cost_over_paper_pct"] == pytest.approx(
        100 * (s["scenarios"]["nominal"]["resilient_hold"]["mean_cost"] / s["scenarios"]["nominal"]["resilient"]["mean_cost"]
               - 1), rel=1e-9, abs=1e-9)
    text = (di_quick / "REPORT.md").read_text()
    assert f"| {c['premise_coverage']:.3f} |" in text and f"| {d['premise_coverage']:.3f} |" in text
