"""The WAT limit (hv wat, pipeline/studies/wat.py) on a real cluster, its store and chart, and the flight-manual chart
of the report beside it."""

import numpy as np
import pytest
import xarray as xr
from helpers import run_main
from matplotlib.image import imread

from pipeline.studies.wat import WatPlan, open_wat, table_rows, wat_limits, write

pytestmark = pytest.mark.xdist_group("wat")  # one worker sweeps the module's store once


def _drawn(path) -> bool:
    img = imread(path)[..., :3]
    return float(img.var()) > 1e-3


@pytest.fixture(scope="module")
def wat_store(vehicle, tmp_path_factory, shared_cluster):
    # One air (4,000 ft ISA), a narrow range around its limit (10,555 lb measured with 25 lb tolerance).
    plan = WatPlan("oei", (4000.0,), (0.0,), None, 11, 10400.0, 10700.0, 100.0)
    with shared_cluster.as_current():
        ds = wat_limits(vehicle, plan, shared_cluster)
    out = tmp_path_factory.mktemp("wat")
    return write(ds, out), out


@pytest.mark.solver
@pytest.mark.cluster
def test_the_wat_limit_at_4000_ft_is_bracketed_below_the_sea_level_one(wat_store):
    _files, out = wat_store
    ds = xr.open_zarr(out / "wat_oei.zarr")  # plain xarray reads it
    assert ds["safe_weight_lb"].dims == ("pressure_altitude_ft", "isa_dev_c")
    (row,) = table_rows(open_wat(out / "wat_oei.zarr"))
    assert row["status"] == "bracketed"
    assert 10400 < row["bracket_low_lb"] < row["bracket_high_lb"] <= row["bracket_low_lb"] + 100
    assert row["safe_weight_lb"] < 11953  # the sea-level, standard-day limit's bracket starts there
    assert row["P_OEI_hp"] < 1250 and row["density_altitude_ft"] == pytest.approx(4000, abs=1)
    assert (out / "wat_oei.csv").read_text().count("\n") == 2
    assert _drawn(out / "wat_oei.png")


@pytest.mark.solver
@pytest.mark.cluster
def test_the_report_draws_the_manual_chart_beside_the_wat_chart(small_store, wat_store, tmp_path):
    from pipeline.report.build import ReportOptions, build_report

    _, out = wat_store
    _spec, store = small_store
    report = build_report([store], tmp_path / "r", options=ReportOptions(write_back=False,
                                                                         wat_paths=(out / "wat_oei.zarr",)))
    text = report.read_text()
    assert "## WAT limit" in text and "flight-manual H–V chart" in text
    charts = sorted((tmp_path / "r").glob("*_manual*.png"))
    assert charts and all(_drawn(c) for c in charts)
    assert np.isfinite(xr.open_zarr(out / "wat_oei.zarr")["safe_weight_lb"].values).all()


@pytest.mark.parametrize("args, word", [
    (["--pressure-altitudes", "90000"], "--pressure-altitudes"),
    (["--isa-dev", "99"], "--isa-dev"),
    (["--low", "13000", "--high", "12000"], "--low"),
])
def test_hv_wat_refuses_bad_input_in_one_line_before_any_cluster(args, word, tmp_path, capsys):
    code, out, err = run_main(["wat", "--out", tmp_path / "w", *args], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and word in err and out == ""
    assert not (tmp_path / "w").exists()


def test_hv_report_refuses_a_wat_option_that_is_no_wat_store(small_store, tmp_path, capsys):
    _, store = small_store
    code, _out, err = run_main(["report", store, "--out", tmp_path / "r", "--wat", store], capsys)
    assert code == 2 and "--wat" in err and "not a WAT store" in err


def test_an_unresolved_search_is_stored_as_unresolved_not_crashed(vehicle):
    """A search whose hover margin did not verify ('unresolved at 15000 lb') read as 'crashed' in the store."""
    from pipeline.studies.wat import STATUS, dataset

    plan = WatPlan("oei", (7000.0,), (20.0,), None, 11, 9000.0, 16000.0, 25.0)
    ds = dataset(vehicle, plan, {(0, 0): {"status": "unresolved at 15000 lb"}}, 0.0)
    assert STATUS[int(ds["status"].values[0, 0])] == "unresolved"
    assert ds.attrs["vehicle_file"].endswith("xv15.yaml")
