"""A resume equals an uninterrupted run (issue 22, item 2): whatever the moment a driver is killed, the store a
resume of it leaves holds bitwise what an uninterrupted run's holds, every variable but the clock's.

The kills are real: `hv sweep` in a session of its own, its process group SIGKILLed by the test-only hook of
pipeline/kill_at.py at a named stage (driver and workers at once, nothing cleaned up). The solves are real IPOPT
solves on real dask clusters, the stores real Zarr. The sweep is tests/specs/resume.yaml: the quick spec with the
branch search, where the resume of a store holding a chain's first results stored another answer at kappa -20
before chains were reused only when complete (pipeline/sweep/graph.py, complete_chains).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import zarr
from helpers import ROOT, cheap_solver, hv_command, write_spec

from pipeline.kill_at import VARIABLE
from pipeline.store.schema import CODE
from pipeline.sweep.grid import build_grid
from pipeline.sweep.run import reusable_points, run_sweep
from pipeline.sweep.spec import load_spec

SPEC = ROOT / "tests" / "specs" / "resume.yaml"
# The clock's: wall times and when each point was stored. Everything else must match bit for bit.
TIMING = {"solve_s", "build_s", "finished_unix_s"}
# (stage, how many times it is reached before the kill): one chain of nine points, solved as its start, then
# its two upper points and its six lower ones (points_per_task 6), then swept back, then flagged complete.
KILLS = {
    "after the reference": "reference:1",
    "after the first point of the chain": "point:1",
    "mid-chain": "point:5",
    "during the sweep back (its results journalled, the chain not flagged)": "back:1",
    # A chain lies in one chunk, and its flags are one write of it: the kill comes right after.
    "once the chain's points are flagged complete": "mark:1",
    "during a flush (the arrays half written)": "flush:1",
}


def arrays(store: Path) -> dict[str, np.ndarray]:
    """Every array of the store and of its groups, by path, but the clock's."""
    root = zarr.open_group(store, mode="r")
    out = {path: a[...] for path, a in root.arrays()}
    for name, group in root.groups():
        out |= {f"{name}/{path}": a[...] for path, a in group.arrays()}
    return {p: a for p, a in out.items() if p.rsplit("/", 1)[-1] not in TIMING}


def assert_same_store(expected: Path, got: Path) -> None:
    a, b = arrays(expected), arrays(got)
    assert sorted(a) == sorted(b)
    differ = [name for name in a if not np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f")]
    assert not differ, {name: (a[name].squeeze(), b[name].squeeze()) for name in differ[:4]}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, shared_cluster) -> Path:
    store = tmp_path_factory.mktemp("uninterrupted") / "s.zarr"
    summary = run_sweep(SPEC, store, shared_cluster, progress=False)
    assert summary.counts["verified"] == 9, summary.counts
    return store


