"""Campaign engine (runtime/studies/campaign.py) on Dask: determinism, worker loss, interruption, raising runs."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from resmpc.runtime.studies.campaign import _part_path, run_campaign, run_chunk
from resmpc.runtime.studies.campaign_records import SCHEMA
from resmpc.runtime.studies.campaign_spec import CampaignError, CampaignSpec

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def spec_for(acc_sets_path, cacc, configs_dir):
    def make(**kw):
        base = dict(config=str(configs_dir / "acc.toml"), sets=str(acc_sets_path), lib=str(cacc.so), seed=3)
        base.update(kw)
        return CampaignSpec(**base)
    return make


def reference(spec):
    """Records of spec computed here, chunk by chunk, without Dask."""
    return read_records_from([r for c, j0, j1 in spec.chunks() for r in run_chunk(spec, c, j0, j1)])


def same(a, b) -> bool:
    """Bit-identical tables (NaN == NaN: Table.equals says NaN != NaN); floats compared by repr."""
    return a.schema.names == b.schema.names and json.dumps(a.to_pydict()) == json.dumps(b.to_pydict())


def read_records_from(rows):
    import pyarrow as pa
    return pa.Table.from_pylist(rows, schema=SCHEMA).sort_by([("cell", "ascending"), ("j", "ascending")])


def test_records_identical_for_1_and_2_workers_and_any_chunking(spec_for, tmp_path):
    spec = spec_for(runs=6, chunk=4, t_final=4.0, scenarios=("nominal", "stress"), modes=("oracle", "detector"))
    s1 = run_campaign(spec, tmp_path / "w1", workers=1, progress=None)
    s2 = run_campaign(spec, tmp_path / "w2", workers=2, progress=None)
    t1, t2 = pq.read_table(tmp_path / "w1" / "records.parquet"), pq.read_table(tmp_path / "w2" / "records.parquet")
    assert t1.num_rows == 24 and same(t1, t2)
    assert s1["workers"] == 1 and s2["workers"] == 2
    # records do not depend on the chunking (a chunk is a numpy batch)
    assert same(reference(spec.with_(chunk=5)), t1)
    d = t1.to_pydict()
    assert all(e == "" for e in d["error"])
    # paired cells: replicate j starts from the same x0 in every cell
    assert d["x0"][0] == d["x0"][6] == d["x0"][12]
    s = json.loads((tmp_path / "w1" / "summary.json").read_text())
    assert [c["runs"] for c in s["cells"]] == [6, 6, 6, 6]
    for c in s["cells"]:
        assert 0 <= c["violation_rate"] <= c["violation_rate_upper95"] <= 1
        assert c["cost"]["p05"] <= c["cost"]["p50"] <= c["cost"]["p95"]
    assert "replay:" in (tmp_path / "w1" / "summary.txt").read_text()
    # the replay command of a worst run reproduces its record with the per-run simulator
    w = s["cells"][1]["worst_runs"][0]
    from resmpc.runtime.cli import main
    argv = w["replay"].split()[1:]
    assert main(argv) == 0
    rec = json.loads((Path(argv[argv.index("--out") + 1]) / "record.json").read_text())
    row = [i for i in range(24) if d["cell"][i] == 1 and d["j"][i] == w["j"]][0]
    assert rec["cost"] == pytest.approx(d["cost"][row], rel=1e-9)
    assert rec["violations"] == d["violations"][row] and rec["fallback_steps"] == d["fallback_steps"][row]


def test_occupied_out_and_resume_mismatch_are_errors(spec_for, tmp_path):
    spec = spec_for(runs=2, chunk=2, t_final=1.0)
    run_campaign(spec, tmp_path / "c", workers=1, progress=None)
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(spec, tmp_path / "c", workers=1, progress=None)
    with pytest.raises(CampaignError, match="differs in: runs"):
        run_campaign(spec.with_(runs=3), tmp_path / "c", workers=1, progress=None, resume=True)
    with pytest.raises(CampaignError, match="holds no campaign"):
        run_campaign(spec, tmp_path / "empty", workers=1, progress=None, resume=True)


def test_raising_run_is_recorded_not_dropped(spec_for):
    """One initial-state draw per run: runs whose draw is infeasible at t = 0 raise; they are records."""
    spec = spec_for(runs=16, chunk=16, t_final=2.0, ic_scale=0.3, ic_max_tries=1)
    rows = run_chunk(spec, 0, 0, 16)
    assert [r["j"] for r in rows] == list(range(16))
    bad = [r for r in rows if r["error"]]
    good = [r for r in rows if not r["error"]]
    assert bad and good, "expected both raising and finished runs"
    assert all("RuntimeError: initial_conditions: only 0 of 1 feasible" in r["error"] for r in bad)
    assert all(np.isfinite(r["cost"]) for r in good)
    # the loop engine records them the same way
    loop = run_chunk(spec.with_(engine="loop"), 0, 0, 16)
    assert [bool(r["error"]) for r in loop] == [bool(r["error"]) for r in rows]


@pytest.mark.slow
def test_worker_killed_mid_campaign_loses_no_run(spec_for, tmp_path):
    from distributed import Client, LocalCluster
    spec = spec_for(runs=120, chunk=6, t_final=20.0, modes=("detector",))
    killed = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            Client(cl) as client:
        pids = client.run(os.getpid)

        def on_part(path):
            if not killed:
                victim = sorted(pids.values())[0]
                os.kill(victim, signal.SIGKILL)
                killed["pid"], killed["after"] = victim, len(list(path.parent.glob("*.parquet")))
        s = run_campaign(spec, tmp_path / "k", client=client, progress=None, on_part=on_part)
        after = client.run(os.getpid)
    assert killed and killed["after"] < len(spec.chunks())          # killed while chunks were left
    assert killed["pid"] not in after.values()                       # that worker process is gone
    t = pq.read_table(tmp_path / "k" / "records.parquet")
    assert t.num_rows == 120 and s["cells"][0]["errors"] == 0
    assert same(t, reference(spec))


@pytest.mark.slow
def test_sigterm_leaves_valid_records_and_resume_finishes(spec_for, tmp_path):
    spec = spec_for(runs=160, chunk=4, t_final=20.0)
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "resmpc.runtime.cli", "campaign", "--config", spec.config, "--sets", spec.sets,
           "--lib", spec.lib, "--seed", str(spec.seed), "--runs", str(spec.runs), "--chunk", str(spec.chunk),
           "--t-final", "20.0", "--workers", "1", "--out", str(out), "--quiet"]
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parts = out / "parts"
    t0 = time.time()
    while len(list(parts.glob("*.parquet"))) < 2:
        assert p.poll() is None, p.communicate()
        assert time.time() - t0 < 240
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["status"] == "interrupted"
    done = sorted(parts.glob("*.parquet"))
    assert 2 <= len(done) < len(spec.chunks())
    stamps = {f.name: (f.stat().st_ino, f.stat().st_mtime_ns) for f in done}
    for f in done:
        assert pq.read_table(f).num_rows == spec.chunk            # every written part is complete
    s = run_campaign(spec, out, workers=1, progress=None, resume=True)
    assert s["chunks_computed"] == len(spec.chunks()) - len(done)   # nothing recomputed
    for f in done:
        assert (f.stat().st_ino, f.stat().st_mtime_ns) == stamps[f.name]
    assert same(pq.read_table(out / "records.parquet"), reference(spec))


def test_resume_recomputes_a_damaged_part(spec_for, tmp_path):
    spec = spec_for(runs=4, chunk=2, t_final=1.0)
    out = tmp_path / "d"
    run_campaign(spec, out, workers=1, progress=None)
    ref = pq.read_table(out / "records.parquet")
    p0 = _part_path(out / "parts", 0, 2)
    p0.write_bytes(b"not parquet")
    s = run_campaign(spec, out, workers=1, progress=None, resume=True)
    assert s["chunks_computed"] == 1
    assert same(pq.read_table(out / "records.parquet"), ref)
