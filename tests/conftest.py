"""Shared fixtures: the default vehicle, a helper to write a broken copy of its config, the session's one
LocalCluster, and a small real sweep store. Shared helpers that are not fixtures: tests/helpers.py."""

import json
from pathlib import Path

import pytest
import yaml
from helpers import cheap_solver

from model.params import load_vehicle
from model.paths import VEHICLE_CONFIG

# Fixtures whose use puts a test in a marker group (so that `-m "not cluster"` leaves out every test that
# needs a cluster, however it gets one).
FIXTURE_MARKERS = {"cluster": ("shared_cluster", "cluster", "scheduler_address", "small_store", "store_copy",
                               "main_job_out"),
                   "solver": ("small_store", "store_copy", "main_job_out")}
# Costly fixtures built once per test process: their tests share one xdist group (--dist loadgroup), so that the
# fixture is built once per run and not once on each worker (about 10 s for the main job's store, 25 s for the
# resume tests' uninterrupted store, measured on 2 cores). A test already in a group keeps its own.
FIXTURE_GROUPS = {"main_job_out": "main_job", "uninterrupted": "resume_equivalence"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        for marker, fixtures in FIXTURE_MARKERS.items():
            if set(fixtures) & names:
                item.add_marker(marker)
        groups = [group for fixture, group in FIXTURE_GROUPS.items() if fixture in names]
        if groups and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(groups[0]))


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture
def broken_config(tmp_path):
    """Write the default config with one edit applied: edit(raw_dict) mutates it in place."""

    def make(edit) -> Path:
        raw = yaml.safe_load(VEHICLE_CONFIG.read_text())
        edit(raw)
        path = tmp_path / "vehicle.yaml"
        path.write_text(yaml.safe_dump(raw))
        return path

    return make


# A real sweep store, small: one OEI chain of three rays at 14,000 lb with a fixed h_c, solved by IPOPT on a
# LocalCluster (about 20 s). Tests copy it (`store_copy`) before they damage or change it.
SMALL_SPEC = {
    "name": "small",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [30, 40, 50]},
    "reference": {"h_c_ft": 40.0},
    "solver": cheap_solver(),
    "trim": {"speeds_kn": [0, 20]},
}


@pytest.fixture(scope="session")
def shared_cluster():
    """The session's one real dask.distributed LocalCluster, started at its first use: 2 single-threaded worker
    processes on loopback with the settings `hv sweep`'s embedded cluster has (pipeline/sweep/cluster.py
    connect: THREAD_ENV, WORKER_CONFIG, LOOPBACK), and a client on it. Tests share it; a test that kills a worker,
    changes the cluster's configuration or counts its memory starts its own.

    The client is the current one only inside `with shared_cluster.as_current():` (what the `cluster` fixture
    does for a test); outside, dask and xarray stay local. run_sweep runs on the client it is given either way
    (tests/test_client_not_default.py)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    from pipeline.sweep.cluster import LOOPBACK, THREAD_ENV, WORKER_CONFIG

    with dask.config.set(WORKER_CONFIG):
        local = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, env=THREAD_ENV, host=LOOPBACK,
                             dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    with local, Client(local, set_as_default=False) as client:
        yield client


@pytest.fixture
def cluster(shared_cluster):
    """The shared cluster's client, the current (default) one for this test."""
    with shared_cluster.as_current():
        yield shared_cluster


@pytest.fixture(scope="session")
def scheduler_address(shared_cluster) -> str:
    """The shared cluster's scheduler, for `hv ... --scheduler ADDR`."""
    return shared_cluster.scheduler.address


@pytest.fixture(scope="session")
def small_store(tmp_path_factory, shared_cluster):
    from pipeline.sweep.run import run_sweep

    tmp = tmp_path_factory.mktemp("small")
    spec = tmp / "small.yaml"
    spec.write_text(yaml.safe_dump(SMALL_SPEC))
    store = tmp / "small.zarr"
    with shared_cluster.as_current():
        summary = run_sweep(spec, store, shared_cluster, progress=False)
    assert summary.counts["verified"] == 3, summary.counts
    return spec, store


@pytest.fixture
def store_copy(small_store, tmp_path):
    """A copy of the small store (and its spec) to damage or change: (spec path, store path)."""
    import shutil

    spec, store = small_store
    shutil.copytree(store, tmp_path / store.name)
    shutil.copy(spec, tmp_path / spec.name)
    return tmp_path / spec.name, tmp_path / store.name


@pytest.fixture(scope="session")
def main_job_out(tmp_path_factory, shared_cluster) -> Path:
    """What the main job (`hv run --out out`) leaves in out/, built once per session on the shared cluster: the
    quick sweep's store out/quick.zarr with its `boundary` group, its H-V figure and characteristic points
    (about a minute on 2 cores). The README's and docs' examples run against it (tests/test_docs_examples.py);
    tests read it and never change it."""
    from model.paths import CONFIG_DIR
    from pipeline.report.build import run_products
    from pipeline.sweep.run import run_sweep

    out = tmp_path_factory.mktemp("main_job") / "out"
    with shared_cluster.as_current():
        summary = run_sweep(CONFIG_DIR / "sweeps" / "quick.yaml", out / "quick.zarr", shared_cluster, progress=False)
    assert summary.counts["verified"] == 9, summary.counts
    (out / "sweep_summary.json").write_text(json.dumps(summary.to_dict(), indent=2))  # as hv run writes it
    run_products(out / "quick.zarr", out)
    return out
