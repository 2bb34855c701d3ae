"""The reference point (V_c, h_c) of eq. 41 and the safe-VTOL weight, both found on the landing margin m(V, h)
(margin.py): the unsafe hover interval is where m(0, h) > 0, its ends are the roots of m(0, h), and the safe-VTOL
weight is the root in W of max_h m(0, h; W). Every verdict rests on a verified margin, never on a solver failing."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from model.normalization import NU, NX, STATE_NAMES
from model.ocp.margin import (
    MARGIN_BOUNDS,
    SEARCH_MULT_BOUND_PUSH,
    MarginOptions,
    MarginResult,
    margin_structure,
    solve_margin,
)
from model.ocp.problem import Conditions, Structure
from model.ocp.result import WarmStart
from model.ocp.solve import PointOptions, Start, solve_point
from model.ocp.transcription import nlp_dimensions
from model.params import Vehicle
from model.roots import brentq

# Statuses of a reference search. hover: an unsafe hover interval exists; off_hover: hover is safe at every
# height tried, but a start at a small speed is not (h_c, V_c there); no_region: every start tried has a
# verified safe landing; unresolved: no verified unsafe start, and some start's margin did not verify.
REFERENCE_STATUSES = ("hover", "off_hover", "no_region", "unresolved")


@dataclass(frozen=True)
class ReferenceSearch:
    """Where to look: margins at a scan of heights (ft, ascending), the ends of the unsafe interval found as
    roots of the margin to `tolerance_ft`; the speeds (kn) of the small-speed lines tried when hover is safe at
    every height."""

    heights_ft: tuple[float, ...] = (4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0)
    tolerance_ft: float = 1.0
    speeds_kn: tuple[float, ...] = (5.0, 10.0, 20.0)
    check_max_iter: int = 300  # IPOPT iterations per margin attempt (an iteration cap, never a clock)
    # Where no scanned height has a verified safe margin above the unsafe ones: the rays of the continuation to
    # the high end.
    continuation_kappas_deg: tuple[float, ...] = (45.0, 65.0, 80.0, 85.0, 89.0)
    family_tf_ratio: float = 1.5
    # A line of starts with no unsafe one yet ends after two margins in a row on e's floor above its largest,
    # once the scan has reached this height (ft): the unsafe hover interval's low end lies below 40 ft in every
    # diagram measured (Figs. 4 and 7, the certification specs; docs/margin.md), so a line deeply safe up to
    # here and falling back to the floor has no interval above it.
    floor_stop_ft: float = 64.0


@dataclass(frozen=True)
class Branch:
    """What the checks and rays of one end of the search fly with: the structure and the pilot delay (s). A
    delay rule gives the upper branch (the high end) a longer delay than the lower (certification practice:
    1 s high up, none near the ground)."""

    structure: Structure
    delay_s: float


@dataclass
class Check:
    """One fixed start: level flight at (V_kn, h_ft) at the failure, judged by its landing margin. safe: m <= 0
    (a verified safe landing exists), False: m > 0 (verified), None: the margin did not verify (no verdict)."""

    h_ft: float
    V_kn: float
    safe: bool | None
    status: str
    tf_s: float
    margin: float = float("nan")
    warm: WarmStart | None = field(default=None, repr=False)  # the margin problem's solution, where verified
    iterations: int = 0
    every_cold: bool = False  # the verdict has seen every cold start (no warm start can have misled it)

    def landing(self) -> WarmStart | None:
        """The margin's landing as a start of the ray problem (primal only)."""
        if self.warm is None:
            return None
        return WarmStart(self.warm.structure, self.warm.w[:-1], None, None)


@dataclass
class ReferencePoint:
    status: str
    h_c_ft: float = float("nan")
    V_c_kn: float = 0.0
    h_low_ft: float = float("nan")  # the unsafe interval at V_c: [h_low, h_high]
    h_high_ft: float = float("nan")
    open_top: bool = False  # unsafe at the highest height scanned: h_high is a lower bound
    checks: list[Check] = field(default_factory=list)
    # How far the probes moved the ends (ft, every end together; _Scan.settle): 0 where every end stands as its
    # chain of warm starts found it. More than 0: near that end the margin has another family of landings, safe
    # where the chain's is not, and the answer rests on the landings the probe found (NaN: no end found).
    probe_shift_ft: float = float("nan")


