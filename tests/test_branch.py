"""The lowest branch by design, with real IPOPT solves at 11 nodes: the sweep back lowers a point left on a
worse local minimum, infeasible is said only after the whole ladder, a ray unsafe down to the ground is a
boundary on the ground, and the reference point sits inside the unsafe hover interval."""

import dataclasses

import numpy as np
import pytest
import yaml

from model.ocp.problem import Conditions, Structure
from model.ocp.reference import find_reference, start_is_safe
from model.ocp.solve import PointOptions, solve_point
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import solve_segment, sweep_back

pytestmark = [pytest.mark.solver,  # real IPOPT solves
              pytest.mark.xdist_group("branch")]  # one worker sweeps the module's chain once

N11 = Structure(nodes=11)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    path = tmp_path_factory.mktemp("branch") / "spec.yaml"
    path.write_text(yaml.safe_dump({
        "name": "branch", "axes": {"case": ["oei"], "weight_lb": [12800], "omega_min": [0.78],
                                   "kappa_deg": [80, 85, 88]},
        "reference": {"h_c_ft": 50.0}, "solver": {"max_nodes": 11, "coarse_first": False},
        "overrides": {"u_f_max_ft_s": 40.0, "I_R_slug_ft2": 700.0}}))  # the earlier reading: two branches here
    grid = build_grid(load_spec(path), path)
    return grid, grid.chains[0]


def _with(job, **options):
    return dataclasses.replace(job, options=dataclasses.replace(job.options, **options))


def test_the_sweep_back_lowers_a_point_left_on_a_worse_branch(chain):
    grid, ch = chain
    order = ch.in_kappa_order()
    jobs = [grid.jobs[i] for i in order]
    # Kappa 80 and 85 on the short-flight branch (tf guess 8 s); kappa 88 alone from a 4 s guess: a longer
    # flight ~25 ft higher, verified, and what a chain that never looks back would keep.
    good = [_with(j, tf_guesses_s=(8.0,), multistart=False, branch_search=False) for j in (jobs[0], jobs[1])]
    bad = _with(jobs[2], tf_guesses_s=(4.0,), multistart=False, branch_search=False)
    outs = solve_segment(tuple(good)) + solve_segment((bad,))
    assert all(o.result.status == "verified" for o in outs)
    before = outs[2].result
    improved = {o.index: o for o in sweep_back(tuple(jobs), outs, None, None)}  # every neighbour untried
    assert order[2] in improved, "the sweep back did not improve the point on the worse branch"
    after = improved[order[2]].result
    assert after.status == "verified" and after.improved
    assert after.rho < before.rho * 0.9 and after.h0_ft < before.h0_ft - 10.0
    assert after.start.split(":")[0] == "warm" and "@pass" in after.start


def test_infeasible_only_after_the_whole_ladder(vehicle):
    options = PointOptions(rescue_rho=(2.0, 16.0), tf_guesses_s=(4.0,), max_nodes=11, coarse_first=False)
    r = solve_point(vehicle.with_weight(30000), Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0), N11, options)
    assert r.status in ("infeasible", "iteration_limit")
    kinds = {a["strategy"].split(":")[0] for a in r.attempts}
    assert {"cold", "rescue"} <= kinds


def test_a_ray_unsafe_down_to_the_ground_is_a_boundary_on_the_ground(vehicle):
    # 14,000 lb OEI with a touchdown speed limit of 1 ft/s: no start on the shallow ray from 20 ft, down to one
    # 1 ft up at 41 kn, can stop in time, so the ray is unsafe all the way down.
    v = vehicle.with_overrides({"weight_lb": 14000, "u_f_max_ft_s": 1.0, "I_R_slug_ft2": 700.0})
    cond = Conditions(case="oei", kappa_deg=-10.0, h_c_ft=20.0)
    options = PointOptions(rescue_rho=(2.0,), tf_guesses_s=(4.0,), max_nodes=11, coarse_first=False)
    r = solve_point(v, cond, N11, options)
    assert r.status == "ground", r.attempts
    assert r.h0_ft == 0.0
    R, v_scale = v["R_ft"], 100 / (v["Omega0_rad_s"] * v["R_ft"])
    rho_g = 20.0 / R / np.sin(np.radians(10.0))
    assert r.rho == pytest.approx(rho_g)
    assert r.V0_kn == pytest.approx(rho_g * np.cos(np.radians(10.0)) / v_scale / 1.68781, rel=1e-3)
    assert any(a["strategy"].startswith("ground_check") and a["status"] == "infeasible" for a in r.attempts)


