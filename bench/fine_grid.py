"""Finer offline grid on Dask (not a test): wall time for 1 and 2 workers, certified count, identical sets.json.

    python bench/fine_grid.py --config configs/acc.toml --n-omega 40 --n-y 6 --out build/fine_grid
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
import tomllib
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="configs/acc.toml")
    ap.add_argument("--n-omega", type=int, default=40)
    ap.add_argument("--n-y", type=int, default=6)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts of the embedded cluster")
    ap.add_argument("--out", default="build/fine_grid")
    a = ap.parse_args(argv)
    from resmpc.offline.compute import compute_sets
    from resmpc.offline.config import parse_config
    from resmpc.offline.cluster import dask_client
    data = tomllib.loads(Path(a.config).read_text())
    data["grid"]["n_omega"], data["grid"]["n_y"] = a.n_omega, a.n_y
    cfg = parse_config(data, f"{a.config} with grid n_omega={a.n_omega}, n_y={a.n_y}")
    out = Path(a.out)
    res = {"n_omega": a.n_omega, "n_y": a.n_y, "runs": {}}
    digests = set()
    for w in (int(t) for t in a.workers.split(",")):
        with dask_client(workers=w) as client:       # cluster start-up outside the timing
            # the workers' CPU seconds as well as the wall time: on a shared (loaded) machine the wall time
            # alone says little about 1 -> 2 worker scaling, the CPU time does not depend on the load
            cpu0 = client.run(time.process_time)
            t0 = time.perf_counter()
            run = compute_sets(cfg, out / f"workers{w}", progress=sys.stderr, client=client)
            dt = time.perf_counter() - t0
            cpu = sum(client.run(time.process_time).values()) - sum(cpu0.values())
        p, results = run.path, run.results
        h = hashlib.sha256(p.read_bytes()).hexdigest()
        digests.add(h)
        n_cert = sum(r.certified for r in results)
        load = os.getloadavg()[1]
        res["runs"][str(w)] = {"wall_seconds": dt, "worker_cpu_seconds": cpu, "points": len(results),
                               "certified": n_cert, "sha256": h, "loadavg_5min_after": load}
        print(f"{w} worker(s): {len(results)} points in {dt:.1f} s wall, {cpu:.1f} worker CPU-s (load {load:.1f}), "
              f"certified {n_cert}, sets.json sha256 {h[:16]}", flush=True)
    res["identical"] = len(digests) == 1
    print(f"sets.json identical for every worker count: {res['identical']}")
    (out / "fine_grid.json").write_text(json.dumps(res, indent=1) + "\n")
    return 0 if res["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