# A warm start from a height more than this ratio away (a scan's doubling, Brent's first steps) is first moved to
# the new height: its height states scaled by h_new/h_old and its flight time by the square root (the time to fall
# a height at the steady sink and flare grows about as sqrt(h) over the scan's range). Across a doubling the warm
# margin from the unmoved neighbour took 40 iterations (median, benchmarks/bench_margin.py), from the moved one
# 12-13, with the same margins (docs/measurements.md, session 20).
PREDICT_RATIO = 1.25
# The probe of an end (_Scan.settle): the scan's own heights within this factor of the probed one lend it their
# landings (the two bracketing heights of a doubling scan); at most PROBE_MOVES moves of one end; each probe
# start capped as a primal-dual warm start is (MarginOptions.warm_max_iter), since a probe only looks for a safe
# landing near one it was given and never decides that a start is unsafe.
PROBE_SPAN = 2.0
PROBE_MOVES = 3
PROBE_MAX_ITER = 60


def predicted(warm: WarmStart, h_from_ft: float, h_to_ft: float) -> WarmStart:
    """A margin solution at h_from moved to a start at h_to (multipliers kept), where the heights differ by more
    than PREDICT_RATIO; else the solution as it is."""
    ratio = h_to_ft / h_from_ft if h_from_ft > 0 else 1.0
    M, n_w, _ = nlp_dimensions(warm.structure, margin=True)
    if 1.0 / PREDICT_RATIO <= ratio <= PREDICT_RATIO or len(warm.w) != n_w:
        return warm
    w = np.array(warm.w, float)  # a copy: the neighbour's solution stays as it is
    h = STATE_NAMES.index("h")
    xm = NX * M + NU * M + M + (M - 1)  # the layout of HermiteSimpson.w: X, C, V, Vm, Xm, tau_f, rho, e
    w[h:NX * M:NX] *= ratio
    w[xm + h:xm + NX * (M - 1):NX] *= ratio
    w[-3] *= math.sqrt(ratio)
    return WarmStart(warm.structure, w, warm.lam_x, warm.lam_g)


def _as_check(r: MarginResult, h_ft: float, V_kn: float) -> Check:
    return Check(h_ft, V_kn, r.safe, r.status, r.tf_s, r.margin, r.warm, r.iterations, r.every_cold)


def margin_check(vehicle: Vehicle, case: str, h_ft: float, V_kn: float, structure: Structure,
                 delay_s: float = 0.0, near: tuple[Check, ...] = (), max_iter: int = 300, cold: bool = True,
                 clustered: bool = True, mult_bound_push: float = SEARCH_MULT_BOUND_PUSH, predict: bool = False,
                 **conditions) -> Check:
    """m(V, h), warm from the nearby checks given. An unsafe answer from a warm start may sit on a worse local
    minimum than a fresh one: then (with `cold`) the cold starts run too and the lowest verified margin wins.
    `clustered`: on the structure's nodes clustered toward the failure (margin_structure); else on the structure
    as given (to compare with a ray solved on it). `mult_bound_push`: the warm starts' least bound multiplier
    (SEARCH_MULT_BOUND_PUSH for a search along a line of starts). `predict`: each nearby check's landing moved to
    this height first (predicted; the reference search's scan)."""
    structure = margin_structure(structure) if clustered else structure
    starts = tuple((f"near{k}", predicted(c.warm, c.h_ft, h_ft) if predict else c.warm)
                   for k, c in enumerate(near) if c.warm is not None)
    options = MarginOptions(max_iter=max_iter, multistart=not starts, until_safe=True,
                            warm_mult_bound_push=mult_bound_push)
    r = solve_margin(vehicle, case, V_kn, h_ft, structure, options, starts, delay_s, **conditions)
    if starts and cold and not (r.status == "verified" and r.safe) and not r.every_cold:
        cold = solve_margin(vehicle, case, V_kn, h_ft, structure, dataclasses.replace(options, multistart=True),
                            (), delay_s, **conditions)
        if cold.status == "verified" and not (r.status == "verified" and r.margin <= cold.margin):
            cold.iterations += r.iterations
            r = cold
        else:
            r.iterations += cold.iterations
        r.every_cold = True
    return _as_check(r, h_ft, V_kn)


