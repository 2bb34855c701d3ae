"""Where the graph runs on Slurm: a dask-jobqueue SLURMCluster whose scheduler runs in this process, one
single-core, single-threaded worker per Slurm job, and every job whose worker is lost (cancelled, preempted,
past its walltime) replaced by a new one."""

from __future__ import annotations

import contextlib
import logging
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from functools import partial

import dask
from distributed import Client
from distributed.core import Status
from tornado.ioloop import PeriodicCallback

from pipeline.errors import SchedulerUnreachable, SpecError, UsageError

log = logging.getLogger(__name__)

MAX_JOBS = 10_000  # a sanity bound on --jobs / --adapt, not a site limit (Slurm enforces those)
DEFAULT_JOBS = 2
DEFAULT_WAIT_S = 300.0
DEFAULT_MEMORY = "2GB"  # a solver is about 100 MB resident at N = 41; the rest is headroom for the worker
JOB_NAME = "hv-worker"
LOOPBACK = "127.0.0.1"

# sbatch options that decide a job's shape: hv runs one single-threaded worker in a job of one task on one CPU.
FIXED = frozenset({"cpus-per-task", "ntasks", "ntasks-per-node", "nodes", "array", "wrap", "c", "n", "N"})
# sbatch options that dask-jobqueue writes itself, from its own parameters (and mem: the job's --mem, and the
# worker's memory limit from it).
MAPPED = {"partition": "queue", "account": "account", "time": "walltime", "job-name": "job_name"}
_KEY = re.compile(r"[A-Za-z][A-Za-z0-9-]*")
# A value goes into a #SBATCH line of a shell script: printable, no white space (a newline would start a command).
_VALUE = re.compile(r"[!-~]+")
_MEM = re.compile(r"(\d+)([KMGTkmgt]?)")

# Replacement: a job's worker that left is closed (its job cancelled) after this long, and the replacer then
# submits a new job under the same name. Dask's default (15 s) waits for a worker that may come back; a Slurm
# job whose worker left does not.
LOST_WORKER_TIMEOUT = "5s"
REPLACE_INTERVAL_MS = 2000
# Adaptive scaling's pace for Slurm jobs: dask's default retires a worker idle for 3 s (3 checks 1 s apart), and
# a job costs a queue wait, a start and its solver builds (seen with the quick spec: jobs started and retired
# twice in 20 s); an idle worker is kept for 30 s.
ADAPT = {"interval": "2s", "wait_count": 15}
# A job's worker is told to close this long before its walltime (dask's --lifetime): it leaves the scheduler as
# a planned departure instead of being killed by Slurm mid-solve, and the replacer submits its successor.
RETIRE_BEFORE_S = 60


@dataclass(frozen=True)
class SlurmOptions:
    """What `hv sweep --slurm` asks of Slurm: a fixed number of jobs, or adaptive bounds (min, max); sbatch
    options as (KEY, VALUE) pairs; the address the scheduler listens on (None: dask-jobqueue's configuration
    where it names one, else loopback); how long to wait for the first worker."""

    jobs: int = DEFAULT_JOBS
    adapt: tuple[int, int] | None = None
    options: tuple[tuple[str, str], ...] = ()
    listen: str | None = None
    wait_s: float = DEFAULT_WAIT_S

    @property
    def first_jobs(self) -> int:
        return self.adapt[0] if self.adapt else self.jobs


def parse_slurm_option(text: str) -> tuple[str, str]:
    """'KEY=VALUE' as an sbatch long option and its value; ValueError says what is wrong."""
    key, sep, value = text.partition("=")
    key = key.strip().removeprefix("--")
    if not sep or not _KEY.fullmatch(key):
        raise ValueError(f"{text!r}: expected KEY=VALUE with KEY an sbatch option, e.g. partition=normal")
    if key in FIXED:
        raise ValueError(f"{key}: hv runs one single-threaded worker per job (one task, one CPU); use --jobs or"
                         f" --adapt for more workers")
    if not _VALUE.fullmatch(value):
        raise ValueError(f"{key}: the value {value!r} is empty or has white space or control characters")
    if key == "mem":
        memory_bytes(value)
    return key, value


