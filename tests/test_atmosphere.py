"""Ambient conditions (model/atmosphere.py): the ISA against the standard table, the engine model's lapse, sea
level standard leaving everything as it was, and the boundary growing with altitude and temperature."""

import json
from pathlib import Path

import pytest
import yaml
from helpers import cheap_solver, run_main

from model.atmosphere import (
    Ambient,
    AmbientError,
    at_ambient,
    engine_power_ratio,
    power_available_aeo_hp,
    power_available_oei,
)
from model.ocp.problem import Conditions, Structure
from model.ocp.solve import solve_point
from pipeline.errors import SpecError
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]

# U.S. Standard Atmosphere 1976 / ICAO, troposphere: (ft, T deg C, delta, sigma).
STANDARD_TABLE = [(0, 15.0, 1.0, 1.0), (2000, 11.04, 0.9298, 0.9428), (5000, 5.094, 0.8320, 0.8617),
                  (7000, 1.132, 0.7716, 0.8106), (10000, -4.812, 0.6877, 0.7385), (20000, -24.62, 0.4595, 0.5328)]


@pytest.mark.parametrize("h_ft, T_c, delta, sigma", STANDARD_TABLE)
def test_the_isa_matches_the_standard_table(h_ft, T_c, delta, sigma):
    a = Ambient.standard(h_ft)
    assert a.oat_c == pytest.approx(T_c, abs=0.01)
    assert a.delta == pytest.approx(delta, abs=2e-4) and a.sigma == pytest.approx(sigma, abs=2e-4)
    assert a.density_altitude_ft == pytest.approx(h_ft, abs=1.0) and a.isa_dev_c == pytest.approx(0.0, abs=1e-9)


def test_density_altitude_is_derived_and_hot_days_differ_from_high_ones():
    hot = Ambient(0.0, 35.0)
    # Rule of thumb: ~120 ft of density altitude per deg C above ISA at low altitude.
    assert 2100 < hot.density_altitude_ft < 2500
    high = Ambient.standard(hot.density_altitude_ft)
    assert high.sigma == pytest.approx(hot.sigma, rel=1e-9)  # one density ...
    engine = {"engine_lapse_hot": 2.0, "engine_lapse_cold": 1.0}
    # ... two engine powers: the hot day's engine is temperature-limited, the high one's pressure-limited.
    assert engine_power_ratio(hot.delta, hot.theta, engine) != pytest.approx(
        engine_power_ratio(high.delta, high.theta, engine), rel=1e-3)
    assert Ambient.standard(4000, 20).oat_c == pytest.approx(Ambient.standard(4000).oat_c + 20)


def test_impossible_ambient_conditions_are_refused():
    with pytest.raises(AmbientError, match="oat_c"):
        Ambient(0.0, 99.0)
    with pytest.raises(AmbientError, match="pressure_altitude_ft"):
        Ambient(60000.0, 15.0)


def test_the_engine_lapse_against_its_sources(vehicle):
    e = vehicle.engine
    std = power_available_oei(vehicle["P_OEI_hp"], Ambient(), e)
    assert std.P_OEI_hp == vehicle["P_OEI_hp"] == 1250.0 and std.limited_by == "engine"
    hot = power_available_oei(1250.0, Ambient(0.0, 35.0), e).P_OEI_hp
    high = power_available_oei(1250.0, Ambient.standard(7000), e).P_OEI_hp
    # The configuration's notes: 89 % at sea level, 35 C; 79 % at 7,000 ft ISA.
    assert hot / 1250 == pytest.approx(0.89, abs=0.01) and high / 1250 == pytest.approx(0.79, abs=0.01)
    # The contingency rating (1,802 shp) on a cold day is held to the one-engine drive limit (1,650 shp).
    cold = power_available_oei(1802.0, Ambient(0.0, -20.0), e)
    assert cold.limited_by == "drive" and cold.P_OEI_hp == e["P_drive_OEI_hp"] == 1650.0
    half = power_available_oei(1250.0, Ambient(0.0, 35.0), e | {"engine_min_spec_fraction": 0.95})
    assert half.P_OEI_hp == pytest.approx(0.95 * hot)


def test_the_all_engines_power_before_the_failure(vehicle):
    # Sea level, standard: 2 x 1,550 shp takeoff rating, held to the drive system's 2,920 shp (TM X-62407).
    assert power_available_aeo_hp(vehicle) == vehicle.engine["P_drive_AEO_hp"] == 2920.0
    hot_high = at_ambient(vehicle, Ambient.standard(7000, 20))
    ratio = engine_power_ratio(Ambient.standard(7000, 20).delta, Ambient.standard(7000, 20).theta, vehicle.engine)
    assert power_available_aeo_hp(hot_high) == pytest.approx(2 * 1550.0 * ratio) and ratio < 0.75
    assert power_available_aeo_hp(hot_high) < 2920.0


def test_sea_level_standard_moves_nothing(vehicle, tmp_path):
    same = at_ambient(vehicle, Ambient())
    assert dict(same.values) == dict(vehicle.values)
    base = yaml.safe_load((ROOT / "configs/sweeps/quick.yaml").read_text())
    plain, sl = tmp_path / "plain.yaml", tmp_path / "sl.yaml"
    plain.write_text(yaml.safe_dump(base))
    sl.write_text(yaml.safe_dump(base | {"ambient": {"pressure_altitude_ft": 0, "oat_c": 15}}))
    a, b = build_grid(load_spec(plain), plain), build_grid(load_spec(sl), sl)
    assert [j.point_hash for j in a.jobs.values()] == [j.point_hash for j in b.jobs.values()]
    with pytest.raises(AmbientError, match="already applied"):
        at_ambient(same, Ambient())


