"""The landing margin m(V, h): for a fixed start, how far the best landing is from a safe one (always an answer).

The ray problem asks IPOPT to prove a fixed start infeasible when it is unsafe, which is slow and says nothing
about how unsafe it is. The margin problem is the same problem (same model, transcription and verification)
from the fixed start (V, h) in level flight, with every limit that can make it infeasible relaxed by one scalar
e in units of its own scale (problem.margin_constraints, configs/margin.yaml) and e minimized:

    m(V, h) = min e   subject to the dynamics, the start, h_f = 0, and  (limit side) / scale + e >= 0.

The problem is feasible for every start (any landing that reaches the ground satisfies the rows for e large
enough), m <= 0 exactly when a safe landing exists (-m is the spare margin, measured up to one scale), and m is
continuous in (V, h) where the minimizer is (the optimal value of a parametric NLP whose constraints are
regular): the boundary of the H-V diagram is the level set m = 0. A verified margin is a verified landing with
the relaxed limits; one that does not verify says so in its status, never counting as safe or unsafe.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from model.dynamics import model_functions
from model.ocp.driver import driver_for, nlp_for
from model.ocp.guess import constant_guess, interpolate
from model.ocp.problem import (
    MARGIN_BOUNDS,
    MARGIN_LIMITS,
    MARGIN_SCALES,
    Conditions,
    Structure,
    bound_expressions,
    point_parameters,
    relaxed_values,
)
from model.ocp.result import WarmStart
from model.ocp.transcription import HermiteSimpson
from model.params import SymParams, Vehicle, earth_axis_sink
from model.paths import CONFIG_DIR
from model.yamlfile import read_yaml

MARGIN_CONFIG = CONFIG_DIR / "margin.yaml"
# Node clustering of the margin's checks (tau_k = (k/(n-1))**1.6): the power decays with t_p = 0.2 s right after
# the failure, far faster than a uniform 11-node mesh resolves; clustered there, a hover landing verifies on
# 11 nodes where a uniform mesh needs a refinement (and its root moves by less than the tolerance, 1 ft).
MARGIN_GRADING = 1.6
# The warm starts' least bound multiplier (SolverOptions.warm_mult_bound_push) of the margins that search along a
# line of starts (the reference search, the safe-VTOL weight's hover peak, the margin field) and of the reference
# search's rays. Their verdicts rest on which local minimum a chain of warm starts follows, and the flight vehicle's
# margins near the high hover have several (certification_oei, 160-220 ft: m = 0.50 and 0.60 at one height, both
# verified): with the ray solves' 1e-5 here, h_high moved by up to 8 ft, either way, in 10 of 32 diagrams. Both
# are local minima of the same problem; keeping the setting keeps those answers (docs/measurements.md, session 12).
SEARCH_MULT_BOUND_PUSH = 1e-9
# Successive iterations in IPOPT's restoration phase after which a margin attempt stops (an iteration cap). The
# margin problem is feasible for every start, so an attempt that stays this long in the phase that seeks
# feasibility has lost its way: measured on certification_aei, such attempts (refinements to 21 nodes from an
# interpolated answer whose first step meets NaN, warm starts across a doubling of the height) sit at a
# regularization of 1e17 with steps of 1e-15 until their cap, 150 iterations at about 30 ms each. Cut at 20, every
# stored answer of fig4_oei, fig7_aei and the certification specs stayed bitwise the same (docs/measurements.md,
# session 16).
MARGIN_MAX_RESTO_ITER = 20
# The largest regularization of the Lagrangian's Hessian a margin attempt may use (IPOPT's max_hessian_perturbation,
# default 1e20): an iteration that needs more goes to the restoration phase, and there it ends the attempt (as
# infeasible; the margin problem never is, so it is a lost attempt like any other). The attempts MARGIN_MAX_RESTO_ITER
# ends are lost from their first step: a refinement started from an interpolated answer takes a step whose every trial
# point evaluates to NaN, and the restoration phase then needs a regularization of 1e17-1e18 at every iteration, each
# found by about 25 factorizations (38-78 ms an iteration at 21 nodes, 0.6-1.8 s an attempt). Attempts that converge
# may pass through 1e14-1e16: capped at 1e10 or 1e14, one certification_oei diagram's chain of warm starts followed
# another local minimum (h_c moved by 2.5 ft). At 1e16 every stored answer stays the same (docs/measurements.md,
# session 17).
MARGIN_MAX_HESSIAN_PERTURBATION = 1e16
# A margin's outcome: verified (m is the verified landing's e), unverified (converged, failed the interval
# check on every mesh tried), or the IPOPT outcome of its last attempt (no margin). Its `infeasible` is IPOPT's
# restoration failing, never a start without a landing: the margin problem is feasible for every start.
MARGIN_STATUSES = ("verified", "unverified", "infeasible", "iteration_limit", "time_limit", "solver_error")


@dataclass(frozen=True)
class MarginScales:
    """Each relaxed limit's scale (physical units) and the rotor-speed floor; configs/margin.yaml says why."""

    sink_ft_s: float = 10.0
    speed_ft_s: float = 20.0
    pitch_deg: float = 5.0
    nacelle_deg: float = 10.0
    rotor_speed: float = 0.05
    rotor_speed_floor: float = 0.5

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"margin scale {f.name}: a positive number expected (got {value!r})")

    def vector(self) -> list[float]:
        return [float(getattr(self, name)) for name in MARGIN_SCALES]