def parse_adapt(text: str) -> tuple[int, int]:
    """'MIN:MAX' job counts, 1 <= MIN <= MAX <= MAX_JOBS; ValueError says what is wrong."""
    low, sep, high = text.partition(":")
    if not sep or not low.strip().isdigit() or not high.strip().isdigit():
        raise ValueError(f"{text!r}: expected MIN:MAX job counts, e.g. 1:16")
    lo, hi = int(low), int(high)
    if not 1 <= lo <= hi <= MAX_JOBS:
        raise ValueError(f"{text!r}: need 1 <= MIN <= MAX <= {MAX_JOBS} (MIN 1: the sweep needs a worker to start)")
    return lo, hi


def walltime_s(text: str) -> float | None:
    """A Slurm time limit in seconds: 'MM', 'MM:SS', 'HH:MM:SS', 'D-HH', 'D-HH:MM', 'D-HH:MM:SS'; None if it
    is none of those (sbatch then says what is wrong)."""
    days, sep, rest = text.partition("-")
    if not sep:
        days, rest = "0", text
    parts = rest.split(":")
    if not days.isdigit() or not 1 <= len(parts) <= 3 or not all(p.isdigit() for p in parts):
        return None
    n = [int(p) for p in parts]
    if sep:
        h, m, s = (n + [0, 0])[:3]
    elif len(n) == 3:
        h, m, s = n
    else:
        h, m, s = 0, n[0], n[1] if len(n) == 2 else 0
    return float(int(days) * 86400 + h * 3600 + m * 60 + s)


def memory_bytes(text: str) -> str:
    """A Slurm memory size ('4G', '4000': MB) as dask writes it ('4GiB', '4000MiB'; Slurm's units are binary);
    ValueError when it is not one."""
    match = _MEM.fullmatch(text)
    if not match:
        raise ValueError(f"mem: {text!r} is not a Slurm memory size (e.g. 4G, or 4000 for MB)")
    number, unit = match.groups()
    return f"{number}{(unit or 'M').upper()}iB"


def _job_kwargs(opts: SlurmOptions, host: str | None) -> dict:
    """SLURMCluster's job parameters: dask-jobqueue's configuration (jobqueue.slurm.*, e.g.
    ~/.config/dask/jobqueue.yaml) first, the command line's --slurm-option over it, hv's fixed shape last."""
    from pipeline.sweep.cluster import NATIVE_MALLOC, QUIET, THREAD_ENV

    conf = partial(dask.config.get, default=None)
    kwargs: dict = {"job_name": JOB_NAME}
    extra = list(conf("jobqueue.slurm.job-extra-directives") or [])
    for key, value in opts.options:
        if key in MAPPED:
            kwargs[MAPPED[key]] = value
        elif key == "mem":  # the job's --mem as given, and the worker's memory limit from it
            kwargs |= {"job_mem": value, "memory": memory_bytes(value)}
        else:
            extra.append(f"--{key}={value}")
    kwargs.setdefault("memory", conf("jobqueue.slurm.memory") or DEFAULT_MEMORY)
    # The workers' Dask settings as the embedded cluster's (QUIET), through the environment the job exports.
    quiet = {"DASK_" + k.upper().replace(".", "__").replace("-", "_"): str(v) for k, v in QUIET.items()}
    # The nanny's environment without MALLOC_TRIM_THRESHOLD_ (cluster.NATIVE_MALLOC). Dask lowercases the keys of
    # its environment variables, so the variable's name travels inside the value, a literal it parses.
    quiet["DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON"] = shlex.quote(repr(
        {k.rsplit(".", 1)[1]: v for k, v in NATIVE_MALLOC.items()}))
    prologue = list(conf("jobqueue.slurm.job-script-prologue") or [])
    prologue += [f"export {k}={v}" for k, v in (THREAD_ENV | quiet).items()]
    worker_args = list(conf("jobqueue.slurm.worker-extra-args") or [])
    if host == LOOPBACK:  # the workers of a one-machine Slurm listen where the scheduler does: loopback only
        worker_args += ["--host", LOOPBACK]
    walltime = kwargs.get("walltime") or conf("jobqueue.slurm.walltime")
    limit = walltime_s(str(walltime)) if walltime else None
    if limit and limit > 5 * RETIRE_BEFORE_S:
        worker_args += ["--lifetime", f"{int(limit - RETIRE_BEFORE_S)}s"]
    return kwargs | {"cores": 1, "processes": 1, "job_cpu": 1, "job_extra_directives": extra,
                     "job_script_prologue": prologue, "worker_extra_args": worker_args}


