"""Airframe loads: fuselage, wing (free-stream and slipstream parts) and horizontal tail (eqs. 8-16, 23-24)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from model.aero import AeroModel
from model.params import SymParams
from model.smooth import clamp01, ramp, step


def stick_mixing(s_bar, i_n, P: SymParams):
    """Rotor cyclic beta and elevator delta_e (rad) from the normalized stick (eqs. 23-24)."""
    beta = s_bar * ca.pi / 180.0 * P.beta_max_deg * ca.sin(i_n)
    delta_e = s_bar * ca.pi / 180.0 * P.de_max_deg
    return beta, delta_e


def _flow(u_rel, w_rel, P: SymParams):
    """Dynamic-pressure factor V^2 and the flow direction (cos alpha, sin alpha).

    The direction is regularized by V_eps so it stays smooth through zero airspeed; forces scale with V^2,
    so the regularized direction carries no force where it is inexact.
    """
    V2 = u_rel**2 + w_rel**2
    V_reg = ca.sqrt(V2 + P.V_eps_ft_s**2)
    return V2, u_rel / V_reg, w_rel / V_reg


def slipstream_area(u, i_n, P: SymParams):
    """Wing area immersed in the rotor slipstream, ft^2: eq. 15 with its switches smoothed.

    Eq. 15's nacelle factor sin(a i_n) + cos(b i_n) crosses zero near 60 deg, where the paper switches the
    slipstream off; it is ramped at zero and gated by a smooth step at 60 deg. The speed factor
    (u_cr - u)/u_cr is clamped to [0, 1] smoothly (backward flight keeps the full area).
    """
    S_max = 2.0 * P.eta_ss * P.R_ft * P.c_w_ft
    nacelle = ramp(ca.sin(P.slip_a * i_n) + ca.cos(P.slip_b * i_n), P.slip_in_smooth)
    gate = step(i_n - ca.pi / 3.0, P.slip_in_smooth)
    speed = clamp01((P.u_cr_ft_s - u) / P.u_cr_ft_s, P.slip_u_smooth_ft_s / P.u_cr_ft_s)
    return S_max * nacelle * gate * speed


@dataclass
class Loads:
    """Aerodynamic forces (lb, body axes, z down) and pitching moment (lb ft, nose up) about the c.g."""

    A_x: object
    A_z: object
    M: object
    S_ss: object
    wing_z: object
    fuselage_z: object
    tail_z: object


def airframe_loads(w, u, q, i_n, s_bar, v_i, aero: AeroModel, P: SymParams, wing_block) -> Loads:
    """Eqs. 8-16: sum of fuselage, free-stream wing, slipstream wing and tail contributions.

    wing_block: the wing coefficients at the vehicle's flap setting (AeroModel.wing_block), a parameter.
    """
    rho = P.rho_slug_ft3
    beta, delta_e = stick_mixing(s_bar, i_n, P)
    tilt = i_n - beta

    def body_axes(L, D, c, s):
        # Lift perpendicular, drag along the relative wind of direction (c, s) = (cos alpha, sin alpha).
        return L * s - D * c, -L * c - D * s

    # Fuselage.
    V2, c, s = _flow(u - q * P.h_f_ft, w + q * P.l_f_ft, P)
    q_f = 0.5 * rho * V2
    L_q, D_q, M_q = aero.fuselage(c, s)
    fx, fz = body_axes(q_f * L_q, q_f * D_q, c, s)
    M_f = q_f * M_q

    # Wing, free-stream and slipstream parts (the slipstream adds eta_i v_i along the thrust line).
    u_w, w_w = u - q * P.h_w_ft, w + q * P.l_w_ft
    S_ss = slipstream_area(u, i_n, P)
    S_fs = P.S_w_ft2 - S_ss
    V2, c, s = _flow(u_w, w_w, P)
    q_fs = 0.5 * rho * V2
    CL, CD = aero.wing_CL_CD_block(wing_block, c, s, i_n)
    wfx, wfz = body_axes(q_fs * S_fs * CL, q_fs * S_fs * CD, c, s)
    V2, c, s = _flow(u_w + P.eta_i * v_i * ca.cos(tilt), w_w - P.eta_i * v_i * ca.sin(tilt), P)
    q_ss = 0.5 * rho * V2
    CL, CD = aero.wing_CL_CD_block(wing_block, c, s, i_n)
    wsx, wsz = body_axes(q_ss * S_ss * CL, q_ss * S_ss * CD, c, s)
    M_w = (q_fs * S_fs + q_ss * S_ss) * P.c_w_ft * aero.wing_Cm_block(wing_block, i_n)

    # Horizontal stabilizer: lift only (the paper's eqs. 8-9 carry no tail drag).
    V2, c, s = _flow(u - q * P.h_hs_ft, w + q * P.l_hs_ft, P)
    L_hs = 0.5 * P.eta_hs * rho * V2 * P.S_hs_ft2 * aero.htail_CL(c, s, delta_e)
    hx, hz = L_hs * s, -L_hs * c

    A_x = fx + wfx + wsx + hx
    A_z = fz + wfz + wsz + hz
    M = (M_f + P.l_f_ft * fz - P.h_f_ft * fx + M_w + P.l_w_ft * (wfz + wsz) - P.h_w_ft * (wfx + wsx)
         + P.l_hs_ft * hz - P.h_hs_ft * hx)
    return Loads(A_x, A_z, M, S_ss, wfz + wsz, fz, hz)
