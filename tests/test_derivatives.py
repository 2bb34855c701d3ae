"""The assembled (compiled and interpreted) Jacobian and Hessian equal CasADi's own AD of the whole NLP."""

import casadi as ca
import numpy as np
import pytest

from model.dynamics import model_functions
from model.ocp.derivatives import nlp_derivatives
from model.ocp.guess import constant_guess
from model.ocp.problem import Conditions, Structure, point_parameters
from model.ocp.transcription import HermiteSimpson

COND = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, delay_s=0.5)


@pytest.mark.parametrize("compiled", [True, False])
def test_assembly_matches_automatic_differentiation(vehicle, compiled):
    fns = model_functions()
    tr = HermiteSimpson(Structure(nodes=4, delay_nodes=2), fns)
    q = point_parameters(fns, vehicle, COND)
    rng = np.random.default_rng(0)
    w = constant_guess(tr, fns, vehicle, COND) * (1 + 0.05 * rng.standard_normal(tr.n_w))
    lam_g = rng.standard_normal(tr.lbg.size)
    ours = nlp_derivatives(tr, fns, compiled)
    nlp = tr.nlp
    g_ref = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"], ca.jacobian(nlp["g"], nlp["x"])])
    lag = 0.7 * nlp["f"] + ca.dot(lam_g, nlp["g"])
    h_ref = ca.Function("h", [nlp["x"], nlp["p"]], [ca.triu(ca.hessian(lag, nlp["x"])[0])])
    g, J = ours["jac_g"](w, q)
    g0, J0 = g_ref(w, q)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ca.DM(J).full(), ca.DM(J0).full(), rtol=1e-10, atol=1e-10)
    H = ca.DM(ours["hess_lag"](w, q, 0.7, lam_g)).full()
    H0 = ca.DM(h_ref(w, q)).full()
    np.testing.assert_allclose(H, H0, rtol=1e-9, atol=1e-9 * np.max(np.abs(H0)))


@pytest.mark.parametrize("margin", [False, True])
def test_constraints_through_the_compiled_node_function_are_the_expressions_values_bitwise(vehicle, margin):
    """IPOPT's g (derivatives.nlp_constraints, f_bar compiled per evaluation) is the SX expression's g to the
    last bit: solves iterate exactly as they did on the SX virtual machine."""
    from model.ocp.derivatives import nlp_constraints

    fns = model_functions()
    tr = HermiteSimpson(Structure(nodes=5, delay_nodes=2, grading=1.6), fns, margin)
    rng = np.random.default_rng(1)
    q = point_parameters(fns, vehicle, COND)
    if margin:  # the margin problem's extra parameters: limits and scales, any positive numbers
        q = np.concatenate([q, 0.5 + rng.random(tr.nlp["p"].numel() - q.size)])
    w = np.abs(constant_guess(tr, fns, vehicle, COND) if not margin else
               np.append(constant_guess(HermiteSimpson(tr.structure, fns), fns, vehicle, COND), 0.3))
    w = w * (1 + 0.05 * rng.standard_normal(tr.n_w))
    ours = np.asarray(nlp_constraints(tr, fns, compiled=True)(w, q)).ravel()
    reference = np.asarray(ca.Function("g", [tr.w, tr.nlp["p"]], [tr.nlp["g"]])(w, q)).ravel()
    assert np.all(np.isfinite(reference))
    assert np.array_equal(ours, reference)
