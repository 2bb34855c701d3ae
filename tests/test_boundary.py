"""Boundary extraction on synthetic rays from known curves (no solves), the store's `boundary` group, and the
membership query.

Tolerances (18 rays, kappa -85..85 deg, as fig4_oei): an ellipse's hover heights within 1 %, its knee within
0.5 % in speed and 1 % in height, its area within 0.5 %; a bell with a sharp knee closed through the hover
checks: hovers exact, knee speed 0.5 %, knee height 3 %, area 1 %; a wide bell extrapolated to V = 0 without
hover checks: hovers within 5 %, knee 0.5 %/1 %, area 1 %.
"""

import numpy as np
import pytest
import xarray as xr

from pipeline.analysis.boundary import BoundaryOptions, analyze, boundary_of, characteristic_rows
from pipeline.analysis.derived import analyze_store, boundary_for, open_boundary, open_store
from pipeline.analysis.membership import covers, inside
from pipeline.analysis.quality import BIT
from pipeline.errors import AnalysisError
from pipeline.store.synthetic import CODE, bell, ellipse, synthetic_store, truth, write_store

KAPPA = np.linspace(-85, 85, 18)


def rows(ds, **kw):
    return characteristic_rows(analyze(ds, BoundaryOptions(**kw)))


def close(got, want, rel):
    assert got == pytest.approx(want, rel=rel), (got, want)


def test_ellipse_hovers_knee_area():
    curve = ellipse(30.0, 100.0, 80.0)  # hovers 20 and 180 ft, knee (30 kn, 100 ft), area pi 30 80 / 2
    r = rows(synthetic_store(lambda at: curve, {}, KAPPA, 90.0))[0]
    assert r["boundary_status"] == "closed" and r["rays_used"] == 18
    assert r["high_hover_source"] == r["low_hover_source"] == "extrapolated"
    close(r["high_hover_ft"], 180.0, 0.01)
    close(r["low_hover_ft"], 20.0, 0.01)
    close(r["knee_speed_kn"], 30.0, 0.005)
    close(r["knee_height_ft"], 100.0, 0.01)
    close(r["area_ft_kn"], np.pi * 30 * 80 / 2, 0.005)
    close(r["scale_ft_per_kn"], 2.736, 1e-6)


def test_bell_knee_between_rays_through_the_hover_checks():
    curve = bell(15.0, 400.0, 40.0, s_knee=0.12, sharpness=1.3)
    t = truth(curve)
    ds = synthetic_store(lambda at: curve, {}, KAPPA, 150.0, hover_checks=True)
    r = rows(ds)[0]
    assert r["high_hover_source"] == r["low_hover_source"] == "hover_check"
    close(r["high_hover_ft"], 400.0, 1e-9)
    close(r["low_hover_ft"], 15.0, 1e-9)
    close(r["knee_speed_kn"], t["knee_speed_kn"], 0.005)
    close(r["knee_height_ft"], t["knee_height_ft"], 0.03)
    close(r["area_ft_kn"], t["area_ft_kn"], 0.01)


@pytest.mark.parametrize("curve, h_c", [(ellipse(30.0, 100.0, 80.0), 90.0), (bell(20.0, 300.0, 35.0, 0.2, 1.0), 100.0)])
def test_knee_is_interpolated_not_the_largest_sample(curve, h_c):
    """On 9 rays the knee lies between two of them: the spline's largest speed is nearer the truth than the
    largest sample (by a factor of 5 or more)."""
    t = truth(curve)
    ds = synthetic_store(lambda at: curve, {}, np.linspace(-80, 80, 9), h_c, hover_checks=True)
    best = float(ds.V0_kn.max())
    knee = rows(ds)[0]["knee_speed_kn"]
    assert best < t["knee_speed_kn"] - 0.1
    assert abs(knee - t["knee_speed_kn"]) < 0.2 * abs(best - t["knee_speed_kn"])


def test_wide_bell_extrapolated_to_the_axis():
    curve = bell(20.0, 300.0, 35.0, s_knee=0.2, sharpness=1.0)
    t = truth(curve)
    r = rows(synthetic_store(lambda at: curve, {}, KAPPA, 100.0))[0]
    for k, rel in (("high_hover_ft", 0.05), ("low_hover_ft", 0.05), ("knee_speed_kn", 0.005),
                   ("knee_height_ft", 0.01), ("area_ft_kn", 0.01)):
        close(r[k], t[k], rel)


