"""Where the graph runs: an embedded LocalCluster (one single-threaded worker process per core) or an
existing dask.distributed scheduler. The embedded cluster listens on loopback only: its scheduler accepts
tasks (code) from anyone who can connect, and the dashboard shows the run."""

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


LOOPBACK = "127.0.0.1"
# The dashboard is served to this machine only unless asked otherwise (dask's own default, ':8787', listens
# on every interface).
DEFAULT_DASHBOARD = f"{LOOPBACK}:8787"


def dashboard_address(text: str) -> str:
    """A dashboard address given as HOST:PORT, checked; ValueError says what is wrong. A bare ':PORT' is
    refused rather than read as dask reads it (every interface): opening the dashboard must be explicit."""
    host, sep, port = text.strip().rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{text!r}: expected HOST:PORT, e.g. {DEFAULT_DASHBOARD} (port 0: any free port)")
    if not host:
        raise ValueError(f"{text!r}: name the host: {LOOPBACK}:{port} (this machine only) or 0.0.0.0:{port}"
                         f" (every interface)")
    return f"{host}:{int(port)}"


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            dashboard_address: str | None = DEFAULT_DASHBOARD) -> Iterator[Client]:
    """A client on an existing scheduler (`scheduler`: 'tcp://host:8786') or on a fresh LocalCluster whose
    scheduler and workers listen on loopback only, and its dashboard at `dashboard_address` (None: none)."""
    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    # host: explicit, not left to distributed's default, so that no version of it can open the scheduler.
    with dask.config.set(QUIET), LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=THREAD_ENV,
                                              host=LOOPBACK, dashboard_address=dashboard_address,
                                              silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def worker_threads(client: Client) -> int:
    """Total threads of the connected workers (the parallelism a sweep can use)."""
    return sum(client.nthreads().values()) or 1