@lru_cache(maxsize=1)
def margin_scales() -> MarginScales:
    """The scales of configs/margin.yaml."""
    data = read_yaml(MARGIN_CONFIG, "margin scales file")
    try:
        values = {k: float(v["value"]) for k, v in data["scales"].items()}
        values["rotor_speed_floor"] = float(data["rotor_speed_floor"]["value"])
        return MarginScales(**values)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{MARGIN_CONFIG}: {exc}") from None


@dataclass(frozen=True)
class MarginOptions:
    """How hard to try: the flight times of the cold starts, and whether they run even after a warm start
    verified (multistart: the lowest verified margin wins; a warm chain may follow a worse local minimum)."""

    max_iter: int = 300
    warm_max_iter: int = 60  # a primal-dual warm start that needs more is on another active set (from_start)
    # A refinement starts from a converged answer interpolated to the finer mesh: measured on the certification
    # searches, those that converge take 7-133 iterations, and the rest ran to the 300-iteration cap.
    refine_max_iter: int = 150
    tf_guesses_s: tuple[float, ...] = (2.0, 6.0, 16.0)
    multistart: bool = False
    # Stop at the first start that verifies safe, offered or cold (a safe verdict needs no second opinion; an
    # unsafe one still sees every start). The reference search's checks decide a sign, not a value.
    until_safe: bool = False
    refine: bool = True
    # Where the offered starts give nothing verified, the cold starts run (False: the margin stays unverified; a
    # probe that only looks for a safe landing the offered starts lead to, reference.py).
    fallback: bool = True
    cluster_grading: float = 1.6
    max_nodes: int = 41
    e_guess: float = 1.0
    warm_mult_bound_push: float = SEARCH_MULT_BOUND_PUSH  # SolverOptions.warm_mult_bound_push of these solves


@dataclass
class MarginResult:
    """One margin solve: m and what it rests on. safe is None when there is no verified margin."""

    status: str
    margin: float = float("nan")
    safe: bool | None = None
    V_kn: float = float("nan")
    h_ft: float = float("nan")
    tf_s: float = float("nan")
    binding: str = ""  # the limit whose row is tightest at the answer (which limit decides the margin)
    iterations: int = 0
    solve_s: float = 0.0
    max_interval_error: float = float("nan")
    start: str = ""
    nodes: int = 0
    attempts: list = field(default_factory=list)
    warm: WarmStart | None = field(default=None, repr=False)  # the margin problem's solution (primal, dual)
    every_cold: bool = False  # every cold start was solved (multistart, or the offered starts gave nothing)

    def summary(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "warm"}
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()}


def margin_structure(structure: Structure) -> Structure:
    """The mesh a margin check runs on: the structure's nodes, clustered toward the failure (MARGIN_GRADING)."""
    return dataclasses.replace(structure, grading=max(structure.grading, MARGIN_GRADING))


def margin_conditions(case: str, V_kn: float, h_ft: float, delay_s: float = 0.0, **conditions) -> Conditions:
    """The start as a ray of length 0: (V_c, h_c) = (V, h), rho fixed at 0."""
    return Conditions(case=case, kappa_deg=90.0, h_c_ft=h_ft, V_c_kn=V_kn, delay_s=delay_s, **conditions)


def margin_parameters(fns, vehicle: Vehicle, cond: Conditions, scales: MarginScales) -> np.ndarray:
    """The margin NLP's parameter input: the ray problem's, then the limits and the scales (MARGIN_PARAMS)."""
    limits = [float(vehicle[name]) for name in MARGIN_LIMITS]
    return np.concatenate([point_parameters(fns, vehicle, cond), limits, scales.vector()])


