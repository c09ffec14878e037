"""`resmpc experiment` (runtime/experiment.py) and the detector-in-the-loop controller (docs/FORMULATION.md §5, §6)."""
from __future__ import annotations

import pytest

import json
import math

import numpy as np

from resmpc.runtime.cli import main

OUTPUTS = ("detection.png", "closed_loop.png", "mpc_vs_resilient.png", "cost.png", "runtime.png", "roc.png",
           "table.md", "table.csv", "summary.json", "REPORT.md")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@pytest.mark.slow
def test_experiment_smoke_double_integrator(di_sets_path, configs_dir, tmp_path):
    """--quick on the double integrator, Python backend (2 runs, 3 s, horizons [1, 2]): every output, finite keys."""
    out = tmp_path / "exp"
    rc = main(["experiment", "--config", str(configs_dir / "double_integrator.toml"), "--sets", str(di_sets_path),
               "--out", str(out), "--quick", "--backend", "python", "--quiet"])
    assert rc == 0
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
    assert "9.2163e+05" in (out / "table.md").read_text()


def test_detector_mode_closed_loop_acc_no_violations(acc, tmp_path):
    """ResilientController(mode='detector') on ACC, nominal scenario, 20 seeded runs: no X or U violation.

    Kept under a minute by short runs (t_final = 8 s: 2 s before the attack starts, 6 s under
    attack) and the N_t = 1 horizon only (exact clip, Python backend); the detector (filterpy,
    docs/FORMULATION.md §5 settings) runs on every sub-step. Fallback and infeasible-step counts are reported.
    """
    from resmpc.offline.config import load_config
    from resmpc.runtime.simulate_cmd import run_simulation
    from pathlib import Path

    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "acc.toml")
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
