"""Where the graph runs: an embedded LocalCluster (one single-threaded worker process per core) or an
existing dask.distributed scheduler."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

from distributed import Client, LocalCluster

# One thread per worker and one BLAS/OpenMP thread per process: a solve is single-threaded by design, and
# oversubscribed math libraries only slow every worker down.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            dashboard_address: str | None = ":8787") -> Iterator[Client]:
    """A client on an existing scheduler (`scheduler`: 'tcp://host:8786') or on a fresh LocalCluster."""
    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=THREAD_ENV,
                      dashboard_address=dashboard_address, silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def worker_threads(client: Client) -> int:
    """Total threads of the connected workers (the parallelism a sweep can use)."""
    return sum(client.nthreads().values()) or 1