def margin_bounds(tr: HermiteSimpson, vehicle: Vehicle, cond: Conditions, scales: MarginScales):
    """lbx, ubx: the ray problem's bounds with the relaxed limits opened up and rho fixed at 0."""
    b = bound_expressions(relaxed_values(vehicle.values, scales.rotor_speed_floor), SymParams(vehicle.vector()),
                          cond)
    lbx, ubx = tr.variable_bounds(b)
    lbx[-2] = ubx[-2] = 0.0  # rho: the start is fixed
    return lbx, ubx


def solve_margin(vehicle: Vehicle, case: str, V_kn: float, h_ft: float, structure: Structure,
                 options: MarginOptions = MarginOptions(), starts: tuple[tuple[str, WarmStart], ...] = (),
                 delay_s: float = 0.0, scales: MarginScales | None = None, **conditions) -> MarginResult:
    """m(V, h): the offered starts first (a neighbouring margin's solution, or a ray landing; with until_safe,
    up to the first that verifies safe), then cold starts when none verified (or always, with multistart); the
    lowest verified e wins. A converged answer that fails the interval check is solved again on a finer mesh, up
    to max_nodes."""
    t0 = time.perf_counter()
    scales = scales or margin_scales()
    fns = model_functions(features=vehicle.features())
    cond = margin_conditions(case, V_kn, h_ft, delay_s, **conditions)
    q = margin_parameters(fns, vehicle, cond, scales)
    search = _MarginSearch(fns, vehicle, cond, q, scales, options)
    for label, warm in starts:
        search.from_start(label, warm, structure)
        if options.until_safe and search.best is not None and search.best[0] <= 0:
            break
    # Where the offered starts gave nothing verified, the cold starts run until one verifies safe, else all of
    # them (the lowest verified wins): an unsafe answer is then the cold starts' own, and a caller need not run
    # them again (reference.py); a verified safe landing needs no second opinion.
    fallback = bool(starts) and search.best is None and options.fallback
    every_cold = options.multistart or fallback
    if (search.best is None and (fallback or not starts)) or options.multistart:
        long_tf = min(round(2.0 + h_ft / 25.0, 1), 0.9 * cond.tf_max_s)  # autorotation sinks at 25-50 ft/s
        for tf in sorted({*options.tf_guesses_s, long_tf}):
            search.cold(structure, tf)
            if search.best is not None and (not every_cold or ((not options.multistart or options.until_safe)
                                                                and search.best[0] <= 0)):
                break
    result = search.result(time.perf_counter() - t0)
    result.every_cold = every_cold
    return result


