"""Where the graph runs: an embedded LocalCluster (one single-threaded worker process per core), an
existing dask.distributed scheduler, or Slurm jobs (pipeline/sweep/slurm.py). The embedded cluster listens on
loopback only: its scheduler accepts tasks (code) from anyone who can connect, and the dashboard shows the run."""

from __future__ import annotations

import contextlib
import gc
import ipaddress
import logging
import os
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Self

import dask
from distributed import Client, LocalCluster

from pipeline.errors import SchedulerUnreachable, UsageError

if TYPE_CHECKING:
    from pipeline.sweep.slurm import SlurmOptions

# One thread per worker and one BLAS/OpenMP thread per process: a solve is single-threaded by design, and
# oversubscribed math libraries only slow every worker down.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

# Dask's own housekeeping, tuned for long single-threaded tasks: the worker's statistical profiler samples the
# task thread every 10 ms (it contends for the GIL with the solve), and the system monitors poll twice a
# second. Measured on 2 cores: an idle LocalCluster with 2 workers used 6 % of a core in the client and 4-5 %
# in each worker.
QUIET = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "2s",
         "distributed.worker.memory.monitor-interval": "1s", "distributed.scheduler.work-stealing-interval": "500ms"}

# glibc's allocator in a worker as in a plain process. distributed's nanny starts every worker with
# MALLOC_TRIM_THRESHOLD_=65536 (to hand freed memory back to the OS); setting it at all also fixes glibc's mmap
# threshold at 128 KiB, so every larger block that IPOPT, MUMPS and CasADi allocate is mapped and unmapped again
# on each solve. Measured on 2 cores: a worker's reference search took 30 % longer than the same search in a plain
# process, in page faults and munmap (docs/measurements.md, session 19). None unsets it for the nanny
# (distributed.nanny._get_env_variables); the allocator changes no number a solve computes.
NATIVE_MALLOC = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
WORKER_CONFIG = QUIET | NATIVE_MALLOC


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
    if host.startswith("[") and host.endswith("]"):  # an IPv6 literal, as dask writes it
        try:
            ip = ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise ValueError(f"{text!r}: '{host}' is not an IPv6 address") from None
        if ip.is_unspecified:  # the dashboard fails to start on it, after the cluster did
            raise ValueError(f"{text!r}: every interface is 0.0.0.0:{port} (IPv6 '[::]' is not supported)")
        return f"[{ip}]:{int(port)}"
    if ":" in host or "[" in host:
        raise ValueError(f"{text!r}: an IPv6 host is written in brackets, e.g. [::1]:{port}")
    if host.replace(".", "").isdigit():  # numbers only: '0' or '127.1' would be read as an address silently
        try:
            host = str(ipaddress.IPv4Address(host))  # four dotted parts, each 0-255
        except ValueError:
            raise ValueError(f"{text!r}: '{host}' is not a dotted IPv4 address (e.g. {LOOPBACK}, or 0.0.0.0 for"
                             f" every interface)") from None
    elif not _HOSTNAME.fullmatch(host):
        raise ValueError(f"{text!r}: '{host}' is not a host name or IPv4 address")
    return f"{host}:{int(port)}"


_HOSTNAME = re.compile(r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*")


CONNECT_TIMEOUT_S = 5.0


class OnDemand:
    """A client whose embedded LocalCluster starts at its first use: a run with nothing to solve (a rerun on a
    current store, a warm `hv reproduce`) starts no worker processes, whose start, imports and close cost a
    2-core machine about 5 s. Any attribute of a Client starts it and is the started client's; `callbacks` run
    on the started client before its first use (the dashboard's address, the workers' code check)."""

    def __init__(self, start: Callable[[], contextlib.AbstractContextManager[Client]], threads: int,
                 callbacks: list[Callable[[Client], None]] | None = None):
        self._start, self._stack, self._client = start, contextlib.ExitStack(), None
        self.planned_threads = threads  # what worker_threads says before the start
        self.callbacks = list(callbacks or ())
        self.start_s = 0.0  # how long the start took (its workers up, the callbacks run)

    @property
    def started(self) -> bool:
        return self._client is not None

    def client(self) -> Client:
        if self._client is None:
            t0 = time.perf_counter()
            client = self._stack.enter_context(self._start())
            self._client = client
            for callback in self.callbacks:
                callback(client)
            self.start_s = time.perf_counter() - t0
        return self._client

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("_start", "_stack", "_client"):  # copy, pickle, half-built
            raise AttributeError(name)
        return getattr(self.client(), name)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> bool | None:
        return self._stack.__exit__(*exc)


def is_started(client) -> bool:
    """Whether the client's cluster runs (always, but for an OnDemand client not yet used)."""
    return not isinstance(client, OnDemand) or client.started


def when_started(client, callback: Callable[[Client], None]) -> None:
    """callback(client) now, or for an OnDemand client not started yet, once it starts (before its first use)."""
    if is_started(client):
        callback(client)
    else:
        client.callbacks.append(callback)


def start_seconds(client, started_before: bool) -> float:
    """The seconds an OnDemand client's start took, where it started after `started_before` was taken (0 else)."""
    return client.start_s if isinstance(client, OnDemand) and not started_before and client.started else 0.0


def dashboard_link(client) -> str:
    """The dashboard's address ('' where there is none, or the cluster never started)."""
    return str(getattr(client, "dashboard_link", "") or "") if is_started(client) else ""


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            dashboard_address: str | None = DEFAULT_DASHBOARD,
            timeout_s: float = CONNECT_TIMEOUT_S, slurm: SlurmOptions | None = None, on_demand: bool = False,
            on_start: Callable[[Client], None] | None = None) -> Iterator[Client]:
    """A client on an existing scheduler (`scheduler`: 'tcp://host:8786'; SchedulerUnreachable if none answers
    within timeout_s), on Slurm jobs (`slurm`: pipeline/sweep/slurm.py) or on a fresh LocalCluster whose
    scheduler and workers listen on loopback only, and its dashboard at `dashboard_address` (None: none).
    `on_demand`: the LocalCluster starts at the client's first use (OnDemand), not here. `on_start`: called
    with the client once it is up."""
    callbacks = [on_start] if on_start is not None else []
    if slurm is not None:
        from pipeline.sweep.slurm import slurm_client  # dask-jobqueue is loaded only for a Slurm run

        with slurm_client(slurm, dashboard_address) as client:
            for callback in callbacks:
                callback(client)
            yield client
        return
    if scheduler:
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:  # refused, unknown host, timed out: distributed retries until then
            raise SchedulerUnreachable(f"--scheduler {scheduler}: no scheduler answered within {timeout_s:g} s"
                                       f" (--connect-timeout; {type(exc).__name__})") from None
        except ValueError as exc:  # an address distributed cannot parse
            raise UsageError(f"--scheduler {scheduler}: not a scheduler address ({exc})") from None
        with client:
            # A scheduler without workers would take the tasks and never answer: the run would wait forever.
            try:
                client.wait_for_workers(1, timeout=timeout_s)
            except TimeoutError:
                raise SchedulerUnreachable(f"--scheduler {scheduler}: the scheduler has no workers (none joined"
                                           f" within {timeout_s:g} s, --connect-timeout)") from None
            for callback in callbacks:
                callback(client)
            yield client
        return
    n = workers or os.cpu_count() or 1
    with OnDemand(lambda: _embedded(n, dashboard_address), n, callbacks) as client:
        yield client if on_demand else client.client()


