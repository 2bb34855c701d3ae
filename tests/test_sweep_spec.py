"""Sweep specs: validation (one line, exit 2, no store touched), grid expansion, chains and content hashes."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import run_main

from model.paths import CONFIG_DIR
from pipeline.errors import SpecError
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import grid_size, load_spec

SWEEPS = CONFIG_DIR / "sweeps"
BASE = {
    "name": "t",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [20, 40, 60], "nodes": [11]},
}


def write(tmp_path: Path, spec: dict, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec))
    return path


def with_(path: list, value, base=BASE) -> dict:
    import copy

    spec = copy.deepcopy(base)
    node = spec
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    return spec


@pytest.mark.parametrize("spec_file", sorted(SWEEPS.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_specs_are_valid(spec_file):
    spec = load_spec(spec_file)
    if spec.axes.is_field:  # a margin field: pipeline/sweep/field.py
        from pipeline.sweep.field import build_field_grid

        grid = build_field_grid(spec, spec_file)
        assert len(grid.jobs) == grid_size(spec) == np.prod(grid.shape) > 0
        return
    grid = build_grid(spec, spec_file)
    assert len(grid.jobs) == grid_size(spec) > 0
    assert np.prod(grid.shape) == len(grid.jobs)


@pytest.mark.reliability
@pytest.mark.parametrize("path, value, key", [
    (["axes", "bogus"], [1], "axes.bogus: unknown key"),
    (["axes", "weight_lb"], "heavy", "axes.weight_lb"),
    (["axes", "weight_lb"], [], "axes.weight_lb"),
    (["axes", "weight_lb"], [-5], "axes.weight_lb"),
    (["axes", "kappa_deg"], [10, 120], "axes.kappa_deg"),
    (["axes", "kappa_deg"], {"start": 0, "stop": 90, "count": 0}, "axes.kappa_deg"),
    (["axes", "omega_min"], [1.5], "axes.omega_min"),
    (["axes", "case"], ["both"], "axes.case"),
    (["axes", "nodes"], [2], "axes.nodes"),
    (["axes", "nodes"], [11, 162], "axes.nodes: at most 161 nodes"),
    (["problem", "delay_nodes"], 1000, "problem.delay_nodes"),
    (["solver", "max_iter"], 0, "solver.max_iter"),
    (["perturbations"], {"K_ind": []}, "perturbations.K_ind"),
    (["perturbations"], {"no_such_param": [1.0]}, "no_such_param"),
    (["perturbations"], {"sigma": [1.5]}, "sigma"),
    (["overrides"], {"K_ind": -1.0}, "overrides: K_ind"),
    (["monte_carlo"], {"samples": 4, "parameters": {"K_ind": {"distribution": "normal", "mean": 1.1}}},
     "monte_carlo.parameters.K_ind"),
    (["monte_carlo"], {"samples": 4, "parameters": {"sigma": {"distribution": "uniform", "low": 0.5, "high": 1.5}}},
     "monte_carlo.parameters"),
    (["reference", "h_c_ft"], {"oei": {12000: 30}}, "reference.h_c_ft.oei.14000"),
    (["max_points"], 2, "max_points"),
])
def test_bad_specs_name_the_key(tmp_path, path, value, key):
    spec_path = write(tmp_path, with_(path, value))
    with pytest.raises(SpecError) as err:
        build_grid(load_spec(spec_path), spec_path)
    message = str(err.value)
    assert key in message and str(spec_path) in message and "\n" not in message


@pytest.mark.reliability
def test_cli_spec_error_is_one_line_exit_2_and_no_store(tmp_path, capsys):
    spec_path = write(tmp_path, with_(["axes", "kappa_deg"], []))
    store = tmp_path / "out.zarr"
    code, _out, err = run_main(["sweep", spec_path, "--store", store], capsys)
    assert code == 2
    assert err.strip().count("\n") == 0 and "axes.kappa_deg" in err
    assert not store.exists()


def test_grid_chains_start_near_the_start_kappa_and_cover_every_point(tmp_path):
    spec = with_(["axes", "kappa_deg"], {"start": 0, "stop": 90, "count": 7})  # 0, 15, ..., 90
    spec["perturbations"] = {"K_ind": [1.2]}
    spec_path = write(tmp_path, spec)
    grid = build_grid(load_spec(spec_path), spec_path)
    assert grid.dims[-2:] == ("perturbation", "kappa_deg")
    assert grid.coords["perturbation"] == ["nominal", "K_ind=1.2"]
    covered = []
    for chain in grid.chains:
        assert grid.coords["kappa_deg"][chain.start[-1]] == 45.0  # nearest to 40
        covered += [chain.start, *chain.up, *chain.down]
        assert [i[-1] for i in chain.up] == [4, 5, 6] and [i[-1] for i in chain.down] == [2, 1, 0]
    assert sorted(covered) == sorted(grid.jobs)
    nominal, perturbed = grid.chains
    assert nominal.root is None and perturbed.root == nominal.start
    assert grid.jobs[perturbed.start].vehicle["K_ind"] == 1.2


def test_hash_depends_on_parameters_coordinates_and_options(tmp_path):
    a = build_grid(load_spec(p := write(tmp_path, BASE)), p)
    b = build_grid(load_spec(p), p)
    assert [j.point_hash for j in a.jobs.values()] == [j.point_hash for j in b.jobs.values()]
    assert len({j.point_hash for j in a.jobs.values()}) == len(a.jobs)  # kappa is in the hash
    c = build_grid(load_spec(p), p, {"K_ind": 1.2})
    assert not {j.point_hash for j in a.jobs.values()} & {j.point_hash for j in c.jobs.values()}
    d = build_grid(load_spec(q := write(tmp_path, with_(["solver", "max_iter"], 100), "d.yaml")), q)
    assert not {j.point_hash for j in a.jobs.values()} & {j.point_hash for j in d.jobs.values()}


def test_monte_carlo_samples_are_reproducible_and_within_bounds(tmp_path):
    spec = dict(BASE, monte_carlo={"samples": 200, "seed": 3, "parameters": {
        "K_ind": {"distribution": "triangular", "low": 1.05, "mode": 1.15, "high": 1.2},
        "c_d": {"distribution": "normal", "mean": 0.015, "std": 0.004, "low": 0.01, "high": 0.03},
        "eta_p": {"distribution": "uniform", "low": 0.9, "high": 1.0}}})
    p = write(tmp_path, spec)
    g1, g2 = build_grid(load_spec(p), p), build_grid(load_spec(p), p)
    assert g1.variants[0].label == "nominal"  # sample 0: the vehicle's own values, then the draws
    assert g1.variants[0].overrides == {n: g1.vehicle.values[n] for n in ("K_ind", "c_d", "eta_p")}
    draws = np.array([[v.overrides[n] for n in ("K_ind", "c_d", "eta_p")] for v in g1.variants[1:]])
    assert np.array_equal(draws, [[v.overrides[n] for n in ("K_ind", "c_d", "eta_p")] for v in g2.variants[1:]])
    assert draws[:, 0].min() >= 1.05 and draws[:, 0].max() <= 1.2
    assert draws[:, 1].min() >= 0.01 and draws[:, 1].max() <= 0.03
    assert abs(np.mean(draws[:, 1]) - 0.015) < 0.001 and abs(np.mean(draws[:, 2]) - 0.95) < 0.01
    assert g1.variant_dim == "sample" and g1.shape[-2] == 201