def start_is_safe(vehicle: Vehicle, case: str, h_ft: float, V_kn: float, structure: Structure,
                  options: PointOptions | None = None, delay_s: float = 0.0, **conditions) -> Check:
    """The hover check (V_kn = 0) or its small-speed twin: the margin from every cold start."""
    return margin_check(vehicle, case, h_ft, V_kn, structure, delay_s, **conditions)


class _Scan:
    """The margins of one line of starts (speed V, one branch), each warm from the nearest evaluated height."""

    def __init__(self, vehicle: Vehicle, case: str, V: float, branch: Branch, conditions: dict,
                 checks: list[Check], max_iter: int, floor_stop_ft: float = math.inf):
        self.vehicle, self.case, self.V, self.branch = vehicle, case, V, branch
        self.floor_stop_ft = floor_stop_ft
        self.conditions, self.checks, self.max_iter = conditions, checks, max_iter
        self.verdicts: dict[float, Check] = {}
        self.confirmed: set[float] = set()  # heights whose verdict has seen every cold start

    def __call__(self, h: float, cold: bool = True) -> Check:
        if h not in self.verdicts:
            # The nearest verified margin on each side: near an end of the interval, one is safe and one unsafe,
            # and the lower of the two answers wins (a warm start may follow a worse local minimum). The safer
            # neighbour goes first, and a safe answer from it ends the check (MarginOptions.until_safe): the
            # unsafe neighbour's family would only lower a margin already safe, and a chain that keeps the safe
            # family's landings finds the same roots (within 0.13 ft on fig4, fig7 and the certification specs,
            # docs/measurements.md, session 18); taken in side order it followed worse minima (up to 7 ft). A
            # neighbour far away (a doubling) is moved to this height first (predicted).
            known = [c for c in self.verdicts.values() if c.warm is not None]
            near = tuple(sorted((n for n in (min((c for c in known if side * (c.h_ft - h) > 0),
                                                 key=lambda c: abs(c.h_ft - h), default=None) for side in (-1, 1))
                                 if n is not None), key=lambda c: c.margin))
            c = margin_check(self.vehicle, self.case, h, self.V, self.branch.structure, self.branch.delay_s,
                             near, self.max_iter, cold, predict=True, **self.conditions)
            self.verdicts[h] = c
            self.checks.append(c)
            if cold or not near or c.every_cold:  # margin_check ran every cold start
                self.confirmed.add(h)
        return self.verdicts[h]

    def probe(self, h: float, heights: list[float]) -> Check | None:
        """The margin at h from every verified landing of the scan's own heights near h (within a factor
        PROBE_SPAN), each as it is and moved to h (predicted): the chains of warm starts that reach h from them
        may follow different local minima, and a safe landing from any of them is a safe start. Safer ones
        first, up to the first safe one; the verdict at h becomes this one where its margin is lower."""
        own = [self.verdicts[x] for x in (1.0, *heights) if x in self.verdicts]
        near = sorted((c for c in own if c.warm is not None and max(h / c.h_ft, c.h_ft / h) <= PROBE_SPAN),
                      key=lambda c: c.margin)
        starts = []
        for c in near:
            for label, warm in ((f"h{c.h_ft:g}", c.warm), (f"h{c.h_ft:g}:moved", predicted(c.warm, c.h_ft, h))):
                if all(warm is not w for _, w in starts):
                    starts.append((label, warm))
        if not starts:
            return None
        options = MarginOptions(max_iter=PROBE_MAX_ITER, until_safe=True, fallback=False,
                                warm_mult_bound_push=SEARCH_MULT_BOUND_PUSH)
        r = solve_margin(self.vehicle, self.case, self.V, h, margin_structure(self.branch.structure), options,
                         tuple(starts), self.branch.delay_s, **self.conditions)
        c = _as_check(r, h, self.V)
        self.checks.append(c)
        old = self.verdicts.get(h)
        if old is None or old.safe is None or (c.safe is not None and c.margin < old.margin):
            self.verdicts[h] = c
        return self.verdicts[h]

    def settle(self, root: float, h_unsafe: float, heights: list[float], tolerance_ft: float) -> float:
        """An end found on one chain of warm starts, checked against the others: a margin one tolerance inside the
        interval, from every landing of the scan near it (probe). Where that start is safe, the chain missed a
        family of landings, and the end moves to the root between it and the unsafe bracket end (and is checked
        again): the end is where every family the probes see is unsafe."""
        for _ in range(PROBE_MOVES):
            inside = root + math.copysign(tolerance_ft, h_unsafe - root)
            if not min(root, h_unsafe) < inside < max(root, h_unsafe):
                return root
            c = self.probe(inside, heights)
            if c is None or not c.safe:
                return root
            moved = self.root(inside, h_unsafe, tolerance_ft)
            if moved is None:
                return inside
            root = moved
        return root

    def confirm(self, h: float) -> Check:
        """The verdict at h after every cold start too: an unsafe (or unverified) margin from a warm start may
        sit on a worse local minimum than a fresh start's; the lower verified margin wins (as margin_check)."""
        c = self.verdicts[h]
        if h in self.confirmed or c.safe:
            return c
        self.confirmed.add(h)
        fresh = margin_check(self.vehicle, self.case, h, self.V, self.branch.structure, self.branch.delay_s, (),
                             self.max_iter, **self.conditions)
        if fresh.safe is not None and not (c.safe is not None and c.margin <= fresh.margin):
            fresh.iterations += c.iterations
            self.checks[self.checks.index(c)] = self.verdicts[h] = fresh
        else:
            c.iterations += fresh.iterations
        return self.verdicts[h]

    def ascend(self, heights: list[float]) -> None:
        """The margins up the scan, stopping at the first verified safe height above an unsafe one: the unsafe
        hover interval is one interval (no start above a safe high hover is unsafe again). Each height starts warm
        from the one below; only the unsafe heights that bound the interval (its lowest and its highest, which
        bracket its ends) are confirmed from every cold start. Where one turns out safe the interval is smaller
        and its new bounding heights are confirmed in turn, or the scan goes on up."""
        while True:
            seen_unsafe, best, floor_run = False, None, 0
            for h in heights:
                c = self(h, cold=False)
                seen_unsafe = seen_unsafe or c.safe is False
                if seen_unsafe and c.safe:
                    break
                if c.safe is None:
                    continue
                # No unsafe start yet: two margins in a row on e's floor above the largest, from floor_stop_ft up,
                # end the line as in hover_peak (the interval is one interval, and its low end lies lower).
                best = c if best is None or c.margin > best.margin else best
                floor_run = floor_run + 1 if _on_floor(c) and c is not best else 0
                if floor_run >= 2 and h >= self.floor_stop_ft:
                    break
            unsafe = [h for h in self.scanned(heights) if self.verdicts[h].safe is not True]
            if not unsafe:
                return
            bounding = [h for h in dict.fromkeys((min(unsafe), max(unsafe))) if h not in self.confirmed]
            if not bounding:
                return
            for h in bounding:
                self.confirm(h)

    def scanned(self, heights: list[float]) -> list[float]:
        """The heights of the scan this line has a margin at."""
        return [h for h in heights if h in self.verdicts]

    def root(self, h_safe: float, h_unsafe: float, tolerance_ft: float) -> float | None:
        """The height between a verified safe and a verified unsafe start where m = 0 (Brent on margin solves
        warm from the nearest: the bracket's ends were checked from every start); None where a margin inside the
        bracket does not verify."""

        def m(h: float) -> float:
            c = self(float(h), cold=False)
            if c.safe is None:
                raise _Unresolved(h)
            return c.margin

        lo, hi = sorted((h_safe, h_unsafe))
        try:
            return float(brentq(m, lo, hi, xtol=0.25 * tolerance_ft, rtol=1e-6, maxiter=40))
        except _Unresolved:
            return None


