"""Campaign throughput (not a test): runs/s per core of the per-run loop vs the batched engine, 1 vs 2 workers.

    python bench/campaign_bench.py --sets build/acc/sets.json --lib build/c/libresmpc.so --out build/campaign_bench

Detector mode, nominal scenario, 20 s ACC runs. "loop": simulator.simulate with CController per run
(what `resmpc simulate --backend c --mode detector` does per run); "batch": runtime/sim/batch.py.
Single-process numbers time run_chunk in this process (no Dask, one core, records checked error-free);
the worker numbers time a whole run_campaign (embedded LocalCluster start-up and shutdown included)
with 1 and 2 workers.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(REPO / "configs" / "acc.toml"))
    ap.add_argument("--sets", required=True)
    ap.add_argument("--lib", required=True)
    ap.add_argument("--out", default="build/campaign_bench")
    ap.add_argument("--loop-runs", type=int, default=40)
    ap.add_argument("--batch-runs", type=int, default=400)
    ap.add_argument("--worker-runs", type=int, default=2000)
    a = ap.parse_args(argv)
    from resmpc.runtime.studies.campaign import run_campaign, run_chunk
    from resmpc.runtime.studies.campaign_spec import CampaignSpec
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {}
    base = CampaignSpec(config=a.config, sets=a.sets, lib=a.lib, seed=1, modes=("detector",))
    for engine, n in (("loop", a.loop_runs), ("batch", a.batch_runs)):
        spec = base.with_(engine=engine, runs=n, chunk=min(n, 100))
        run_chunk(spec, 0, 0, 2)                      # warm-up (imports, library load)
        t0, c0 = time.perf_counter(), time.process_time()
        for c, j0, j1 in spec.chunks():
            rows = run_chunk(spec, c, j0, j1)
            assert not any(r["error"] for r in rows), rows[0]["error"]
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        res[f"{engine}_single_process"] = {"runs": n, "seconds": dt, "cpu_seconds": cpu, "runs_per_second": n / dt,
                                           "runs_per_cpu_second": n / cpu}
        print(f"{engine:5s} in-process: {n} runs in {dt:.2f} s wall ({n / dt:.1f} runs/s), {cpu:.2f} s CPU "
              f"({n / cpu:.1f} runs per CPU second)", flush=True)
    for w in (1, 2):
        spec = base.with_(runs=a.worker_runs, chunk=100)
        d = out / f"workers{w}"
        shutil.rmtree(d, ignore_errors=True)
        t0 = time.perf_counter()
        s = run_campaign(spec, d, workers=w, progress=None)
        dt = time.perf_counter() - t0
        res[f"batch_workers{w}"] = {"runs": a.worker_runs, "seconds_incl_cluster_start": dt,
                                    "task_phase_seconds": s["wall_seconds"], "runs_per_second": a.worker_runs / dt,
                                    "runs_per_cpu_second": s["runs_per_cpu_second"],
                                    "task_cpu_seconds": s["task_cpu_seconds"]}
        print(f"batch on {w} worker(s): {a.worker_runs} runs in {dt:.1f} s = {a.worker_runs / dt:.1f} runs/s wall; "
              f"{s['runs_per_cpu_second']:.1f} runs per task CPU second", flush=True)
    (out / "campaign_bench.json").write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out / 'campaign_bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
