"""Where the graph runs: an embedded LocalCluster (one single-threaded worker process per core) or an
existing dask.distributed scheduler."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

import dask
from distributed import Client, LocalCluster

# One thread per worker and one BLAS/OpenMP thread per process: a solve is single-threaded by design, and
# oversubscribed math libraries only slow every worker down.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

# Dask's own housekeeping, tuned for long single-threaded tasks: the worker's statistical profiler samples the
# task thread every 10 ms (it contends for the GIL with the solve), and the system monitors poll twice a
# second. Measured on 2 cores: an idle LocalCluster with 2 workers used 6 % of a core in the client and 4-5 %
# in each worker.
QUIET = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "2s",
         "distributed.worker.memory.monitor-interval": "1s", "distributed.scheduler.work-stealing-interval": "500ms"}


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            dashboard_address: str | None = ":8787") -> Iterator[Client]:
    """A client on an existing scheduler (`scheduler`: 'tcp://host:8786') or on a fresh LocalCluster."""
    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    with dask.config.set(QUIET), LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=THREAD_ENV,
                      dashboard_address=dashboard_address, silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def worker_threads(client: Client) -> int:
    """Total threads of the connected workers (the parallelism a sweep can use)."""
    return sum(client.nthreads().values()) or 1
