"""Dask distributed client for ResMPC's parallel work: an embedded LocalCluster, or an existing scheduler.

`resmpc offline` (grid points) and `resmpc campaign` (closed-loop runs) submit their tasks to
the client this context manager yields. Nothing here schedules anything itself: Dask does the
placement, retries on lost workers and load balancing. Workers run one task at a time
(threads_per_worker=1): the generated C controller keeps static solver workspaces, and the
small dense linear algebra gains nothing from threads.
"""
from __future__ import annotations

import logging
import os
import warnings
from contextlib import contextmanager

__all__ = ["dask_client", "default_workers"]


def default_workers() -> int:
    """Worker processes of the embedded cluster: one per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:        # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """Yield a distributed.Client: on `scheduler` (e.g. 'tcp://host:8786') if given, else on an
    embedded LocalCluster of `workers` single-threaded worker processes (default: one per core).

    The embedded cluster has no dashboard and is shut down on exit. With `scheduler`, the
    cluster's own worker count applies and `workers` is ignored.
    """
    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    # worker processes inherit the environment: keep BLAS single-threaded there too
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    with warnings.catch_warnings():
        # another cluster on this machine holds the default HTTP port: distributed warns on stderr and picks another
        warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    with cluster, Client(cluster) as client:
        client.wait_for_workers(n)        # all of them up before the first task (worker counts are reported)
        yield client
