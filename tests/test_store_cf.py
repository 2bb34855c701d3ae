"""A real store (the main job's quick sweep) as a user's xarray, netCDF and CF tools read it (issue 20): no text
data variable, so `ds.where`, arithmetic and netCDF export work; flag attributes in their variable's type."""

from __future__ import annotations

import cf_xarray  # noqa: F401 - registers the .cf accessor
import numpy as np
import pytest
import xarray as xr

from pipeline.store.cf import typed_flags
from pipeline.store.schema import CODE, HASHES, QUALITY_FLAGS


@pytest.fixture(scope="module")
def quick(main_job_out):
    return main_job_out / "quick.zarr"


def test_no_group_of_the_store_has_a_text_data_variable(quick):
    for group in (None, "boundary"):
        ds = xr.open_zarr(quick, group=group)
        text = [n for n, v in ds.data_vars.items() if v.dtype.kind not in "biufcmM"]
        assert not text, f"group {group or 'root'}: text data variables {text}"
    ds = xr.open_zarr(quick)
    assert {"point_hash", "reference_hash", "trim_hash"} <= set(ds.coords) and set(HASHES) - set(ds.data_vars)
    assert all(len(h) == 16 for h in ds.point_hash.values.ravel())


def test_where_selects_the_verified_points_and_arithmetic_runs_on_the_whole_dataset(quick):
    ds = xr.open_zarr(quick)
    ok = ds.where(ds.status == CODE["verified"])  # raised DTypePromotionError with the hashes as data variables
    verified = ds.status.values == CODE["verified"]
    assert verified.sum() == 9
    assert np.array_equal(ok.h0_ft.values[verified], ds.h0_ft.values[verified])
    assert np.isnan(ok.h0_ft.values[~verified]).all()
    anomaly = (ds - ds.mean("kappa_deg")).h0_ft  # every data variable, the CF time included (a timedelta)
    assert np.allclose(anomaly.values, ds.h0_ft.values - np.nanmean(ds.h0_ft.values, axis=-1, keepdims=True))
    assert float(ok.h0_ft.max()) == pytest.approx(float(ds.h0_ft.max()))
    frame = ok[["h0_ft", "V0_kn"]].squeeze().reset_coords(drop=True).to_dataframe()
    assert list(frame.columns) == ["h0_ft", "V0_kn"] and len(frame) == 9
    bds = xr.open_zarr(quick, group="boundary")
    closed = bds.boundary_status.attrs["flag_meanings"].split().index("closed")
    hovers = bds.where(bds.boundary_status == closed)[["high_hover_ft", "low_hover_ft"]].squeeze()
    assert float(hovers.high_hover_ft) > float(hovers.low_hover_ft) > 0


def test_flag_attributes_are_in_their_variables_type_through_a_netcdf_round_trip(quick, tmp_path):
    ds = typed_flags(xr.open_zarr(quick))
    raw = xr.open_zarr(quick)
    assert isinstance(raw.status.attrs["flag_values"], list)  # Zarr's JSON: no integer type (why typed_flags)
    checked = 0
    for name, var in ds.variables.items():
        for attr in ("flag_values", "flag_masks"):
            if attr in var.attrs:
                assert var.attrs[attr].dtype == var.dtype, (name, attr)
                assert var.attrs[attr].tolist() == list(raw[name].attrs[attr])
                checked += 1
    assert checked >= 6  # status, ipopt_status, start, quality, reference_status, trim_status
    path = tmp_path / "quick.nc"
    ds.to_netcdf(path)
    back = xr.open_dataset(path).load()
    def width(values) -> str:  # netCDF-3 is big-endian: the type, not the byte order
        return f"{np.dtype(values.dtype).kind}{np.dtype(values.dtype).itemsize}"

    for name in ("status", "ipopt_status", "start", "reference_status", "trim_status"):
        assert width(back[name]) == width(back[name].attrs["flag_values"]) == "i1", name
    assert width(back.quality) == width(back.quality.attrs["flag_masks"]) == "i2"
    assert list(back.point_hash.values.ravel()) == list(ds.point_hash.values.ravel())
    assert "point_hash" in back.coords
    assert np.array_equal(back.h0_ft.values, ds.h0_ft.values, equal_nan=True)


def test_cf_xarray_reads_the_flags_by_their_meanings(quick, tmp_path):
    ds = typed_flags(xr.open_zarr(quick)).load()
    assert np.array_equal((ds.status.cf == "verified").values, ds.status.values == CODE["verified"])
    assert not (ds.status.cf == "crashed").values.any()
    bit = 1 << QUALITY_FLAGS.index("improved")
    assert np.array_equal((ds.quality.cf == "improved").values, (ds.quality.values & bit) != 0)
    path = tmp_path / "quick.nc"
    ds.to_netcdf(path)
    back = xr.open_dataset(path)
    assert np.array_equal((back.status.cf == "verified").values, ds.status.values == CODE["verified"])


def test_typed_flags_refuses_codes_that_do_not_fit_the_variable():
    ds = xr.Dataset({"s": ("x", np.zeros(2, np.int8), {"flag_values": [0, 1, 300]})})
    with pytest.raises(ValueError, match="s: flag_values"):
        typed_flags(ds)
    assert typed_flags(xr.Dataset({"s": ("x", np.zeros(2, np.int8), {"flag_values": [0, 1]})})).s.attrs[
        "flag_values"].dtype == np.int8


def test_the_reference_search_stores_how_far_its_probes_moved_the_ends(quick):
    """probe_shift_ft (model/ocp/reference.py, _Scan.settle): in feet, per diagram, 0 where every end stands as its
    chain found it; on Fig. 4's 14,000 lb diagram the margin has one family near both ends."""
    ds = xr.open_zarr(quick)
    shift = ds.probe_shift_ft
    assert shift.attrs["units"] == "ft" and "probes" in shift.attrs["long_name"]
    assert shift.dims == ds.h_c_ft.dims
    assert float(shift.squeeze()) == 0.0


def test_the_boundary_analysis_carries_the_probes_shift_to_hv_boundary(quick):
    """probe_shift_ft in the boundary group and in `hv boundary --json`'s rows (the report's characteristic CSV
    and JSON are those rows): where the hover heights rest on a probe's landing, a reader of the characteristic
    points sees it."""
    from pipeline.analysis.boundary import analyze, characteristic_rows

    ds = xr.open_zarr(quick)
    bds = analyze(ds)
    assert bds.probe_shift_ft.attrs["units"] == "ft" and bds.probe_shift_ft.dims == bds.boundary_status.dims
    assert [r["probe_shift_ft"] for r in characteristic_rows(bds)] == [0.0]
    moved = analyze(ds.assign(probe_shift_ft=ds.probe_shift_ft + 2.5))
    assert [r["probe_shift_ft"] for r in characteristic_rows(moved)] == [2.5]
    assert "probe_shift_ft" not in characteristic_rows(analyze(ds.drop_vars("probe_shift_ft")))[0]  # layout < 5
