"""The margin field (a grid of fixed starts instead of rays): spec validation, the contour m = 0 of a synthetic
known margin (no solves), `hv inside`'s margin, the comparison with a ray store, a tiny real field stored and
resumed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import run_main

from pipeline.errors import SpecError
from pipeline.store.synthetic import ellipse, synthetic_field, synthetic_store, write_store
from pipeline.sweep.spec import load_spec

TINY = Path(__file__).parent / "specs" / "field_tiny.yaml"
BASE_AXES = {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "nodes": [11]}

# The known margin: an ellipse about (0 kn, 80 ft), 20 kn by 70 ft: hovers 10 and 150 ft, knee 20 kn at 80 ft.
SPEEDS = np.linspace(0.0, 40.0, 40)
HEIGHTS = np.linspace(2.0, 260.0, 30)
DV, DH = SPEEDS[1] - SPEEDS[0], HEIGHTS[1] - HEIGHTS[0]
AREA = np.pi * 20.0 * 70.0 / 2.0


def known_margin(V, h):
    return 1.0 - ((V / 20.0) ** 2 + ((h - 80.0) / 70.0) ** 2)


def spec_file(tmp_path: Path, axes: dict, **rest) -> Path:
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump({"name": "t", "axes": BASE_AXES | axes, **rest}))
    return p


@pytest.fixture
def field_store(tmp_path):
    return synthetic_field(tmp_path / "field.zarr", known_margin, SPEEDS, HEIGHTS)


# Spec validation ---------------------------------------------------------------------------------------------
def test_field_spec_is_a_field():
    spec = load_spec(TINY)
    assert spec.axes.is_field and spec.axes.speeds() == [0, 10, 30] and spec.axes.heights() == [5, 40, 120, 250]


@pytest.mark.parametrize("axes, message", [
    ({"kappa_deg": [0], "speed_kn": [0, 10], "height_ft": [5, 10]}, "give one kind of axes"),
    ({"speed_kn": [0, 10]}, "speed_kn and height_ft together"),
    ({"height_ft": [5, 10]}, "speed_kn and height_ft together"),
    ({}, "kappa_deg (rays), or speed_kn and height_ft"),
    ({"speed_kn": [10, 0], "height_ft": [5, 10]}, "distinct and ascending"),
    ({"speed_kn": [0, 10], "height_ft": [0, 10]}, "(0, 5000] ft"),
    ({"speed_kn": {"start": 0, "stop": 10, "count": 3}, "height_ft": [5, 5]}, "distinct and ascending"),
])
def test_field_spec_refused(tmp_path, axes, message):
    with pytest.raises(SpecError) as err:
        load_spec(spec_file(tmp_path, axes))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_field_spec_refuses_perturbations(tmp_path):
    with pytest.raises(SpecError, match="perturbations: not for a margin field"):
        load_spec(spec_file(tmp_path, {"speed_kn": [0, 10], "height_ft": [5, 10]}, perturbations={"K_ind": [1.1]}))


def test_field_grid_columns_and_hashes():
    from pipeline.sweep.field import build_field_grid
    from pipeline.sweep.grid import build_grid

    grid = build_field_grid(load_spec(TINY), TINY)
    assert grid.shape == (1, 1, 1, 1, 1, 3, 4) and len(grid.columns) == 3
    assert all([grid.jobs[i].height_ft for i in col] == [5, 40, 120, 250] for col in grid.columns)
    assert len({j.point_hash for j in grid.jobs.values()}) == 12
    with pytest.raises(SpecError, match="has no rays"):
        build_grid(load_spec(TINY), TINY)


def test_field_sweep_refuses_a_ray_store(tmp_path, capsys):
    copy = write_store(synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0),
                       tmp_path / "ray.zarr")
    before = sorted(p.name for p in copy.iterdir())
    code, _, err = run_main(["sweep", TINY, "--store", copy, "--workers", "1"], capsys)
    assert code != 0 and "not a margin-field store" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in copy.iterdir()) == before


def test_field_sweep_refuses_a_store_of_another_layout(field_store, capsys):
    import warnings

    import zarr

    group = zarr.open_group(field_store, mode="r+")
    group.attrs["field_layout_version"] = 1  # before `across`
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zarr: consolidated metadata is not in the v3 specification
        zarr.consolidate_metadata(field_store)
    before = {p.relative_to(field_store): p.stat().st_mtime_ns for p in field_store.rglob("*") if p.is_file()}
    code, _, err = run_main(["sweep", TINY, "--store", field_store, "--workers", "1"], capsys)
    assert code != 0 and "margin-field store of layout 1" in err and len(err.strip().splitlines()) == 1
    assert {p.relative_to(field_store): p.stat().st_mtime_ns for p in field_store.rglob("*") if p.is_file()} == before


def test_ray_sweep_and_verify_refuse_a_field_store(field_store, capsys):
    from model.paths import CONFIG_DIR

    before = sorted(p.name for p in field_store.iterdir())
    code, _, err = run_main(["sweep", CONFIG_DIR / "sweeps" / "quick.yaml", "--store", field_store, "--dry-run"],
                            capsys)
    assert code == 2 and "a margin-field store" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_main(["verify", field_store], capsys)
    assert code == 2 and "a margin-field store" in err
    assert sorted(p.name for p in field_store.iterdir()) == before


# The contour of a known margin (no solves) ------------------------------------------------------------------
def test_synthetic_contour_exact_to_the_grid(field_store, capsys):
    code, out, _ = run_main(["boundary", field_store, "--json"], capsys)
    assert code == 0
    (row,) = json.loads(out)[str(field_store)]
    assert row["boundary_status"] == "closed" and row["high_hover_source"] == row["low_hover_source"] == "contour"
    assert abs(row["high_hover_ft"] - 150.0) <= DH and abs(row["low_hover_ft"] - 10.0) <= DH
    assert abs(row["knee_speed_kn"] - 20.0) <= DV and abs(row["knee_height_ft"] - 80.0) <= DH
    assert abs(row["knee_height_ft"] - 80.0) <= 0.1 * DH  # between the grid lines: the parabola through the vertices
    assert abs(row["area_ft_kn"] - AREA) <= 0.01 * AREA
    assert row["rays_used"] == SPEEDS.size * HEIGHTS.size
    # the same names as a ray store's
    ray = synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0)
    from pipeline.analysis.boundary import analyze, characteristic_rows

    assert set(characteristic_rows(analyze(ray))[0]) == set(row)


def test_contour_written_as_boundary_group(field_store, capsys):
    import xarray as xr

    from pipeline.analysis.derived import boundary_for, intact

    run_main(["boundary", field_store], capsys)
    bds = xr.open_zarr(field_store, group="boundary")
    assert intact(bds) and bds.attrs["source_kind"] == "margin_field"
    V, h = bds["curve_V_kn"].values.ravel(), bds["curve_h_ft"].values.ravel()
    keep = np.isfinite(V)
    assert np.abs(known_margin(V[keep], h[keep])).max() < 0.05  # on the ellipse, to the grid's resolution
    assert boundary_for(field_store)[1] == "boundary group"
    assert xr.open_zarr(field_store)["margin"].attrs["long_name"] == "landing margin (<= 0 safe)"


def test_field_without_region_and_open_region(tmp_path):
    from pipeline.analysis.field import field_boundary

    assert field_boundary(SPEEDS, HEIGHTS, -np.ones((40, 30))).status == "no_region"
    V, h = np.meshgrid(SPEEDS, HEIGHTS, indexing="ij")
    top = field_boundary(SPEEDS, HEIGHTS, 1.0 - ((V / 20.0) ** 2 + ((h - 250.0) / 70.0) ** 2))
    assert top.status == "open" and np.isnan(top.area_ft_kn)  # the region leaves through the top of the grid
    masked = known_margin(V, h)
    masked[:, :3] = np.nan  # not verified: left out, never counted
    assert field_boundary(SPEEDS, HEIGHTS, masked).rays_used == 40 * 27


# hv inside ----------------------------------------------------------------------------------------------------
def test_inside_reports_the_margin(field_store, capsys):
    code, out, _ = run_main(["inside", field_store, "--weight", "14000", "--speed", "10", "--height", "80",
                             "--json"], capsys)
    m = json.loads(out)
    assert code == 0 and m["inside"] is True and m["margin"] == pytest.approx(0.75, abs=0.01)
    _, out, _ = run_main(["inside", field_store, "--weight", "14000", "--speed", "30", "--height", "200",
                          "--json"], capsys)
    m = json.loads(out)
    assert m["inside"] is False and m["margin"] == pytest.approx(known_margin(30.0, 200.0), abs=0.02)
    _, out, _ = run_main(["inside", field_store, "--weight", "14000", "--speed", "50", "--height", "80",
                          "--json"], capsys)
    assert json.loads(out)["margin"] is None  # outside the grid: NaN, printed as null


def test_inside_of_a_ray_store_has_no_margin(tmp_path, capsys):
    ray = write_store(synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0),
                      tmp_path / "ray.zarr")
    _, out, _ = run_main(["inside", ray, "--weight", "14000", "--speed", "10", "--height", "80", "--json"], capsys)
    assert "margin" not in json.loads(out)


# The two methods compared -------------------------------------------------------------------------------------
def test_compare_ray_and_field(field_store, tmp_path, capsys):
    ray = write_store(synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0),
                      tmp_path / "ray.zarr")
    code, out, _ = run_main(["boundary", ray, "--compare", field_store, "--json"], capsys)
    assert code == 0
    report = json.loads(out)
    (row,) = report["diagrams"]
    assert row["ray_status"] == row["field_status"] == "closed"
    for name in ("knee_speed_kn", "knee_height_ft", "high_hover_ft", "low_hover_ft", "area_ft_kn"):
        assert set(row[name]) == {"ray", "field", "difference", "relative"}
    assert abs(row["high_hover_ft"]["relative"]) < 0.03 and abs(row["area_ft_kn"]["relative"]) < 0.02
    assert 0 < row["largest_gap_ft"] < DH and row["largest_gap_kn"] == pytest.approx(
        row["largest_gap_ft"] / row["gap_scale_ft_per_kn"])
    assert set(row["agrees"]) == {"high_hover_ft", "low_hover_ft", "knee_speed_kn", "area_ft_kn"}
    assert row["agrees"]["knee_speed_kn"] and row["agrees"]["area_ft_kn"] and row["agrees"]["high_hover_ft"]
    assert row["agree"] is all(row["agrees"].values())
    code, text, _ = run_main(["boundary", ray, "--compare", field_store, "--no-write"], capsys)
    assert code == 0 and "largest gap between the curves" in text and "| area_ft_kn |" in text


def test_compare_refuses_two_ray_stores(tmp_path, capsys):
    ray = write_store(synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0),
                      tmp_path / "ray.zarr")
    code, _, err = run_main(["boundary", ray, "--compare", ray], capsys)
    assert code != 0 and "not a margin-field store" in err


# A tiny real field ---------------------------------------------------------------------------------------------
@pytest.mark.solver
@pytest.mark.cluster
def test_tiny_field_stored_and_resumed(shared_cluster, tmp_path):
    import xarray as xr

    from pipeline.sweep.run import run_sweep

    store = tmp_path / "tiny.zarr"
    first = run_sweep(TINY, store, shared_cluster, progress=False)
    assert first.points == 12 and first.computed == 12 and first.counts["verified"] == 12
    ds = xr.open_zarr(store)
    m = ds["margin"].squeeze().values
    assert m.shape == (3, 4) and ds["margin"].attrs["units"] == "1"
    assert m[0, 1] > 0 and m[0, 0] < 0 and m[2, 1] < 0  # hover at 40 ft unsafe; at 5 ft and at 30 kn safe
    assert (ds["safe"].squeeze().values == np.where(m <= 0, 1, 2)).all()
    again = run_sweep(TINY, store, shared_cluster, progress=False)
    assert again.reused == 12 and again.computed == 0
    assert np.array_equal(xr.open_zarr(store)["margin"].squeeze().values, m)
    # a lost column is solved again, warm from what the store holds
    import zarr

    group = zarr.open_group(store, mode="r+")
    status = group["status"][...]
    status[..., 1, 2:] = 0
    group["status"][...] = status
    third = run_sweep(TINY, store, shared_cluster, progress=False)
    assert third.reused == 10 and third.computed == 2 and third.counts["verified"] == 12
    assert np.allclose(xr.open_zarr(store)["margin"].squeeze().values, m, atol=1e-4)
    assert len(json.loads(xr.open_zarr(store).attrs["runs"])) == 3
    # a planted wrong minimum: 30 kn at 40 ft (safe) stored as verified unsafe, m = +3, as a column's chain of
    # warm starts can leave it; the pass across solves it again from its safe neighbour above and stores that
    across = group["across"][...].reshape(m.shape)
    assert (across[m <= 0] == 0).all() and (across[m > 0] == 1).any()  # safe: never tried; unsafe: some tried, kept
    for name, value in (("margin", 3.0), ("safe", 2)):
        arr = group[name][...]
        arr[..., 2, 1] = value
        group[name][...] = arr
    fourth = run_sweep(TINY, store, shared_cluster, progress=False)
    # (its unsafe neighbour at 10 kn is offered the new landing in a second round: the pass only ever lowers)
    assert fourth.reused == 12 and fourth.computed == 0 and fourth.improved >= 1 and fourth.across_tried >= 1
    ds = xr.open_zarr(store).squeeze()
    assert ds["margin"].values[2, 1] <= 0 and ds["safe"].values[2, 1] == 1 and ds["across"].values[2, 1] == 2
    after = ds["margin"].values.copy()
    after[2, 1] = m[2, 1]
    assert (after <= m + 1e-4).all() and json.loads(ds.attrs["runs"])[-1]["across_improved"] == fourth.improved


def test_across_candidates_are_unsafe_starts_next_to_safe_ones():
    from pipeline.store.field import FieldPoint
    from pipeline.sweep.field import across_candidates, build_field_grid

    grid = build_field_grid(load_spec(TINY), TINY)  # 3 speeds x 4 heights
    safe = np.array([[True, False, False, True], [True, False, True, True], [True, True, True, True]])
    pts = {idx: FieldPoint(idx, job.point_hash, "verified", bool(safe[idx[-2:]]), -1.0 if safe[idx[-2:]] else 0.5,
                           3.0, 10, 0.1, np.zeros(4), 11, 1.6)
           for idx, job in grid.jobs.items()}
    head = (0, 0, 0, 0, 0)
    got = across_candidates(grid, pts)
    # (0 kn, 40 ft): safe above? no (120 ft unsafe), beside it 10 kn unsafe: no offer; the rest have one
    assert sorted(i[-2:] for i in got) == [(0, 2), (1, 1)]
    assert got[(*head, 1, 1)] == [(*head, 1, 2), (*head, 2, 1)]  # the start above and the next speed
    pts[(*head, 1, 1)].across = 1
    assert sorted(i[-2:] for i in across_candidates(grid, pts)) == [(0, 2)]
    # in a later round only the starts next to one that turned safe
    assert list(across_candidates(grid, pts, turned_safe={(*head, 2, 1)})) == [(*head, 1, 1)]
    for i in ((*head, 0, 3), (*head, 1, 2)):  # a neighbour without a verified landing offers nothing
        pts[i].status = "unverified"
    assert list(across_candidates(grid, pts)) == []


def test_the_report_overlays_the_field_on_the_rays(field_store, tmp_path, capsys):
    ray = write_store(synthetic_store(lambda at: ellipse(20.0, 80.0, 70.0), {}, np.linspace(-85, 85, 18), 80.0),
                      tmp_path / "ray.zarr")
    out = tmp_path / "report"
    code, _, err = run_main(["report", ray, "--out", out, "--field", field_store], capsys)
    assert code == 0, err
    text = (out / "report.md").read_text()
    assert "## Two methods: the rays against the margin field" in text and "largest gap between the curves" in text
    (png,) = out.glob("methods_*.png")
    assert png.name in text and png.stat().st_size > 10_000
    code, _, err = run_main(["report", ray, "--out", tmp_path / "r2", "--field", ray], capsys)
    assert code == 2 and "--field" in err and "not a margin-field store" in err