def test_ground_rays_are_drawn_on_the_ground():
    curve = ellipse(30.0, 40.0, 60.0)  # reaches 20 ft below the ground: the ground bounds the region
    t = truth(curve)
    ds = synthetic_store(lambda at: curve, {}, KAPPA, 40.0)
    ground = ds.status.values.ravel() == CODE["ground"]
    assert ground.sum() >= 3
    bds = analyze(ds)
    r = characteristic_rows(bds)[0]
    assert r["low_hover_ft"] == 0.0
    close(r["high_hover_ft"], 100.0, 0.01)
    close(r["area_ft_kn"], t["area_ft_kn"], 0.005)
    b = boundary_of(bds)
    assert np.all(b.h_ft >= 0.0)
    # Between the outermost ground rays the curve lies on the ground.
    V_g = ds.V0_kn.values.ravel()[ground]
    on = (b.V_kn >= V_g.min()) & (b.V_kn <= V_g.max()) & (b.h_ft < 30)
    assert on.sum() > 5 and np.all(b.h_ft[on] == 0.0)


def test_flagged_and_failed_points_are_left_out_and_counted():
    curve = ellipse(30.0, 100.0, 80.0)
    ds = synthetic_store(lambda at: curve, {}, KAPPA, 90.0)
    bad = {1: ("status", "infeasible"), 3: ("status", "crashed"), 5: ("quality", "spike"),
           12: ("quality", "backward"), 14: ("quality", "ground_contact"), 16: ("quality", "reference_safe")}
    status, quality, h0 = ds.status.values, ds.quality.values, ds.h0_ft.values
    for k, (var, what) in bad.items():
        h0[..., k] = 1e4  # nonsense: it must not reach the boundary
        if var == "status":
            status[..., k] = CODE[what]
        else:
            quality[..., k] |= BIT[what]
    quality[..., 8] |= BIT["tf_at_bound"] | BIT["improved"]  # other flags keep a point
    bds = analyze(ds)
    r = characteristic_rows(bds)[0]
    assert r["rays_used"] == 12
    assert r["left_out"] == {"infeasible": 1, "crashed": 1, "spike": 1, "backward": 1, "ground_contact": 1,
                             "reference_safe": 1}
    close(r["knee_speed_kn"], 30.0, 0.005)
    close(r["high_hover_ft"], 180.0, 0.02)
    close(r["area_ft_kn"], np.pi * 30 * 80 / 2, 0.01)
    assert np.nanmax(bds.curve_h_ft.values) < 200
    reasons = dict(zip(bds.ray_reason.attrs["flag_meanings"].split(), bds.ray_reason.attrs["flag_values"]))
    assert int(bds.ray_reason.values.ravel()[12]) == reasons["backward"]


def test_several_weights_no_region_and_open_diagrams():
    def curve(at):
        w = at["weight_lb"]
        return None if w < 12500 else ellipse(10 + (w - 12000) / 100, 100.0, 40 + (w - 12000) / 50)

    ds = synthetic_store(curve, {"weight_lb": [12000.0, 13000.0, 14000.0]}, KAPPA, 100.0)
    by_w = {r["weight_lb"]: r for r in rows(ds)}
    assert by_w[12000.0]["boundary_status"] == "no_region" and by_w[12000.0]["area_ft_kn"] == 0.0
    assert by_w[12000.0]["left_out"] == {"no_region": 18}
    assert by_w[13000.0]["area_ft_kn"] < by_w[14000.0]["area_ft_kn"]
    close(by_w[14000.0]["knee_speed_kn"], 30.0, 0.005)
    # Rays only over 20..60 deg: no end reaches the axis, so no hover heights and no area, but still a knee.
    part = synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {}, [20.0, 40.0, 60.0], 60.0)
    r = rows(part)[0]
    assert r["boundary_status"] == "open" and r["high_hover_ft"] is None and r["area_ft_kn"] is None
    one = synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {}, [40.0], 60.0)
    assert rows(one)[0]["boundary_status"] == "too_few_rays"


def test_membership_of_known_points():
    curve = ellipse(30.0, 100.0, 80.0)
    b = boundary_of(analyze(synthetic_store(lambda at: curve, {}, KAPPA, 90.0)))
    V = np.array([1.0, 15.0, 29.0, 0.0, 0.0, 31.0, 20.0, 5.0, 0.0])
    h = np.array([100.0, 150.0, 100.0, 25.0, 175.0, 100.0, 170.0, 15.0, 190.0])
    truly = (V / 30.0) ** 2 + ((h - 100.0) / 80.0) ** 2 < 1.0
    assert list(covers(b, V, h)) == list(truly)
    assert truly.sum() == 5 and (~truly).sum() == 4


