"""Pilot delay by branch (problem.delay_rule): the upper branch's rays get the delay, the lower ones none."""

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import cheap_solver

from pipeline.errors import SpecError
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

SPEC = {"name": "delay_rule", "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78],
                                       "kappa_deg": [-40, 40], "nodes": [11]},
        "reference": {"V_c_kn": 0, "h_c_ft": 40}, "solver": cheap_solver(branch_search=False),
        "problem": {"delay_rule": {"upper_s": 1.0, "lower_s": 0.0, "split_kappa_deg": 0,
                                   "basis": "civil: 1 s upper, 0 s lower"}},
        "trim": {"speeds_kn": [0]}}


def test_the_rule_sets_each_rays_delay_and_is_refused_beside_a_delay_axis(tmp_path):
    path = tmp_path / "rule.yaml"
    path.write_text(yaml.safe_dump(SPEC))
    grid = build_grid(load_spec(path), path)
    by_kappa = {j.conditions.kappa_deg: j for j in grid.jobs.values()}
    assert by_kappa[40].conditions.delay_s == 1.0 and by_kappa[40].structure.delay_nodes == 4
    assert by_kappa[-40].conditions.delay_s == 0.0 and by_kappa[-40].structure.delay_nodes == 0
    auto = tmp_path / "auto.yaml"  # h_c auto: the search's high end at the upper delay, the rest at the lower
    auto.write_text(yaml.safe_dump(SPEC | {"reference": {"V_c_kn": 0, "h_c_ft": "auto"}}))
    ref = build_grid(load_spec(auto), auto).chains[0].reference
    assert ref.delay_s == 0.0 and ref.structure.delay_nodes == 0
    assert ref.upper.delay_s == 1.0 and ref.upper.structure.delay_nodes == 4
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(SPEC | {"axes": SPEC["axes"] | {"delay_s": [0.0, 0.5]}}))
    with pytest.raises(SpecError, match="bad.yaml: .*delay_rule"):
        load_spec(bad)
    worse = tmp_path / "worse.yaml"
    worse.write_text(yaml.safe_dump(SPEC | {"problem": {"delay_rule": {"upper_s": 99}}}))
    with pytest.raises(SpecError, match="worse.yaml: problem.delay_rule.upper_s"):
        load_spec(worse)


@pytest.mark.solver
def test_a_swept_rule_delays_the_upper_branch_only(tmp_path, cluster):
    from pipeline.sweep.run import run_sweep
    from pipeline.verify import verify

    plain = SPEC | {"name": "no_delay", "problem": {}}
    paths = {}
    for name, spec in (("rule", SPEC), ("plain", plain)):
        paths[name] = tmp_path / f"{name}.yaml"
        paths[name].write_text(yaml.safe_dump(spec))
    client = cluster  # the session's shared LocalCluster (tests/conftest.py)
    for name, path in paths.items():
        assert run_sweep(path, tmp_path / f"{name}.zarr", client, progress=False).counts["verified"] == 2
    rule, base = (xr.open_zarr(tmp_path / f"{n}.zarr") for n in ("rule", "plain"))
    np.testing.assert_array_equal(rule["pilot_delay_s"].values, [0.0, 1.0])
    assert "civil" in rule["pilot_delay_s"].attrs["comment"]
    h_rule, h_base = rule["h0_ft"].squeeze().values, base["h0_ft"].squeeze().values
    assert h_rule[0] == pytest.approx(h_base[0], abs=1e-6)  # the lower branch: no delay, the same point
    assert h_rule[1] > h_base[1] + 1.0  # the upper branch: a second of delay raises it
    assert verify(tmp_path / "rule.zarr").clean
