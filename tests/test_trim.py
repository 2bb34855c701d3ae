"""Trim (eqs. 27-30) against the paper's Table 1, the GTRS points and TM-81244's 'no single-engine hover'."""

import itertools

import numpy as np
import pytest

from model.calibration import deviations
from model.dynamics import model_functions
from model.trim import trim, trim_sweep, trim_unknowns
from model.units import DEG, KN_TO_FT_S
from pipeline.studies.targets import paper_targets

pytestmark = pytest.mark.solver  # real IPOPT solves

TABLE1 = paper_targets()["table1"]


@pytest.fixture(scope="module")
def table1_points(vehicle):
    return trim_sweep(vehicle.with_weight(TABLE1["weight_lb"]), [r["speed_kn"] for r in TABLE1["rows"]])


def test_trim_converges_with_zero_residual(table1_points):
    for p in table1_points:
        assert p.status == "trimmed"
        assert p.residual < 1e-9


def test_table1_within_tolerances(table1_points):
    tol = TABLE1["tolerances"]
    for d in deviations(table1_points, TABLE1["rows"]):
        assert abs(d["theta_deg"]) <= tol["theta_deg"], d
        assert abs(d["thrust_rel"]) <= tol["thrust_rel"], d
        assert abs(d["stick"]) <= tol["stick"], d
        assert abs(d["w_kn"]) <= tol["w_kn"], d


def test_trim_is_an_equilibrium_of_the_dynamics(vehicle, table1_points):
    # Independent of the trim equations' scaling: every derivative but x-dot vanishes.
    fns = model_functions()
    p = fns.parameters(vehicle)
    for pt in table1_points:
        w, theta, C_T, s_bar, vbar = trim_unknowns(pt)
        x = [w, pt.speed_kn * KN_TO_FT_S, theta, 0.0, vehicle["Omega0_rad_s"], 100.0, 0.0]
        P_r = pt.power_required_hp * 550.0
        xdot, res = fns.f(x, [C_T, s_bar, 90 * DEG], vbar, P_r, p)
        xdot = np.asarray(xdot).ravel()
        assert np.max(np.abs(xdot[:6])) < 1e-7
        assert abs(float(res)) < 1e-9


def test_hover_download_and_no_single_engine_hover(vehicle, table1_points):
    hover = table1_points[0]
    assert hover.thrust_total_lb > vehicle["weight_lb"]  # the wing in the slipstream pushes down
    assert 0.03 < hover.thrust_total_lb / vehicle["weight_lb"] - 1 < 0.12
    # TM-81244: "single engine hover is not possible" -- even at the lightest weight studied.
    light = trim(vehicle.with_weight(11000), 0.0)
    assert light.power_required_hp > vehicle["P_OEI_hp"]


def test_power_bucket_and_gtrs_trend(vehicle):
    pts = trim_sweep(vehicle, [0, 20, 40, 60, 80, 100])
    power = [p.power_required_hp for p in pts]
    assert power[0] > power[2] > min(power)  # induced power falls with speed ...
    assert power[-1] > min(power)  # ... then profile and parasite power rise again (the bucket)
    gtrs = {r["speed_kn"]: r for r in paper_targets()["gtrs_trim"]["rows"]}
    assert abs(pts[2].theta_deg - gtrs[40]["theta_deg"]) < 1.0
    thetas = [p.theta_deg for p in pts[2:]]
    assert all(a > b for a, b in itertools.pairwise(thetas))  # nose further down as speed grows, as in GTRS


def test_overrides_change_power_not_thrust(vehicle):
    base = trim(vehicle, 0.0)
    more = trim(vehicle.with_overrides({"K_ind": 1.25}), 0.0)
    assert more.power_required_hp > base.power_required_hp * 1.05
    assert more.thrust_total_lb == pytest.approx(base.thrust_total_lb, rel=1e-9)


def test_heavier_needs_more_thrust_and_power(vehicle):
    a, b = trim(vehicle.with_weight(12000), 0.0), trim(vehicle.with_weight(15000), 0.0)
    assert b.thrust_total_lb > a.thrust_total_lb * 1.2 and b.power_required_hp > a.power_required_hp