def killed_run(store: Path, at: str) -> None:
    """`hv sweep` until the hook kills it and its cluster at `at` (it must: else the stage was never reached)."""
    proc = subprocess.Popen([*hv_command(), "sweep", str(SPEC), "--store", str(store), "--workers", "2",
                             "--no-progress", "--dashboard-address", "127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=os.environ | {VARIABLE: at})
    try:
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, err[-2000:])
    assert store.exists()


# CI runs three stages (a chain's first point, mid-chain, the sweep back: where the review's kills struck); the
# other three are `slow` (pytest -m slow) to keep the CI run near its 10 minutes.
IN_CI = {"point:1", "point:5", "back:1"}


@pytest.mark.parametrize("at", [pytest.param(at, id=name, marks=() if at in IN_CI else pytest.mark.slow)
                                for name, at in KILLS.items()])
@pytest.mark.e2e
@pytest.mark.reliability
@pytest.mark.solver
@pytest.mark.cluster
def test_a_run_killed_at_any_stage_resumes_to_the_uninterrupted_store(uninterrupted, shared_cluster, tmp_path,
                                                                      at):
    store = tmp_path / "s.zarr"
    killed_run(store, at)
    summary = run_sweep(SPEC, store, shared_cluster, progress=False)
    assert summary.counts["verified"] == 9, summary.counts
    assert_same_store(uninterrupted, store)


@pytest.mark.e2e
@pytest.mark.reliability
@pytest.mark.solver
@pytest.mark.cluster
def test_a_store_holding_only_a_chains_first_result_resumes_to_the_uninterrupted_store(uninterrupted,
                                                                                         shared_cluster, tmp_path):
    """The issue's reproduction without a kill: the uninterrupted store with every result but the chain's first
    (its start) taken out, as a run killed right after it arrived leaves it. Before, the resume reused it and
    started its neighbours from it without the families it had handed on, and stored another answer."""
    store = tmp_path / "s.zarr"
    shutil.copytree(uninterrupted, store)
    (start,) = [c.start for c in build_grid(load_spec(SPEC), SPEC).chains]
    g = zarr.open_group(store, mode="r+")
    status, point_hash = g["status"][...], g["point_hash"][...]
    others = np.ones(status.shape, bool)
    others[start] = False
    status[others], point_hash[others] = 0, ""
    g["status"][...], g["point_hash"][...] = status, point_hash
    g["swept_back"][...] = np.zeros(status.shape, np.int8)  # its chain was not swept back yet
    summary = run_sweep(SPEC, store, shared_cluster, progress=False)
    assert summary.counts["verified"] == 9, summary.counts
    assert_same_store(uninterrupted, store)


@pytest.mark.parametrize("weight_rescue", [False, True])
def test_only_complete_chains_are_reused_and_the_rescue_couples_a_weight_group(tmp_path, weight_rescue):
    """The rule the resumes above rest on, on the store's flags alone (no solve): a chain is reused only with
    every point flagged `swept_back`; where the rescue in weight may change chains, only with its whole weight
    group (two weights here: one group of two chains)."""
    spec = write_spec(tmp_path / "s.yaml", {
        "name": "rule", "axes": {"case": ["oei"], "weight_lb": [14000, 15000], "omega_min": [0.78],
                                 "kappa_deg": [30, 40, 50]},
        "reference": {"h_c_ft": 40.0}, "solver": cheap_solver(),
        "continuation": {"weight_rescue": weight_rescue}})
    grid = build_grid(load_spec(spec), spec)
    shape = (1, 2, 1, 1, 1, 3)
    state = SimpleNamespace(point_hash=np.zeros(shape, np.uint64), status=np.full(shape, CODE["verified"], np.int8),
                            swept_back=np.ones(shape, np.int8))
    for idx, job in grid.jobs.items():
        state.point_hash[idx] = np.uint64(job.point_hash)
    assert reusable_points(grid, state) == set(grid.jobs)  # every chain complete
    state.swept_back[0, 1, 0, 0, 0, 2] = 0  # the 15,000 lb chain killed before its last flag was written
    heavy = {i for i in grid.jobs if i[1] == 1}
    assert reusable_points(grid, state) == (set() if weight_rescue else set(grid.jobs) - heavy)


@pytest.mark.e2e
@pytest.mark.reliability
@pytest.mark.solver
@pytest.mark.cluster
def test_a_perturbed_chain_resumed_from_a_complete_nominal_one_is_seeded_as_uninterrupted(shared_cluster,
                                                                                           tmp_path):
    """A store whose nominal chain is complete and whose perturbed chain had not run (a kill before its first
    point): the resume reuses the nominal chain and seeds the perturbed one from the nominal start's first
    solve, solved again, as the uninterrupted run did. Seeded from the stored answer, every perturbed point
    differed."""
    spec = ROOT / "tests" / "specs" / "resume_perturbed.yaml"
    whole, store = tmp_path / "whole.zarr", tmp_path / "s.zarr"
    assert run_sweep(spec, whole, shared_cluster, progress=False).counts["verified"] == 8
    shutil.copytree(whole, store)
    g = zarr.open_group(store, mode="r+")
    for name, none in (("status", 0), ("point_hash", ""), ("swept_back", 0)):
        values = g[name][...]
        values[..., 1, :] = none  # perturbation 1 (c_d 0.03): not run
        g[name][...] = values
    summary = run_sweep(spec, store, shared_cluster, progress=False)
    assert (summary.reused, summary.computed, summary.counts["verified"]) == (4, 4, 8)
    assert_same_store(whole, store)
