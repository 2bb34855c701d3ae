"""Faults from outside a running sweep: a Ctrl-C, a write that fails (a full disk). Each ends in one line and
its own exit code, and the store stays valid and resumable. Real `hv sweep` processes on a 2-worker cluster."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import HV, cheap_solver

from pipeline.cli.main import EXIT_INTERRUPTED, EXIT_WRITE

pytestmark = [pytest.mark.reliability, pytest.mark.e2e, pytest.mark.solver, pytest.mark.cluster]

# Four rays at a fixed h_c, one point per task, no searches: a few seconds of solving once the cluster is up.
SPEC = {
    "name": "faults",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [30, 40, 50, 60]},
    "reference": {"h_c_ft": 40.0},
    "solver": cheap_solver(branch_search=False),
    "continuation": {"points_per_task": 1, "sweep_back": False, "weight_rescue": False},
    "trim": {"speeds_kn": [0.0]},
}


class Sweep:
    """`hv sweep` in a session of its own (its process group is what a terminal's Ctrl-C reaches)."""

    def __init__(self, spec: Path, store: Path):
        # SIGINT handled while the child starts, so that it starts with SIGINT at its default as a terminal's
        # shell starts a command (a handler resets to the default across exec, an ignore is inherited): the test
        # run's own process may have it ignored by then (seen in CI's end-to-end stage: the interrupt was lost).
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            self.proc = self._start(spec, store)
        finally:
            signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        self.stderr: list[str] = []
        self._reader = threading.Thread(target=lambda: self.stderr.extend(self.proc.stderr), daemon=True)
        self._reader.start()

    @staticmethod
    def _start(spec: Path, store: Path) -> subprocess.Popen:
        return subprocess.Popen(
            [str(HV), "sweep", str(spec), "--store", str(store), "--workers", "2", "--no-progress",
             "--dashboard-address", "127.0.0.1:0"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)

    def wait_for(self, condition, what: str, timeout: float = 300.0) -> None:
        t0 = time.monotonic()
        while not condition():
            if self.proc.poll() is not None:
                pytest.fail(f"hv sweep ended (rc {self.proc.returncode}) before {what}: {''.join(self.stderr)}")
            if time.monotonic() - t0 > timeout:
                self.proc.kill()
                pytest.fail(f"no {what} within {timeout} s: {''.join(self.stderr)}")
            time.sleep(0.1)

    def finish(self, timeout: float = 180.0) -> tuple[int, list[str]]:
        rc = self.proc.wait(timeout)
        self._reader.join(10)
        self.proc.stdout.close()
        # The first line is the dashboard's address, printed once the cluster is up.
        lines = [ln.rstrip("\n") for ln in self.stderr if not ln.startswith("dashboard: ")]
        return rc, lines


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "faults.yaml"
    path.write_text(yaml.safe_dump(SPEC))
    return path


def journal_has_a_record(store: Path) -> bool:
    journal = store / "_journal.bin"
    return journal.exists() and journal.stat().st_size > 0


def assert_store_valid_and_resumable(spec: Path, store: Path, points: int = 4) -> None:
    ds = xr.open_zarr(store)
    status = ds.status.values
    assert status.shape[-1] == points and np.isin(status, np.arange(16)).all()
    plan = subprocess.run([str(HV), "sweep", str(spec), "--store", str(store), "--dry-run", "--json"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["points"] == points


def test_ctrl_c_is_one_line_exit_130_without_worker_tracebacks_and_the_store_resumes(tmp_path):
    # Twenty-four rays, and the interrupt sent once the first result is in the journal: the driver ignores SIGINT
    # while its cluster starts (pipeline/sweep/cluster.py), and the store can exist before that start ends (an
    # interrupt sent then was ignored and the sweep finished: seen in CI's end-to-end stage). Twelve rays ended
    # about a second after the first result, so the interrupt could land in the finished run's close (now
    # ignored there too) instead of mid-run.
    kappas = [25.0 + 2.5 * k for k in range(24)]
    spec = tmp_path / "faults24.yaml"
    spec.write_text(yaml.safe_dump(SPEC | {"axes": SPEC["axes"] | {"kappa_deg": kappas}}))
    store = tmp_path / "s.zarr"
    sweep = Sweep(spec, store)
    sweep.wait_for(lambda: any(ln.startswith("dashboard: ") for ln in sweep.stderr), "cluster")
    sweep.wait_for(lambda: journal_has_a_record(store), "first result in the journal")
    os.killpg(sweep.proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: driver and workers alike
    rc, lines = sweep.finish()
    assert rc == EXIT_INTERRUPTED == 130, lines
    assert lines == [f"hv: interrupted; the points already written stay in {store}: run again to resume"]
    assert_store_valid_and_resumable(spec, store, points=24)
    # The run again finishes the sweep from where it stopped.
    again = subprocess.run([str(HV), "sweep", str(spec), "--store", str(store), "--workers", "2", "--no-progress",
                            "--dashboard-address", "127.0.0.1:0", "--json"],
                           capture_output=True, text=True, timeout=600, check=False)
    assert again.returncode == 0, again.stderr[-3000:]
    assert json.loads(again.stdout)["counts"]["verified"] == 24


def test_a_write_that_fails_is_one_line_exit_4_and_the_store_stays_valid(spec, tmp_path):
    """The disk fills while results arrive. Reproduced without privileges by a file size limit of 1 byte set
    on the running driver (prlimit): every write that grows a file then fails (EFBIG), as it would on a full
    disk (ENOSPC; same handling, checked by hand on a small tmpfs, docs/measurements.md)."""
    store = tmp_path / "s.zarr"
    sweep = Sweep(spec, store)
    sweep.wait_for(lambda: journal_has_a_record(store), "first result in the journal")
    resource.prlimit(sweep.proc.pid, resource.RLIMIT_FSIZE, (1, resource.RLIM_INFINITY))
    rc, lines = sweep.finish()
    assert rc == EXIT_WRITE == 4, lines
    assert len(lines) == 1 and lines[0].startswith("hv: error: writing ") and "File too large" in lines[0], lines
    assert "stays valid" in lines[0]
    assert_store_valid_and_resumable(spec, store)
