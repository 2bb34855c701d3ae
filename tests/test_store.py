"""The store's layout for perturbation and Monte Carlo grids, point writes and read-back (no solves)."""

import json
import os
import socket

import numpy as np
import pytest
import xarray as xr
import yaml
import zarr

from model.ocp.problem import Structure
from model.ocp.result import PointResult, WarmStart
from model.ocp.transcription import nlp_dimensions
from pipeline.grid import build_grid
from pipeline.spec import SpecError, load_spec
from pipeline.store import CODE, REFERENCE_CODE, StoreLock, StoreWriter, prepare, read_state, read_warm, store_attrs
from pipeline.tasks import PointOutput

AXES = {"case": ["oei", "aei"], "weight_lb": [13000, 14000], "omega_min": [0.78], "kappa_deg": [0, 45, 90]}


def grid_for(tmp_path, **extra):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "layout", "axes": AXES, **extra}))
    return build_grid(load_spec(path), path)


def test_perturbation_store_layout_and_point_round_trip(tmp_path):
    grid = grid_for(tmp_path, perturbations={"K_ind": [1.2, 1.05], "c_d": [0.03]},
                    reference={"h_c_ft": {"oei": 40, "aei": {13000: 90, 14000: 100}}})
    store = tmp_path / "p.zarr"
    assert prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    assert not prepare(store, grid, {})  # second time: checked, not recreated
    ds = xr.open_zarr(store).load()
    assert ds.status.dims == ("case", "weight_lb", "omega_min", "delay_s", "nodes", "perturbation", "kappa_deg")
    assert list(ds.perturbation.values) == ["nominal", "K_ind=1.2", "K_ind=1.05", "c_d=0.03"]
    assert list(ds.perturbation_parameter.values) == ["none", "K_ind", "K_ind", "c_d"]
    # One reference point per diagram (every point dimension but kappa), here fixed by the spec.
    assert ds.h_c_ft.dims == ds.status.dims[:-1]
    assert np.all(ds.h_c_ft.sel(case="aei", weight_lb=14000).values == 100.0)
    assert np.all(ds.h_c_ft.sel(case="oei", weight_lb=13000).values == 40.0)
    assert np.all(ds.reference_status.values == REFERENCE_CODE["fixed"])
    assert int(ds.status.max()) == CODE["not_run"] == 0 and np.all(np.isnan(ds.h0_ft.values))
    assert ds.trim_status.dims == ("weight_lb", "perturbation", "trim_speed_kn")

    structure = Structure(nodes=11)
    _, n_w, n_g = nlp_dimensions(structure)
    warm = WarmStart(structure, np.arange(n_w, dtype=float), np.ones(n_w), np.full(n_g, 2.0))
    result = PointResult(status="unverified", h0_ft=71.5, V0_kn=13.9, rho=0.5, iterations=17,
                         ipopt_status="Solve_Succeeded",
                         mesh={"nodes": 11, "delay_nodes": 0, "grading": 1.6}, warm=warm)
    idx = (1, 0, 0, 0, 0, 2, 1)
    writer = StoreWriter(store)
    writer.write_point(PointOutput(idx, 42, result, warm, "host:1"))
    writer.close()
    ds = xr.open_zarr(store).load()
    point = ds.isel(case=1, weight_lb=0, omega_min=0, delay_s=0, nodes=0, perturbation=2, kappa_deg=1)
    assert point.status.item() == CODE["unverified"] and point.h0_ft.item() == 71.5 and point.iterations.item() == 17
    assert point.point_hash.item() == 42 and point.mesh_grading.item() == 1.6
    assert int(np.sum(ds.status.values != 0)) == 1
    state = read_state(store)
    assert state.status[idx] == CODE["unverified"] and state.point_hash[idx] == 42
    back = read_warm(store, idx, constant_nacelle=False)
    assert back.structure == Structure(nodes=11, grading=1.6)
    assert np.array_equal(back.w, warm.w) and np.array_equal(back.lam_g, warm.lam_g)
    assert read_warm(store, (0,) * 7, constant_nacelle=False) is None


