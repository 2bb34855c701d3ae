"""The sweep on a real LocalCluster (2 worker processes, the session's shared one): store layout, serial
equivalence, resume, staleness."""

import dataclasses
import json

import numpy as np
import pytest
import xarray as xr
import yaml
import zarr
from helpers import cheap_solver, run_main

from pipeline.errors import SpecError
from pipeline.store.schema import CODE, FLAGS
from pipeline.sweep.grid import build_grid
from pipeline.sweep.run import plan_sweep, run_sweep
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import solve_task, sweep_back

pytestmark = [pytest.mark.solver, pytest.mark.cluster,
              pytest.mark.xdist_group("sweep_cluster")]  # one worker sweeps the module's store once

# One chain that solves (the paper's sensitivity case, 14,000 lb) and one that cannot (30,000 lb: IPOPT never
# meets the constraints, max_violation stays above 1). The failing chain is capped so that it fails for that
# reason in seconds, not minutes: max_iter 60 for each of its attempts (the 14,000 lb points converge in at
# most 45), and no weight rescue (its attempts from the 14,000 lb solutions took as long again and cannot help
# a weight that cannot be flown; the 14,000 lb chain never needs it).
SPEC = {
    "name": "test",
    "axes": {"case": ["oei"], "weight_lb": [14000, 30000], "omega_min": [0.78], "kappa_deg": [30, 40, 50],
             "nodes": [11]},
    "reference": {"V_c_kn": 0, "h_c_ft": 40},
    "solver": cheap_solver(tf_guesses_s=[8.0], max_iter=60),
    "continuation": {"weight_rescue": False},
    "trim": {"speeds_kn": [0, 20]},
}
DIMS = ("case", "weight_lb", "omega_min", "delay_s", "nodes", "kappa_deg")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, shared_cluster):
    tmp = tmp_path_factory.mktemp("sweep")
    spec_path = tmp / "spec.yaml"
    spec_path.write_text(yaml.safe_dump(SPEC))
    store = tmp / "store.zarr"
    client = shared_cluster
    with client.as_current():  # as connect's client is during a sweep
        assert len(client.nthreads()) == 2
        first = run_sweep(spec_path, store, client, progress=False)
        before = xr.open_zarr(store).load()
        second = run_sweep(spec_path, store, client, progress=False)
        after_rerun = xr.open_zarr(store).load()
        # Make two points stale (as a changed parameter or code would) and run again.
        g = zarr.open_group(store, mode="r+")
        stale = [(0, 0, 0, 0, 0, 0), (0, 1, 0, 0, 0, 2)]
        for idx in stale:
            g["point_hash"][idx] = f"{12345:016x}"  # hashes are stored as 16 hex digits
        third = run_sweep(spec_path, store, client, progress=False)
        after_stale = xr.open_zarr(store).load()
    return {"spec_path": spec_path, "store": store, "first": first, "second": second, "third": third,
            "before": before, "after_rerun": after_rerun, "after_stale": after_stale, "stale": stale}


@pytest.mark.reliability
def test_first_run_solves_every_point_and_records_failures(sweep):
    s = sweep["first"]
    assert s.created_store and s.points == 6 and s.computed == 6 and s.reused == 0 and s.trims == 2
    ds = sweep["before"]
    status = ds.status.sel(weight_lb=14000).values.ravel()
    assert list(status) == [CODE["verified"]] * 3
    failed = ds.status.sel(weight_lb=30000).values.ravel()
    assert all(FLAGS[c] in ("infeasible", "iteration_limit", "solver_error", "unverified") for c in failed)
    assert np.all(np.isnan(ds.h0_ft.sel(weight_lb=30000).values))
    assert s.counts["verified"] == 3 and sum(s.counts.values()) == 6 and len(s.failures) == 3
    assert 0 < s.parallel_efficiency <= 1.0


def test_store_is_plain_xarray_with_names_units_flags_and_provenance(sweep):
    ds = xr.open_zarr(sweep["store"]).load()
    for name in ("h0_ft", "V0_kn", "rho", "status", "tf_s", "iterations", "solve_s", "max_interval_error"):
        assert ds[name].dims == DIMS, name
    assert list(ds.case.values) == ["oei"] and list(ds.kappa_deg.values) == [30.0, 40.0, 50.0]
    assert ds.h_ft.dims == DIMS + ("node",) and ds.power_available_hp.attrs["units"] == "hp"
    assert ds.h0_ft.attrs["units"] == "ft" and ds.V0_kn.attrs["units"] == "kn" and "long_name" in ds.V0_kn.attrs
    assert ds.status.dtype == np.int8 and ds.status.attrs["flag_meanings"].split() == list(FLAGS)
    assert list(ds.status.attrs["flag_values"]) == list(range(len(FLAGS)))
    assert json.loads(ds.attrs["spec"])["name"] == "test"
    assert json.loads(ds.attrs["vehicle"])["K_ind"] == pytest.approx(1.15)
    assert json.loads(ds.attrs["versions"])["casadi"] and len(ds.attrs["sweep_hash"]) == 64
    assert len(json.loads(ds.attrs["runs"])) == 3
    hover = ds.trim_power_required_hp.sel(weight_lb=14000, trim_speed_kn=0).item()
    assert 1500 < hover < 3000  # OEI (1,250 hp) cannot hover at 14,000 lb
    # The stored trajectory starts on the boundary point and lands.
    traj = ds.sel(weight_lb=14000, kappa_deg=40).squeeze()
    n = int(np.sum(np.isfinite(traj.h_ft.values)))
    assert traj.h_ft.values[0] == pytest.approx(traj.h0_ft.item()) and abs(traj.h_ft.values[n - 1]) < 1e-6


