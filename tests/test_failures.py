"""Why a point failed is kept (IPOPT's status, the last iterate's violation, a message), and --fail-on uses it."""

import json

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import cheap_solver

from pipeline.cli.main import build_parser, main
from pipeline.store.schema import IPOPT_FLAGS
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import solve_task

pytestmark = [pytest.mark.reliability, pytest.mark.solver]

# One ray that cannot be solved: 30,000 lb on one engine, with an iteration cap that keeps each attempt short.
FAILING = {
    "name": "failing",
    "axes": {"case": ["oei"], "weight_lb": [30000], "omega_min": [0.78], "kappa_deg": [40]},
    "reference": {"h_c_ft": 40.0},
    "solver": cheap_solver(tf_guesses_s=[8.0], max_iter=15),
    "trim": {"speeds_kn": [0]},
}


@pytest.fixture(scope="module")
def failing_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("failing") / "failing.yaml"
    path.write_text(yaml.safe_dump(FAILING))
    return path


def test_a_failed_point_keeps_ipopt_status_and_the_last_violation(failing_spec):
    grid = build_grid(load_spec(failing_spec), failing_spec)
    out = solve_task(grid.jobs[(0, 0, 0, 0, 0, 0)])
    r = out.result
    assert r.status in ("infeasible", "iteration_limit", "solver_error", "unverified")
    assert r.ipopt_status and r.ipopt_status in out.message and f"{len(r.attempts)} attempts" in out.message
    assert np.isfinite(r.max_violation) and r.max_violation > 0  # NaN before: lost for every failed point
    assert all("ipopt_status" in a and "max_violation" in a for a in r.attempts)
    assert r.max_violation == r.attempts[-1]["max_violation"]  # the attempt whose status the point reports


def test_fail_on_gives_its_own_exit_code_and_the_store_says_why(failing_spec, tmp_path, capfd, scheduler_address):
    store = tmp_path / "failing.zarr"
    # on the session's cluster (--scheduler), not an embedded one started for each of the four runs
    run = ["sweep", str(failing_spec), "--store", str(store), "--scheduler", scheduler_address, "--no-progress"]
    assert main([*run, "--fail-on", "nonsense"]) == 2 and not store.exists()  # checked before anything runs
    assert "--fail-on nonsense: 'nonsense' is no status" in capfd.readouterr().err
    assert main([*run, "--fail-on", "failed"]) == 5
    err = capfd.readouterr().err
    assert "hv: --fail-on: failed 1 point(s)" in err
    ds = xr.open_zarr(store)
    status = str(ds.status.attrs["flag_meanings"]).split()[int(ds.status.values.ravel()[0])]
    assert np.isfinite(ds.max_violation.values.ravel()[0]) and IPOPT_FLAGS[int(ds.ipopt_status.values.ravel()[0])]
    (failure,) = json.loads(ds.attrs["runs"])[-1]["failures"]
    assert failure["status"] == status and failure["message"]  # was empty for every failure
    assert main([*run, "--fail-on", "crashed,spike"]) == 0  # a rerun (nothing solved) with other names
    assert main([*run, "--fail-on", f"verified,{status}"]) == 5
    assert f"--fail-on: {status} 1 point(s)" in capfd.readouterr().err
    help_text = build_parser()._subparsers._group_actions[0].choices["sweep"].format_help()
    assert "--fail-on" in help_text and "exit code 5" in help_text
