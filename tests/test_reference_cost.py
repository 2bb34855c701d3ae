"""What the reference search no longer spends (issue 18's speed): a safe verdict from the first start that verifies
safe (cold, or a neighbour's, the safer neighbour first), and a deeply safe line of starts ended early. No rule
decides a verdict."""

from __future__ import annotations

from pathlib import Path

import pytest

from model.ocp.margin import MarginOptions, margin_structure, solve_margin
from model.ocp.problem import Structure
from model.ocp.reference import ReferenceSearch, find_reference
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
def test_until_safe_stops_at_the_first_offered_start_that_verifies_safe(v14):
    """Of two neighbours offered, a safe answer from the first ends the solve; an unsafe one sees the second."""
    structure = margin_structure(N11)
    low = solve_margin(v14, "oei", 0.0, 4.0, structure, MarginOptions(multistart=True, until_safe=True))
    high = solve_margin(v14, "oei", 0.0, 64.0, structure, MarginOptions(multistart=True, until_safe=True))
    assert low.safe and high.safe is False
    starts = (("near0", low.warm), ("near1", high.warm))
    first = solve_margin(v14, "oei", 0.0, 5.0, structure, MarginOptions(until_safe=True), starts)
    both = solve_margin(v14, "oei", 0.0, 5.0, structure, MarginOptions(), starts)
    assert first.safe and both.safe and both.margin <= first.margin
    assert [a["strategy"] for a in first.attempts] == ["warm:near0"]
    assert [a["strategy"] for a in both.attempts] == ["warm:near0", "warm:near1"]
    unsafe = solve_margin(v14, "oei", 0.0, 56.0, structure, MarginOptions(until_safe=True), starts[::-1])
    assert unsafe.safe is False and len(unsafe.attempts) >= 2


def test_a_scan_offers_the_safer_neighbour_first(monkeypatch):
    """A check between a safe and an unsafe margin is warm from the safe one first, whichever side it is on."""
    from model.ocp import reference
    from model.ocp.reference import Branch, Check, _Scan
    from model.ocp.result import WarmStart

    offered = []

    def record(vehicle, case, h, V, structure, delay_s, near, *args, **kwargs):
        offered.append([c.h_ft for c in near])
        return Check(h, V, True, "verified", 5.0, -0.1)

    monkeypatch.setattr(reference, "margin_check", record)
    warm = WarmStart(N11, [0.0], None, None)
    for safe_h, unsafe_h in ((10.0, 40.0), (40.0, 10.0)):  # the low end's bracket, then the high end's
        scan = _Scan(None, "oei", 0.0, Branch(N11, 0.0), {}, [], 300)
        scan.verdicts = {safe_h: Check(safe_h, 0.0, True, "verified", 5.0, -0.2, warm),
                         unsafe_h: Check(unsafe_h, 0.0, False, "verified", 5.0, 0.3, warm)}
        scan(20.0, cold=False)
        assert offered[-1] == [safe_h, unsafe_h]


@pytest.mark.solver
def test_a_deeply_safe_diagram_ends_its_lines_before_the_top_of_the_scan():
    """The flight vehicle at 13,000 lb, sea level, ISA (certification_oei): safe everywhere, most margins on e's
    floor. Each line ends two floor margins above its largest (from 64 ft up) instead of climbing to 1,024 ft
    on 21- and 41-node meshes."""
    spec = ROOT / "configs" / "sweeps" / "certification_oei.yaml"
    grid = build_grid(load_spec(spec), spec)
    job = next(c.reference for c in grid.chains if c.reference is not None
               and c.reference.vehicle["weight_lb"] == 13000 and c.reference.index[-2:] == (0, 0))
    r = find_reference(job.vehicle, job.case, job.structure, job.options, job.search, job.delay_s, job.upper,
                       **job.conditions)
    assert r.status == "no_region"
    assert all(c.status == "verified" and c.safe for c in r.checks)
    top = ReferenceSearch().heights_ft[-1]
    assert max(c.h_ft for c in r.checks) < top / 2  # no line climbed to the long descents at 512 and 1,024 ft


@pytest.mark.solver
def test_a_margin_attempt_lost_from_its_first_step_ends_there(monkeypatch):
    """certification_aei, 11,000 lb, 4,000 ft, ISA: the hover at 1,024 ft. Its first cold start converges on 11
    nodes (on e's floor) but fails the interval check; the refinement to 21 nodes meets NaN at every trial point of
    its first step, and its restoration phase needs a regularization of 1e17-1e18 at every iteration. It sat there
    until its 150-iteration cap (4 s); MARGIN_MAX_RESTO_ITER ended it after 20 such iterations (0.6 s), and
    MARGIN_MAX_HESSIAN_PERTURBATION ends it at its first. The next cold start gives the verified safe verdict."""
    from model.ocp import margin

    spec = ROOT / "configs" / "sweeps" / "certification_aei.yaml"
    grid = build_grid(load_spec(spec), spec)
    job = next(c.reference for c in grid.chains if c.reference is not None
               and c.reference.vehicle["weight_lb"] == 11000 and c.reference.index[-2:] == (2, 0))

    def lost_refinement() -> dict:
        r = solve_margin(job.vehicle, job.case, 0.0, 1024.0, margin_structure(job.structure),
                         MarginOptions(multistart=True, until_safe=True), (), job.delay_s, **job.conditions)
        assert r.status == "verified" and r.safe
        lost = [a for a in r.attempts if a["strategy"] == "cold:tf=2+refine"]
        assert lost
        return lost[0]

    first = lost_refinement()
    assert first["status"] == "infeasible" and first["iterations"] <= 2
    monkeypatch.setattr(margin, "MARGIN_MAX_HESSIAN_PERTURBATION", None)  # IPOPT's own: the restoration cap ends it
    capped = lost_refinement()
    assert capped["status"] == "iteration_limit"
    assert margin.MARGIN_MAX_RESTO_ITER < capped["iterations"] <= margin.MARGIN_MAX_RESTO_ITER + 5
    assert capped["iterations"] < MarginOptions().refine_max_iter