def test_monte_carlo_store_records_the_samples(tmp_path):
    grid = grid_for(tmp_path, monte_carlo={"samples": 5, "seed": 1, "parameters": {
        "eta_p": {"distribution": "uniform", "low": 0.9, "high": 1.0}}})
    store = tmp_path / "mc.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    ds = xr.open_zarr(store)
    assert ds.sizes["sample"] == 5 and list(ds["sample"].values) == list(range(5))
    assert np.allclose(ds.sample_eta_p.values, [v.overrides["eta_p"] for v in grid.variants])
    assert json.loads(ds.attrs["spec"])["monte_carlo"]["seed"] == 1
    assert ds.attrs["code_fingerprint"] == "f" * 64


def test_writing_into_an_existing_store_never_recreates_it(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "s.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    writer = StoreWriter(store)
    writer.write_point(PointOutput((0, 0, 0, 0, 0, 0), 7, PointResult(status="infeasible"), None, "w"))
    writer.close()
    prepare(store, grid, store_attrs(grid, "g" * 64, "h" * 64))
    assert read_state(store).status[0, 0, 0, 0, 0, 0] == CODE["infeasible"]
    assert xr.open_zarr(store).attrs["code_fingerprint"] == "f" * 64  # attributes change only when a run finishes


def test_results_journalled_before_a_crash_are_replayed_by_the_next_writer(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "j.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    writer = StoreWriter(store, flush_interval_s=1e9)
    writer.write_point(PointOutput((1, 1, 0, 0, 0, 2), 9, PointResult(status="verified", h0_ft=80.0), None, "w"))
    writer.write_point(PointOutput((0, 1, 0, 0, 0, 0), 8, PointResult(status="iteration_limit"), None, "w"))
    writer._journal.write(b"\x10\x00\x00")  # a record cut short as the process died
    writer._journal.flush()
    assert read_state(store).status.max() == 0  # nothing moved into the arrays yet: the 'crash' comes now
    again = StoreWriter(store)
    assert again.replayed == 2
    state = read_state(store)
    assert state.status[1, 1, 0, 0, 0, 2] == CODE["verified"] and state.point_hash[0, 1, 0, 0, 0, 0] == 8
    assert state.status[0, 1, 0, 0, 0, 0] == CODE["iteration_limit"] and int((state.status != 0).sum()) == 2
    again.close()
    assert not (store / StoreWriter.JOURNAL).exists()
    assert xr.open_zarr(store).h0_ft.values[1, 1, 0, 0, 0, 2] == 80.0


def test_one_sweep_at_a_time_per_store_and_stale_locks_are_taken_over(tmp_path):
    store = tmp_path / "s.zarr"
    with StoreLock(store) as lock:
        assert lock.path.read_text() == f"{socket.gethostname()} {os.getpid()}"
        with pytest.raises(SpecError, match="in use by another sweep"):
            StoreLock(store).__enter__()
    assert not lock.path.exists()
    lock.path.write_text(f"{socket.gethostname()} 999999999")  # a process that no longer exists
    with StoreLock(store):
        pass
    assert not lock.path.exists()


def test_a_store_from_another_layout_is_refused_untouched(tmp_path):
    grid = grid_for(tmp_path)
    store = tmp_path / "old.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    zarr.open_group(store, mode="r+").__delitem__("trim_hash")
    before = sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*"))
    with pytest.raises(SpecError, match="another version.*trim_hash"):
        prepare(store, grid, {})
    assert sorted((p.relative_to(store), p.stat().st_mtime_ns) for p in store.rglob("*")) == before
    not_a_store = tmp_path / "plain"
    not_a_store.mkdir()
    with pytest.raises(SpecError, match="not a sweep store"):
        prepare(not_a_store, grid, {})
