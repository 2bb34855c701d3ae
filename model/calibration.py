"""Calibration of the c.g. station against trim targets (the paper's Table 1), within the c.g. envelope."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from scipy.optimize import minimize_scalar

from model.params import Vehicle
from model.trim import TrimPoint, trim_sweep

# Errors are weighted by the acceptance tolerances, so the optimum balances them as the issue judges them.
WEIGHTS = {"theta_deg": 1.0, "stick": 0.10, "w_kn": 0.5}


@dataclass
class Calibration:
    cg_SL_in: float
    cost: float
    points: list[TrimPoint]


def deviations(points: Sequence[TrimPoint], rows: Sequence[dict]) -> list[dict[str, float]]:
    """Per row: ours minus target for theta, stick and w, and the relative thrust difference."""
    out = []
    for p, r in zip(points, rows):
        out.append({
            "speed_kn": p.speed_kn,
            "theta_deg": p.theta_deg - r["theta_deg"],
            "stick": p.stick - r["stick"],
            "w_kn": p.w_kn - r["w_kn"],
            "thrust_rel": p.thrust_total_lb / r["thrust_total_lb"] - 1.0,
        })
    return out


def calibrate_cg(vehicle: Vehicle, rows: Sequence[dict], i_n_deg: float = 90.0,
                 envelope_in: tuple[float, float] = (292.0, 302.0)) -> Calibration:
    """The c.g. station (inside the TM X-62407 envelope, FS 292-302 at 13,000 lb) that best fits the rows.

    Hover pitch and stick are set by the pitching-moment balance, i.e. mostly by the pivot - c.g. offset l_R,
    which is why the c.g. station is the calibrated quantity.
    """
    speeds = [r["speed_kn"] for r in rows]

    def cost(cg: float) -> float:
        pts = trim_sweep(vehicle.with_overrides({"cg_SL_in": cg}, origin="calibration"), speeds, i_n_deg)
        return sum((d[k] / w) ** 2 for d in deviations(pts, rows) for k, w in WEIGHTS.items())

    best = minimize_scalar(cost, bounds=envelope_in, method="bounded", options={"xatol": 0.01})
    cg = float(best.x)
    points = trim_sweep(vehicle.with_overrides({"cg_SL_in": cg}, origin="calibration"), speeds, i_n_deg)
    return Calibration(cg, float(best.fun), points)