def _scheduler_options(opts: SlurmOptions, dashboard_address: str | None) -> tuple[dict, str | None]:
    """The scheduler's options and the host it listens on (None: an interface dask-jobqueue's configuration
    names). Loopback unless --slurm-listen or the configuration says otherwise: a scheduler runs whatever tasks
    reach it, so opening it to a network is a choice made explicitly."""
    configured = dict(dask.config.get("jobqueue.slurm.scheduler-options", default=None) or {})
    if opts.listen:
        configured.pop("interface", None)
        host: str | None = opts.listen
        configured["host"] = host
    elif "host" in configured or "interface" in configured or dask.config.get("jobqueue.slurm.interface",
                                                                             default=None):
        host = configured.get("host")
    else:
        host = configured["host"] = LOOPBACK
    # Always given: dask-jobqueue's default (':8787') would open the scheduler's HTTP server on every interface.
    # Without a dashboard the server still serves its health routes: on loopback, on any free port.
    configured["dashboard_address"] = dashboard_address or f"{LOOPBACK}:0"
    if not dashboard_address:
        configured["dashboard"] = False
    return configured, host


def _jobqueue():
    """dask_jobqueue, imported with this process's SIGINT handler kept: its runner module installs one at import
    (sys.exit), which turned a Ctrl-C into exit code 0 without a word instead of hv's interrupt (exit 130)."""
    previous = signal.getsignal(signal.SIGINT)
    import dask_jobqueue

    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is not previous:
        # None: a handler installed outside Python; Python's own is the nearest to it that can be restored
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
    return dask_jobqueue


def job_script(opts: SlurmOptions, scheduler: str = "tcp://SCHEDULER:PORT") -> str:
    """The sbatch script one job runs (with a placeholder scheduler address unless given); starts nothing."""
    SLURMJob = _jobqueue().slurm.SLURMJob

    _, host = _scheduler_options(opts, None)
    return SLURMJob(scheduler, name="hv-worker-N", **_job_kwargs(opts, host)).job_script()


class _Replacer:
    """Called in the cluster's event loop every REPLACE_INTERVAL_MS: a job whose worker was lost (its name still
    wanted, no job behind it any more) is submitted again. dask's SpecCluster opens missing workers only when it
    is rescaled, and adaptive scaling at an unchanged target never rescales. Only names that had a job count:
    a name adaptive scaling has just added is not lost, its job is being submitted."""

    def __init__(self, cluster) -> None:
        self.cluster = cluster
        self.seen: set = set()
        self.reported: set = set()

    def __call__(self) -> None:
        cluster = self.cluster
        if cluster.status != Status.running:
            return
        self.seen |= set(cluster.workers)
        self.reported &= set(cluster.worker_spec) - set(cluster.workers)  # a name with a job again: forget it
        lost = (set(cluster.worker_spec) - set(cluster.workers)) & self.seen
        if not lost:
            return
        if lost - self.reported:
            log.warning("slurm: replacing the job(s) of lost worker(s) %s", ", ".join(sorted(map(str, lost))))
            self.reported |= lost
        cluster.scale(jobs=len(cluster.worker_spec))  # reopens the missing names, touches the others not


def job_ids(cluster) -> list[str]:
    """The Slurm job ids of the cluster's current jobs (submitted, running or pending)."""
    return sorted((str(j.job_id) for j in list(cluster.workers.values()) if getattr(j, "job_id", None)), key=int)


