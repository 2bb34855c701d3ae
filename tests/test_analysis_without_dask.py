"""The analysis layer is plain xarray on numpy (import-linter keeps Dask out of its imports): run on real
store files with a Dask scheduler that refuses to compute (xarray's raise_if_dask_computes pattern), every
analysis entry point answers without building or computing a Dask graph."""

from __future__ import annotations

import warnings

import dask
import numpy as np
import pytest

from pipeline.analysis.bands import GrowingBand, band_of_first, convergence, open_for_band
from pipeline.analysis.boundary import analyze, characteristic_rows
from pipeline.analysis.derived import boundary_for, open_boundary, open_store, write_boundary
from pipeline.analysis.membership import inside
from pipeline.analysis.perturbation import monte_carlo_band
from pipeline.analysis.quality import quality_flags
from pipeline.store.synthetic import ellipse, synthetic_store


def _refuse(dsk, keys, **kwargs):
    raise AssertionError("the analysis computed a Dask graph")


def _write(ds, path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds.to_zarr(path, zarr_format=3, consolidated=True)
    return path


@pytest.fixture
def stores(tmp_path):
    plain = synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {"weight_lb": [13000.0, 14000.0]},
                            [-80.0, -40.0, 0.0, 40.0, 80.0], 60.0)
    n = 12
    scale = np.r_[1.0, np.linspace(0.85, 1.15, n)]
    mc = synthetic_store(lambda at: ellipse(30.0 * scale[at["sample"]], 100.0, 80.0 * scale[at["sample"]]), {},
                         [-60.0, 0.0, 60.0], 60.0, variant=("sample", list(range(n + 1))))
    mc = mc.assign_coords(sample_is_nominal=("sample", (np.arange(n + 1) == 0).astype(np.int8)))
    return _write(plain, tmp_path / "plain.zarr"), _write(mc, tmp_path / "mc.zarr")


def test_every_analysis_entry_point_answers_without_dask(stores):
    plain, mc = stores
    with dask.config.set(scheduler=_refuse):
        ds = open_store(plain)
        assert quality_flags(ds).shape == ds["status"].shape
        bds = analyze(ds)
        assert characteristic_rows(bds)
        write_boundary(plain, bds)
        assert open_boundary(plain)["curve_V_kn"].size and boundary_for(plain)[1] == "boundary group"
        assert inside(plain, 14000.0, 20.0, 60.0).inside
        band_ds = open_for_band(mc)
        assert band_of_first(band_ds, 6)["h_ft"].size and convergence(band_ds)["conv_h_ft"].size
        assert monte_carlo_band(band_ds)["V_kn"].size
        assert GrowingBand(mc).band_of_first(12)["h_ft"].size


def test_the_refusing_scheduler_does_refuse_a_dask_computation(stores):
    import xarray as xr

    plain, _ = stores
    with dask.config.set(scheduler=_refuse), pytest.raises(AssertionError, match="computed a Dask graph"):
        xr.open_zarr(plain)["h0_ft"].sum().compute()  # chunked: a Dask graph, computed
