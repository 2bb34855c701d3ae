"""Every ray point checked against the landing margin: just inside the boundary unsafe, just outside safe.

A verified ray point is the lowest verified rho the search found, which may sit on a worse branch (a long
flight that flies on, where a short landing from nearer exists) or rest on an unproven infeasibility. The margin
answers both: m at rho (1 - eps) must be > 0 (the start just inside is unsafe) and m at rho (1 + eps) <= 0 (just
outside is safe). A safe start just inside means the boundary lies nearer: the ray is solved again from that
start's safe landing (on a lower branch); a point that stays inconsistent is flagged (`not_boundary`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

from model.ocp.driver import SolverOptions
from model.ocp.problem import Conditions, Structure, start_on_ray
from model.ocp.reference import Check, margin_check
from model.ocp.result import PointResult
from model.ocp.solve import PointOptions, Start, solve_point
from model.params import Vehicle

EPSILON = 0.02  # the relative step along the ray either side of a point
# How far past 0 a margin must be to contradict the point: the NLP's own tolerance, far below what 2 % of rho
# moves the margin anywhere but in a diagram a few feet wide (12,000 lb OEI: 1e-3 over the whole diagram).
TOLERANCE = 1e-5


@dataclass
class BoundaryCheck:
    """The margins either side of a point (NaN where the margin did not verify) and the verdict: True when
    inside > 0 and outside <= 0, False when a verified margin contradicts it, None when either did not verify."""

    margin_inside: float
    margin_outside: float
    consistent: bool | None
    inside: Check | None = None


def _side(vehicle: Vehicle, cond: Conditions, structure: Structure, result: PointResult, rho: float) -> Check:
    V_kn, h_ft = start_on_ray(vehicle, cond, rho)
    if h_ft <= 0.0:  # below the ground: nothing to check there
        return Check(h_ft, V_kn, None, "not_run", math.nan)
    near = Check(result.h0_ft, result.V0_kn, True, result.status, result.tf_s, warm=result.warm)
    conditions = {k: getattr(cond, k) for k in ("rate_scale", "i_n0_deg", "tf_min_s", "tf_max_s")}
    # Warm from the point's own landing only: the relaxed problem leaves that landing's family freely (from the
    # 28-40 s flights of issue 18's three cases it finds the 6-8 s landings that the cold starts find), at a
    # fifth of the cost of every cold start on every point.
    # On the mesh the point passed on: the margin then discretizes the same problem, and at rho itself it is 0.
    # Warm-started as the ray solves are (SolverOptions.warm_mult_bound_push): a start 2 % off the landing's.
    return margin_check(vehicle, cond.case, h_ft, max(V_kn, 0.0), result.warm.structure, cond.delay_s, (near,),
                        cold=False, clustered=False, mult_bound_push=SolverOptions().warm_mult_bound_push,
                        **conditions)


def check_boundary(vehicle: Vehicle, cond: Conditions, structure: Structure, result: PointResult,
                   epsilon: float = EPSILON) -> BoundaryCheck:
    """The margins at rho (1 -+ epsilon) of a verified ray point, each warm from the point's own landing."""
    if result.status != "verified" or not result.rho > 1e-6 or result.warm is None:
        return BoundaryCheck(math.nan, math.nan, None)
    inside = _side(vehicle, cond, structure, result, result.rho * (1.0 - epsilon))
    outside = _side(vehicle, cond, structure, result, result.rho * (1.0 + epsilon))

    def value(c: Check) -> float:
        return c.margin if c.safe is not None else math.nan

    if inside.safe is None or outside.safe is None:
        contradicted = (inside.safe is not None and value(inside) <= -TOLERANCE
                        or outside.safe is not None and value(outside) > TOLERANCE)
        verdict = False if contradicted else None
    else:
        verdict = value(inside) > -TOLERANCE and value(outside) <= TOLERANCE
    return BoundaryCheck(value(inside), value(outside), verdict, inside)


def checked_point(vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions,
                  starts: tuple[Start, ...] = (), epsilon: float = EPSILON) -> PointResult:
    """solve_point, then the margin either side; where the start just inside is safe, the ray solved again from
    that start's landing, kept when it verifies at a lower rho (result.start names the 'margin' start). The
    result carries margin_inside, margin_outside and not_boundary (the check contradicted, after any re-solve)."""
    return confirmed(vehicle, cond, structure, options, solve_point(vehicle, cond, structure, options, starts=starts),
                     epsilon)


def confirmed(vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions,
              result: PointResult, epsilon: float = EPSILON) -> PointResult:
    """A solved point checked against the margin either side, and solved again where it is not on the boundary
    (checked_point's second half, for a point solved elsewhere)."""
    start = time.perf_counter()
    spent = result.check_s
    check = check_boundary(vehicle, cond, structure, result, epsilon)
    if check.consistent is False and check.inside is not None and check.inside.safe:
        landing = check.inside.landing()
        w = landing.w.copy()
        w[-1] = result.rho * (1.0 - epsilon)  # the same landing, as a start on this ray
        again = solve_point(vehicle, cond, structure, dataclasses.replace(options, neighbours_only=True),
                            starts=(Start("margin", dataclasses.replace(landing, w=w)),))
        if again.status == "verified" and again.rho < result.rho:
            again.improved = True
            again.attempts = result.attempts + again.attempts
            again.iterations += result.iterations
            result = again
            check = check_boundary(vehicle, cond, structure, result, epsilon)
    result.margin_inside, result.margin_outside = check.margin_inside, check.margin_outside
    result.not_boundary = check.consistent is False
    result.check_s = spent + time.perf_counter() - start
    return result
