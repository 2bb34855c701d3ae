"""Why a point failed is kept: IPOPT's status, the last iterate's constraint violation, a message."""

import numpy as np
import pytest
import yaml

from pipeline.grid import build_grid
from pipeline.spec import load_spec
from pipeline.tasks import solve_task

# One ray that cannot be solved: 30,000 lb on one engine, with an iteration cap that keeps each attempt short.
FAILING = {
    "name": "failing",
    "axes": {"case": ["oei"], "weight_lb": [30000], "omega_min": [0.78], "kappa_deg": [40]},
    "reference": {"h_c_ft": 40.0},
    "solver": {"max_nodes": 11, "coarse_first": False, "multistart": False, "tf_guesses_s": [8.0], "max_iter": 15},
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