class _MarginSearch:
    def __init__(self, fns, vehicle, cond, q, scales, options: MarginOptions):
        self.fns, self.vehicle, self.cond, self.q, self.scales, self.options = fns, vehicle, cond, q, scales, options
        self.attempts: list[dict] = []
        self.best: tuple | None = None  # (e, structure, outcome, verification, label)
        self.last: tuple | None = None
        self._bounds: dict[Structure, tuple[np.ndarray, np.ndarray]] = {}  # lbx, ubx per mesh (built symbolically)

    def driver(self, structure: Structure, max_iter: int | None = None):
        from model.ocp.solve import PointOptions

        cap = self.options.max_iter if max_iter is None else max_iter
        solver = dataclasses.replace(PointOptions().solver, max_iter=cap,
                                     warm_mult_bound_push=self.options.warm_mult_bound_push,
                                     max_resto_iter=MARGIN_MAX_RESTO_ITER,
                                     max_hessian_perturbation=MARGIN_MAX_HESSIAN_PERTURBATION)
        return driver_for(structure, solver, margin=True,
                          features=self.fns.features, earth_sink=earth_axis_sink(self.vehicle))

    def from_start(self, label: str, warm: WarmStart, structure: Structure) -> None:
        dst = self.driver(structure).transcription
        w = np.asarray(warm.w, float)
        # A primal-dual warm start converges in a few iterations or not at all (a solution on e's floor, a plainly
        # safe start, has another active set than a start near the boundary): it gets a cap of its own, and where
        # it stops there the cold starts take over (the same states without their multipliers, started afresh,
        # take IPOPT hundreds of iterations: measured, not understood).
        if warm.structure == structure and len(w) == dst.n_w and warm.lam_g is not None:
            self.attempt(structure, f"warm:{label}", w, warm.lam_x, warm.lam_g, max_iter=self.options.warm_max_iter)
            return
        if warm.structure == structure and len(w) == _ray_size(structure) and warm.lam_g is not None:
            # A ray landing on this mesh: at its own start it is the margin's solution (e = 0), and its
            # multipliers, rescaled, are the margin's (ray_duals). Warm from both, a few iterations; where that
            # stops short, the states alone below.
            duals = ray_duals(dst, w, warm.lam_x, warm.lam_g, self.q)
            if duals is not None:
                w0 = np.append(w, 0.0)
                w0[-2] = 0.0  # rho: the start is fixed
                if self.attempt(structure, f"warm:{label}", w0, *duals, max_iter=self.options.warm_max_iter,
                                refine=False) and self.best is not None:
                    return
        at_floor = len(w) == dst.n_w and w[-1] <= MARGIN_BOUNDS[0] + 1e-6
        if at_floor:
            w = w.copy()
            w[-1] = 0.0
        if (warm.structure.delay_nodes > 0) != (structure.delay_nodes > 0):
            return
        src = _transcription(warm.structure, len(w) != _ray_size(warm.structure))
        w0 = interpolate(src, w, dst)
        if not src.margin:  # a ray landing: the start moves to this one, e starts where the landing is safe
            w0[-1] = 0.0
        self.attempt(structure, f"seed:{label}", w0)

    def cold(self, structure: Structure, tf_s: float) -> None:
        tr = self.driver(structure).transcription
        w0 = constant_guess(tr, self.fns, self.vehicle, self.cond, 0.0, tf_s)
        w0[-1] = self.options.e_guess
        self.attempt(structure, f"cold:tf={tf_s:g}", w0)

    def attempt(self, structure: Structure, label: str, w0, lam_x=None, lam_g=None,
                max_iter: int | None = None, refine: bool = True) -> bool:
        """One solve (verified, and refined where it fails the check, when it could win); True if it converged."""
        from model.ocp.solve import PointOptions, _verify

        drv = self.driver(structure, max_iter)
        tr = drv.transcription
        if structure not in self._bounds:
            self._bounds[structure] = margin_bounds(tr, self.vehicle, self.cond, self.scales)
        lbx, ubx = self._bounds[structure]
        out = drv.solve(np.clip(w0, lbx, ubx), self.q, lbx, ubx, lam_x, lam_g)
        record = {"strategy": label, "nodes": structure.nodes, "status": out.status, "iterations": out.iterations,
                  "solve_s": round(out.solve_s, 4)}
        ver = None
        if out.status == "converged":
            record["margin"] = float(out.w[-1])
            if self.best is None or out.w[-1] < self.best[0]:
                ver = _verify(self.fns, tr, out.w, self.q, self.vehicle, PointOptions())
                record["max_interval_error"] = ver.max_interval_error
                if ver.passed:
                    self.best = (float(out.w[-1]), structure, out, ver, label)
        self.attempts.append(record)
        self.last = (float(out.w[-1]), structure, out, ver, label)
        if ver is not None and not ver.passed and self.options.refine and refine:
            finer = _finer(structure, self.options)
            if finer is not None:
                self.attempt(finer, label.split("+")[0] + "+refine", interpolate(tr, out.w, self.driver(finer)
                                                                                 .transcription),
                             max_iter=min(self.options.refine_max_iter, self.options.max_iter))
        return out.status == "converged"

    def result(self, elapsed_s: float) -> MarginResult:
        iterations = sum(a["iterations"] for a in self.attempts)
        if any(a["status"] == "time_limit" for a in self.attempts):  # the clock decided: no answer
            return MarginResult("time_limit", iterations=iterations, solve_s=elapsed_s, attempts=self.attempts,
                                V_kn=self.cond.V_c_kn, h_ft=self.cond.h_c_ft)
        chosen = self.best or self.last
        e, structure, out, ver, label = chosen
        common = {"iterations": iterations, "solve_s": elapsed_s, "attempts": self.attempts, "start": label,
                  "nodes": structure.nodes, "V_kn": self.cond.V_c_kn, "h_ft": self.cond.h_c_ft}
        if self.best is None:
            status = "unverified" if out.status == "converged" else out.status
            return MarginResult(status, margin=e if out.status == "converged" else float("nan"),
                                max_interval_error=ver.max_interval_error if ver is not None else float("nan"),
                                **common)
        tr = self.driver(structure).transcription
        t = tr.node_times(out.w, self.q)
        return MarginResult("verified", margin=e, safe=bool(e <= 0.0), tf_s=float(t[-1]),
                            binding=_binding(tr, out, self.q), max_interval_error=ver.max_interval_error,
                            warm=WarmStart(structure, out.w, out.lam_x, out.lam_g), **common)


