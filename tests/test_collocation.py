"""The collocation and its check on problems with known answers, in seconds.

The transcription (model/ocp/transcription.py), the driver and the verification are written for the XV-15's
7 states and 3 controls: no layer takes another dynamics. What is generic is used here:

- HermiteSimpson.g_split(w, q, Fp) takes the dynamics' outputs as an input (Fp, placeholders for f_bar), so
  the project's own defect and midpoint equations can be fed an analytic trajectory and its derivatives, and
  even be made the constraints of another problem: a double integrator flown from rest to rest in minimum
  time (answer 2 s, bang-bang), solved by IPOPT with the driver's options (SolverOptions.ipopt);
- verify.rk4_step(fns, substeps) takes any object with f_sim and n_p: the RK4 step the verification integrates
  with, on a harmonic oscillator (exact solution known) and on the double integrator's solution.
"""

from __future__ import annotations

import types

import casadi as ca
import numpy as np
import pytest

from model.dynamics import model_functions
from model.normalization import NU, NX
from model.ocp.driver import SolverOptions
from model.ocp.problem import Conditions, Structure, point_parameters
from model.ocp.transcription import HermiteSimpson, Unpacked
from model.ocp.verify import rk4_step
from model.params import PARAM_INDEX

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def fns():
    return model_functions()


@pytest.fixture(scope="module")
def q(fns, vehicle):
    return point_parameters(fns, vehicle.with_weight(14000), Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0))


def transcription(fns, nodes: int, grading: float = 1.0) -> HermiteSimpson:
    return HermiteSimpson(Structure(nodes=nodes, grading=grading), fns)


def residuals(tr: HermiteSimpson, q, X, F, tau_f: float) -> tuple[np.ndarray, np.ndarray]:
    """The transcription's defect and midpoint (Hermite) residuals for a trajectory X(tau) with derivative F(tau),
    tau in the NLP's normalized time, nodes at the structure's fractions of tau_f."""
    tau = np.asarray(tr.fractions[1]) * tau_f
    mid = 0.5 * (tau[:-1] + tau[1:])
    M = tr.M
    w = tr.pack(Unpacked(X(tau), np.zeros((NU, M)), np.ones(M), np.ones(M - 1), X(mid), tau_f, 0.0))
    Fp = np.zeros((NX + 1, 2 * M - 1))
    Fp[:NX, :M], Fp[:NX, M:] = F(tau), F(mid)
    g = np.asarray(tr.g_split(w, q, Fp)).ravel()
    return g[tr.group_slices["defects"]], g[tr.group_slices["hermite_midpoints"]]


def polynomial(coeffs: np.ndarray):
    """X_i(tau) = sum_j coeffs[i, j] tau^j and its derivative."""
    powers = np.arange(coeffs.shape[1])

    def X(tau):
        return coeffs @ (np.asarray(tau)[None, :] ** powers[:, None])

    def F(tau):
        return (coeffs[:, 1:] * powers[1:]) @ (np.asarray(tau)[None, :] ** (powers[1:, None] - 1))

    return X, F


@pytest.mark.parametrize("grading", [1.0, 1.6])
def test_hermite_simpson_is_exact_for_cubic_trajectories(fns, q, grading):
    """Simpson's rule integrates a cubic's derivative exactly, and the Hermite midpoint of a cubic is exact."""
    tr = transcription(fns, 11, grading)
    X, F = polynomial(np.random.default_rng(1).normal(size=(NX, 4)))
    defects, hermite = residuals(tr, q, X, F, tau_f=2.5)
    assert defects.size == NX * (tr.M - 1) and hermite.size == NX * (tr.M - 1)
    assert np.max(np.abs(defects)) < 1e-11 and np.max(np.abs(hermite)) < 1e-11
    # A wrong derivative is seen: 1 % on one state's slope leaves a defect on every interval of that state.
    wrong = residuals(tr, q, X, lambda t: F(t) * np.array([1.01] + [1.0] * (NX - 1))[:, None], tau_f=2.5)[0]
    per_state = np.abs(wrong.reshape(tr.M - 1, NX))
    assert np.all(per_state[:, 0] > 1e-6) and np.max(per_state[:, 1:]) < 1e-11


