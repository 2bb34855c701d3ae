"""Hover ceilings: the pressure altitude where hover power required meets both engines' power available."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from model.atmosphere import (
    LAPSE_K_PER_FT,
    OAT_RANGE_C,
    PRESSURE_ALTITUDE_RANGE_FT,
    Ambient,
    at_ambient,
    isa_temperature_c,
    power_available_aeo_hp,
)
from model.params import Vehicle
from model.roots import brentq
from model.trim import OUT_OF_GROUND_EFFECT_FT, trim

# TM-81244 and TM X-62407 Figs. 5.1.1-5.1.2 quote hover ceilings at takeoff power with thrust = weight: the model's
# hover trim (u = 0, nacelles vertical, its download included) at the weight, against power_available_aeo_hp.
HOVER_NACELLE_DEG = 90.0
# IGE wheel height unless asked: TM-81244 Fig. 12 does not state one; 5 ft is the customary hover-IGE height of
# US helicopter performance charts (a hover taxi height), a setting to state, not a datum.
DEFAULT_WHEEL_HEIGHT_FT = 5.0
ALTITUDE_TOL_FT = 1.0
POWER_AVAILABLE = ("both engines at the takeoff rating (P_takeoff_hp each), lapsed to the ambient condition "
                   "by the engine model (model/atmosphere.py), at most the all-engines drive limit P_drive_AEO_hp")


class CeilingError(ValueError):
    """A ceiling that cannot be asked (an impossible day), with the one-line message shown to the user."""


@dataclass(frozen=True)
class Day:
    """The day of a ceiling: a fixed outside air temperature at every altitude (a '95 F day'), or the ISA day
    shifted by isa_dev_c (0: the standard day)."""

    oat_c: float | None = None
    isa_dev_c: float = 0.0

    def at(self, pressure_altitude_ft: float) -> Ambient:
        if self.oat_c is not None:
            return Ambient(pressure_altitude_ft, self.oat_c)
        return Ambient.standard(pressure_altitude_ft, self.isa_dev_c)

    def describe(self) -> str:
        if self.oat_c is not None:
            return f"OAT {self.oat_c:g} C at every altitude"
        return "ISA" if self.isa_dev_c == 0 else f"ISA{self.isa_dev_c:+g} C"


def hover_power_margin_hp(vehicle: Vehicle, day: Day, pressure_altitude_ft: float,
                          wheel_height_ft: float = OUT_OF_GROUND_EFFECT_FT) -> float:
    """Power required to hover minus power available, hp, at a pressure altitude (vehicle: its file's values)."""
    at = at_ambient(vehicle, day.at(pressure_altitude_ft))
    point = trim(at, 0.0, HOVER_NACELLE_DEG, height_ft=wheel_height_ft)
    if point.status != "trimmed":
        # No hover trim (thrust beyond the rotor's limit): as if no power sufficed, so the root lies lower.
        return math.inf
    return point.power_required_hp - power_available_aeo_hp(at)


def hover_ceiling_ft(vehicle: Vehicle, day: Day = Day(), wheel_height_ft: float = OUT_OF_GROUND_EFFECT_FT
                     ) -> float | None:
    """The pressure altitude (ft) where hover power required equals power available; None when hover is not
    possible even at the lowest altitude of the model's atmosphere; its top (the tropopause) when possible
    there. Power required rises and power available falls with altitude, so the root is unique."""
    if vehicle.ambient is not None:
        raise CeilingError("ceiling: give the vehicle's file values (the ceiling sets the ambient itself)")
    lo, hi = _altitude_range(day)

    def margin(h: float) -> float:
        return hover_power_margin_hp(vehicle, day, h, wheel_height_ft)

    m_lo, m_hi = margin(lo), margin(hi)
    if m_lo > 0:
        return None
    if m_hi <= 0:
        return hi

    def finite(h: float) -> float:  # brentq needs finite values: no trim counts as a large deficit
        m = margin(h)
        return m if math.isfinite(m) else 1e6

    return float(brentq(finite, lo, hi, xtol=ALTITUDE_TOL_FT, maxiter=100))


def _altitude_range(day: Day) -> tuple[float, float]:
    """The pressure altitudes of the model's atmosphere where the day's temperature is within its range (an
    ISA+40 day is hotter than any recorded air at sea level; an ISA-60 day colder aloft)."""
    lo, hi = PRESSURE_ALTITUDE_RANGE_FT
    if day.oat_c is not None:
        Ambient(0.0, day.oat_c)  # refuses an impossible temperature (AmbientError)
        return lo, hi
    t_lo, t_hi = OAT_RANGE_C
    # ISA temperature falls linearly: t(h) = 15 - L h; keep t(h) + dev within [t_lo, t_hi]
    per_ft = LAPSE_K_PER_FT
    lo = max(lo, (isa_temperature_c(0.0) + day.isa_dev_c - t_hi) / per_ft)
    hi = min(hi, (isa_temperature_c(0.0) + day.isa_dev_c - t_lo) / per_ft)
    if lo >= hi:
        raise CeilingError(f"isa_dev_c: {day.isa_dev_c:g} C puts every altitude outside the model's temperatures "
                           f"[{t_lo:g}, {t_hi:g}] C")
    return lo, hi


@dataclass(frozen=True)
class Ceilings:
    """Hover ceilings out of and in ground effect at one weight and day (None: no hover at any altitude)."""

    oge_ft: float | None
    ige_ft: float | None
    wheel_height_ft: float
    weight_lb: float
    day: str
    ground_effect: bool  # whether the vehicle models it (off: ige_ft equals oge_ft by construction)
    power_available: str = POWER_AVAILABLE

    def to_dict(self) -> dict:
        return asdict(self)


def hover_ceilings(vehicle: Vehicle, weight_lb: float | None = None, day: Day = Day(),
                   wheel_height_ft: float = DEFAULT_WHEEL_HEIGHT_FT) -> Ceilings:
    """OGE and IGE (at wheel_height_ft) hover ceilings of a vehicle (its file's values) at a weight."""
    v = vehicle if weight_lb is None else vehicle.with_weight(weight_lb)
    return Ceilings(hover_ceiling_ft(v, day), hover_ceiling_ft(v, day, wheel_height_ft), wheel_height_ft,
                    float(v["weight_lb"]), day.describe(), v.features().ground_effect)


def calibrated_lapse(vehicle: Vehicle, name: str, ceiling_ft: float, day: Day, bracket=(0.0, 20.0)) -> float:
    """The engine-lapse constant `name` (engine_lapse_hot or engine_lapse_cold) with which the vehicle's OGE
    hover ceiling on `day` is ceiling_ft: a one-unknown root, for the constant that alone acts on that day (the
    hot slope above the standard temperature, the cold one below it)."""
    theta = day.at(ceiling_ft).theta
    if (name == "engine_lapse_hot") != (theta >= 1.0):
        raise CeilingError(f"{name}: does not act at {ceiling_ft:g} ft on that day (theta {theta:.3f})")

    def miss(k: float) -> float:
        return hover_power_margin_hp(vehicle.with_overrides({name: k}, origin="calibration"), day, ceiling_ft)

    return float(brentq(miss, *bracket, xtol=1e-6))
