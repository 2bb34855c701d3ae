"""Every ray point checked against the landing margin (model/ocp/consistency.py): a planted wrong-branch point
is caught and solved again on the lower branch, a right one passes, and the store's flag says which."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from model.ocp.consistency import check_boundary, checked_point
from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions, solve_point
from model.params import load_vehicle
from pipeline.analysis.quality import BIT, quality_flags

N11 = Structure(nodes=11)
COND = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, V_c_kn=0.0)


@pytest.mark.solver
def test_a_wrong_branch_point_is_caught_and_solved_again_on_the_short_flight_family():
    """K_ind 1.20 at 14,000 lb, kappa 40: the plain search lands on a 28.5 s flight at 85.9 ft (issue 18); the
    margin just inside it is safe, so it is not the boundary; solved again from that landing: 75.8 ft, 6 s."""
    v = load_vehicle().with_weight(14000).with_overrides({"K_ind": 1.20})
    plain = solve_point(v, COND, N11, PointOptions())
    assert plain.status == "verified" and plain.tf_s > 20.0 and plain.h0_ft == pytest.approx(85.9, abs=1.0)
    check = check_boundary(v, COND, N11, plain)
    assert check.consistent is False and check.margin_inside <= 0
    fixed = checked_point(v, COND, N11, PointOptions(margin_check=True))
    assert fixed.status == "verified" and fixed.start.endswith("margin") and fixed.improved
    assert fixed.h0_ft == pytest.approx(75.8, abs=0.5) and fixed.tf_s < 10.0 and fixed.rho < plain.rho
    assert fixed.margin_inside > 0 >= fixed.margin_outside and not fixed.not_boundary


@pytest.mark.solver
def test_the_table2_point_is_on_the_boundary():
    r = checked_point(load_vehicle().with_weight(14000), COND, N11, PointOptions(margin_check=True))
    assert r.status == "verified" and r.h0_ft == pytest.approx(71.4, abs=0.5)
    assert r.margin_inside > 0 >= r.margin_outside and not r.not_boundary


@pytest.mark.cluster
def test_the_store_keeps_the_margins_and_the_flag_follows_them(small_store):
    _, store = small_store
    ds = xr.open_zarr(store).load()
    verified = ds["status"].values == 1
    assert verified.all()
    assert (ds["margin_inside"].values > 0).all() and (ds["margin_outside"].values <= 0).all()
    assert not (quality_flags(ds) & BIT["not_boundary"]).any()
    planted = ds.copy(deep=True)
    idx = np.unravel_index(1, planted["margin_inside"].shape)
    planted["margin_inside"].values[idx] = -0.2  # a safe start just inside: not the boundary
    flags = quality_flags(planted)
    assert flags[idx] & BIT["not_boundary"] and (flags & BIT["not_boundary"]).sum() == BIT["not_boundary"]
    unknown = ds.copy(deep=True)
    unknown["margin_inside"].values[idx] = np.nan  # no verified margin: no verdict, no flag
    assert not (quality_flags(unknown) & BIT["not_boundary"]).any()