def test_hermite_simpson_errors_fall_at_their_orders(fns, q):
    """On a smooth non-polynomial trajectory: defects O(h^5) per interval, the Hermite midpoint O(h^4)."""
    omega = np.linspace(0.5, 2.0, NX)[:, None]

    def X(tau):
        return np.sin(omega * np.asarray(tau)[None, :]) + 0.1 * np.exp(omega * np.asarray(tau)[None, :] / 4)

    def F(tau):
        t = np.asarray(tau)[None, :]
        return omega * np.cos(omega * t) + 0.1 * omega / 4 * np.exp(omega * t / 4)

    coarse = residuals(transcription(fns, 11), q, X, F, tau_f=3.0)
    fine = residuals(transcription(fns, 21), q, X, F, tau_f=3.0)  # h halved
    defect_ratio = np.max(np.abs(coarse[0])) / np.max(np.abs(fine[0]))
    hermite_ratio = np.max(np.abs(coarse[1])) / np.max(np.abs(fine[1]))
    assert 2**5 * 0.75 < defect_ratio < 2**5 * 1.25, defect_ratio
    assert 2**4 * 0.75 < hermite_ratio < 2**4 * 1.25, hermite_ratio


def analytic_fns(f, n_p: int):
    """What rk4_step needs of the model functions: f_sim(x, c, P_a, p) and n_p."""
    return types.SimpleNamespace(f_sim=lambda x, c, P_a, p: f(x, c), n_p=n_p)


def double_integrator(x, c):
    """x[0] position, x[1] speed, c[0] acceleration; the other states stay where they are."""
    return ca.vertcat(x[1], c[0], ca.DM.zeros(NX - 2, 1))


def oscillator(x, c):
    return ca.vertcat(x[1], -x[0], ca.DM.zeros(NX - 2, 1))


def integrate(fns_like, substeps: int, x0, c0, c1, dt: float) -> np.ndarray:
    """x(dt) from x0 by the verification's RK4 step, controls linear from c0 to c1 (p: t_p = 1)."""
    step = rk4_step(fns_like, substeps)
    p = np.ones(fns_like.n_p)
    p[PARAM_INDEX["t_p_s"]] = 1.0
    xs = np.concatenate([x0, [0.0]])
    aux = np.concatenate([c0, c1, [0.0, dt, 0.0, 0.0]])
    for _ in range(substeps):
        xs = np.asarray(step(xs, aux, p)).ravel()
    return xs[:NX]


def test_the_verifications_rk4_step_is_fourth_order_on_a_harmonic_oscillator(fns):
    osc = analytic_fns(oscillator, fns.n_p)
    x0, zero = np.r_[1.0, 0.0, np.zeros(NX - 2)], np.zeros(NU)
    exact = np.r_[np.cos(2.0), -np.sin(2.0)]
    err = {n: np.max(np.abs(integrate(osc, n, x0, zero, zero, 2.0)[:2] - exact)) for n in (8, 16)}
    assert err[16] < 1e-5
    assert 16 * 0.75 < err[8] / err[16] < 16 * 1.25, err


