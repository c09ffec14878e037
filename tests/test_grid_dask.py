"""Offline grid on Dask (offline/grid.py): sets.json byte-identical whatever the workers."""
from resmpc.offline.artifact import write_sets
from resmpc.offline.config import load_config
from resmpc.offline.grid import run_grid


def test_sets_identical_for_1_and_2_workers_and_a_scheduler(configs_dir, tmp_path):
    from distributed import LocalCluster
    cfg = load_config(configs_dir / "double_integrator.toml")
    paths = []
    for name, kw in (("serial", {"jobs": 1}), ("dask2", {"jobs": 2})):
        model, res = run_grid(cfg, progress=None, **kw)
        paths.append(write_sets(tmp_path / name, cfg, model, res))
    # an existing (here: 1-worker) cluster reached by its scheduler address
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        model, res = run_grid(cfg, progress=None, scheduler=cl.scheduler_address)
        paths.append(write_sets(tmp_path / "sched", cfg, model, res))
    data = [p.read_bytes() for p in paths]
    assert all(d == data[0] for d in data[1:])
    assert [r.unc.q for r in res] == list(range(len(res)))