def test_the_reference_point_lies_inside_the_unsafe_hover_interval(vehicle):
    v = vehicle.with_weight(14000)
    ref = find_reference(v, "oei", N11)
    assert ref.status == "hover" and not ref.open_top
    assert 0 < ref.h_low_ft < ref.h_c_ft < ref.h_high_ft
    assert ref.h_c_ft == pytest.approx(0.5 * (ref.h_low_ft + ref.h_high_ft))
    # The evidence: hover in the middle is unsafe, just outside each end it is safe.
    assert not start_is_safe(v, "oei", ref.h_c_ft, 0.0, N11).safe
    assert start_is_safe(v, "oei", ref.h_high_ft + 3.0, 0.0, N11).safe
    assert start_is_safe(v, "oei", max(ref.h_low_ft - 3.0, 1.0), 0.0, N11).safe


def test_under_a_delay_rule_the_high_end_takes_the_upper_branchs_delay(vehicle):
    """The civil rule (1 s upper, none lower): h_c and the low end as without delay, the high end higher, and
    just above it a hover start with the delay is safe, just below it not."""
    from model.ocp.reference import Branch

    v = vehicle.with_weight(14000)
    plain = find_reference(v, "oei", N11)
    delayed = Structure(nodes=11, delay_nodes=4)
    ref = find_reference(v, "oei", N11, upper=Branch(delayed, 1.0))
    assert ref.status == "hover" and not ref.open_top
    assert ref.h_c_ft == pytest.approx(plain.h_c_ft) and ref.h_low_ft == pytest.approx(plain.h_low_ft)
    assert ref.h_high_ft > plain.h_high_ft + 5.0
    assert start_is_safe(v, "oei", ref.h_high_ft + 3.0, 0.0, delayed, delay_s=1.0).safe
    assert not start_is_safe(v, "oei", ref.h_high_ft - 3.0, 0.0, delayed, delay_s=1.0).safe


def test_the_aei_high_hover_is_continued_in_kappa_where_no_high_check_verifies(vehicle):
    """AEI, 13,000 lb: no hover check above 256 ft verifies on 11 nodes (long descents), so the high end comes
    from the ray problem continued in kappa from a height proven unsafe; it reaches 89 deg on one family."""
    from model.ocp.reference import ReferenceSearch, _continued_end

    v = vehicle.with_overrides({"weight_lb": 13000, "Omega_bar_min": 0.6})
    ray = PointOptions(branch_search=True, tf_guesses_s=(2.0, 4.0, 8.0, 16.0))
    base = start_is_safe(v, "aei", 256.0, 0.0, N11)
    assert base.status == "verified" and base.safe is False and base.margin > 0  # the base is unsafe, verified
    h_high, exact = _continued_end(v, "aei", N11, ray, ReferenceSearch(), 256.0, 0.0, 0.0, {})
    assert exact
    assert 500.0 < h_high < 900.0  # 663.6 ft when written
    # A chain that jumps to another family (flight time x1.5) stops before it: the answer is a lower bound.
    strict = ReferenceSearch(family_tf_ratio=1.01)
    h_low_bound, exact = _continued_end(v, "aei", N11, ray, strict, 256.0, 0.0, 0.0, {})
    assert not exact and 256.0 < h_low_bound < h_high
