"""The Monte Carlo early stop's band, read sample by sample as a sweep writes them, equals the band of the
whole store read at once (the early stop no longer rereads the store at every batch)."""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr

from pipeline.analysis.bands import GrowingBand, band_of_first, open_for_band
from pipeline.store.synthetic import ellipse, synthetic_store


def test_the_growing_band_is_the_band_of_the_whole_store(tmp_path):
    n = 30
    scale = np.r_[1.0, np.random.default_rng(3).uniform(0.8, 1.2, n)]
    ds = synthetic_store(lambda at: ellipse(30.0 * scale[at["sample"]], 100.0, 80.0 * scale[at["sample"]]), {},
                         [-60.0, -20.0, 20.0, 60.0], 60.0, variant=("sample", list(range(n + 1))))
    ds = ds.assign_coords(sample_is_nominal=("sample", (np.arange(n + 1) == 0).astype(np.int8)))
    ds["status"][{"sample": 7, "kappa_deg": 1}] = 0  # a point without an answer: left out of the band
    store = tmp_path / "mc.zarr"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds.to_zarr(store, zarr_format=3, consolidated=True)
    growing, whole = GrowingBand(store), open_for_band(store)
    for samples in (5, 10, 20, 30):
        xr.testing.assert_identical(growing.band_of_first(samples), band_of_first(whole, samples))
    assert growing._read == n + 1  # every sample read once: the nominal, then 30 drawn
