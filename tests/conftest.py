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