def test_a_spec_ambient_is_validated_and_reaches_every_point(tmp_path):
    base = yaml.safe_load((ROOT / "configs/sweeps/quick.yaml").read_text())
    for bad, key in (({"pressure_altitude_ft": 4000, "oat_c": 99}, "oat_c"),
                     ({"pressure_altitude_ft": 4000, "oat_c": 30, "isa_dev_c": 5}, "isa_dev_c"),
                     ({"pressure_altitude_ft": 90000}, "pressure_altitude_ft")):
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(base | {"ambient": bad}))
        with pytest.raises(SpecError, match=f"bad.yaml: ambient: .*{key}"):
            load_spec(path)
    path = tmp_path / "hot.yaml"
    path.write_text(yaml.safe_dump(base | {"ambient": {"pressure_altitude_ft": 4000, "isa_dev_c": 20}}))
    grid = build_grid(load_spec(path), path)
    job = next(iter(grid.jobs.values()))
    assert job.vehicle["rho_slug_ft3"] < 0.002377 * 0.86 and job.vehicle["P_OEI_hp"] < 1250 * 0.9
    assert job.vehicle.ambient["density_altitude_ft"] > 6000
    from pipeline.store.layout import skeleton

    ds, _ = skeleton(grid, {})
    assert float(ds["pressure_altitude_ft"]) == 4000 and ds["oat_c"].attrs["units"] == "degC"
    assert float(ds["density_altitude_ft"]) == pytest.approx(job.vehicle.ambient["density_altitude_ft"])


@pytest.mark.solver
def test_hv_trim_at_an_ambient_condition_marks_the_level_flight_both_engines_cannot_give(capsys):
    code, out, err = run_main(["trim", "--weight", "15000", "--speeds", "0,40", "--pressure-altitude-ft", "7000",
                               "--isa-dev-c", "20"], capsys)
    assert code == 0, err
    hover, forty = (line for line in out.splitlines() if line.strip().startswith(("0.0", "40.0")))
    assert "OVER POWER" in hover and "OVER POWER" not in forty
    assert "T1" not in out and "all-engines power available 2,314 hp" in out  # no sea-level Table 1 beside it


@pytest.mark.solver
def test_at_14000_lb_oei_the_boundary_rises_with_altitude_and_with_temperature(vehicle):
    """Real solves on the Table 4 ray: thinner air and a weaker engine put the boundary higher."""
    cond = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0)
    h0 = {}
    for label, ambient in (("sea level", Ambient()), ("4,000 ft ISA", Ambient.standard(4000)),
                           ("4,000 ft ISA+20", Ambient.standard(4000, 20))):
        r = solve_point(at_ambient(vehicle.with_weight(14000), ambient), cond, Structure(nodes=11))
        assert r.status == "verified", (label, r.message)
        h0[label] = r.h0_ft
    assert h0["sea level"] < h0["4,000 ft ISA"] < h0["4,000 ft ISA+20"], h0


@pytest.mark.solver
def test_hv_point_takes_the_ambient_condition_and_says_what_it_made_of_it(capsys):
    code, out, err = run_main(["point", "--weight", "14000", "--no-refine", "--pressure-altitude-ft", "4000",
                               "--isa-dev-c", "20", "--json"], capsys)
    assert code == 0, err
    a = json.loads(out)["ambient"]
    assert a["pressure_altitude_ft"] == 4000 and a["isa_dev_c"] == pytest.approx(20)
    assert a["P_OEI_hp"] < 1250 and a["rho_slug_ft3"] < 0.002377
    code, out, err = run_main(["point", "--oat-c", "99"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--oat-c" in err and out == ""


@pytest.mark.solver
def test_ambient_axes_sweep_into_dimensions_of_the_store(tmp_path, cluster):
    import numpy as np
    import xarray as xr

    from pipeline.sweep.run import run_sweep
    from pipeline.verify import verify

    spec = {"name": "ambient_axes", "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78],
                                             "kappa_deg": [40, 70], "nodes": [11],
                                             "pressure_altitude_ft": [0, 4000], "isa_dev_c": [0, 20]},
            "reference": {"V_c_kn": 0, "h_c_ft": 40}, "solver": cheap_solver(branch_search=False),
            "trim": {"speeds_kn": [0]}}
    path, store = tmp_path / "amb.yaml", tmp_path / "amb.zarr"
    path.write_text(yaml.safe_dump(spec))
    client = cluster  # the session's shared LocalCluster (tests/conftest.py)
    first = run_sweep(path, store, client, progress=False)
    again = run_sweep(path, store, client, progress=False)
    assert first.counts["verified"] == 8 and again.computed == 0 and again.trims == 0
    ds = xr.open_zarr(store)
    assert ds["h0_ft"].dims[5:7] == ("pressure_altitude_ft", "isa_dev_c")
    assert ds["pressure_altitude_ft"].attrs["units"] == "ft" and ds["isa_dev_c"].attrs["units"] == "K"
    d_alt = ds["density_altitude_ft"].values
    assert d_alt[0, 0] == pytest.approx(0.0, abs=1) and d_alt[1, 1] > d_alt[1, 0] > d_alt[0, 1] > 0
    h = ds["h0_ft"].squeeze().values  # (altitude, isa_dev, kappa)
    assert np.all(h[1] > h[0]) and np.all(h[:, 1] > h[:, 0])  # higher and hotter: a higher boundary
    hover = ds["trim_power_required_hp"].squeeze().values
    assert hover[1, 1] > hover[0, 0]  # more power to hover in thinner air
    aeo = ds["power_available_aeo_hp"].squeeze().values  # (altitude, isa_dev): less in thinner, hotter air
    assert aeo[0, 0] == 2920.0 and aeo[1, 1] < aeo[1, 0] < aeo[0, 0]
    assert verify(store).clean
