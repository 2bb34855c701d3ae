"""The reference point (V_c, h_c) of eq. 41, found as the paper places it: in the middle of the unsafe hover
interval [low hover, high hover], by hover checks (is a start in hover at height h safe?) and bracketing."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from model.ocp.problem import Conditions, Structure
from model.ocp.result import WarmStart
from model.ocp.solve import PointOptions, Start, solve_fixed_start, solve_point
from model.params import Vehicle

# Statuses of a reference search. hover: an unsafe hover interval exists; off_hover: hover is safe at every
# height tried, but a start at a small speed is not (h_c, V_c there); no_region: no unsafe start was found.
REFERENCE_STATUSES = ("hover", "off_hover", "no_region")


@dataclass(frozen=True)
class ReferenceSearch:
    """Where to look: a scan of heights (ft, ascending), refined by bisection to `tolerance_ft`; the speeds (kn)
    of the small-speed lines tried when hover is safe everywhere."""

    heights_ft: tuple[float, ...] = (4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0)
    tolerance_ft: float = 1.0
    speeds_kn: tuple[float, ...] = (5.0, 10.0, 20.0)
    check_max_iter: int = 150  # IPOPT iterations per attempt of a fixed-start check
    # Where no scanned height proves safe above the unsafe ones: the rays of the continuation to the high end.
    continuation_kappas_deg: tuple[float, ...] = (45.0, 65.0, 80.0, 85.0, 89.0)
    family_tf_ratio: float = 1.5


@dataclass(frozen=True)
class Branch:
    """What the checks and rays of one end of the search fly with: the structure and the pilot delay (s). A
    delay rule gives the upper branch (the high end) a longer delay than the lower (certification practice:
    1 s high up, none near the ground)."""

    structure: Structure
    delay_s: float


@dataclass
class Check:
    """One fixed start: level flight at (V_kn, h_ft) at the failure; safe if a verified safe landing exists."""

    h_ft: float
    V_kn: float
    safe: bool
    status: str
    tf_s: float
    warm: WarmStart | None = field(default=None, repr=False)  # the landing's solution, if one converged


@dataclass
class ReferencePoint:
    status: str
    h_c_ft: float = float("nan")
    V_c_kn: float = 0.0
    h_low_ft: float = float("nan")  # the unsafe interval at V_c: [h_low, h_high]
    h_high_ft: float = float("nan")
    open_top: bool = False  # unsafe at the highest height scanned: h_high is a lower bound
    checks: list[Check] = field(default_factory=list)


def start_is_safe(vehicle: Vehicle, case: str, h_ft: float, V_kn: float, structure: Structure,
                  options: PointOptions | None = None, delay_s: float = 0.0, **conditions) -> Check:
    """The hover check (V_kn = 0) or its small-speed twin: the ray problem with rho fixed at 0 from (V, h)."""
    cond = Conditions(case=case, kappa_deg=90.0, h_c_ft=h_ft, V_c_kn=V_kn, delay_s=delay_s, **conditions)
    options = options or PointOptions()
    # A high start descends for long (autorotation sinks at 25-50 ft/s): a flight-time guess of that order.
    long_tf = min(round(2.0 + h_ft / 25.0, 1), 0.9 * cond.tf_max_s)
    if options.tf_guesses_s and long_tf > max(options.tf_guesses_s):
        options = dataclasses.replace(options, tf_guesses_s=(*options.tf_guesses_s, long_tf))
    r = solve_fixed_start(vehicle, cond, structure, 0.0, options)
    safe = r.status == "verified"
    return Check(h_ft, V_kn, safe, r.status, r.tf_s, r.warm)


def find_reference(vehicle: Vehicle, case: str, structure: Structure, options: PointOptions | None = None,
                   search: ReferenceSearch | None = None, delay_s: float = 0.0, upper: Branch | None = None,
                   **conditions) -> ReferencePoint:
    """h_c in the middle of the unsafe hover interval; where hover is safe at every height, the same along the
    first small-speed line that has an unsafe interval (V_c there); else no region.

    A scan finds one unsafe height h_u (from the middle of the scan outward); each end is bracketed by the
    scan (the nearest safe height above and below h_u: unsafe at h_u, safe there), then found exactly by the
    boundary-point problem on the vertical ray from h_u (kappa = +-90 deg) started from the safe end's landing,
    which lies on that ray. Unsafe down to the lowest height scanned, a start 1 ft up decides: safe, it brackets
    the low end; unsafe, the interval reaches the ground (h_low = 0). With no safe height above h_u (AEI: long
    descents from high up do not verify on a coarse mesh) the high end is found by continuation in kappa up to
    89 deg; where that chain breaks, its last verified point is a lower bound of h_high (open_top).

    `upper`, where given (a delay rule), moves the high end to the upper branch's delay: the unsafe hover
    interval is then [low end at `delay_s`, high end at the upper delay], the ends the rays of each branch meet
    at kappa = -+90 deg. h_c stays in the middle of the interval at `delay_s`, unsafe at both delays (a delay
    only takes landings away), so that the rays of both branches start from an unsafe point. The upper walk
    starts above the high end at `delay_s` (unsafe below it at the longer delay too).
    """
    checks: list[Check] = []
    options, search = options or PointOptions(), search or ReferenceSearch()
    # A fixed start near the boundary is nearly feasible, and proving it infeasible can take IPOPT thousands of
    # iterations; capped, an unproven check counts as unsafe (the interval errs on the large side).
    fixed = dataclasses.replace(options, branch_search=False, exhaustive=False,
                                solver=dataclasses.replace(options.solver, max_iter=search.check_max_iter))
    ray = dataclasses.replace(options, branch_search=True, exhaustive=True)  # an end is worth every start
    heights = sorted(search.heights_ft)
    for V in (0.0, *search.speeds_kn):
        here = Branch(structure, delay_s)
        check, verdicts = _checker(vehicle, case, V, here, fixed, conditions, checks)
        h_u = next((h for h in _middle_out(search.heights_ft) if not check(h).safe), None)
        if h_u is None:
            continue
        # Walk out from h_u to the nearest safe height each way (a landing that converged but failed its check at
        # this mesh also ends the walk: it starts the ray); the last unsafe height is where the ray starts.
        base_hi, safe_above = _walk_up(heights, h_u, check)
        base_lo, safe_below = h_u, None
        for h in [h for h in heights if h < h_u][::-1] + [1.0]:
            c = check(h)
            if c.safe:
                safe_below = c
                break
            base_lo = h

        def end(bracket: Check, kappa: float, h_u: float = h_u, V: float = V, branch: Branch = here) -> float:
            """The end bracketed by a verified safe start: the ray from the last unsafe height, warm from it."""
            w = bracket.warm.w.copy()
            w[-1] = abs(bracket.h_ft - h_u) / vehicle["R_ft"]  # the same landing, as a start on this ray
            start = Start("bracket", dataclasses.replace(bracket.warm, w=w))
            cond = Conditions(case=case, kappa_deg=kappa, h_c_ft=h_u, V_c_kn=V, delay_s=branch.delay_s,
                              **conditions)
            r = solve_point(vehicle, cond, branch.structure, ray, starts=(start,))
            return r.h0_ft if r.status == "verified" else bracket.h_ft

        def high_end(base_hi: float, safe_above: Check | None, verdicts: dict, branch: Branch = here,
                     h_u: float = h_u, V: float = V) -> tuple[float, bool]:
            if safe_above is not None and safe_above.safe:
                return end(safe_above, 89.0, base_hi, branch=branch), True
            # No height of the scan proved safe above h_u: a long descent from high up fails its check on this
            # mesh (a check capped unproven only counts as unsafe). The ray problem itself then, by continuation
            # in kappa from the highest height proven unsafe.
            base = max((h for h, c in verdicts.items() if h <= base_hi and c.status == "infeasible"), default=h_u)
            return _continued_end(vehicle, case, branch.structure, ray, search, base, V, branch.delay_s,
                                  conditions)

        h_high, exact = high_end(base_hi, safe_above, verdicts)
        h_low = end(safe_below, -89.0, base_lo) if safe_below is not None else 0.0
        h_c = 0.5 * (h_low + _within_scan(h_high, heights))
        if upper is not None and upper != here:
            check_up, up_verdicts = _checker(vehicle, case, V, upper, fixed, conditions, checks)
            base_up, safe_up = _walk_up(heights, max([h for h in heights if h <= h_high] + [h_u]), check_up)
            h_high, exact = high_end(base_up, safe_up, verdicts | up_verdicts, upper)
        open_top = not (exact and h_high <= heights[-1])  # also NaN: no safe start found above
        h_high = _within_scan(h_high, heights)
        return ReferencePoint("hover" if V == 0.0 else "off_hover", h_c, V, h_low, h_high, open_top, checks)
    return ReferencePoint("no_region", checks=checks)


def _within_scan(h_ft: float, heights: list[float]) -> float:
    """A high end at most the top of the scan (also for NaN: no safe start found above)."""
    return heights[-1] if math.isnan(h_ft) or h_ft > heights[-1] else h_ft


def _walk_up(heights: list[float], h_u: float, check) -> tuple[float, Check | None]:
    """Up the scan from the unsafe h_u: (the last unsafe height, the first start above it that is safe or at
    least converged)."""
    base = h_u
    for h in (h for h in heights if h > h_u):
        c = check(h)
        if c.safe or c.warm is not None:
            return base, c
        base = h
    return base, None


def _checker(vehicle: Vehicle, case: str, V: float, branch: Branch, fixed: PointOptions, conditions: dict,
             checks: list[Check]):
    """Cached hover (or small-speed) checks on one branch (each joins `checks`), and their verdicts."""
    verdicts: dict[float, Check] = {}

    def check(h: float) -> Check:
        if h not in verdicts:
            verdicts[h] = start_is_safe(vehicle, case, h, V, branch.structure, fixed, branch.delay_s, **conditions)
            checks.append(verdicts[h])
        return verdicts[h]
    return check, verdicts


def _continued_end(vehicle: Vehicle, case: str, structure: Structure, ray: PointOptions, search: ReferenceSearch,
                   base_ft: float, V: float, delay_s: float, conditions: dict) -> tuple[float, bool]:
    """The high end by continuation in kappa from (V, base_ft): each ray warm from the one before, up to 89 deg.
    Returns (h_high, exact): exact when the 89 deg ray verified on the same family; else the highest verified
    point before the chain broke, a lower bound of the high hover (the upper boundary falls as the speed grows).
    A flight time that jumps by more than `family_tf_ratio` between steps is another family of landings (a long
    descent that flies on), not the continuation of this one: the chain stops there."""
    prev = None
    for kappa in search.continuation_kappas_deg:
        cond = Conditions(case=case, kappa_deg=kappa, h_c_ft=base_ft, V_c_kn=V, delay_s=delay_s, **conditions)
        starts = (Start("prev", prev.warm),) if prev is not None else ()
        options = dataclasses.replace(ray, exhaustive=False, neighbours_only=bool(starts))
        r = solve_point(vehicle, cond, structure, options, starts=starts)
        if r.status != "verified" or (prev is not None and r.tf_s > search.family_tf_ratio * prev.tf_s):
            break
        prev = r
    else:
        return prev.h0_ft, True
    return (prev.h0_ft, False) if prev is not None else (float("nan"), False)


def _middle_out(heights: tuple[float, ...]) -> list[float]:
    """The scan in the order most likely to meet an unsafe height first: from the middle outward."""
    hs = sorted(heights)
    mid = len(hs) // 2 - 1
    order = sorted(range(len(hs)), key=lambda i: (abs(i - mid), -i))
    return [hs[i] for i in order]


DENSE_HEIGHTS_FT = tuple(float(round(4.0 * 2 ** (k / 2), 1)) for k in range(17))  # 4 ... 1024 ft, ratio sqrt 2


@dataclass
class SafeWeight:
    """The weight at which the unsafe hover interval closes (the H-V diagram shrinks to a point): below it a
    vertical operation survives the failure at every hover height. bracket_lb: [every hover height safe,
    some hover height unsafe]; evidence: the hover checks at each end (and every weight tried)."""

    weight_lb: float
    bracket_lb: tuple[float, float]
    status: str  # bracketed | safe_throughout (no unsafe hover up to the top weight) | unsafe_throughout
    evidence: dict[float, list[Check]] = field(default_factory=dict)


def has_unsafe_hover(vehicle: Vehicle, case: str, structure: Structure, options: PointOptions | None = None,
                     search: ReferenceSearch | None = None, delay_s: float = 0.0, **conditions) -> list[Check]:
    """The hover checks of a middle-out scan up to the first unsafe height (all safe: the list's last is
    safe)."""
    options, search = options or PointOptions(), search or ReferenceSearch()
    fixed = dataclasses.replace(options, branch_search=False, exhaustive=False,
                                solver=dataclasses.replace(options.solver, max_iter=search.check_max_iter))
    checks = []
    for h in _middle_out(search.heights_ft):
        checks.append(start_is_safe(vehicle, case, h, 0.0, structure, fixed, delay_s, **conditions))
        if not checks[-1].safe:
            break
    return checks


def safe_weight(vehicle: Vehicle, case: str, structure: Structure, low_lb: float, high_lb: float,
                tolerance_lb: float = 25.0, options: PointOptions | None = None,
                search: ReferenceSearch | None = None, delay_s: float = 0.0, **conditions) -> SafeWeight:
    """Bisection on weight for the safe-VTOL weight: at `low_lb` every hover height should be safe, at
    `high_lb` some should not; each weight is judged by hover checks (has_unsafe_hover). Near that weight the
    unsafe interval is a few feet wide, so the default scan is twice as dense as the reference search's."""
    search = search or ReferenceSearch(heights_ft=DENSE_HEIGHTS_FT)
    evidence: dict[float, list[Check]] = {}

    def unsafe(weight: float) -> bool:
        checks = has_unsafe_hover(vehicle.with_weight(weight), case, structure, options, search, delay_s,
                                  **conditions)
        evidence[weight] = checks
        return not checks[-1].safe

    if unsafe(low_lb):
        return SafeWeight(low_lb, (float("nan"), low_lb), "unsafe_throughout", evidence)
    if not unsafe(high_lb):
        return SafeWeight(high_lb, (high_lb, float("nan")), "safe_throughout", evidence)
    lo, hi = low_lb, high_lb
    while hi - lo > tolerance_lb:
        mid = 0.5 * (lo + hi)
        if unsafe(mid):
            hi = mid
        else:
            lo = mid
    return SafeWeight(0.5 * (lo + hi), (lo, hi), "bracketed", evidence)