def test_store_matches_serial_solves_point_for_point(sweep):
    grid = build_grid(load_spec(sweep["spec_path"]), sweep["spec_path"])
    ds = sweep["before"]
    chain = next(c for c in grid.chains if c.start[1] == 0)  # 14,000 lb
    outputs = {chain.start: solve_task(grid.jobs[chain.start])}
    for branch in (chain.up, chain.down):
        prev = chain.start
        for idx in branch:
            outputs[idx] = solve_task(grid.jobs[idx], outputs[prev])
            prev = idx
    # Then the chain swept back to its fixed point, as the sweep does once all its points have arrived.
    order = chain.in_kappa_order()
    for out in sweep_back(tuple(grid.jobs[i] for i in order), list(outputs.values()), None, chain.start):
        outputs[out.index] = out
    for idx, out in outputs.items():
        assert CODE[out.result.status] == ds.status.values[idx]
        for name in ("h0_ft", "V0_kn", "rho", "tf_s"):
            assert getattr(out.result, name) == pytest.approx(float(ds[name].values[idx]), rel=1e-6, abs=1e-9), name
        assert out.result.iterations == ds.iterations.values[idx]


@pytest.mark.reliability
def test_rerun_computes_nothing_and_failed_points_keep_their_status(sweep):
    s = sweep["second"]
    assert s.computed == 0 and s.reused == 6 and s.trims == 0
    a, b = sweep["before"], sweep["after_rerun"]
    assert np.array_equal(a.status.values, b.status.values)
    assert np.array_equal(a.finished_unix_s.values, b.finished_unix_s.values)
    assert np.allclose(a.h0_ft.values, b.h0_ft.values, equal_nan=True)


@pytest.mark.reliability
def test_stale_points_and_only_those_are_recomputed(sweep):
    s = sweep["third"]
    assert s.computed == 2 and s.reused == 4
    a, c = sweep["after_rerun"], sweep["after_stale"]
    changed = np.argwhere(a.finished_unix_s.values != c.finished_unix_s.values)
    assert sorted(map(tuple, changed)) == sorted(sweep["stale"])
    assert np.array_equal(a.status.values, c.status.values)  # same outcomes, failures included
    assert np.all(c.point_hash.values != f"{12345:016x}")


@pytest.mark.reliability
def test_a_different_grid_is_refused_without_touching_the_store(sweep, tmp_path):
    other = dict(SPEC, axes=dict(SPEC["axes"], kappa_deg=[30, 45]))
    path = tmp_path / "other.yaml"
    path.write_text(yaml.safe_dump(other))
    mtime = (sweep["store"] / "zarr.json").stat().st_mtime_ns
    with pytest.raises(SpecError, match="kappa_deg differs"):
        plan_sweep(path, sweep["store"])
    assert (sweep["store"] / "zarr.json").stat().st_mtime_ns == mtime


@pytest.mark.reliability
def test_cli_resumes_the_store_on_a_running_scheduler(sweep, capsys, scheduler_address):
    """`hv sweep --scheduler` (its real main, in this process) on the session's cluster. On an embedded
    cluster of its own: the e2e stage (tests/test_sweep_faults.py, tests/test_regeneration.py, hv run)."""
    code, out, err = run_main(["sweep", sweep["spec_path"], "--store", sweep["store"], "--scheduler",
                               scheduler_address, "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["computed"] == 0 and summary["reused"] == 6
    assert "dashboard: http" in err


@pytest.mark.reliability
def test_a_crashing_task_is_a_status_not_a_lost_chain(sweep):
    grid = build_grid(load_spec(sweep["spec_path"]), sweep["spec_path"])
    job = grid.jobs[(0, 0, 0, 0, 0, 1)]
    out = solve_task(dataclasses.replace(job, conditions=None))
    assert out.result.status == "crashed" and "AttributeError" in out.message


@pytest.mark.reliability
def test_dry_run_says_what_would_be_solved_without_touching_anything(sweep, capsys):
    mtime = (sweep["store"] / "zarr.json").stat().st_mtime_ns
    args = ["sweep", sweep["spec_path"], "--store", sweep["store"], "--dry-run", "--json"]
    code, out, err = run_main(args, capsys)
    assert code == 0, err
    plan = json.loads(out)
    assert plan["points"] == 6 and plan["to_solve"] == 0 and plan["to_reuse"] == 6 and plan["chains"] == 2
    code, out, err = run_main(args + ["--force"], capsys)
    assert code == 0, err
    assert json.loads(out)["to_solve"] == 6
    assert (sweep["store"] / "zarr.json").stat().st_mtime_ns == mtime
