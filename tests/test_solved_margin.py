"""`hv inside --solve`: the landing margin solved for a ray store's diagram, with the vehicle, case and mesh the
store recorded, agrees with `hv margin` for the same start; a diagram the store does not have is refused."""

from __future__ import annotations

import json

import pytest
import xarray as xr
from helpers import run_main

from model.ocp.problem import Structure
from model.ocp.reference import margin_check
from model.params import load_vehicle
from pipeline.errors import AnalysisError
from pipeline.studies.solved_margin import solved_margin

DIAGRAM = {"case": "oei", "weight_lb": 14000.0, "omega_min": 0.78, "delay_s": 0.0, "nodes": 11}


@pytest.mark.solver
def test_the_solved_margin_is_the_recorded_vehicles(small_store):
    _, store = small_store
    attrs = xr.open_zarr(store).attrs
    unsafe = solved_margin(attrs, DIAGRAM, 0.0, 50.0)
    direct = margin_check(load_vehicle().with_weight(14000), "oei", 50.0, 0.0, Structure(nodes=11))
    assert unsafe.status == "verified" and unsafe.safe is False and unsafe.margin > 0.5
    assert unsafe.margin == pytest.approx(direct.margin, abs=1e-6)
    safe = solved_margin(attrs, DIAGRAM, 30.0, 20.0)
    assert safe.safe is True and safe.margin < 0 and safe.tf_s > 0
    with pytest.raises(AnalysisError, match="no diagram"):
        solved_margin(attrs, DIAGRAM | {"weight_lb": 15000.0}, 0.0, 50.0)


def test_a_store_whose_spec_does_not_expand_is_refused_in_one_line():
    with pytest.raises(AnalysisError, match="do not expand"):
        solved_margin({"spec": "{not json", "vehicle": "{}"}, DIAGRAM, 0.0, 50.0)


def test_solve_on_a_margin_field_is_refused(tmp_path, capsys):
    from test_margin_field import HEIGHTS, SPEEDS, known_margin

    from pipeline.store.synthetic import synthetic_field

    store = synthetic_field(tmp_path / "field.zarr", known_margin, SPEEDS, HEIGHTS)
    code, _, err = run_main(["inside", store, "--weight", "14000", "--speed", "10", "--height", "80", "--solve",
                             "--json"], capsys)
    assert code == 2 and "--solve" in err and "margin field" in err
    code, out, _ = run_main(["inside", store, "--weight", "14000", "--speed", "10", "--height", "80", "--json"],
                            capsys)
    assert code == 0 and json.loads(out)["margin_source"] == "field (interpolated)"
