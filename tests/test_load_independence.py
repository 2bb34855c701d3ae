"""Answers never depend on the clock or the load: the same spec swept on an idle machine and beside a CPU hog
stores bitwise the same numbers (results are decided by iteration caps; a wall-time limit only ends a point as
time_limit, never makes another answer win: model/ocp/solve.py)."""

from __future__ import annotations

import multiprocessing
import time

import numpy as np
import pytest
import xarray as xr

from model.paths import ROOT
from tests.helpers import run_main

pytestmark = [pytest.mark.slow, pytest.mark.cluster]

QUICK = ROOT / "configs" / "sweeps" / "quick.yaml"
NUMBERS = ("h0_ft", "V0_kn", "rho", "h_c_ft", "h_low_ft", "h_high_ft", "probe_shift_ft", "tf_s")


def _busy(until: float) -> None:
    x = 0
    while time.time() < until:
        x += 1


def _sweep(store, capsys) -> xr.Dataset:
    code, _, err = run_main(["sweep", str(QUICK), "--store", str(store), "--workers", "2", "--no-progress"], capsys)
    assert code == 0, err
    return xr.open_zarr(store).load()


def test_a_sweep_beside_a_cpu_hog_stores_the_same_numbers_as_an_idle_one(tmp_path, capsys):
    idle = _sweep(tmp_path / "idle.zarr", capsys)
    hogs = [multiprocessing.Process(target=_busy, args=(time.time() + 600,), daemon=True) for _ in range(2)]
    for p in hogs:
        p.start()
    try:
        loaded = _sweep(tmp_path / "loaded.zarr", capsys)
    finally:
        for p in hogs:
            p.terminate()
    for name in NUMBERS:
        if name in idle:
            np.testing.assert_array_equal(idle[name].values, loaded[name].values, err_msg=name)
    np.testing.assert_array_equal(idle["status"].values, loaded["status"].values)