def _on_floor(c: Check) -> bool:
    """The margin sits on e's floor (MARGIN_BOUNDS[0]): the start is safe by a whole scale or more."""
    return c.margin <= MARGIN_BOUNDS[0] + 1e-6


class _Unresolved(Exception):
    pass


def find_reference(vehicle: Vehicle, case: str, structure: Structure, options: PointOptions | None = None,
                   search: ReferenceSearch | None = None, delay_s: float = 0.0, upper: Branch | None = None,
                   **conditions) -> ReferencePoint:
    """h_c in the middle of the unsafe hover interval; where hover is safe at every height, the same along the
    first small-speed line that has an unsafe interval (V_c there); else no region.

    The margins along the scan (ascending, each warm from the one below) give the unsafe heights (m > 0,
    verified); the most unsafe is h_u. Each end is bracketed by the nearest verified safe height and the nearest
    unsafe height on that side, then found as the root of m (Brent, warm solves), and probed one tolerance inside
    from the landings of the scan's heights around it (_Scan.settle): where one of them gives a safe landing there,
    the chain followed a worse family of landings, and the end moves. Unsafe down to the lowest
    height scanned, a start 1 ft up decides: safe, it brackets the low end; unsafe, the interval reaches the
    ground (h_low = 0). With no verified safe height above (a long descent whose margin does not verify on this
    mesh), the high end is found by the ray problem in continuation in kappa up to 89 deg from the highest
    unsafe height; where that chain breaks, its last verified point is a lower bound of h_high (open_top).
    Where a root cannot be found (a margin inside the bracket does not verify) the ray from the unsafe end,
    warm from the safe end's landing, finds the end as before.

    `upper`, where given (a delay rule), moves the high end to the upper branch's delay: the unsafe hover
    interval is then [low end at `delay_s`, high end at the upper delay]. h_c stays in the middle of the interval
    at `delay_s`, unsafe at both delays (a delay only takes landings away).
    """
    checks: list[Check] = []
    options, search = options or PointOptions(), search or ReferenceSearch()
    # A fallback end is worth every start; its rays warm-start as the margins do (SEARCH_MULT_BOUND_PUSH).
    ray = dataclasses.replace(options, branch_search=True, exhaustive=True,
                              solver=dataclasses.replace(options.solver, warm_mult_bound_push=SEARCH_MULT_BOUND_PUSH))
    heights = sorted(search.heights_ft)
    unresolved = False
    shifts: list[float] = []
    for V in (0.0, *search.speeds_kn):
        here = Branch(structure, delay_s)
        scan = _Scan(vehicle, case, V, here, conditions, checks, search.check_max_iter, search.floor_stop_ft)
        scan.ascend(heights)
        unsafe = [h for h in scan.scanned(heights) if scan(h).safe is False]
        if not unsafe:
            unresolved = unresolved or any(scan(h).safe is None for h in scan.scanned(heights))
            continue
        h_u = max(unsafe, key=lambda h: scan(h).margin)
        below = [h for h in scan.scanned(heights) if h < h_u and scan(h).safe]
        if not below and scan(1.0).safe:
            below = [1.0]

        def end(scan: _Scan, h_safe: float, h_unsafe: float, kappa: float, branch: Branch, V: float = V) -> float:
            root = scan.root(h_safe, h_unsafe, search.tolerance_ft)
            if root is not None:
                settled = scan.settle(root, h_unsafe, heights, search.tolerance_ft)
                shifts.append(abs(settled - root))
                return settled
            # The ray from the unsafe end, warm from the safe end's landing (which lies on that ray).
            safe = scan(h_safe)
            w = safe.landing().w.copy()
            w[-1] = abs(h_safe - h_unsafe) / vehicle["R_ft"]
            cond = Conditions(case=case, kappa_deg=kappa, h_c_ft=h_unsafe, V_c_kn=V, delay_s=branch.delay_s,
                              **conditions)
            start = Start("bracket", dataclasses.replace(safe.landing(), w=w))
            r = solve_point(vehicle, cond, branch.structure, ray, starts=(start,))
            return r.h0_ft if r.status == "verified" else h_safe

        def high_end(scan: _Scan, base: float, branch: Branch, V: float = V) -> tuple[float, bool]:
            seen = [base, *scan.scanned(heights)]
            above = next((h for h in seen if h > base and scan(h).safe), None)
            if above is not None:
                h_unsafe = max(h for h in seen if h < above and scan(h).safe is False)
                return end(scan, above, h_unsafe, 89.0, branch), True
            # No verified safe height above: the ray problem on the diagram's own mesh decides the top, continued
            # in kappa from the highest height whose margin is unsafe on that mesh. Higher margins that verify
            # only on a finer mesh (long descents) are not its evidence: there the rotor speed dips below its
            # minimum between the coarse mesh's nodes, which the rays cannot see either (docs/margin.md).
            own = [h for h in seen if scan(h).safe is False and scan(h).warm.structure.nodes == branch.structure.nodes]
            unsafe_here = [h for h in seen if scan(h).safe is False]
            if not unsafe_here:  # no verified margin on this branch at all (a delay rule's upper delay): no verdict
                raise _Unresolved(base)
            top = max(own) if own else max(unsafe_here)
            return _continued_end(vehicle, case, branch.structure, ray, search, top, V, branch.delay_s, conditions)

        if below:
            h_unsafe = min(h for h in scan.scanned(heights) if h > below[-1] and scan(h).safe is False)
            h_low = end(scan, below[-1], h_unsafe, -89.0, here)
        else:
            h_low = 0.0
        try:
            h_high, exact = high_end(scan, h_u, here)
            h_c = 0.5 * (h_low + _within_scan(h_high, heights))
            if upper is not None and upper != here:
                up = _Scan(vehicle, case, V, upper, conditions, checks, search.check_max_iter)
                up.ascend([h for h in heights if h >= h_u])
                h_high, exact = high_end(up, h_u, upper)
        except _Unresolved:  # the high end has no verified margin to rest on: the diagram has no verdict
            return ReferencePoint("unresolved", checks=checks)
        open_top = not (exact and h_high <= heights[-1])  # also NaN: no safe start found above
        h_high = _within_scan(h_high, heights)
        return ReferencePoint("hover" if V == 0.0 else "off_hover", h_c, V, h_low, h_high, open_top, checks,
                              float(sum(shifts)))
    return ReferencePoint("unresolved" if unresolved else "no_region", checks=checks)


