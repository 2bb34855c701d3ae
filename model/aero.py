"""Smooth XV-15 aerodynamic coefficients (fuselage, wing, horizontal tail) from configs/aero_fits.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from model.paths import AERO_FITS_JSON

# Every function takes the relative-wind direction cosines (cos_a, sin_a) instead of alpha and uses
# only + - * / on them, so the same code evaluates numpy arrays/floats and CasADi SX/MX/DM, without
# atan2 (branch cut at +-180 deg, undefined at zero airspeed). Inputs are not normalised: near zero
# airspeed callers pass regularised, not-quite-unit vectors; harmonic k then scales like r^k
# (r = |(cos_a, sin_a)|), so the series shrinks smoothly towards its mean a0 instead of blowing up.


def harmonics_of(cos_a, sin_a, n: int) -> tuple[list, list]:
    """([cos k a], [sin k a]) for k = 1..n by the angle-addition recurrence."""
    cs, ss = [cos_a], [sin_a]
    for _ in range(n - 1):
        c, s = cs[-1], ss[-1]
        cs.append(c * cos_a - s * sin_a)
        ss.append(s * cos_a + c * sin_a)
    return cs, ss


def series(coeffs: list, basis: tuple[list, list]):
    """a0 + sum_k a_k cos k a + b_k sin k a for coeffs [a0, a_1..a_K, b_1..b_K] (floats or symbols).

    basis = harmonics_of(cos_a, sin_a, n) with n >= K, shared by every series at the same angle.
    """
    n = (len(coeffs) - 1) // 2
    cs, ss = basis
    out = coeffs[0]
    for k in range(n):
        out = out + coeffs[1 + k] * cs[k] + coeffs[1 + n + k] * ss[k]
    return out


def coeffs_from_record(rec: dict, harmonics: int | None = None) -> list[float]:
    """JSON {a0, a, b} -> [a0, a.., b..], zero-padded to `harmonics` so fits of different K can blend."""
    pad = [0.0] * ((harmonics or len(rec["a"])) - len(rec["a"]))
    return [float(rec["a0"]), *map(float, rec["a"]), *pad, *map(float, rec["b"]), *pad]


def lagrange_weights(x, nodes: list[float]) -> list:
    """Lagrange basis polynomials of `nodes` at x (cubic for 4 nodes); x may be symbolic."""
    weights = []
    for j, xj in enumerate(nodes):
        w = 1.0
        for m, xm in enumerate(nodes):
            if m != j:
                w = w * (x - xm) / (xj - xm)
        weights.append(w)
    return weights


def blend(weights: list, vectors: list[list[float]]) -> list:
    """sum_j weights[j] * vectors[j], element by element (weights may be symbolic)."""
    return [sum(w * v[i] for w, v in zip(weights, vectors)) for i in range(len(vectors[0]))]


class AeroModel:
    """The fitted GTRS aerodynamics; build it once with AeroModel.load() and share it."""

    def __init__(self, fits: dict):
        self.fits = fits
        fus = fits["fuselage"]
        self._fuselage = [
            coeffs_from_record(fus[n]) for n in ("L_over_q_ft2", "D_over_q_ft2", "M_over_q_ft3")
        ]

        wing = fits["wing"]
        self._flap_nodes = [float(f) for f in wing["flap_nodes_deg"]]
        self._wing: dict[tuple[str, str], list[list[float]]] = {}  # (coef, mode) -> per-flap coefficients
        # One harmonic count for every wing series, so a wing block splits into four equal parts.
        k = max(len(r["a"]) for coef in ("CL", "CD") for mode in ("heli", "airplane") for r in wing[coef][mode])
        for coef in ("CL", "CD"):
            for mode in ("heli", "airplane"):
                self._wing[(coef, mode)] = [coeffs_from_record(r, k) for r in wing[coef][mode]]

        cm = fits["wing_Cm"]
        self._cm_flap_nodes = [float(f) for f in cm["flap_nodes_deg"]]
        self._cm_polys = [[float(c) for c in r["poly_u_ascending"]] for r in cm["per_flap"]]

        tail = fits["htail_CL"]
        self._htail_de_ref_rad = math.radians(tail["de_ref_deg"])
        self._htail_terms = [coeffs_from_record(t) for t in tail["terms"]]
        self._htail_cd = coeffs_from_record(fits["htail_CD"])

        def order(vectors) -> int:
            return max((len(v) - 1) // 2 for v in vectors)

        self._k_fuselage = order(self._fuselage)
        self._k_wing = order([v for vs in self._wing.values() for v in vs])
        self._k_htail = order([*self._htail_terms, self._htail_cd])

    @classmethod
    def load(cls, path: Path = AERO_FITS_JSON) -> AeroModel:
        return cls(json.loads(Path(path).read_text()))

    def fuselage(self, cos_a, sin_a) -> tuple:
        """(L/q ft^2, D/q ft^2, M/q ft^3) of the fuselage at fuselage angle of attack alpha_F."""
        basis = harmonics_of(cos_a, sin_a, self._k_fuselage)
        return tuple(series(c, basis) for c in self._fuselage)

    def wing_block(self, flap_deg) -> list:
        """The wing coefficients blended to one flap setting, flat: C_L heli, C_L airplane, C_D heli,
        C_D airplane (Fourier), then the C_m polynomial in beta_M.

        The flap is constant within a solve, so callers compute this block once (numerically) and pass it
        as parameters: each evaluation then costs one series per mode instead of four.
        """
        flap_w = lagrange_weights(flap_deg, self._flap_nodes)
        block = []
        for coef in ("CL", "CD"):
            for mode in ("heli", "airplane"):
                block += blend(flap_w, self._wing[(coef, mode)])
        return block + blend(lagrange_weights(flap_deg, self._cm_flap_nodes), self._cm_polys)

    @property
    def wing_block_size(self) -> int:
        return 4 * (2 * self._k_wing + 1) + len(self._cm_polys[0])

    def wing_CL_CD_block(self, block, cos_a, sin_a, i_n_rad) -> tuple:
        """(C_L, C_D) of wing + pylon from a wing block, at nacelle angle i_n (rad)."""
        basis = harmonics_of(cos_a, sin_a, self._k_wing)
        n = 2 * self._k_wing + 1
        w = i_n_rad / (math.pi / 2.0)  # GTRS: linear in mast angle; beyond [0, pi/2] this extrapolates
        heli_L, air_L, heli_D, air_D = (series([block[j] for j in range(i * n, (i + 1) * n)], basis) for i in range(4))
        return w * heli_L + (1.0 - w) * air_L, w * heli_D + (1.0 - w) * air_D

    def wing_Cm_block(self, block, i_n_rad):
        """C_m of wing + pylon (GTRS Table 4-VIII, no alpha dependence) from a wing block: quartic in beta_M."""
        start = 4 * (2 * self._k_wing + 1)
        poly = [block[j] for j in range(start, start + len(self._cm_polys[0]))]
        u = 1.0 - i_n_rad / (math.pi / 2.0)  # beta_M / 90 deg
        out = poly[-1]
        for c in reversed(poly[:-1]):  # Horner: fewest nodes in a CasADi graph
            out = out * u + c
        return out

    def wing_CL_CD(self, cos_a, sin_a, i_n_rad, flap_deg) -> tuple:
        """(C_L, C_D) of wing + pylon at wing angle of attack, nacelle angle i_n (rad) and flap (deg)."""
        return self.wing_CL_CD_block(self.wing_block(flap_deg), cos_a, sin_a, i_n_rad)

    def wing_Cm(self, i_n_rad, flap_deg):
        """C_m of wing + pylon: quartic in beta_M, cubic Lagrange in flap."""
        return self.wing_Cm_block(self.wing_block(flap_deg), i_n_rad)

    def htail_CL(self, cos_a, sin_a, de_rad):
        """C_L of the horizontal stabilizer: sum_j (de / de_ref)^j F_j(alpha_H), de in rad."""
        basis = harmonics_of(cos_a, sin_a, self._k_htail)
        x = de_rad / self._htail_de_ref_rad
        out = series(self._htail_terms[-1], basis)
        for term in reversed(self._htail_terms[:-1]):  # Horner in x, as for C_m
            out = out * x + series(term, basis)
        return out

    def htail_CD(self, cos_a, sin_a):
        """C_D of the horizontal stabilizer at zero elevator (the paper's model leaves tail drag out)."""
        return series(self._htail_cd, harmonics_of(cos_a, sin_a, self._k_htail))

    def at_alpha_deg(
        self, curve: str, alpha_deg, *, flap_deg: float = 0.0, i_n_deg: float = 90.0, de_deg: float = 0.0
    ) -> np.ndarray:
        """Numpy convenience for tests and figures: one curve at alpha in degrees.

        curve: fuselage_L, fuselage_D, fuselage_M, wing_CL, wing_CD, htail_CL or htail_CD.
        """
        a = np.radians(np.asarray(alpha_deg, dtype=float))
        c, s = np.cos(a), np.sin(a)
        evaluators = {
            "fuselage_L": lambda: self.fuselage(c, s)[0],
            "fuselage_D": lambda: self.fuselage(c, s)[1],
            "fuselage_M": lambda: self.fuselage(c, s)[2],
            "wing_CL": lambda: self.wing_CL_CD(c, s, math.radians(i_n_deg), flap_deg)[0],
            "wing_CD": lambda: self.wing_CL_CD(c, s, math.radians(i_n_deg), flap_deg)[1],
            "htail_CL": lambda: self.htail_CL(c, s, math.radians(de_deg)),
            "htail_CD": lambda: self.htail_CD(c, s),
        }
        if curve not in evaluators:
            raise KeyError(f"unknown curve {curve!r}; choose from {sorted(evaluators)}")
        return np.asarray(evaluators[curve]())
