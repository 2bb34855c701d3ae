"""Rotor physics: the corrected momentum equation, hover inflow, induced power and the vortex-ring branch."""

import math

import casadi as ca
import numpy as np
import pytest

from model.params import SymParams
from model.rotor import (
    hover_induced_velocity,
    in_vortex_ring,
    inflow_equation,
    inflow_newton,
    inflow_residual,
    power_required,
    thrust,
    vortex_ring_inflow,
)

Uc, Ut = ca.SX.sym("Uc"), ca.SX.sym("Ut")
BLEND = 0.05
NEWTON = ca.Function("v", [Uc, Ut], [inflow_newton(Uc, Ut, BLEND)])


def test_corrected_eq21_is_momentum_theory():
    # vbar^2 [(vbar + U_c)^2 + U_t^2] = 1 expands to the residual with 2 U_c vbar^3 (not 2 U_c^2).
    rng = np.random.default_rng(1)
    for v, uc, ut in rng.uniform([0.1, -3, -3], [3, 3, 3], size=(50, 3)):
        assert float(inflow_residual(v, uc, ut)) == pytest.approx(v**2 * ((v + uc) ** 2 + ut**2) - 1, abs=1e-12)


@pytest.mark.parametrize("uc, ut", [(0.0, 0.0), (0.5, 0.0), (2.0, 0.3), (0.0, 1.5), (0.0, 4.0), (-0.5, 0.2),
                                    (-3.0, 0.0), (1.0, 2.0)])
def test_newton_solves_momentum_theory_outside_vortex_ring(uc, ut):
    assert not in_vortex_ring(uc, ut)
    v = float(NEWTON(uc, ut))
    assert abs(float(inflow_residual(v, uc, ut))) < 1e-12
    assert v > 0


def test_hover_inflow_equals_v_h(vehicle):
    P = SymParams(vehicle.vector())
    assert float(NEWTON(0.0, 0.0)) == pytest.approx(1.0, abs=1e-14)
    C_T = 0.01
    T = float(thrust(C_T, P.Omega0_rad_s, P))
    v_h = float(hover_induced_velocity(C_T, P.Omega0_rad_s, P))
    assert v_h == pytest.approx(math.sqrt(T / (2 * P.rho_slug_ft3 * math.pi * P.R_ft**2)), rel=1e-12)


def test_vortex_ring_branch():
    uc, ut = -1.5, 0.2
    assert in_vortex_ring(uc, ut)
    assert float(NEWTON(uc, ut)) == pytest.approx(vortex_ring_inflow(uc, ut))


def test_optimizer_and_simulation_share_one_inflow_law():
    # The NLP's algebraic inflow solves inflow_equation = 0; the simulation's Newton must land on that root,
    # inside the vortex ring (eq. 22), outside it (eq. 21) and across the smoothed boundary.
    V = ca.SX.sym("V")
    law = ca.Function("law", [V, Uc, Ut], [inflow_equation(V, Uc, Ut, BLEND)])
    for uc in np.linspace(-1.95, -1.05, 10):
        for ut in (0.0, 0.3):
            v = float(NEWTON(uc, ut))
            assert abs(float(law(v, uc, ut))) < 1e-10
    # Deep in the ring the law is eq. 22; far outside it is momentum theory.
    assert float(NEWTON(-1.5, 0.0)) == pytest.approx(vortex_ring_inflow(-1.5, 0.0), abs=1e-9)
    assert float(NEWTON(0.3, 0.5)) == pytest.approx(float(ca.DM(0)) + _momentum_root(0.3, 0.5), abs=1e-9)
    # Continuous across the boundary: no jump where the paper switches laws (U_c = -1, -2 at U_t = 0).
    vs = [float(NEWTON(uc, 0.0)) for uc in np.linspace(-0.9, -1.1, 41)]
    assert np.max(np.abs(np.diff(vs))) < 0.02


def _momentum_root(uc, ut):
    roots = np.roots([1, 2 * uc, uc**2 + ut**2, 0, -1])
    return min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)


def test_induced_power_matches_hand_formula(vehicle):
    P = SymParams(vehicle.vector())
    C_T, Omega, vbar, U_c = 0.011, P.Omega0_rad_s, 1.0, 0.0
    T = float(thrust(C_T, Omega, P))
    v_i = vbar * float(hover_induced_velocity(C_T, Omega, P))
    profile = 2 / P.eta_p * P.rho_slug_ft3 * math.pi * P.R_ft**5 * Omega**3 * P.sigma * P.c_d / 8
    induced = float(power_required(C_T, Omega, vbar, U_c, 0.0, P)) - profile
    # Two rotors, each K_ind T v_i, through a transmission of efficiency eta_p.
    assert induced == pytest.approx(2 * P.K_ind * P.f_G * T * v_i / P.eta_p, rel=1e-12)
    # Climb at U_c adds T * U_c * v_h per rotor.
    climb = float(power_required(C_T, Omega, vbar, 0.3, 0.0, P)) - induced - profile
    assert climb == pytest.approx(2 * T * 0.3 * v_i / P.eta_p, rel=1e-12)