def _within_scan(h_ft: float, heights: list[float]) -> float:
    """A high end at most the top of the scan (also for NaN: no safe start found above)."""
    return heights[-1] if math.isnan(h_ft) or h_ft > heights[-1] else h_ft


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


DENSE_HEIGHTS_FT = tuple(float(round(4.0 * 2 ** (k / 2), 1)) for k in range(17))  # 4 ... 1024 ft, ratio sqrt 2


@dataclass
class SafeWeight:
    """The weight at which the unsafe hover interval closes (the H-V diagram shrinks to a point): below it a
    vertical operation survives the failure at every hover height. It is the root in W of the peak hover
    margin max_h m(0, h; W). bracket_lb: [peak margin <= 0, peak margin > 0] among the weights tried;
    evidence: the hover checks at each weight tried (the last of each list is its peak)."""

    weight_lb: float
    bracket_lb: tuple[float, float]
    status: str  # bracketed | safe_throughout (no unsafe hover up to the top weight) | unsafe_throughout
    evidence: dict[float, list[Check]] = field(default_factory=dict)


def hover_peak(vehicle: Vehicle, case: str, structure: Structure, search: ReferenceSearch | None = None,
               delay_s: float = 0.0, near: dict[float, Check] | None = None, around_ft: float | None = None,
               **conditions) -> list[Check]:
    """The hover margins on the scan, then the peak refined by golden-section search in log h between the
    neighbours of the largest; the last check returned is the peak (its margin is max_h m(0, h)).

    `near`: checks at the same heights to warm from (another weight's); `around_ft`: the peak's height there,
    when the scan may stay within a factor 4 of it (the peak moves smoothly with weight). Up the scan, two
    heights in a row on e's floor (a whole scale of spare margin) above the largest end it: the unsafe hover
    interval is one interval.
    """
    search = search or ReferenceSearch(heights_ft=DENSE_HEIGHTS_FT)
    near = near or {}
    checks: list[Check] = []
    scan = _Scan(vehicle, case, 0.0, Branch(structure, delay_s), conditions, checks, search.check_max_iter)
    every = sorted(search.heights_ft)
    heights = [h for h in every if around_ft is None or around_ft / 4 <= h <= 4 * around_ft]
    best = None

    def climb(hs: list[float]) -> None:  # margins along hs, ending two heights in a row on e's floor past the best
        nonlocal best
        floor_run = 0
        for h in hs:
            if h in near and near[h].warm is not None and h not in scan.verdicts:
                c = margin_check(vehicle, case, h, 0.0, structure, delay_s, (near[h],), search.check_max_iter,
                                 cold=False, **conditions)
                scan.verdicts[h] = c
                checks.append(c)
            c = scan(h)
            if c.safe is None:
                continue
            best = c if best is None or c.margin > best.margin else best
            floor_run = floor_run + 1 if c.margin <= MARGIN_BOUNDS[0] + 1e-6 and c is not best else 0
            if floor_run >= 2:
                break

    climb(heights)
    # The largest margin at an edge of the window around another weight's peak: the peak may lie outside it (the
    # margin still rising there: measured on the flight vehicle, where the peak jumped from 11 to ~80 ft between
    # two weights), so the scan goes on beyond that edge.
    if best is not None and around_ft is not None:
        seen = scan.scanned(heights)
        if best.h_ft == seen[-1] and seen[-1] < every[-1]:
            climb([h for h in every if h > seen[-1]])
        elif best.h_ft == seen[0] and seen[0] > every[0]:
            climb([h for h in reversed(every) if h < seen[0]])
        heights = every
    if best is None:
        return checks
    seen = scan.scanned(heights)
    k = seen.index(best.h_ft)
    a, b = math.log(seen[max(k - 1, 0)]), math.log(seen[min(k + 1, len(seen) - 1)])
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - ratio * (b - a), a + ratio * (b - a)

    def value(h: float) -> float:
        m = scan(math.exp(h), cold=False)
        return m.margin if m.safe is not None else -np.inf

    for _ in range(8):  # the bracket shrinks to 0.62**8 of two scan steps: about 2 % in h
        if value(c) >= value(d):
            b, d = d, c
            c = b - ratio * (b - a)
        else:
            a, c = c, d
            d = a + ratio * (b - a)
    best = max((x for x in checks if x.safe is not None), key=lambda x: x.margin)
    checks.remove(best)
    checks.append(best)
    return checks


