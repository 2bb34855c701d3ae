"""The paper's normalization and scaling (eqs. 32-34): the one place where physical and normalized units meet.

Physical state x = (w ft/s, u ft/s, theta rad, q rad/s, Omega rad/s, h ft, x ft), physical control
c = (C_T, s_bar, i_n rad). Normalized: w_bar = 100 w/(Omega_0 R), u_bar likewise, h_bar = h/R, x_bar = x/R,
q_bar = 100 q/Omega_0, Omega_bar = Omega/Omega_0; C_T_bar = 1e4 (2 rho pi R^3/m) C_T, s_bar = s/s_max;
tau = 0.01 Omega_0 t. Every scale is a function of the parameter vector, so symbolic and numeric use agree.
"""

from __future__ import annotations

import casadi as ca

from model.params import SymParams

STATE_NAMES = ("w", "u", "theta", "q", "Omega", "h", "x")
CONTROL_NAMES = ("C_T", "s_bar", "i_n")
NX, NU = len(STATE_NAMES), len(CONTROL_NAMES)


def state_scale(P: SymParams):
    """x_bar = state_scale * x (element-wise)."""
    v = 100.0 / (P.Omega0_rad_s * P.R_ft)
    return ca.vertcat(v, v, 1.0, 100.0 / P.Omega0_rad_s, 1.0 / P.Omega0_rad_s, 1.0 / P.R_ft, 1.0 / P.R_ft)


def control_scale(P: SymParams):
    """c_bar = control_scale * c: only C_T is rescaled (eq. 33); s is already s/s_max, i_n stays in rad."""
    return ca.vertcat(1e4 * 2.0 * P.rho_slug_ft3 * ca.pi * P.R_ft**3 / P.m_slug, 1.0, 1.0)


def seconds_per_tau(P: SymParams):
    """dt/dtau (eq. 34)."""
    return 100.0 / P.Omega0_rad_s


def normalized_rhs(xdot_phys, P: SymParams):
    """d x_bar / d tau from dx/dt."""
    return state_scale(P) * xdot_phys * seconds_per_tau(P)
