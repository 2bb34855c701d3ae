"""What the reference search no longer spends (issue 18's speed): a safe verdict from the first cold start that
verifies safe, a deeply safe line of starts ended early, and no primal-dual warm start from a neighbour on e's
floor of the same mesh (it stops at its cap there). Each rule saves solves without deciding a verdict."""

from __future__ import annotations

from pathlib import Path

import pytest

from model.ocp import reference
from model.ocp.margin import MarginOptions, margin_structure, solve_margin
from model.ocp.problem import Structure
from model.ocp.reference import Branch, Check, ReferenceSearch, _Scan, find_reference
from model.ocp.result import WarmStart
from model.params import load_vehicle
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
N11 = Structure(nodes=11)


@pytest.fixture(scope="module")
def v14():
    return load_vehicle().with_weight(14000)


@pytest.mark.solver
def test_until_safe_stops_at_the_first_cold_start_that_verifies_safe(v14):
    every = solve_margin(v14, "oei", 0.0, 4.0, margin_structure(N11), MarginOptions(multistart=True))
    first = solve_margin(v14, "oei", 0.0, 4.0, margin_structure(N11), MarginOptions(multistart=True,
                                                                                       until_safe=True))
    assert every.safe and first.safe and first.every_cold
    assert len(first.attempts) == 1 < len(every.attempts)
    # An unsafe start still sees every cold start.
    unsafe = solve_margin(v14, "oei", 0.0, 64.0, margin_structure(N11), MarginOptions(multistart=True,
                                                                                        until_safe=True))
    assert unsafe.safe is False and len(unsafe.attempts) >= len(MarginOptions().tf_guesses_s)


@pytest.mark.solver
def test_a_deeply_safe_diagram_ends_its_lines_before_the_top_of_the_scan():
    """The flight vehicle at 13,000 lb, sea level, ISA (certification_oei): every margin on e's floor. Each
    line ends at floor_stop_ft (64 ft) instead of climbing to 1,024 ft on 21- and 41-node meshes."""
    spec = ROOT / "configs" / "sweeps" / "certification_oei.yaml"
    grid = build_grid(load_spec(spec), spec)
    job = next(c.reference for c in grid.chains if c.reference is not None
               and c.reference.vehicle["weight_lb"] == 13000 and c.reference.index[-2:] == (0, 0))
    r = find_reference(job.vehicle, job.case, job.structure, job.options, job.search, job.delay_s, job.upper,
                       **job.conditions)
    assert r.status == "no_region"
    assert all(c.status == "verified" and c.safe for c in r.checks)
    assert max(c.h_ft for c in r.checks) == ReferenceSearch().floor_stop_ft


def test_a_floor_neighbour_on_the_same_mesh_is_no_warm_start(monkeypatch, v14):
    seen = []

    def fake_check(vehicle, case, h_ft, V_kn, structure, delay_s=0.0, near=(), *args, **kwargs):
        seen.append(tuple(c.h_ft for c in near))
        return Check(h_ft, V_kn, True, "verified", 1.0, -0.5, None)

    monkeypatch.setattr(reference, "margin_check", fake_check)
    mesh = margin_structure(N11)
    finer = Structure(nodes=21, grading=mesh.grading)
    scan = _Scan(v14, "oei", 0.0, Branch(N11, 0.0), {}, [], 300)
    warm = WarmStart(mesh, [0.0], None, None)
    scan.verdicts = {100.0: Check(100.0, 0.0, False, "verified", 5.0, 0.8, warm),
                     200.0: Check(200.0, 0.0, True, "verified", 9.0, -1.0, warm)}
    scan(150.0)
    assert seen[-1] == (100.0,)  # the floor neighbour above, on the same mesh, is left out
    scan.verdicts[200.0] = Check(200.0, 0.0, True, "verified", 9.0, -1.0, WarmStart(finer, [0.0], None, None))
    scan(160.0)
    assert seen[-1] == (100.0, 200.0)  # on another mesh it seeds the primal: it stays