def has_unsafe_hover(vehicle: Vehicle, case: str, structure: Structure, options: PointOptions | None = None,
                     search: ReferenceSearch | None = None, delay_s: float = 0.0, **conditions) -> list[Check]:
    """The hover checks of `hover_peak`: the last is the peak, unsafe when some hover height is."""
    return hover_peak(vehicle, case, structure, search, delay_s, **conditions)


def safe_weight(vehicle: Vehicle, case: str, structure: Structure, low_lb: float, high_lb: float,
                tolerance_lb: float = 25.0, options: PointOptions | None = None,
                search: ReferenceSearch | None = None, delay_s: float = 0.0, **conditions) -> SafeWeight:
    """The root in W of the peak hover margin between `low_lb` (every hover height should be safe) and
    `high_lb` (some should not), by Brent's method on warm solves (each weight's margins warm from the last's),
    to `tolerance_lb`. Near that weight the unsafe interval is a few feet wide, so the scan is twice as dense as
    the reference search's, and the peak is refined between scan heights."""
    search = search or ReferenceSearch(heights_ft=DENSE_HEIGHTS_FT)
    evidence: dict[float, list[Check]] = {}
    around: list[float] = []

    def peak(weight: float) -> float:
        if weight in evidence:  # Brent's method evaluates the ends again
            return evidence[weight][-1].margin
        # Each weight's scan starts afresh (cold at the lowest height, then up the chain): a start warm from
        # another weight's solution can settle on another local minimum, and the peak's noise would then move
        # the root by more than the tolerance. `around`: the last peak's height bounds the scan.
        checks = hover_peak(vehicle.with_weight(weight), case, structure, search, delay_s, None,
                            around[-1] if around else None, **conditions)
        evidence[weight] = checks
        if not checks or checks[-1].safe is None:
            raise _Unresolved(weight)
        around.append(checks[-1].h_ft)
        return checks[-1].margin

    try:
        if peak(low_lb) > 0:
            return SafeWeight(low_lb, (float("nan"), low_lb), "unsafe_throughout", evidence)
        if peak(high_lb) <= 0:
            return SafeWeight(high_lb, (high_lb, float("nan")), "safe_throughout", evidence)
        root = float(brentq(peak, low_lb, high_lb, xtol=0.5 * tolerance_lb, rtol=1e-9, maxiter=40))
    except _Unresolved as exc:
        return SafeWeight(float("nan"), (float("nan"), float("nan")), f"unresolved at {exc.args[0]:g} lb", evidence)
    safe_w = [w for w, c in evidence.items() if c[-1].margin <= 0]
    unsafe_w = [w for w, c in evidence.items() if c[-1].margin > 0]
    return SafeWeight(root, (max(safe_w), min(unsafe_w)), "bracketed", evidence)
