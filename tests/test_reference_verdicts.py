"""A reference search that crashed or has no verified margin at its high end gives its diagram no verdict: the
points fail (solver_error, saying why), never 'no_region' (certification_aei's 1 s upper delay: every margin there
infeasible, which crashed the search and read as a safe diagram)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from model.ocp.reference import ReferencePoint, find_reference
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import ReferenceOutput, solve_task

ROOT = Path(__file__).resolve().parents[1]
CERT_AEI = ROOT / "configs" / "sweeps" / "certification_aei.yaml"


def test_a_crashed_reference_search_is_a_failure_not_a_safe_diagram():
    grid = build_grid(load_spec(CERT_AEI), CERT_AEI)
    chain = grid.chains[0]
    job = grid.jobs[chain.start]
    crashed = ReferenceOutput(chain.reference.index, ReferencePoint("crashed"), 0, "ValueError: boom (at x.py:1)")
    out = solve_task(job, reference=crashed)
    assert out.result.status == "solver_error" and "crashed" in out.message and "boom" in out.message
    unresolved = ReferenceOutput(chain.reference.index, ReferencePoint("unresolved"), 0)
    assert solve_task(job, reference=unresolved).result.status == "solver_error"


@pytest.mark.solver
def test_no_verified_margin_at_the_upper_delay_leaves_the_diagram_unresolved():
    """AEI 11,000 lb at sea level under the civil delay rule: at the 1 s upper delay no hover margin verifies
    (the rotor falls below the model's floor while the controls are held), so the high end rests on nothing."""
    grid = build_grid(load_spec(CERT_AEI), CERT_AEI)
    job = grid.chains[0].reference
    assert job.upper is not None and job.upper.delay_s == 1.0
    r = find_reference(job.vehicle, job.case, job.structure, job.options, job.search, job.delay_s, job.upper,
                       **job.conditions)
    assert r.status == "unresolved" and any(c.safe is False for c in r.checks)
    assert dataclasses.replace(r).h_c_ft != r.h_c_ft  # NaN: no reference point is claimed