def test_boundary_group_round_trip_and_query(tmp_path):
    curve = ellipse(30.0, 100.0, 80.0)
    path = write_store(synthetic_store(lambda at: curve, {"weight_lb": [13000.0, 14000.0]}, KAPPA, 90.0),
                       tmp_path / "s.zarr")
    assert inside(path, 14000, 10, 100).source == "computed"  # no group yet
    analyze_store(path)
    group = xr.open_zarr(path, group="boundary")
    for name in ("knee_speed_kn", "knee_height_ft", "high_hover_ft", "low_hover_ft", "area_ft_kn"):
        assert group[name].dims == ("case", "weight_lb", "omega_min", "delay_s", "nodes")
        assert group[name].attrs["units"] and group[name].attrs["long_name"]
    assert group.area_ft_kn.attrs["units"] == "ft kn"
    assert boundary_for(path)[1] == "boundary group"
    m = inside(path, 14000, 10, 100)
    assert m.inside and m.source == "boundary group"
    assert not inside(path, 13000, 40, 100).inside
    assert xr.open_zarr(path).sizes["kappa_deg"] == 18  # the root is untouched
    with pytest.raises(ValueError, match="--weight 14500: not in the store"):
        inside(path, 14500, 10, 100)
    with pytest.raises(ValueError, match="no such store"):
        open_boundary(tmp_path / "missing.zarr")


def test_analysis_reads_no_trajectories(tmp_path):
    """Every chunk of the trajectory variables is replaced by garbage: the analysis still runs (it never reads
    them), while reading one of them fails."""
    path = write_store(synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {}, KAPPA, 90.0), tmp_path / "s.zarr")
    from pipeline.store.synthetic import TRAJECTORY

    broken = 0
    for name in TRAJECTORY:
        for chunk in (path / name / "c").rglob("*"):
            if chunk.is_file():
                chunk.write_bytes(b"not a chunk")
                broken += 1
    assert broken >= len(TRAJECTORY)
    ds = open_store(path)
    r = characteristic_rows(analyze(ds))[0]
    close(r["knee_speed_kn"], 30.0, 0.005)
    with pytest.raises(Exception):  # noqa: B017 - whatever zarr's codec raises on garbage
        ds["h_ft"].load()


def test_an_ambient_axis_is_chosen_by_its_own_option():
    from pipeline.analysis.membership import select_diagram

    bds = xr.Dataset({"boundary_status": (("weight_lb", "pressure_altitude_ft", "isa_dev_c"), np.zeros((1, 2, 1)))},
                     coords={"weight_lb": [14000.0], "pressure_altitude_ft": [0.0, 4000.0], "isa_dev_c": [20.0]})
    with pytest.raises(AnalysisError, match="^--pressure-altitude-ft: the store has several"):
        select_diagram(bds, {"weight_lb": 14000})
    with pytest.raises(AnalysisError, match="^--pressure-altitude-ft 3000: not in the store"):
        select_diagram(bds, {"weight_lb": 14000, "pressure_altitude_ft": 3000})
    assert select_diagram(bds, {"weight_lb": 14000, "pressure_altitude_ft": 4000}) == {
        "weight_lb": 14000.0, "pressure_altitude_ft": 4000.0, "isa_dev_c": 20.0}


def test_an_extrapolated_high_hover_far_above_everything_seen_leaves_the_top_open():
    from pipeline.analysis.boundary import Rays, diagram_boundary

    kappa = np.array([-80.0, -40.0, 0.0, 40.0, 70.0, 80.0, 85.0])
    hc, c = 300.0, 10.0  # ft; ft per kn of the rays
    wall = 20.0  # kn: the upper boundary stands vertical there (a rotor that runs down within the delay)
    r = np.array([30.0, 45.0, 40.0, 35.0, wall / np.cos(np.radians(70.0)), wall / np.cos(np.radians(80.0)),
                  wall / np.cos(np.radians(85.0))])  # distances in kn-equivalent along each ray
    V, h = r * np.cos(np.radians(kappa)), hc + c * r * np.sin(np.radians(kappa))
    h[0] = max(h[0], 3.0)
    ones = np.ones(kappa.size, bool)
    rays = Rays(kappa, V, h, ones, ~ones, 0.0, hc, 3.0, 1024.0, high_open=True)
    b = diagram_boundary(rays, scale_ft_per_kn=c)
    assert b.status == "open" and not np.isfinite(b.high_hover_ft) and b.V_kn[0] > 0
    # A gentle top, the same rays but a rounded one: the extrapolation stays near what was seen and closes.
    r2 = r.copy()
    r2[4:] = [25.0, 24.0, 23.5]
    V2, h2 = r2 * np.cos(np.radians(kappa)), hc + c * r2 * np.sin(np.radians(kappa))
    h2[0] = h[0]
    b2 = diagram_boundary(Rays(kappa, V2, h2, ones, ~ones, 0.0, hc, 3.0, float(h2.max()), high_open=True),
                          scale_ft_per_kn=c)
    assert b2.status == "closed" and b2.high_hover_ft <= 1.1 * h2.max()