@contextmanager
def _embedded(n: int, dashboard_address: str | None) -> Iterator[Client]:
    """A LocalCluster of n single-threaded worker processes on loopback, and a client on it."""
    # host: explicit, not left to distributed's default, so that no version of it can open the scheduler.
    with dask.config.set(WORKER_CONFIG):
        with _sigint_ignored():  # only while the worker processes are spawned
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=THREAD_ENV,
                                   host=LOOPBACK, dashboard_address=dashboard_address, silence_logs=logging.ERROR)
        with contextlib.ExitStack() as stack:
            stack.enter_context(cluster)
            client = stack.enter_context(Client(cluster))
            try:
                yield client
            except BaseException:  # interrupted or failed: the driver reports it, the workers' close is noise
                _quiet_shutdown(client)
                raise
            # A finished run: every result is written, and its close takes under a second. A Ctrl-C there would
            # only interrupt distributed mid-close, which then prints its traceback (seen in CI's end-to-end
            # stage); ignored, the command ends as it would have a moment later.
            with _sigint_ignored():
                _frozen_exit(client)
                stack.close()


def _frozen_exit(client: Client) -> None:
    """Before a finished run's cluster closes: each worker's objects frozen (gc.freeze), so that its exit does
    not collect through the solvers and results it holds. The close waits for every worker process to end:
    0.5 s of fig4_oei's 11 s on 2 cores, 0.1-0.3 s frozen (docs/measurements.md, session 19). Best effort."""
    with contextlib.suppress(Exception):  # a worker already gone: the close that follows is what matters
        client.run(gc.freeze, on_error="ignore")


def _quiet_logs() -> None:
    """In a worker: distributed's messages off (run just before an interrupted or failed run's cluster closes)."""
    for handler in logging.getLogger("distributed").handlers:
        handler.setLevel(logging.CRITICAL + 1)


def _quiet_shutdown(client: Client) -> None:
    """Before an interrupted or failed run's cluster closes: a worker busy in a solve reacts slowly to the
    close, and its heartbeat then fails against the closing connection pool and logs a traceback (a race inside
    distributed, harmless: the driver has written what arrived). Its logs are turned off first, best effort."""
    with contextlib.suppress(Exception):  # the close that follows is what matters
        client.run(_quiet_logs, on_error="ignore")


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while the cluster's worker processes are spawned (and while a finished run's cluster
    closes). A Ctrl-C goes to the terminal's whole process group: workers that caught it printed a traceback
    each while the driver stopped them anyway. A process started with SIGINT ignored keeps it ignored (Python
    installs its handler only over the default), so the driver alone answers a Ctrl-C: one line, the store
    kept. The driver ignores it only during the start (a few seconds) and the close; a worker that the nanny
    restarts later is started with the driver's handler."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread; no terminal drives other threads
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        # None: a handler installed outside Python; Python's own is the nearest to it that can be restored
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)


def trim_threshold() -> str | None:
    """On a worker: its MALLOC_TRIM_THRESHOLD_ (pipeline/sweep/run.py warns where it is set). A function of a
    module that a worker imports anyway and that imports little: what a worker unpickles with a function is its
    module, and from pipeline/sweep/run.py that was the store's stack too (xarray, zarr, pandas: 0.7 s of each
    worker's start on 2 cores, docs/measurements.md, session 21). `client.run(os.environ.get, ...)` would pickle
    the caller's os.environ along with the method."""
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def worker_threads(client: Client) -> int:
    """Total threads of the connected workers (the parallelism a sweep can use; an OnDemand client not started
    yet: those it would start)."""
    if not is_started(client):
        return client.planned_threads
    return sum(client.nthreads().values()) or 1
