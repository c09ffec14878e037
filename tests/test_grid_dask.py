"""Offline grid on Dask (offline/grid.py): sets.json byte-identical whatever the workers."""
import time

import pytest

from resmpc.offline.artifact import write_sets
from resmpc.offline.config import load_config
from resmpc.offline.grid import run_grid


@pytest.mark.slow
def test_sets_identical_in_process_and_on_1_or_2_workers(configs_dir, tmp_path):
    from distributed import Client, LocalCluster
    cfg = load_config(configs_dir / "double_integrator.toml")
    model, res = run_grid(cfg, jobs=1, progress=None)                 # in this process
    paths = [write_sets(tmp_path / "serial", cfg, model, res)]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        # an existing cluster reached by its scheduler address (2 workers), then 1 worker of it
        model, res = run_grid(cfg, progress=None, scheduler=cl.scheduler_address)
        paths.append(write_sets(tmp_path / "sched2", cfg, model, res))
        cl.scale(1)
        with Client(cl) as client:
            t0 = time.time()
            while len(client.scheduler_info()["workers"]) != 1:
                assert time.time() - t0 < 120, "the cluster did not scale down to 1 worker"
                time.sleep(0.1)
            model, res = run_grid(cfg, progress=None, client=client)
        paths.append(write_sets(tmp_path / "client1", cfg, model, res))
    data = [p.read_bytes() for p in paths]
    assert all(d == data[0] for d in data[1:])
    assert [r.unc.q for r in res] == list(range(len(res)))
