"""The landing margin (model/ocp/margin.py): its sign, its continuity through the boundary, the reference search
and the safe-VTOL weight built on it, and `hv margin`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from model.ocp.margin import MarginScales, margin_structure, solve_margin
from model.ocp.problem import Structure
from model.ocp.reference import find_reference, margin_check
from model.params import load_vehicle
from tests.helpers import run_main

pytestmark = pytest.mark.solver  # real IPOPT solves

N11 = Structure(nodes=11)


@pytest.fixture(scope="module")
def v14():
    return load_vehicle().with_weight(14000)


def test_a_known_safe_and_a_known_unsafe_start_have_margins_of_the_right_sign(v14):
    """OEI, 14,000 lb: a hover at 50 ft is inside the unsafe hover interval (9.4-151 ft), 30 kn at 20 ft is a
    run-on landing well outside the diagram; both answers are verified landings with the relaxed limits."""
    unsafe = margin_check(v14, "oei", 50.0, 0.0, N11)
    safe = margin_check(v14, "oei", 20.0, 30.0, N11)
    assert unsafe.status == "verified" and unsafe.safe is False and unsafe.margin > 0.5
    assert safe.status == "verified" and safe.safe is True and safe.margin < -0.5
    # The margin problem answers where the ray problem's fixed start is infeasible: the landing exists.
    assert unsafe.warm is not None and np.isfinite(unsafe.tf_s)


def test_the_margin_is_continuous_through_the_boundary(v14):
    """A line of hover starts across the low end of the unsafe interval (about 9.4 ft), each warm from the one
    below: the margin changes sign once, between neighbours it moves by little, and it interpolates to the root."""
    heights = np.linspace(6.0, 14.0, 17)
    margins, prev = [], ()
    for h in heights:
        c = margin_check(v14, "oei", float(h), 0.0, N11, near=prev, cold=False)
        assert c.status == "verified"
        margins.append(c.margin)
        prev = (c,)
    m = np.array(margins)
    assert np.count_nonzero(np.diff(np.sign(m))) == 1
    assert np.max(np.abs(np.diff(m))) < 0.1  # 0.5 ft steps; m spans about 0.35 over the line
    k = int(np.argmax(m > 0))
    root = heights[k - 1] - m[k - 1] * (heights[k] - heights[k - 1]) / (m[k] - m[k - 1])
    assert root == pytest.approx(9.4, abs=0.5)


# The unsafe hover intervals of Fig. 4 (OEI, 11 nodes) found by the fixed-start hover checks before the margin
# (docs/measurements.md, "Right boundaries"): the margin's roots must find the same within 1 ft.
FIG4_INTERVALS_FT = {12000: (24.3, 35.7), 13000: (13.3, 97.2), 14000: (9.4, 151.3), 15000: (7.4, 204.5)}


@pytest.mark.parametrize("weight", sorted(FIG4_INTERVALS_FT))
def test_the_reference_search_finds_the_same_hover_interval_as_the_fixed_start_checks(weight):
    ref = find_reference(load_vehicle().with_weight(weight), "oei", N11)
    low, high = FIG4_INTERVALS_FT[weight]
    assert ref.status == "hover" and not ref.open_top
    assert ref.h_low_ft == pytest.approx(low, abs=1.0)
    assert ref.h_high_ft == pytest.approx(high, abs=1.0)
    # Every verdict rests on a verified margin.
    assert all(c.status == "verified" for c in ref.checks if c.safe is not None)
    assert sum(c.iterations for c in ref.checks) < 3000


def test_the_margin_does_not_depend_on_the_scales_in_sign(v14):
    """The scales weigh one limit's exceedance against another's; the sign (safe or not) is the problem's."""
    s = margin_structure(N11)
    for h, V in ((50.0, 0.0), (20.0, 30.0)):
        a = solve_margin(v14, "oei", V, h, s)
        b = solve_margin(v14, "oei", V, h, s, scales=MarginScales(sink_ft_s=5.0, speed_ft_s=40.0, pitch_deg=2.0,
                                                                  nacelle_deg=20.0, rotor_speed=0.1))
        assert a.status == b.status == "verified" and a.safe == b.safe


def test_bad_scales_are_refused():
    with pytest.raises(ValueError, match="sink_ft_s"):
        MarginScales(sink_ft_s=0.0)


def test_hv_margin_prints_margin_status_safe_and_tf(capsys):
    code, out, _ = run_main(["margin", "--case", "oei", "--weight", "14000", "--speed", "0", "--height", "50",
                             "--json"], capsys)
    assert code == 0
    r = json.loads(out)
    assert r["status"] == "verified" and r["safe"] is False and r["margin"] > 0 and r["tf_s"] > 0
    assert r["weight_lb"] == 14000.0


def test_hv_margin_refuses_a_bad_start(capsys):
    code, _, err = run_main(["margin", "--speed", "0", "--height", "9000"], capsys)
    assert code == 2 and "--height" in err


