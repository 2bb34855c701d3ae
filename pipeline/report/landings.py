"""The optimal landings from a diagram's characteristic points, solved at those points (not the nearest rays').

The high hover, the knee and the low hover are each the boundary point of one ray from the diagram's reference
point: kappa = +90 deg, the knee's own angle (the boundary group's knee_kappa_deg) and -90 deg. Each is solved
as `hv point` solves one point, with the vehicle and the problem options the store recorded, so the landing
starts where the figure says the point is. Where that cannot be done faithfully (no recorded vehicle, other
air than the standard day, a delay rule, a variant) or a solve does not verify, the caller draws the nearest
rays' stored landings instead and says so.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
import xarray as xr

from pipeline.report.vehicles import recorded

ROLE_KAPPA = {"high hover": 90.0, "low hover": -90.0}  # the knee's angle is the diagram's own
AMBIENT = ("pressure_altitude_ft", "oat_c", "isa_dev_c")


def solved_landings(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping, variables: tuple[str, ...]) -> dict | None:
    """{role: {"kappa", "V0", "h0", variable: node values}} for the three characteristic points of the diagram
    `sel`, each solved at its point; None where they cannot be solved faithfully or one does not verify."""
    from model.ocp.problem import Conditions, Structure
    from model.ocp.solve import PointOptions, solve_point

    vehicle, _, _ = recorded(ds.attrs, None)
    unsupported = any(a in ds.coords for a in AMBIENT) or "pilot_delay_s" in ds.coords or any(
        d in ds.dims for d in ("sample", "perturbation"))
    if vehicle is None or unsupported:
        return None
    problem = json.loads(ds.attrs.get("spec", "{}")).get("problem", {})
    one = ds[["h_c_ft", "V_c_kn"]].sel(dict(sel)).squeeze()
    h_c, V_c = float(one["h_c_ft"]), float(one["V_c_kn"])
    knee = float(bds["knee_kappa_deg"].sel(dict(sel)).squeeze())
    if not (np.isfinite(h_c) and np.isfinite(V_c) and np.isfinite(knee)):
        return None
    vehicle = vehicle.with_weight(float(sel["weight_lb"])).with_overrides(
        {"Omega_bar_min": float(sel["omega_min"])}, origin="the store's omega_min")
    nacelle = problem.get("nacelle_at_failure_deg", 90.0)
    delay = float(sel.get("delay_s", 0.0))
    structure = Structure(nodes=int(sel["nodes"]), delay_nodes=int(problem.get("delay_nodes", 4)) if delay > 0 else 0,
                          constant_nacelle=bool(problem.get("constant_nacelle", False)))
    out = {}
    for role, kappa in (("high hover", ROLE_KAPPA["high hover"]), ("knee", knee),
                        ("low hover", ROLE_KAPPA["low hover"])):
        cond = Conditions(case=str(sel["case"]), kappa_deg=kappa, h_c_ft=h_c, V_c_kn=V_c, delay_s=delay,
                          rate_scale=float(problem.get("rate_scale", 1.0)),
                          i_n0_deg=None if nacelle == "free" else float(nacelle),
                          tf_max_s=float(problem.get("tf_max_s", 30.0)))
        r = solve_point(vehicle, cond, structure, PointOptions())
        if r.status != "verified" or r.trajectory is None:
            return None
        out[role] = {"kappa": kappa, "V0": float(r.V0_kn), "h0": float(r.h0_ft),
                     **{v: np.asarray(getattr(r.trajectory, v), float) for v in variables}}
    return out
