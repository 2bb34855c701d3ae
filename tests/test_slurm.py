"""Sweeps on a real Slurm: the single-node one scripts/local-slurm starts on loopback (munged, slurmctld, slurmd).
`hv sweep --slurm` runs the quick spec with its workers in Slurm jobs, one of them cancelled mid-sweep with
scancel, and stores bitwise what the embedded cluster stores; the workers report Slurm's SLURM_JOB_ID. The
stage of .ci/run that runs these (`pytest -m slurm`) sets HV_REQUIRE_SLURM=1: there a Slurm that cannot be
started fails the test instead of skipping it. The options' refusals need no Slurm and run in the default run."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr
from helpers import HV, cheap_solver, run_main, write_spec

from model.paths import ROOT
from pipeline.sweep.slurm import SlurmOptions, _job_kwargs

SCRIPT = ROOT / "scripts" / "local-slurm"
QUICK = ROOT / "configs" / "sweeps" / "quick.yaml"
# What differs between two runs of the same sweep by design: how long things took and when they finished.
NOT_COMPARED = {"solve_s", "build_s", "finished_unix_s"}


def _slurm_dir() -> Path:
    return Path(os.environ.get("HV_SLURM_DIR", "/tmp/hv-slurm"))


@pytest.fixture(scope="module")
def slurm_env():
    """The local Slurm, started by scripts/local-slurm unless it already runs (then left running), and the
    environment that reaches it. Skipped, saying why, where it cannot start; failed instead with
    HV_REQUIRE_SLURM=1 (CI, and this project's machines)."""
    env = os.environ | {"SLURM_CONF": str(_slurm_dir() / "slurm.conf")}
    running = subprocess.run([str(SCRIPT), "status"], env=env, capture_output=True, text=True, timeout=60,
                             check=False).returncode == 0
    if not running:
        start = subprocess.run([str(SCRIPT), "start"], env=env, capture_output=True, text=True, timeout=600,
                               check=False)
        if start.returncode != 0:
            why = f"scripts/local-slurm start failed (exit {start.returncode}): {start.stderr.strip()[-800:]}"
            if os.environ.get("HV_REQUIRE_SLURM") == "1":
                pytest.fail(why)
            pytest.skip(why)
    yield env
    if not running:
        subprocess.run([str(SCRIPT), "stop"], env=env, capture_output=True, text=True, timeout=120, check=False)


def _squeue(env: dict, *args: str) -> list[str]:
    out = subprocess.run(["squeue", "-h", *args], env=env, capture_output=True, text=True, timeout=30, check=True)
    return out.stdout.split()


def _jobcomp() -> dict[str, str]:
    """Slurm's own record of every finished job (jobcomp/filetxt): job id -> JobState."""
    text = (_slurm_dir() / "log" / "jobcomp.txt").read_text()
    return dict(re.findall(r"JobId=(\d+) .*?JobState=(\S+)", text))


def _finished_since(before: set[str], count: int, timeout: float = 30.0) -> dict[str, str]:
    """The jobs Slurm recorded as finished since `before`, once there are `count` of them (a job cancelled at
    the sweep's close is recorded when its processes have exited: a moment later)."""
    t0 = time.monotonic()
    while True:
        ran = {job: state for job, state in _jobcomp().items() if job not in before}
        if len(ran) >= count or time.monotonic() - t0 > timeout:
            return ran
        time.sleep(0.2)


def _arrays(store: Path) -> dict[str, np.ndarray]:
    """Every array of the store and of its groups, by path, but those NOT_COMPARED."""
    out = {}
    for path, array in zarr.open_group(store, mode="r").arrays():
        out[path] = array[...]
    for name, group in zarr.open_group(store, mode="r").groups():
        for path, array in group.arrays():
            out[f"{name}/{path}"] = array[...]
    return {p: a for p, a in out.items() if p.rsplit("/", 1)[-1] not in NOT_COMPARED}


@pytest.mark.slurm
@pytest.mark.solver
@pytest.mark.cluster
def test_workers_are_slurm_jobs_that_report_their_job_id(slurm_env, monkeypatch, tmp_path):
    """Through the Python API (docs/examples/slurm_sweep.py's route), adaptive at two jobs: every worker runs
    inside a Slurm job that squeue shows running, and its SLURM_JOB_ID is that job's."""
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.slurm import JOB_NAME, SlurmOptions, job_ids, worker_job_ids

    for name, value in slurm_env.items():
        monkeypatch.setenv(name, value)
    options = SlurmOptions(adapt=(2, 2), options=(("output", f"{tmp_path}/%j.out"),), wait_s=120)
    with connect(dashboard_address=None, slurm=options) as client:
        client.wait_for_workers(2, timeout=120)
        ids = worker_job_ids(client)
        submitted = set(job_ids(client.cluster))
        running = set(_squeue(slurm_env, "-n", JOB_NAME, "-t", "RUNNING", "-o", "%i"))
    assert len(ids) == 2 and None not in ids.values(), ids
    assert set(ids.values()) == submitted, (ids, submitted)  # the jobs this cluster submitted, no others
    assert set(ids.values()) <= running, (ids, running)
    assert len(set(ids.values())) == 2  # one worker per job


@pytest.mark.slurm
@pytest.mark.solver
@pytest.mark.cluster
def test_a_slurm_sweep_with_its_job_cancelled_midway_stores_bitwise_the_embedded_clusters(slurm_env, tmp_path):
    """The quick spec (9 rays and the reference search) through `hv sweep --slurm --jobs 1`, and that one job
    cancelled with scancel once the sweep has started (its store exists, its first tasks are on the worker):
    nothing can go on but on the job that replaces it. The sweep finishes, exit 0, every point verified, and
    the store holds bitwise the numbers of the same sweep on the embedded cluster (all but the clock's)."""
    embedded = tmp_path / "embedded.zarr"
    ref = subprocess.run([str(HV), "sweep", str(QUICK), "--store", str(embedded), "--workers", "2", "--no-progress",
                          "--dashboard-address", "127.0.0.1:0"], capture_output=True, text=True, timeout=600,
                         check=False, cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr[-3000:]

    store = tmp_path / "slurm.zarr"
    logs = tmp_path / "jobs"
    logs.mkdir()
    before = set(_jobcomp())
    started = time.monotonic()
    proc = subprocess.Popen([str(HV), "sweep", str(QUICK), "--store", str(store), "--slurm", "--jobs", "1",
                             "--slurm-option", f"output={logs}/%j.out", "--slurm-wait", "120", "--no-progress",
                             "--dashboard-address", "127.0.0.1:0", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=slurm_env)
    stdout: list[str] = []
    stderr: list[str] = []
    readers = [threading.Thread(target=lambda f=f, lines=lines: lines.extend(f), daemon=True)
               for f, lines in ((proc.stdout, stdout), (proc.stderr, stderr))]
    for reader in readers:
        reader.start()

    def wait_for(condition, what: str, timeout: float = 180.0) -> None:
        while not condition():
            if proc.poll() is not None:
                pytest.fail(f"hv sweep ended (rc {proc.returncode}) before {what}: {''.join(stderr)}")
            if time.monotonic() - started > timeout:
                proc.kill()
                pytest.fail(f"no {what} within {timeout} s: {''.join(stderr)}")
            time.sleep(0.1)

    wait_for(lambda: any(ln.startswith("slurm: jobs ") for ln in stderr), "Slurm job's worker")
    (line,) = [ln for ln in stderr if ln.startswith("slurm: jobs ")]
    first = re.match(r"slurm: jobs (\d+) ", line).group(1)
    assert _squeue(slurm_env, "-j", first, "-o", "%T") == ["RUNNING"]
    wait_for(lambda: (store / "zarr.json").exists(), "store")  # the sweep's first tasks are submitted
    subprocess.run(["scancel", first], env=slurm_env, check=True, timeout=30)
    proc.wait(timeout=420)
    for reader in readers:
        reader.join(10)
    elapsed = time.monotonic() - started
    text = "".join(stderr)
    assert proc.returncode == 0, text[-3000:]
    assert "replacing the job(s) of lost worker(s)" in text, text[-3000:]

    # Slurm's own record: the cancelled job, and the job that replaced it and ran the rest (cancelled in its
    # turn by the sweep's close), both of this run.
    ran = _finished_since(before, 2)
    assert first in ran and ran[first] == "CANCELLED", ran
    assert len(ran) >= 2, ran
    summary = json.loads("".join(stdout))
    assert summary["counts"]["verified"] == 9 and summary["computed"] == 9, summary["counts"]

    a, b = _arrays(embedded), _arrays(store)
    assert a.keys() == b.keys()
    differ = sorted(p for p in a if not np.array_equal(a[p], b[p], equal_nan=a[p].dtype.kind == "f"))
    assert not differ, differ
    assert xr.open_zarr(store).status.size == 9
    print(f"slurm sweep with a cancelled job: {elapsed:.1f} s, jobs {sorted(ran, key=int)}")


# The refusals: one line naming the option, exit 2, before anything starts (no Slurm needed).
@pytest.mark.parametrize("argv, message", [
    (["--jobs", "2"], "--jobs: only with --slurm"),
    (["--slurm-option", "partition=x"], "--slurm-option: only with --slurm"),
    (["--slurm", "--scheduler", "tcp://127.0.0.1:1"], "--slurm and --scheduler: give one"),
    (["--slurm", "--workers", "2"], "--workers: the embedded cluster's"),
    (["--slurm", "--jobs", "2", "--adapt", "1:2"], "--jobs and --adapt: give one"),
    (["--slurm", "--jobs", "0"], "--jobs 0: must lie in [1, 10000]"),
    (["--slurm", "--adapt", "0:4"], "--adapt '0:4': need 1 <= MIN <= MAX"),
    (["--slurm", "--adapt", "four"], "--adapt 'four': expected MIN:MAX"),
    (["--slurm", "--slurm-option", "cpus-per-task=4"], "--slurm-option cpus-per-task: hv runs one single-threaded"),
    (["--slurm", "--slurm-option", "partition"], "--slurm-option 'partition': expected KEY=VALUE"),
    (["--slurm", "--slurm-option", "comment=a\nrm -rf /"], "--slurm-option comment: the value"),
    (["--slurm", "--slurm-option", "mem=lots"], "--slurm-option mem: 'lots' is not a Slurm memory size"),
    (["--slurm", "--slurm-listen", "no host!"], "--slurm-listen 'no host!': not a host name"),
    (["--slurm", "--slurm-wait", "0"], "--slurm-wait 0: must lie in (0, 86400] s"),
])
def test_bad_slurm_options_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    code, _, err = run_main(["sweep", QUICK, "--store", tmp_path / "s.zarr", *argv], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "s.zarr").exists()


def test_the_job_script_is_one_single_threaded_worker_on_one_cpu(capsys, tmp_path):
    """--dry-run --slurm prints the script each job runs; the sbatch options given land in it, over hv's."""
    code, out, err = run_main(["sweep", QUICK, "--store", tmp_path / "s.zarr", "--slurm", "--dry-run",
                               "--slurm-option", "partition=long", "--slurm-option", "mem=4000",
                               "--slurm-option", "time=2:00:00", "--slurm-option", "qos=low"], capsys)
    assert code == 0, err
    script = out[out.index("#!"):]
    for line in ("#SBATCH -J hv-worker", "#SBATCH -p long", "#SBATCH -n 1", "#SBATCH --cpus-per-task=1",
                 "#SBATCH --mem=4000", "#SBATCH -t 2:00:00", "#SBATCH --qos=low", "export OMP_NUM_THREADS=1",
                 "export OPENBLAS_NUM_THREADS=1", "export MKL_NUM_THREADS=1",
                 "export DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False"):
        assert line in script.splitlines(), (line, script)
    worker = script.strip().splitlines()[-1]
    # one thread, the memory limit from mem (MB, binary), on loopback, retired a minute before the time limit
    for arg in ("--nthreads 1", "--memory-limit 3.91GiB", "--host 127.0.0.1", "--lifetime 7140s"):
        assert arg in worker, (arg, worker)
    assert not (tmp_path / "s.zarr").exists()


def test_the_job_script_starts_its_worker_on_glibcs_own_allocator():
    """The job's exports leave the nanny no MALLOC_TRIM_THRESHOLD_ to set (pipeline/sweep/cluster.py
    NATIVE_MALLOC), and keep one BLAS thread: read back by a shell and Python as the job would."""
    prologue = _job_kwargs(SlurmOptions(), None)["job_script_prologue"]
    read = ("import json, distributed.nanny as n;"
            " print(json.dumps(n._get_env_variables('distributed.nanny.pre-spawn-environ')))")
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_" and not k.startswith("DASK_")}
    job = "\n".join([*prologue, f"{shlex.quote(sys.executable)} -c {shlex.quote(read)}"])
    out = subprocess.run(["bash", "-c", job], env=env, capture_output=True, text=True, check=True).stdout
    spawn_env = json.loads(out)
    assert "MALLOC_TRIM_THRESHOLD_" not in spawn_env, spawn_env
    assert "export OPENBLAS_NUM_THREADS=1" in prologue


def test_no_sbatch_on_path_is_exit_3_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # a directory without sbatch
    code, _, err = run_main(["sweep", QUICK, "--store", tmp_path / "s.zarr", "--slurm"], capsys)
    assert code == 3 and err.count("\n") == 1 and "--slurm: no sbatch on PATH" in err, err
    assert not (tmp_path / "s.zarr").exists()


def _slurm_sweep(argv, slurm_env, tmp_path, capsys, monkeypatch) -> tuple[int, str]:
    for name, value in slurm_env.items():
        monkeypatch.setenv(name, value)
    code, _, err = run_main(["sweep", QUICK, "--store", tmp_path / "s.zarr", "--slurm", "--dashboard-address",
                             "127.0.0.1:0", "--slurm-option", f"output={tmp_path}/%j.out", *argv], capsys)
    return code, err


@pytest.mark.slurm
def test_a_job_script_slurm_refuses_is_one_line_naming_sbatchs_reason(slurm_env, tmp_path, capsys, monkeypatch):
    code, err = _slurm_sweep(["--slurm-option", "partition=nope"], slurm_env, tmp_path, capsys, monkeypatch)
    assert code == 2 and err.count("\n") == 1, err
    assert "--slurm: sbatch refused the job script: " in err and "invalid partition" in err, err
    assert not (tmp_path / "s.zarr").exists()


@pytest.mark.slurm
def test_jobs_that_never_start_are_exit_3_with_their_states_and_are_cancelled(slurm_env, tmp_path, capsys,
                                                                               monkeypatch):
    before = set(_jobcomp())
    code, err = _slurm_sweep(["--slurm-option", "begin=now+1hour", "--slurm-wait", "3"], slurm_env, tmp_path,
                             capsys, monkeypatch)
    assert code == 3 and err.count("\n") == 1, err
    assert "--slurm: no worker joined within 3 s (--slurm-wait): " in err and "PENDING (BeginTime)" in err, err
    assert not (tmp_path / "s.zarr").exists()
    # Both jobs were cancelled by the run's close: none is left queued for the hour.
    ids = re.findall(r"(\d+) PENDING", err)
    assert len(ids) == 2 and not _squeue(slurm_env, "-j", ",".join(ids), "-o", "%i"), ids
    assert _finished_since(before, 2) == dict.fromkeys(ids, "CANCELLED")


@pytest.mark.slurm
@pytest.mark.solver
@pytest.mark.cluster
def test_ctrl_c_is_exit_130_in_one_line_and_cancels_the_jobs(slurm_env, tmp_path):
    """dask_jobqueue installs a SIGINT handler of its own at import (sys.exit: exit 0, not a word); hv keeps its
    own, so a Ctrl-C of a Slurm sweep is the embedded cluster's: one line, exit 130, and the jobs cancelled."""
    import signal

    # Twelve rays at a fixed h_c, no searches: the first result comes seconds after the workers join (the quick
    # spec's reference search takes 15 s), and the interrupt is sent once it is in the journal, as in
    # tests/test_sweep_faults.py (an interrupt while the store is being created leaves zarr's coroutines
    # unawaited, and Python warns of them).
    spec = write_spec(tmp_path / "twelve.yaml", {
        "name": "twelve", "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78],
                                   "kappa_deg": list(range(25, 85, 5))},
        "reference": {"h_c_ft": 40.0}, "solver": cheap_solver(branch_search=False),
        "continuation": {"points_per_task": 1, "sweep_back": False, "weight_rescue": False},
        "trim": {"speeds_kn": [0.0]}})
    store = tmp_path / "s.zarr"
    before = set(_jobcomp())
    # SIGINT at its default in the child, as a terminal's shell starts a command (see tests/test_sweep_faults.py)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([str(HV), "sweep", str(spec), "--store", str(store), "--slurm", "--no-progress",
                                 "--dashboard-address", "127.0.0.1:0", "--slurm-option", f"output={tmp_path}/%j.out"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=slurm_env,
                                start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
    t0 = time.monotonic()
    journal = store / "_journal.bin"
    while not (journal.exists() and journal.stat().st_size > 0):  # the first result is in
        assert proc.poll() is None and time.monotonic() - t0 < 180, proc.stderr.read() if proc.poll() else "timeout"
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    _, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if not ln.startswith(("slurm: jobs ", "dashboard: "))]
    assert proc.returncode == 130, err
    assert lines == [f"hv: interrupted; the points already written stay in {store}: run again to resume"], err
    ran = _finished_since(before, 2)
    assert len(ran) == 2 and set(ran.values()) == {"CANCELLED"}, ran
    assert not _squeue(slurm_env, "-j", ",".join(ran), "-o", "%i")