@pytest.mark.slow  # two whole hover scans (about a minute idle)
def test_a_hover_peak_at_the_edge_of_its_window_is_looked_for_beyond_it(v14):
    """safe_weight bounds each weight's scan by the last peak's height (a factor 4 either way); where the largest
    margin sits at the window's top the peak may lie above (the flight vehicle's WAT search at 2,000 ft, ISA+20
    read 'safe throughout' with its margin still rising at the window's 45 ft). The scan goes on past the edge
    and finds the peak the whole scan finds."""
    from model.ocp.reference import hover_peak

    whole = hover_peak(v14, "oei", N11)[-1]
    assert whole.h_ft > 20.0 and whole.safe is False
    windowed = hover_peak(v14, "oei", N11, around_ft=4.0)[-1]  # the window is 1-16 ft
    assert windowed.safe is False and abs(windowed.h_ft - whole.h_ft) < 0.05 * whole.h_ft
    assert abs(windowed.margin - whole.margin) < 1e-3


def test_the_reference_search_does_not_take_the_ray_solves_warm_start_setting():
    """The search's margins and fallback rays warm-start with SEARCH_MULT_BOUND_PUSH whatever the ray solves use
    (SolverOptions.warm_mult_bound_push): on the flight vehicle a larger floor there moved high ends by up to 8 ft
    (docs/margin.md), so a ray setting must not reach the reference point."""
    import dataclasses

    from model.ocp.driver import SolverOptions
    from model.ocp.solve import PointOptions

    v = load_vehicle().with_weight(12000)
    usual = find_reference(v, "oei", N11)
    other = find_reference(v, "oei", N11, PointOptions(solver=dataclasses.replace(SolverOptions(),
                                                                                   warm_mult_bound_push=1e-3)))
    assert (other.h_low_ft, other.h_high_ft, other.h_c_ft) == (usual.h_low_ft, usual.h_high_ft, usual.h_c_ft)
    assert [(c.h_ft, c.margin) for c in other.checks] == [(c.h_ft, c.margin) for c in usual.checks]


def _ray_duals_through_scipy(tr, w_ray, lam_x_ray, lam_g_ray, q):
    """ray_duals as it read the Jacobian's entries before (scipy.sparse), to compare against."""
    from model.ocp.margin import _margin_rows_jacobian

    n_ray = len(lam_g_ray)
    J = _margin_rows_jacobian(tr)(np.append(w_ray, 0.0), q).sparse().tocsr()
    lam_x = np.append(np.asarray(lam_x_ray, float), 0.0)
    lam_r = np.zeros(len(tr.lbg) - n_ray)
    for i in range(J.shape[0]):
        cols = [j for j in J.getrow(i).indices if j < tr.n_w - 1]
        assert len(cols) == 1
        lam_r[i] = lam_x[cols[0]] / J[i, cols[0]]
        lam_x[cols[0]] = 0.0
    c = -1.0 / lam_r.sum()
    lam_x *= c
    lam_x[-2] = 0.0
    return lam_x, np.concatenate([c * np.asarray(lam_g_ray, float), c * lam_r])


def test_the_margins_multipliers_at_a_ray_landing_are_read_from_its_jacobian_exactly(v14):
    """ray_duals reads the relaxed rows' Jacobian from CasADi's sparsity (no scipy.sparse in a worker): the same
    multipliers, to the bit, as through scipy.sparse, at the Table 2 landing (14,000 lb, kappa 40 deg)."""
    from model.dynamics import model_functions
    from model.ocp.driver import driver_for
    from model.ocp.margin import margin_conditions, margin_parameters, margin_scales, ray_duals
    from model.ocp.problem import Conditions
    from model.ocp.solve import PointOptions, solve_point

    r = solve_point(v14, Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, V_c_kn=0.0), N11, PointOptions())
    assert r.status == "verified" and r.warm is not None
    tr = driver_for(r.warm.structure, margin=True).transcription
    cond = margin_conditions("oei", r.V0_kn, r.h0_ft)
    q = margin_parameters(model_functions(), v14, cond, margin_scales())
    got = ray_duals(tr, r.warm.w, r.warm.lam_x, r.warm.lam_g, q)
    want = _ray_duals_through_scipy(tr, r.warm.w, r.warm.lam_x, r.warm.lam_g, q)
    assert got is not None
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a, b)
    assert np.count_nonzero(got[1][len(r.warm.lam_g):]) > 0  # some relaxed limit is active: a real test


def test_a_solving_process_builds_the_model_once_and_imports_no_scipy_sparse(tmp_path):
    """What a worker's first point costs beyond its solves (docs/measurements.md, session 22): a fresh process
    that checks a ray point against the margin (the ray solve, both margins from its landing: ray_duals) builds
    the paper's model once, however model_functions is called, and never imports scipy.sparse (0.2 s). (The first
    process after a change to the model's code also builds the model with every optional term, for the code
    fingerprint: model/version.py.)"""
    import subprocess
    import sys

    script = """
import sys
import model.dynamics as D
built = []
real = D.build_model_functions
D.build_model_functions = lambda aero, features=D.PAPER_MODEL: built.append(features) or real(aero, features)
from model.ocp.consistency import checked_point
from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions
from model.params import load_vehicle
r = checked_point(load_vehicle().with_weight(14000), Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0),
                  Structure(nodes=11), PointOptions(margin_check=True))
assert D.model_functions() is D.model_functions(features=D.PAPER_MODEL) is D.model_functions(D.AERO_FITS_JSON)
print(r.status, r.margin_inside > 0 >= r.margin_outside, built.count(D.PAPER_MODEL), "scipy.sparse" in sys.modules)
"""
    run = subprocess.run([sys.executable, "-c", script], check=False, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    assert out.split() == ["verified", "True", "1", "False"]