def _check_submission(cluster) -> None:
    """sbatch --test-only on the job script: a partition, account or limit that Slurm refuses is one line
    before any job is queued (a refused submission inside dask-jobqueue is only logged)."""
    with tempfile.NamedTemporaryFile("w", suffix=".sh", prefix="hv-slurm-") as f:
        f.write(cluster.job_script())
        f.flush()
        run = subprocess.run(["sbatch", "--test-only", f.name], capture_output=True, text=True, timeout=60,
                             check=False)
    if run.returncode != 0:
        message = " ".join((run.stderr or run.stdout).split()) or f"exit code {run.returncode}"
        raise UsageError(f"--slurm: sbatch refused the job script: {message}")


def _states(ids: list[str]) -> str:
    """'ID STATE (REASON)' of each job as squeue reports it, for the message when no worker joined."""
    if not ids:
        return "no job was submitted"
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        run = subprocess.run(["squeue", "-h", "-t", "all", "-j", ",".join(ids), "-o", "%i %T (%r)"],
                             capture_output=True, text=True, timeout=30, check=False)
        if run.returncode == 0 and run.stdout.strip():
            return "; ".join(line.strip() for line in run.stdout.splitlines())
    return "jobs " + ", ".join(ids) + " (squeue did not answer)"


@contextlib.contextmanager
def slurm_client(opts: SlurmOptions, dashboard_address: str | None) -> Iterator[Client]:
    """A client on a fresh SLURMCluster (scheduler in this process, workers in Slurm jobs), once its first
    worker has joined; the jobs are cancelled when the block ends. UsageError when sbatch refuses the job
    script, SchedulerUnreachable when Slurm is not there or no worker joins within opts.wait_s."""
    if shutil.which("sbatch") is None:
        raise SchedulerUnreachable("--slurm: no sbatch on PATH (run hv on a Slurm login node or in an allocation;"
                                   " scripts/local-slurm starts a Slurm on this machine)")
    from pipeline.sweep.cluster import QUIET

    SLURMCluster = _jobqueue().SLURMCluster

    scheduler_options, host = _scheduler_options(opts, dashboard_address)
    started = time.perf_counter()
    with dask.config.set(QUIET | {"distributed.deploy.lost-worker-timeout": LOST_WORKER_TIMEOUT}):
        cluster = SLURMCluster(scheduler_options=scheduler_options, silence_logs=logging.ERROR,
                               **_job_kwargs(opts, host))
        with cluster, Client(cluster) as client:
            _check_submission(cluster)
            if opts.adapt:
                cluster.adapt(minimum_jobs=opts.adapt[0], maximum_jobs=opts.adapt[1], **ADAPT)
            cluster.scale(jobs=opts.first_jobs)
            replacer = PeriodicCallback(_Replacer(cluster), REPLACE_INTERVAL_MS)
            cluster.periodic_callbacks["hv-replace-lost"] = replacer  # stopped by the cluster's close
            cluster.loop.add_callback(replacer.start)
            try:
                client.wait_for_workers(1, timeout=opts.wait_s)
            except TimeoutError:
                raise SchedulerUnreachable(f"--slurm: no worker joined within {opts.wait_s:g} s (--slurm-wait):"
                                           f" {_states(job_ids(cluster))}") from None
            _same_code(client)
            print(f"slurm: jobs {', '.join(job_ids(cluster))} ({JOB_NAME}, scheduler {cluster.scheduler_address});"
                  f" first worker after {time.perf_counter() - started:.1f} s", file=sys.stderr)
            yield client


def _same_code(client: Client) -> None:
    """The check run_sweep makes of every worker, made here first to name --slurm: a job whose node sees another
    installation (another package or CasADi version) would store results hashed with the wrong code."""
    from model.version import code_fingerprint

    mine = code_fingerprint()
    stray = sorted(w for w, fp in client.run(code_fingerprint).items() if fp != mine)
    if stray:
        raise SpecError(f"--slurm: {len(stray)} worker(s) run different model code than this client (e.g."
                        f" {stray[0]}); the jobs must see the same tiltrotor-hv installation as this client")


def worker_job_ids(client: Client) -> dict[str, str | None]:
    """Each connected worker's SLURM_JOB_ID (None: a worker not started by Slurm), asked of the worker itself."""
    return client.run(_slurm_job_id)


def _slurm_job_id() -> str | None:
    import os

    return os.environ.get("SLURM_JOB_ID")
