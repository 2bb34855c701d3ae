"""The 2-D rigid-body XV-15 (eqs. 1-7) as CasADi SX functions of (state, control, inflow, power, parameters)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from model.aero import AeroModel
from model.forces import airframe_loads, stick_mixing
from model.normalization import NU, NX, control_scale, normalized_rhs, state_scale
from model.params import PAPER_MODEL, PARAM_NAMES, ModelFeatures, SymParams, Vehicle
from model.paths import AERO_FITS_JSON
from model.rotor import (
    ground_effect_reduction,
    hover_induced_velocity,
    hub_height,
    inflow_equation,
    inflow_newton,
    power_required,
    rotor_flow,
    thrust,
)

NP = len(PARAM_NAMES)  # vehicle parameters; the model's vector p appends the wing block (see parameters())
OUTPUT_NAMES = ("thrust_total_lb", "power_required_ft_lb_s", "U_c", "U_t", "mu", "v_h_ft_s", "beta_rad",
                "delta_e_rad", "A_x_lb", "A_z_lb", "M_lb_ft", "S_ss_ft2", "wing_z_lb", "fuselage_z_lb", "tail_z_lb")


def governed_power(P_a, Omega, P):
    """The power the engines deliver under a rotor-speed governor: all of P_a up to Omega_bar_governed, then
    down to nothing by Omega_bar_governed + governor_band (a quintic step: twice differentiable, exactly 1
    below the band, so a start at Omega_0 is the trim it was). Without it (the paper) the engines deliver P_a
    whatever the rotor speed, and a start with more power available than it needs cannot shed it: the rotor
    overspeeds to Omega_bar_max, which makes a light aircraft's hover 'unsafe' once the one-engine power exceeds
    the hover power (the flight vehicle's contingency rating at 9,000 lb, measured)."""
    s = ca.fmin(ca.fmax((Omega / P.Omega0_rad_s - P.Omega_bar_governed) / P.governor_band, 0.0), 1.0)
    return P_a * (1.0 - s**3 * (10.0 - 15.0 * s + 6.0 * s**2))


def _equations(x, c, vbar, P_a, p, aero: AeroModel, inflow=None, features: ModelFeatures = PAPER_MODEL):
    """Right-hand side of eqs. 1-7 and everything the power and load bookkeeping reports."""
    P = SymParams(p)
    w, u, theta, q, Omega = (x[i] for i in range(5))
    C_T, s_bar, i_n = c[0], c[1], c[2]
    beta, delta_e = stick_mixing(s_bar, i_n, P)
    tilt = i_n - beta
    v_h = hover_induced_velocity(C_T, Omega, P)
    U_c, U_t = rotor_flow(w, u, q, i_n, beta, v_h, P)
    if inflow is not None:
        vbar = inflow(U_c, U_t, P.vrs_blend)
    mu = U_t * ca.sqrt(C_T / 2.0)
    T = thrust(C_T, Omega, P)
    # Ground effect acts through the height state x[5] (the wheel height; 0 at touchdown) on the induced power.
    ground = (1.0 - ground_effect_reduction(hub_height(x[5], i_n, P), U_t, vbar, P)
              if features.ground_effect else None)
    P_r = power_required(C_T, Omega, vbar, U_c, mu, P, ground, features.profile_drag_rise)
    loads = airframe_loads(w, u, q, i_n, s_bar, vbar * v_h, aero, P, p[NP:])
    m = P.m_slug
    xdot = ca.vertcat(
        (loads.A_z - 2 * T * ca.sin(tilt)) / m + P.g_ft_s2 * ca.cos(theta) + q * u,                 # eq. 1
        (loads.A_x + 2 * T * ca.cos(tilt)) / m - P.g_ft_s2 * ca.sin(theta) - q * w,                 # eq. 2
        q,                                                                                          # eq. 3
        (loads.M - 2 * T * (P.l_R_ft * ca.sin(tilt) + P.h_R_ft * ca.cos(tilt) + P.d_ft * ca.sin(beta)))
        / P.I_y_slug_ft2,                                                                           # eq. 4
        ((governed_power(P_a, Omega, P) if features.governor else P_a) - P_r) / (P.I_R_slug_ft2 * Omega),  # eq. 5
        u * ca.sin(theta) - w * ca.cos(theta),                                                      # eq. 6
        u * ca.cos(theta) + w * ca.sin(theta),                                                      # eq. 7
    )
    outputs = ca.vertcat(2 * T, P_r, U_c, U_t, mu, v_h, beta, delta_e, loads.A_x, loads.A_z, loads.M,
                         loads.S_ss, loads.wing_z, loads.fuselage_z, loads.tail_z)
    return xdot, inflow_equation(vbar, U_c, U_t, P.vrs_blend), outputs


@dataclass(frozen=True)
class ModelFunctions:
    """The built CasADi functions; build once per process (`model_functions()`), call for every point.

    f(x, c, vbar, P_a, p) -> (xdot, inflow_residual)          physical units, inflow algebraic
    f_bar(x_bar, c_bar, vbar, P_a, p) -> (x_bar', residual)   normalized (eqs. 32-34), for collocation
    f_sim(x, c, P_a, p) -> xdot                               inflow by Newton (eqs. 21-22), for simulation
    outputs(x, c, vbar, p) -> OUTPUT_NAMES                    thrust, power required, loads
    """

    f: ca.Function
    f_bar: ca.Function
    f_sim: ca.Function
    outputs: ca.Function
    aero: AeroModel
    features: ModelFeatures = PAPER_MODEL

    @property
    def n_p(self) -> int:
        return NP + self.aero.wing_block_size

    def parameters(self, vehicle: Vehicle) -> np.ndarray:
        """The vector p of every function: vehicle parameters, then the wing coefficients at its flap."""
        return np.concatenate([vehicle.vector(), self.aero.wing_block(vehicle["flap_deg"])])


def build_model_functions(aero: AeroModel, features: ModelFeatures = PAPER_MODEL) -> ModelFunctions:
    x, c = ca.SX.sym("x", NX), ca.SX.sym("c", NU)
    vbar, P_a, p = ca.SX.sym("vbar"), ca.SX.sym("P_a"), ca.SX.sym("p", NP + aero.wing_block_size)
    P = SymParams(p)
    xdot, res, out = _equations(x, c, vbar, P_a, p, aero, features=features)
    f = ca.Function("f", [x, c, vbar, P_a, p], [xdot, res], ["x", "c", "vbar", "P_a", "p"], ["xdot", "res"])
    outputs = ca.Function("outputs", [x, c, vbar, p], [out], ["x", "c", "vbar", "p"], ["out"])

    xb, cb = ca.SX.sym("x_bar", NX), ca.SX.sym("c_bar", NU)
    xdot_b, res_b, _ = _equations(xb / state_scale(P), cb / control_scale(P), vbar, P_a, p, aero,
                                  features=features)
    f_bar = ca.Function("f_bar", [xb, cb, vbar, P_a, p], [normalized_rhs(xdot_b, P), res_b],
                        ["x_bar", "c_bar", "vbar", "P_a", "p"], ["xdot_bar", "res"])

    xdot_s, _, _ = _equations(x, c, vbar, P_a, p, aero, inflow=inflow_newton, features=features)
    f_sim = ca.Function("f_sim", [x, c, P_a, p], [xdot_s], ["x", "c", "P_a", "p"], ["xdot"])
    return ModelFunctions(f, f_bar, f_sim, outputs, aero, features)


def model_functions(aero_path: Path = AERO_FITS_JSON, features: ModelFeatures = PAPER_MODEL) -> ModelFunctions:
    """The process-wide built model for a fit file and a set of optional terms (building takes 0.3-0.6 s; done
    once). A vehicle's own model: model_functions(features=vehicle.features()). However the arguments are given
    (or left out), the same model is the same object: the solvers, transcriptions and compiled parts built on it
    are cached by it (a cache keyed by the call's own spelling built the paper's model twice in every worker)."""
    return _built(Path(aero_path), features)


@lru_cache(maxsize=8)
def _built(aero_path: Path, features: ModelFeatures) -> ModelFunctions:
    return build_model_functions(_aero(aero_path), features)


@lru_cache(maxsize=4)
def _aero(aero_path: Path) -> AeroModel:
    return AeroModel.load(aero_path)


def named_outputs(values) -> dict[str, float]:
    return {name: float(v) for name, v in zip(OUTPUT_NAMES, ca.DM(values).full().ravel())}
