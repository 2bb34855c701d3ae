"""Shared fixtures: the default vehicle and a helper to write a broken copy of its config."""

from pathlib import Path

import pytest
import yaml

from model.params import load_vehicle
from model.paths import VEHICLE_CONFIG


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
    "solver": {"max_nodes": 11, "coarse_first": False, "multistart": False, "tf_guesses_s": [4.0]},
    "trim": {"speeds_kn": [0, 20]},
}


@pytest.fixture(scope="session")
def small_store(tmp_path_factory):
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import run_sweep

    tmp = tmp_path_factory.mktemp("small")
    spec = tmp / "small.yaml"
    spec.write_text(yaml.safe_dump(SMALL_SPEC))
    store = tmp / "small.zarr"
    with connect(workers=1, dashboard_address="127.0.0.1:0") as client:
        summary = run_sweep(spec, store, client, progress=False)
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
