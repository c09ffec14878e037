"""Smoke test of the benchmark harness (bench/bench.py, `make bench`): one grid point, tiny counts.

Checks only that it runs end to end and writes bench.json / bench.md with the documented keys; no timing
is asserted (the benchmark is not a test). Needs the built library of `make codegen` (build/c/libresmpc.a
and .so with the DF and FF horizons, generated from build/acc/sets.json): skipped, with that reason,
when it is not there.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LIB = REPO / "build" / "c"
SETS = REPO / "build" / "acc" / "sets.json"


def test_bench_smoke(tmp_path):
    if not ((LIB / "libresmpc.a").exists() and (LIB / "libresmpc.so").exists() and SETS.exists()):
        pytest.skip("needs `make codegen` (build/c/libresmpc.{a,so} from build/acc/sets.json)")
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    sys.path.insert(0, str(REPO / "bench"))
    try:
        import bench
    finally:
        sys.path.pop(0)
    rc = bench.main(["--sets", str(SETS), "--lib-dir", str(LIB), "--out", str(tmp_path), "--qs", "0",
                     "--traj", "1", "--steps", "2", "--py-states", "2", "--c-reps", "2", "--c-reps-df", "1",
                     "--ctypes-reps", "1", "--ipopt-vertex-states", "1", "--cg-df-qs", "0", "--cg-df-states", "1"])
    assert rc == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert set(doc) == {"meta", "per_q", "overall"}
    assert {"targets", "phases_s", "args", "fingerprint", "df_py_qs"} <= set(doc["meta"])
    (e,) = doc["per_q"]
    assert e["q"] == 0 and e["states"] == 2 and e["py_states"] == 2
    for key in ("facets", "df_horizons", "ff_horizons", "qp", "df_size", "c_loop", "c_loop_common", "ctypes",
                "ref", "ipopt", "osqp", "ratios", "agreement", "callgrind"):
        assert key in e, key
    for kind in ("clip", "ff", "df"):
        assert {"single_median_us", "single_max_us", "min_median_us", "min_max_us", "raw_max_us",
                "feasible"} <= set(e["c_loop"][kind])
        assert {"median_us", "max_us"} <= set(e["ctypes"][kind]) and {"median_us", "max_us"} <= set(e["ref"][kind])
        assert {"median_us", "max_us"} <= set(e["ipopt"][kind]) and {"median_us", "max_us"} <= set(e["osqp"][kind])
        assert {"ref", "ipopt", "osqp"} <= set(e["ratios"][kind])
        o = doc["overall"][kind]
        assert {"c_min_median_us", "c_min_max_us", "c_single_median_us", "c_single_max_us", "ratios",
                "meets_median", "meets_max", "q_over_median", "q_over_max"} <= set(o)
        if shutil.which("valgrind"):
            assert e["callgrind"][kind]["ir_per_call"] > 0
    assert "| q |" in (tmp_path / "bench.md").read_text()
