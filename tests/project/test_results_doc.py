"""docs/RESULTS.md is generated from its artefacts (tools/results.py) and matches them.

(a) the committed page is exactly the rendering of the committed artefacts in docs/results/ (so no
number in it is typed by hand or stale); (b) the renderer puts the artefacts' own numbers on the page,
names each artefact's sha256, and says so when an artefact is missing.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("results_tool", REPO / "tools" / "results.py")
results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(results)


def test_committed_page_is_the_rendering_of_its_artefacts():
    page = (REPO / "docs" / "RESULTS.md").read_text()
    assert page == results.render(REPO / "docs" / "results"), "docs/RESULTS.md is stale: run `make results`"
    for p in sorted((REPO / "docs" / "results").glob("*.json")):
        assert hashlib.sha256(p.read_bytes()).hexdigest() in page, p.name


def test_render_uses_the_artefact_numbers(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({
        "config": "acc", "runs": 3, "t_final": 20.0, "seed": 0, "backend": "c", "horizons": [1, 2],
        "scenarios": {"nominal": {"mpc": {"mean_cost": 66865.25, "violations": 0, "infeasible_steps": 0,
                                          "fallback_steps": 0},
                                  "resilient": {"mean_cost": 61234.5, "violations": 1, "infeasible_steps": 2,
                                                "fallback_steps": 7}, "improvement_pct": 8.42}},
        "detection": {"fpr": 0.0116}, "runtime_us": {"mpc": 1475.0}, "runtime_us_p95": {"mpc": 2000.0},
        "runtime_samples": {"mpc": 10}, "runtime_labels": {"mpc": "MPC"}}))
    (tmp_path / "fuzz.json").write_text(json.dumps({"targets": {"ecu": {
        "seconds": 60.2, "executions": 123457, "exec_per_sec": 2051, "coverage": {"edges": 586, "features": 2008},
        "crashes": 0, "exit_code": 0}}}))
    (tmp_path / "campaign.json").write_text(json.dumps({
        "spec": {"config": "configs/acc.toml", "lib": "x.so", "engine": "batch", "ic_scale": 0.5}, "seed": 0,
        "runs_per_cell": 10000, "runs_computed": 10000, "workers": 2, "wall_seconds": 314.56,
        "cells": [{"name": "nominal/detector", "runs": 10000, "errors": 0, "runs_with_violation": 3,
                   "violation_rate": 0.0003, "violation_rate_upper95": 0.000876543,
                   "cost": {"p50": 64658.2, "p95": 166324.0}, "fallback_steps_total": 4005}]}))
    page = results.render(tmp_path)
    for s in ("66865.2", "61234.5", "8.42", "0.0116", "123457", "586", "2008", "1475",
              "314.56", "0.000876543", "4005", "nominal/detector"):
        assert s in page, s
    assert hashlib.sha256((tmp_path / "summary.json").read_bytes()).hexdigest() in page
    assert "Not measured: `docs/results/size.json` is missing" in page
    assert "Not measured: `docs/results/bench.json` is missing" in page
    assert results.render(tmp_path) == page                      # deterministic
