"""Offline grid on Dask (offline/grid.py): sets.json byte-identical whatever the workers."""
import time

import pytest

from resmpc.offline.compute import compute_sets
from resmpc.offline.config import load_config


@pytest.mark.slow
def test_sets_identical_in_process_and_on_1_or_2_workers(configs_dir, tmp_path):
    from distributed import Client, LocalCluster
    cfg = load_config(configs_dir / "double_integrator.toml")
    serial = compute_sets(cfg, tmp_path / "serial", jobs=1)                 # in this process
    paths, res = [serial.path], serial.results
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        # an existing cluster reached by its scheduler address (2 workers), then 1 worker of it
        paths.append(compute_sets(cfg, tmp_path / "sched2", scheduler=cl.scheduler_address).path)
        cl.scale(1)
        with Client(cl) as client:
            t0 = time.time()
            while len(client.scheduler_info()["workers"]) != 1:
                assert time.time() - t0 < 120, "the cluster did not scale down to 1 worker"
                time.sleep(0.1)
            paths.append(compute_sets(cfg, tmp_path / "client1", client=client).path)
    data = [p.read_bytes() for p in paths]
    assert all(d == data[0] for d in data[1:])
    assert [r.unc.q for r in res] == list(range(len(res)))
