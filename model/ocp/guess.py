"""Initial guesses for the boundary-point NLP: the paper's constant guess, and interpolation between meshes."""

from __future__ import annotations

import numpy as np

from model.normalization import control_scale, seconds_per_tau, state_scale
from model.ocp.problem import Conditions, start_on_ray
from model.ocp.transcription import HermiteSimpson, Unpacked
from model.params import SymParams, Vehicle
from model.trim import trim, trim_unknowns
from model.units import DEG, KN_TO_FT_S


def constant_guess(tr: HermiteSimpson, fns, vehicle: Vehicle, cond: Conditions, rho: float = 4.0,
                   tf_s: float = 6.0) -> np.ndarray:
    """States and controls held at the trim of the guessed start (as the paper did), except the height and
    distance, which run linearly to touchdown so the guess is not absurd at the terminal bounds."""
    P = SymParams(fns.parameters(vehicle))
    V0_kn, h0_ft = start_on_ray(vehicle, cond, rho)
    i_n0 = 90.0 if cond.i_n0_deg is None else cond.i_n0_deg
    point = trim(vehicle, max(V0_kn, 0.0), i_n0, fns=fns)
    w, theta, C_T, s_bar, vbar = trim_unknowns(point)
    u = max(V0_kn, 0.0) * KN_TO_FT_S
    sx = np.asarray(state_scale(P)).ravel()
    sc = np.asarray(control_scale(P)).ravel()
    M = tr.M
    s = np.linspace(0.0, 1.0, M)
    t_total = tf_s + cond.delay_s
    X = np.empty((7, M))
    X[:] = (np.array([w, u, theta, 0.0, P.Omega0_rad_s, 0.0, 0.0]) * sx)[:, None]
    X[5] = h0_ft * (1.0 - s) * sx[5]
    X[6] = u * t_total * s * sx[6]
    C = np.tile((np.array([C_T, s_bar, i_n0 * DEG]) * sc)[:, None], (1, M))
    tau_f = tf_s / float(seconds_per_tau(P))
    return tr.pack(Unpacked(X, C, np.full(M, vbar), np.full(M - 1, vbar), midpoints(X), tau_f, rho))


def interpolate(src: HermiteSimpson, w_src: np.ndarray, dst: HermiteSimpson) -> np.ndarray:
    """A solution on one mesh resampled onto another (same delay phase), linearly in each phase's time."""
    a = src.unpack(w_src)
    (fa_s, fb_s), (fa_d, fb_d) = src.fractions, dst.fractions
    # Position of every node on a common axis: delay phase on [-1, 0], free phase on [0, 1].
    axis_s = np.concatenate([fa_s - 1.0, fb_s[1:]]) if len(fa_s) else fb_s
    axis_d = np.concatenate([fa_d - 1.0, fb_d[1:]]) if len(fa_d) else fb_d
    if len(fa_s) != 0 and len(fa_d) == 0 or len(fa_s) == 0 and len(fa_d) != 0:
        raise ValueError("interpolate: both meshes must have, or both lack, a delay phase")

    def resample(rows: np.ndarray) -> np.ndarray:
        return np.vstack([np.interp(axis_d, axis_s, r) for r in np.atleast_2d(rows)])

    X, C, V = resample(a.X), resample(a.C), resample(a.V)[0]
    Vm = 0.5 * (V[:-1] + V[1:])
    return dst.pack(Unpacked(X, C, V, Vm, midpoints(X), a.tau_f, a.rho, a.e))


def midpoints(X: np.ndarray) -> np.ndarray:
    """Midpoint states of a guess: the interval averages (the Hermite constraint corrects them)."""
    return 0.5 * (X[:, :-1] + X[:, 1:])
