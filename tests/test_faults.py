"""Faults from outside a sweep, on real processes: YAML tags that would run code, a driver killed outright,
a second sweep on the same store, memory over repeated runs (docs/reliability.md; Ctrl-C and a full disk:
tests/test_sweep_faults.py)."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest
import yaml
import zarr
from helpers import cheap_solver, hv, hv_command, run_main

from pipeline.store.schema import CODE
from pipeline.store.writer import StoreWriter
from pipeline.sweep.cluster import connect
from pipeline.sweep.run import run_sweep

pytestmark = pytest.mark.reliability

# Eight rays, one per task, cheap solves (a few seconds each on 2 cores): long enough to be interrupted.
SPEC = {
    "name": "faults",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [10, 20, 30, 40, 50, 60, 70, 80],
             "nodes": [11]},
    "reference": {"V_c_kn": 0, "h_c_ft": 40},
    "solver": cheap_solver(multistart=True, tf_guesses_s=[4.0, 8.0], max_iter=150, branch_search=False),
    "continuation": {"points_per_task": 1, "sweep_back": False, "weight_rescue": False},
    "trim": {"speeds_kn": [0]},
}
CLI = hv_command()


@pytest.mark.parametrize("where", ["vehicle", "spec"])
def test_a_yaml_tag_that_would_run_code_is_refused_and_runs_nothing(tmp_path, where, capsys):
    marker = tmp_path / "ran"
    tag = f'!!python/object/apply:os.system ["touch {marker}"]'
    path = tmp_path / f"{where}.yaml"
    if where == "vehicle":
        path.write_text(f"mass: {tag}\n")
        code, out, err = run_main(["trim", "--config", path], capsys)
    else:
        path.write_text(f"name: tagged\naxes: {tag}\n")
        code, out, err = run_main(["sweep", path, "--store", tmp_path / "s.zarr"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and f"{path}: not valid YAML" in err
    assert not marker.exists() and not (tmp_path / "s.zarr").exists()


def _spec(tmp_path: Path) -> Path:
    path = tmp_path / "faults.yaml"
    path.write_text(yaml.safe_dump(SPEC))
    return path


def _start(spec: Path, store: Path, workers: int = 2) -> subprocess.Popen:
    """hv sweep in a session of its own: its group is the driver and its cluster, as a terminal would signal it."""
    return subprocess.Popen([*CLI, "sweep", str(spec), "--store", str(store), "--workers", str(workers),
                             "--dashboard-address", "127.0.0.1:0", "--no-progress", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_a_result(proc: subprocess.Popen, store: Path, timeout: float = 300) -> None:
    """Until the first result is journalled (results land in the journal the moment they arrive)."""
    journal = store / StoreWriter.JOURNAL
    deadline = time.monotonic() + timeout
    while not (journal.exists() and journal.stat().st_size > 0):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no result arrived"
        time.sleep(0.05)


def _resume(spec: Path, store: Path) -> dict:
    proc = hv("sweep", spec, "--store", store, "--workers", "2", "--dashboard-address", "127.0.0.1:0",
              "--no-progress", "--json", timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


@pytest.mark.slow
def test_a_second_sweep_is_refused_and_a_killed_driver_resumes_keeping_its_results(tmp_path):
    spec, store = _spec(tmp_path), tmp_path / "s.zarr"
    first = _start(spec, store)
    try:
        _wait_for_a_result(first, store)
        for child in psutil.Process(first.pid).children(recursive=True):
            child.suspend()  # its workers held mid-solve (SIGSTOP): the first sweep cannot finish meanwhile
        second = hv("sweep", spec, "--store", store, "--workers", "1", "--dashboard-address",
                    "127.0.0.1:0", "--no-progress", timeout=300)
        assert first.poll() is None
        assert second.returncode == 2 and second.stdout == ""
        assert f"{store}: in use by another sweep" in second.stderr
        os.killpg(first.pid, signal.SIGKILL)  # driver and cluster at once, mid-solve: no cleanup of any kind
        first.wait(60)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait(60)
    journal = store / StoreWriter.JOURNAL
    assert journal.exists() and journal.stat().st_size > 0  # what arrived was kept, not yet in the arrays
    summary = _resume(spec, store)
    # The journal is replayed into the arrays; the chain it belongs to was left incomplete by the kill, so it is
    # solved again whole (issue 22, item 2: a resumed store holds what an uninterrupted run stores).
    assert summary["reused"] + summary["computed"] == 8
    assert summary["counts"]["verified"] == 8 and not (store / StoreWriter.JOURNAL).exists()


@pytest.mark.slow
def test_memory_stays_flat_over_repeated_runs(tmp_path):
    spec, store = _spec(tmp_path), tmp_path / "s.zarr"
    small = dict(SPEC, axes=dict(SPEC["axes"], kappa_deg=[40, 50]))
    spec.write_text(yaml.safe_dump(small))
    rss = []
    with connect(workers=2, dashboard_address="127.0.0.1:0") as client:
        for run in range(5):
            if run:  # each run solves one point again and writes it
                zarr.open_group(store, mode="r+")["point_hash"][0, 0, 0, 0, 0, run % 2] = 12345
            summary = run_sweep(spec, store, client, progress=False)
            assert summary.computed == (2 if run == 0 else 1) and summary.counts["verified"] == 2
            workers = client.run(lambda: psutil.Process().memory_info().rss)
            rss.append((psutil.Process().memory_info().rss, max(workers.values())))
    grown = [(later - early) / 2**20 for early, later in zip(rss[1], rss[4])]  # MiB, run 2 to run 5
    assert max(grown) < 40, (grown, rss)
    assert int(zarr.open_group(store, mode="r")["status"][...].max()) == CODE["verified"]