def _finer(structure: Structure, options: MarginOptions) -> Structure | None:
    if structure.grading < options.cluster_grading:
        return dataclasses.replace(structure, grading=options.cluster_grading)
    if 2 * structure.nodes - 1 <= options.max_nodes:
        return dataclasses.replace(structure, nodes=2 * structure.nodes - 1)
    return None


def ray_duals(tr: HermiteSimpson, w_ray, lam_x_ray, lam_g_ray, q) -> tuple[np.ndarray, np.ndarray] | None:
    """The margin problem's multipliers at a ray solution, from the ray's (None where they give none).

    At the ray solution's own start the landing is the margin's solution with e = 0: the ray's rows come first
    in the margin problem, unchanged, and each relaxed limit that was a variable bound there is a margin row
    here, r_i = (limit side of x_j) / scale + e. The bound's multiplier moves to its row (lam_r dr/dx_j =
    lam_x_j) and every multiplier is scaled by c so that the margin's stationarity in e, 1 + sum(lam_r) = 0,
    holds; the ray's objective (rho) is fixed in the margin problem, so nothing else changes."""
    n_ray = len(lam_g_ray)
    if len(lam_x_ray) != tr.n_w - 1 or n_ray > len(tr.lbg):
        return None
    if tr.group_slices["margin_touchdown"].start != n_ray:
        return None
    J = _margin_rows_jacobian(tr)(np.append(w_ray, 0.0), q)
    # Its structural entries (a structural zero counts: the row depends on that variable), read from CasADi's
    # own sparsity rather than through scipy.sparse, whose import was 0.2 s of every worker's first margin.
    rows, cols = J.sparsity().get_triplet()
    values = J.nonzeros()
    entries: list[list[tuple[int, float]]] = [[] for _ in range(J.size1())]
    for i, j, v in zip(rows, cols, values):
        if j < tr.n_w - 1:  # the one state or control the row limits (e, the last variable, is in every row)
            entries[i].append((j, v))
    lam_x = np.append(np.asarray(lam_x_ray, float), 0.0)
    lam_r = np.zeros(len(tr.lbg) - n_ray)
    for i, row in enumerate(entries):
        if len(row) != 1:
            return None
        j, v = row[0]
        lam_r[i] = lam_x[j] / v
        lam_x[j] = 0.0  # that bound is open in the margin problem
    total = lam_r.sum()
    if not total < -1e-12:  # no relaxed limit active at the ray's answer: nothing to scale by
        return None
    c = -1.0 / total
    lam_x *= c
    lam_x[-2] = 0.0  # rho, fixed
    return lam_x, np.concatenate([c * np.asarray(lam_g_ray, float), c * lam_r])


@lru_cache(maxsize=16)
def _margin_rows_jacobian(tr: HermiteSimpson):
    import casadi as ca

    rows = slice(tr.group_slices["margin_touchdown"].start, len(tr.lbg))
    g = tr.nlp["g"][rows]
    return ca.Function("margin_rows_jac", [tr.w, tr.nlp["p"]], [ca.jacobian(g, tr.w)])


def _transcription(structure: Structure, margin: bool) -> HermiteSimpson:
    """The transcription the drivers of this structure share (built once per process, driver._nlp)."""
    return nlp_for(structure, model_functions(), margin).transcription


@lru_cache(maxsize=64)
def _ray_size(structure: Structure) -> int:
    from model.ocp.transcription import nlp_dimensions

    return nlp_dimensions(structure)[1]


_ROWS = ("sink rate", "touchdown speed (high)", "touchdown speed (low)", "touchdown pitch (high)",
         "touchdown pitch (low)", "nacelle angle")


def _binding(tr: HermiteSimpson, out, q) -> str:
    """The tightest relaxed limit at the answer: the row of the margin groups with the smallest slack."""
    g = np.asarray(driver_g(tr)(out.w, q)).ravel()
    touch = g[tr.group_slices["margin_touchdown"]]
    rotor = g[tr.group_slices["margin_rotor_speed"]]
    if rotor.size and rotor.min() < touch.min():
        return "rotor speed"
    return _ROWS[int(np.argmin(touch))]


@lru_cache(maxsize=64)
def driver_g(tr: HermiteSimpson):
    import casadi as ca

    return ca.Function("g", [tr.w, tr.nlp["p"]], [tr.nlp["g"]])