def test_minimum_time_double_integrator_through_the_projects_collocation_and_ipopt(fns, q):
    """From rest at 0 to rest at 1, |acceleration| <= 1: T* = 2, full acceleration then full braking.
    Controls linear between nodes make every trajectory of the NLP an exact one (cubic in time), so the
    discrete optimum is at least 2 and approaches it as the mesh is refined."""
    T = {}
    for nodes in (11, 21):
        tr = transcription(fns, nodes)
        M, w = tr.M, tr.w
        X = ca.reshape(w[:NX * M], NX, M)
        C = ca.reshape(w[NX * M:(NX + NU) * M], NU, M)
        k = (NX + NU) * M + 2 * M - 1
        Xm = ca.reshape(w[k:k + NX * (M - 1)], NX, M - 1)
        C_mid = 0.5 * (C[:, :-1] + C[:, 1:])
        F = ca.horzcat(*[double_integrator(X[:, i], C[:, i]) for i in range(M)])
        F_mid = ca.horzcat(*[double_integrator(Xm[:, i], C_mid[:, i]) for i in range(M - 1)])
        Fp = ca.vertcat(ca.horzcat(F, F_mid), ca.DM.zeros(1, 2 * M - 1))
        g_all = tr.g_split(w, q, Fp)
        rows = np.concatenate([np.arange(s.start, s.stop) for s in (tr.group_slices["defects"],
                                                                     tr.group_slices["hermite_midpoints"])])
        g = g_all[rows.tolist()]
        lo = Unpacked(np.zeros((NX, M)), np.zeros((NU, M)), np.ones(M), np.ones(M - 1),
                      np.full((NX, M - 1), -np.inf), 0.1, 0.0)
        hi = Unpacked(np.zeros((NX, M)), np.zeros((NU, M)), np.ones(M), np.ones(M - 1),
                      np.full((NX, M - 1), np.inf), 10.0, 0.0)
        lo.X[:2, 1:-1], hi.X[:2, 1:-1] = -10.0, 10.0  # position and speed free between the ends
        lo.X[0, -1] = hi.X[0, -1] = 1.0  # at rest at 1
        lo.C[0], hi.C[0] = -1.0, 1.0
        guess = Unpacked(np.zeros((NX, M)), np.zeros((NU, M)), np.ones(M), np.ones(M - 1),
                         np.zeros((NX, M - 1)), 3.0, 0.0)
        guess.X[0] = np.linspace(0, 1, M)
        tau_f = w[-2]
        solver = ca.nlpsol("double_integrator", "ipopt", {"x": w, "f": tau_f, "g": g}, SolverOptions().ipopt(False))
        sol = solver(x0=tr.pack(guess), lbx=tr.pack(lo), ubx=tr.pack(hi), lbg=0.0, ubg=0.0)
        assert solver.stats()["return_status"] == "Solve_Succeeded", (nodes, solver.stats()["return_status"])
        u = tr.unpack(np.asarray(sol["x"]).ravel())
        T[nodes] = u.tau_f
        # The discrete optimum, known too: full acceleration to the node before the middle one, a ramp through
        # zero at the middle node (tau_f / 2), full braking after, symmetric. With n = nodes - 1 intervals of h
        # and m = n / 2, half the distance is h^2 ((m - 1)^2 / 2 + (m - 1) + 1/3).
        m = (nodes - 1) // 2
        h_star = np.sqrt(0.5 / ((m - 1) ** 2 / 2 + (m - 1) + 1 / 3))
        assert u.tau_f == pytest.approx((nodes - 1) * h_star, rel=1e-6), nodes
        assert 2.0 < u.tau_f < 2.02
        accel = u.C[0]
        np.testing.assert_allclose(accel, np.r_[np.ones(m), 0.0, -np.ones(m)], atol=1e-6)
        # The verification's RK4 step flies the optimal controls: it lands where the NLP says, at rest at 1.
        di = analytic_fns(double_integrator, fns.n_p)
        x = u.X[:, 0]
        h = np.diff(np.asarray(tr.fractions[1])) * u.tau_f
        for i in range(M - 1):
            x = integrate(di, 4, x, u.C[:, i], u.C[:, i + 1], h[i])
            np.testing.assert_allclose(x[:2], u.X[:2, i + 1], atol=1e-7)
        assert x[0] == pytest.approx(1.0, abs=1e-7) and x[1] == pytest.approx(0.0, abs=1e-7)
    assert T[21] < T[11]  # the finer mesh gets closer to the bang-bang answer


@pytest.mark.parametrize(("structure", "margin", "earth_sink"), [
    (Structure(nodes=3), False, False), (Structure(nodes=11), False, False), (Structure(nodes=11), False, True),
    (Structure(nodes=11), True, False), (Structure(nodes=11), True, True),
    (Structure(nodes=41, grading=1.6), True, False),
    (Structure(nodes=11, delay_nodes=2), False, True), (Structure(nodes=21, delay_nodes=4), True, False),
    (Structure(nodes=11, constant_nacelle=True), False, False),
    (Structure(nodes=5, delay_nodes=3, constant_nacelle=True), True, True)])
def test_the_counted_nlp_dimensions_are_the_built_ones(structure, margin, earth_sink):
    """nlp_dimensions counts the layout instead of building it: it must match the transcription's own sizes."""
    from model.ocp.transcription import nlp_dimensions

    tr = HermiteSimpson(structure, model_functions(), margin, earth_sink)
    assert nlp_dimensions(structure, margin, earth_sink) == (tr.M, tr.n_w, len(tr.lbg))
