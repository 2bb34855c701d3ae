"""One boundary point, robustly: warm start -> cold constant guess -> coarse mesh first, then verification and
mesh refinement until the interval check passes. Always returns a PointResult; never raises on a bad solve."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from model.dynamics import model_functions
from model.normalization import control_scale, seconds_per_tau, state_scale
from model.ocp.driver import SolverOptions, SolverOutcome, driver_for
from model.ocp.guess import constant_guess, interpolate
from model.ocp.problem import POINT_PARAMS, Conditions, Structure, bounds, point_parameters, start_on_ray
from model.ocp.result import PointResult, Trajectory, WarmStart
from model.ocp.verify import DEFAULT_TOLERANCE, GROUND_TOLERANCE_FT, mapped, prepare_verification, verify
from model.params import PAPER_MODEL, ModelFeatures, SymParams, Vehicle, earth_axis_sink
from model.units import FT_S_TO_KN, HP_TO_FT_LB_S

# The solve strategy's version: part of the code fingerprint (model/version.py), so of every stored point's hash.
# Bump it by hand when a change to the Python logic of a solve can change what it returns: the rungs and their
# order here, the reference search (reference.py), the acceptance (verify.py), the starts (guess.py), the trim
# solve (trim.py), the numeric bounds (problem.py), the outcome's reading (driver.py, result.py). Symbolic
# functions, the fits, solver options and module-level constants are hashed as they are and need no bump.
# tests/test_version.py fails when those modules' code (not comments) changes until the change is recorded.
STRATEGY_VERSION = 12  # 7: results carry path_error (verify.py), touchdown_sink_earth picks the NLP; 8: a resume
# reuses only complete chains and re-solves a reused root's first point as the seed (issue 22, item 2); 9: the
# reference search's checks stop at the first cold start that verifies safe and end a deeply safe line early, and
# a margin's refinement is capped at 150 iterations (issue 18); 10: a warm start's bound multipliers start at 1e-5,
# not 1e-9 (SolverOptions.warm_mult_bound_push: the same answers within 1e-5 ft, in fewer iterations); 11: a
# reference search's check tries the safer neighbour first and stops at the first start that verifies safe; 12: a
# reference search's warm start from a neighbour far away is moved to the new height, and each end is probed from
# the scan's landings around it (model/ocp/reference.py: predicted, _Scan.settle)


@dataclass(frozen=True)
class PointOptions:
    """How hard to try. Rungs: neighbours' solutions, cold starts, rescue, coarse-to-fine; max_nodes caps
    refinement; exhaustive runs every rung even after a verified answer and keeps the best verified.

    branch_search: every neighbour offered and every cold start is solved and the lowest verified rho kept
    (local minima abound: short flights that land at once, long ones that fly on); without it the first
    verified answer is kept. When nothing verifies, the rescue rung tries cold starts at `rescue_rho` (scaled
    to the ray: no start below the ground), then a coarse mesh; a downward ray that stays infeasible is
    checked near the ground (`ground_check`) before it is called infeasible.
    """

    solver: SolverOptions = field(default_factory=SolverOptions)
    tolerance: tuple = tuple(DEFAULT_TOLERANCE)
    refine: bool = True
    max_nodes: int = 41
    cluster_grading: float = 1.6  # node fractions (k/(n-1))**1.6 when a uniform mesh fails verification
    coarse_nodes: int = 11
    coarse_first: bool = True  # the last rung: a coarse mesh solved first and interpolated up
    exhaustive: bool = False
    rho_guess: float = 4.0
    tf_guesses_s: tuple = (4.0, 8.0, 16.0)  # flight times of the cold starts
    multistart: bool = True  # run every cold start and keep the best verified (else stop at the first)
    branch_search: bool = False
    rescue_rho: tuple = (1.0, 2.0, 8.0, 16.0, 32.0)  # normalized distances of the rescue rung's cold starts
    ground_check: bool = True
    neighbours_only: bool = False  # solve the offered starts (and refine them) and nothing else
    max_families: int = 3  # distinct verified solutions a branch search hands on to the next point
    # Check every verified point against the landing margin either side (model/ocp/consistency.py, called by
    # the sweep's tasks and `hv point`; solve_point itself does not look at it).
    margin_check: bool = False

    def largest_mesh(self, structure: Structure) -> Structure:
        """The finest mesh refinement can reach from `structure` (for sizing stored solutions)."""
        nodes = structure.nodes
        while self.refine and 2 * nodes - 1 <= self.max_nodes:
            nodes = 2 * nodes - 1
        return dataclasses.replace(structure, nodes=nodes)


@dataclass(frozen=True)
class Start:
    """A solution offered as a start: a neighbour's (same structure: primal and dual; else interpolated)."""

    label: str  # 'prev', 'next', 'weight', ... : recorded as the winning start when it wins
    warm: WarmStart


@dataclass
class _Deadline:
    """A point's wall-time budget over all its attempts: SolverOptions.max_wall_time_s, which IPOPT also
    applies to each call (the solver is built with it), so a point ends at most one call past its budget.
    Solver builds (once per structure and process) do not count against it. A spent budget ends the point as
    time_limit, never with another answer: results depend on iteration caps only, not on the clock."""

    budget_s: float
    start: float = field(default_factory=time.perf_counter)

    def spent(self, build_s: float) -> bool:
        return time.perf_counter() - self.start - build_s >= self.budget_s


@dataclass
class _Candidate:
    structure: Structure
    outcome: SolverOutcome
    label: str
    verification: object = None


class _Search:
    """The attempts of one point: each solved, verified when it could win, the lowest verified kept."""

    def __init__(self, vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions):
        self.fns = model_functions(features=vehicle.features())  # the vehicle's own optional terms (none: paper)
        self.vehicle, self.cond, self.structure, self.options = vehicle, cond, structure, options
        self.q = point_parameters(self.fns, vehicle, cond)
        self.b = bounds(vehicle, cond)
        self.earth_sink = earth_axis_sink(vehicle)  # picks the NLP (an extra row), not only its numbers
        self.attempts: list[dict] = []
        self.tried: list[_Candidate] = []
        self.best: _Candidate | None = None
        self.first_verified: _Candidate | None = None
        self.verified: list[_Candidate] = []
        self.build_s = 0.0
        self.deadline = _Deadline(options.solver.max_wall_time_s)
        self.out_of_time = False  # an attempt was not started because the budget was spent
        self._bounds: dict[Structure, tuple[np.ndarray, np.ndarray]] = {}  # lbx, ubx per mesh (built symbolically)

    def transcription(self, struct: Structure):
        return driver_for(struct, self.options.solver, features=self.fns.features,
                          earth_sink=self.earth_sink).transcription

    def attempt(self, struct: Structure, label: str, w0, lam_x=None, lam_g=None, eligible: bool = True,
                rho_fixed: float | None = None) -> _Candidate:
        if self.tried and self.deadline.spent(self.build_s):  # the first attempt always runs
            self.out_of_time = True
            return _Candidate(struct, _not_started(w0), label)  # not converged: no rung builds on it
        t0 = time.perf_counter()
        drv = driver_for(struct, self.options.solver, features=self.fns.features, earth_sink=self.earth_sink)
        drv.solver(warm=lam_g is not None)  # built once per process; timed apart from the solve
        prepare_verification(self.fns)
        self.build_s += time.perf_counter() - t0
        if struct not in self._bounds:
            self._bounds[struct] = drv.transcription.variable_bounds(self.b)
        lbx, ubx = (a.copy() for a in self._bounds[struct])
        if rho_fixed is not None:
            lbx[-1] = ubx[-1] = rho_fixed
        out = drv.solve(np.clip(w0, lbx, ubx), self.q, lbx, ubx, lam_x, lam_g)
        if out.status == "time_limit":  # IPOPT's clock cut this attempt: what follows would depend on the load
            self.out_of_time = True
        cand = _Candidate(struct, out, label)
        record = {"strategy": label, "nodes": struct.nodes, "status": out.status, "ipopt_status": out.ipopt_status,
                  "iterations": out.iterations, "solve_s": round(out.solve_s, 4), "max_violation": out.max_violation}
        if out.status == "converged":
            record["rho"] = float(out.w[-1])
            # Only a candidate that could win (or, in a branch search, be carried on as a family) is worth its
            # verification (a third of a warm solve's cost).
            if (not eligible or self.best is None or out.w[-1] < self.best.outcome.w[-1] or rho_fixed is not None
                    or self.options.branch_search):
                cand.verification = _verify(self.fns, drv.transcription, out.w, self.q, self.vehicle, self.options)
                record["max_interval_error"] = cand.verification.max_interval_error
                record["worst"] = f"{cand.verification.worst_state}@{cand.verification.worst_interval}"
                if eligible and cand.verification.passed:
                    self.first_verified = self.first_verified or cand
                    self.verified.append(cand)
                    if self.best is None or out.w[-1] < self.best.outcome.w[-1]:
                        self.best = cand
        self.attempts.append(record)
        self.tried.append(cand)
        return cand

    def from_start(self, start: Start) -> _Candidate | None:
        warm = start.warm

        def name(kind: str) -> str:
            return kind if start.label in ("warm", "seed") else f"{kind}:{start.label}"

        if warm.structure == self.structure:
            return self.attempt(self.structure, name("warm"), warm.w, warm.lam_x, warm.lam_g)
        if (warm.structure.delay_nodes > 0) != (self.structure.delay_nodes > 0):
            return None
        src, dst = self.transcription(warm.structure), self.transcription(self.structure)
        return self.attempt(self.structure, name("seed"), interpolate(src, warm.w, dst))

    def cold(self, tf_s: float, rho: float, label: str = "cold", struct: Structure | None = None,
             eligible: bool = True, rho_fixed: float | None = None) -> _Candidate:
        struct = struct or self.structure
        w0 = constant_guess(self.transcription(struct), self.fns, self.vehicle, self.cond, rho, tf_s)
        return self.attempt(struct, f"{label}:tf={tf_s:g},rho={rho:.3g}", w0, eligible=eligible,
                            rho_fixed=rho_fixed)

    def refine(self, cand: _Candidate | None, done) -> None:
        """Converged but not verified, and able to win: first the same nodes clustered toward the failure (where
        the power decays with t_p = 0.2 s, far faster than the node spacing), then more nodes (2N-1), each warm
        from the interpolated solution, up to max_nodes."""
        o = self.options
        while (cand is not None and o.refine and cand.outcome.status == "converged"
               and cand.verification is not None and not cand.verification.passed and not done()):
            s = cand.structure
            if s.grading < o.cluster_grading:
                finer = dataclasses.replace(s, grading=o.cluster_grading)
            elif 2 * s.nodes - 1 <= o.max_nodes:
                finer = dataclasses.replace(s, nodes=2 * s.nodes - 1)
            else:
                return
            w0 = interpolate(self.transcription(s), cand.outcome.w, self.transcription(finer))
            cand = self.attempt(finer, f"{cand.label.split('+')[0]}+refine", w0)

    def chosen(self) -> _Candidate:
        """The answer: the lowest verified, else the lowest converged (verified now if it was skipped), else
        the last attempt."""
        cand = self.best or _best_converged(self.tried) or self.tried[-1]
        if cand.outcome.status == "converged" and cand.verification is None:
            cand.verification = _verify(self.fns, self.transcription(cand.structure), cand.outcome.w, self.q,
                                        self.vehicle, self.options)
        return cand

    def families(self) -> list[WarmStart]:
        """The distinct verified solutions, lowest rho first, at most max_families: local minima a neighbour
        may continue (the same answer reached from two starts counts once)."""
        out: list[_Candidate] = []
        for c in sorted(self.verified, key=lambda c: c.outcome.w[-1]):
            if all(not _same_family(c, d, self.transcription) for d in out):
                out.append(c)
        return [WarmStart(c.structure, c.outcome.w, c.outcome.lam_x, c.outcome.lam_g)
                for c in out[:self.options.max_families]]

    def at_tf_cap(self, cand: _Candidate) -> bool:
        """Whether a candidate's free flight time sits at its upper bound (a landing that flies on until the cap)."""
        tau_f = self.transcription(cand.structure).unpack(cand.outcome.w).tau_f
        return bool(tau_f > self.b.tf_tau[1] * (1 - 1e-4))

    def ground_rho(self) -> float:
        """Normalized distance along the ray to the ground (inf for rays that do not point down)."""
        if self.cond.kappa_deg >= 0:
            return np.inf
        P = SymParams(self.q[:self.fns.n_p])
        return self.cond.h_c_ft / P.R_ft / abs(np.sin(np.radians(self.cond.kappa_deg)))

    def rho_guesses(self, hint: float | None) -> list[float]:
        """Cold starts' distances, scaled to the ray: the default and the hint (a verified answer's, when it
        differs), never at or below the ground."""
        cap = 0.8 * self.ground_rho()
        guesses = [self.options.rho_guess] + ([hint] if hint is not None and abs(hint - self.options.rho_guess)
                                               > 0.1 * self.options.rho_guess else [])
        return [min(g, cap) for g in guesses]


def solve_point(vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions = PointOptions(),
                warm: WarmStart | None = None, seeds: tuple[WarmStart, ...] = (),
                starts: tuple[Start, ...] = ()) -> PointResult:
    """Solve eqs. 41-47 for one ray; the result's status says what happened (see result.STATUSES).

    starts: neighbours' solutions, each tried (primal-dual on the same structure, else interpolated); warm and
    seeds are the same for callers with one neighbour (labelled 'warm' and 'seed').
    """
    t_start = time.perf_counter()
    o = options
    search = _Search(vehicle, cond, structure, o)
    offered = list(starts) + ([Start("warm", warm)] if warm is not None else []) + [Start("seed", s) for s in seeds]
    # Keep going while the options ask for every rung (exhaustive, branch search) or nothing has verified.
    keep_all = o.exhaustive or o.branch_search

    def done() -> bool:
        return search.out_of_time or (search.best is not None and not keep_all)

    # Rung 1: the neighbours' solutions.
    for st in offered:
        if done():
            break
        search.refine(search.from_start(st), done)
    hint = float(search.best.outcome.w[-1]) if search.best is not None else None
    # Rung 2: the paper's constant guess, once per guessed flight time (with multistart every guess is run and
    # the best verified kept). In a branch search the cold results live on as families in the neighbours' starts,
    # so a point runs them when no offered start verified (the chain's first point, a lost branch) or always
    # with `exhaustive`. A neighbour's answer that lands at the flight-time cap is the fly-on family, which
    # often sits on a larger rho than a short landing the cold starts find: it gets them too.
    fly_on = search.best is not None and search.at_tf_cap(search.best)
    if (search.best is None or o.exhaustive or fly_on) and not o.neighbours_only:
        for rho in search.rho_guesses(hint):
            for tf in o.tf_guesses_s or (6.0,):
                search.refine(search.cold(tf, rho), lambda: False)
                if search.best is not None and not (o.multistart or keep_all):
                    break
    # Rung 3 (nothing verified): cold starts at distances spread along the ray, then a coarse mesh first.
    if search.best is None and not o.neighbours_only:
        cap = 0.95 * search.ground_rho()
        for rho in sorted({min(r, cap) for r in o.rescue_rho} - {o.rho_guess}):
            for tf in (o.tf_guesses_s[0], o.tf_guesses_s[-1]) if o.tf_guesses_s else (6.0,):
                search.refine(search.cold(tf, rho, "rescue"), done)
            if search.best is not None:
                break
    if search.best is None and o.coarse_first and structure.nodes > o.coarse_nodes and not o.neighbours_only:
        coarse = dataclasses.replace(structure, nodes=o.coarse_nodes)
        c = search.cold((*o.tf_guesses_s, 6.0)[0], o.rho_guess, "coarse", struct=coarse, eligible=False)
        if c.outcome.status == "converged":
            w0 = interpolate(search.transcription(coarse), c.outcome.w, search.transcription(structure))
            search.refine(search.attempt(structure, "coarse_to_fine", w0), done)
    # Rung 4: a downward ray with no safe start at all may be unsafe down to the ground.
    ground = None
    if search.best is None and o.ground_check and np.isfinite(search.ground_rho()) and not o.neighbours_only:
        ground = _ground_check(search)

    elapsed = time.perf_counter() - t_start - search.build_s
    if ground is not None:
        return ground(elapsed)
    chosen = search.chosen()
    result = _result(search.fns, vehicle, cond, structure, chosen, search.attempts, search.q, search.b, elapsed,
                     search.build_s)
    # The ladder was cut short by the clock: the answer would depend on the machine's load (a later rung might
    # have won), so the point ends as time_limit even where something verified. Iteration caps decide results.
    if search.out_of_time:
        out = PointResult(status="time_limit", ipopt_status=result.ipopt_status, iterations=result.iterations,
                          solve_s=result.solve_s, build_s=result.build_s, attempts=result.attempts,
                          nodes_requested=result.nodes_requested, conditions=result.conditions,
                          max_violation=result.max_violation)
        out.message = failure_message(out, o.solver.max_wall_time_s)
        return out
    result.start = chosen.label
    result.message = failure_message(result, o.solver.max_wall_time_s)
    result.families = search.families() if o.branch_search else []
    first = search.first_verified
    result.improved = bool(search.best is not None and first is not None
                           and search.best.outcome.w[-1] < first.outcome.w[-1] * (1 - 1e-4) - 1e-9)
    return result


def solve_fixed_start(vehicle: Vehicle, cond: Conditions, structure: Structure, rho: float,
                      options: PointOptions = PointOptions()) -> PointResult:
    """Can the start at distance `rho` on the ray land safely? The boundary-point problem with rho fixed (a
    feasibility problem): 'verified' means a safe landing exists and passed the check; otherwise the status of
    the last attempt (infeasible after every flight-time guess means: no safe landing found)."""
    t_start = time.perf_counter()
    search = _Search(vehicle, cond, structure, options)
    for tf in options.tf_guesses_s or (6.0,):
        search.refine(search.cold(tf, rho, "fixed", rho_fixed=rho), lambda: search.best is not None)
        if search.best is not None:
            break
    chosen = search.chosen()
    result = _result(search.fns, vehicle, cond, structure, chosen, search.attempts, search.q, search.b,
                     time.perf_counter() - t_start - search.build_s, search.build_s)
    result.start = chosen.label
    return result


def _ground_check(search: _Search):
    """A start just above the ground on the ray: if even it cannot land, the ray is unsafe down to h = 0 and its
    boundary lies on the ground (status 'ground'); if it can, that start is a feasible point of the ray's
    problem and the ray is solved again from it."""
    cond = search.cond
    h_check = min(1.0, 0.5 * cond.h_c_ft)
    rho_g = search.ground_rho()
    rho_check = rho_g * (1.0 - h_check / cond.h_c_ft)
    for tf in (0.5, 2.0):
        cand = search.cold(tf, rho_check, "ground_check", eligible=False, rho_fixed=rho_check)
        if cand.outcome.status == "converged":
            if cand.verification.passed:
                out = cand.outcome
                search.refine(search.attempt(search.structure, "from_ground_check", out.w, out.lam_x, out.lam_g),
                              lambda: search.best is not None)
            return None
        if cand.outcome.status != "infeasible":  # not proven: no verdict
            return None
    V0_kn, _ = start_on_ray(search.vehicle, cond, rho_g)

    def result(elapsed: float) -> PointResult:
        return PointResult(
            status="ground", h0_ft=0.0, V0_kn=V0_kn, rho=float(rho_g), start="ground_check",
            iterations=sum(a["iterations"] for a in search.attempts), solve_s=elapsed, build_s=search.build_s,
            attempts=search.attempts, nodes_requested=search.structure.nodes,
            conditions=_conditions(search.vehicle, cond))

    return result


def prepare_solvers(structures, options: PointOptions = PointOptions(),
                    features: ModelFeatures = PAPER_MODEL, earth_sink: bool = False) -> float:
    """Build the cold and warm solvers of these structures and their first refinement (node clustering) in
    this process now, rather than on first use (for a vehicle with these model features); returns the seconds
    it took."""
    start = time.perf_counter()
    for structure in structures:
        for s in {structure, dataclasses.replace(structure, grading=options.cluster_grading)}:
            for warm in (False, True):
                driver_for(s, options.solver, features=features, earth_sink=earth_sink).solver(warm=warm)
    prepare_verification(model_functions(features=features))
    return time.perf_counter() - start


def _not_started(w0) -> SolverOutcome:
    """The outcome of an attempt the budget did not allow (never recorded as an attempt)."""
    w = np.asarray(w0, float)
    return SolverOutcome("time_limit", "", w, np.zeros_like(w), np.zeros(0), 0, 0.0, np.inf)


def _same_family(a: _Candidate, b: _Candidate, transcription) -> bool:
    """Two verified answers are one local minimum when rho agrees to 1e-3 and the flight time to 5 %."""
    ra, rb = a.outcome.w[-1], b.outcome.w[-1]
    ta, tb = (transcription(c.structure).unpack(c.outcome.w).tau_f for c in (a, b))
    return abs(ra - rb) <= 1e-3 * max(abs(ra), 0.1) and abs(ta - tb) <= 0.05 * max(ta, tb)


def _best_converged(cands: list) -> _Candidate | None:
    ok = [c for c in cands if c is not None and c.outcome.status == "converged"]
    return min(ok, key=lambda c: c.outcome.w[-1]) if ok else None


def _verify(fns, tr, w, q, vehicle, options):
    X, C, V, t, P_r0 = _physical(fns, tr, w, q)
    P_case = q[fns.n_p + POINT_PARAMS.index("P_case_ft_lb_s")]
    return verify(fns, X, C, t, P_r0, P_case, q[:fns.n_p], np.asarray(options.tolerance), V=V)


def _physical(fns, tr, w, q):
    """Nodes in physical units, their times, and the trim power at the failure."""
    P = SymParams(q[:fns.n_p])
    u = tr.unpack(w)
    X = u.X / np.asarray(state_scale(P)).ravel()[:, None]
    C = u.C / np.asarray(control_scale(P)).ravel()[:, None]
    t = tr.node_times(w, q)
    P_r0 = float(fns.outputs(X[:, 0], C[:, 0], u.V[0], q[:fns.n_p])[1])
    return X, C, u.V, t, P_r0


def _result(fns, vehicle, cond, structure, cand, attempts, q, b, elapsed, build_s) -> PointResult:
    common = {"iterations": sum(a["iterations"] for a in attempts), "solve_s": elapsed, "build_s": build_s,
              "attempts": attempts,
              "nodes_requested": structure.nodes, "conditions": _conditions(vehicle, cond)}
    out = cand.outcome
    if out.status != "converged":  # the last iterate's violation says how far from feasible it stopped
        return PointResult(status=out.status, ipopt_status=out.ipopt_status, max_violation=out.max_violation,
                           **common)
    drv = driver_for(cand.structure, features=fns.features, earth_sink=earth_axis_sink(vehicle))
    tr = drv.transcription
    X, C, V, t, P_r0 = _physical(fns, tr, out.w, q)
    p = q[:fns.n_p]
    P = SymParams(p)
    P_case = q[fns.n_p + POINT_PARAMS.index("P_case_ft_lb_s")]
    outputs = np.asarray(mapped(fns.outputs, tr.M)(X, C, V[None, :], p))
    P_a = (P_r0 - P_case) * np.exp(-t / P.t_p_s) + P_case
    ver = cand.verification
    u = tr.unpack(out.w)
    tf_free_s = u.tau_f * float(seconds_per_tau(P))
    lo, hi = b.tf_tau
    traj = Trajectory(
        t_s=t, w_ft_s=X[0], u_ft_s=X[1], theta_deg=np.degrees(X[2]), q_deg_s=np.degrees(X[3]),
        Omega_bar=X[4] / P.Omega0_rad_s, h_ft=X[5], x_ft=X[6], C_T=C[0], stick=C[1], i_n_deg=np.degrees(C[2]),
        inflow_bar=V, power_required_hp=outputs[1] / HP_TO_FT_LB_S, power_available_hp=P_a / HP_TO_FT_LB_S,
        thrust_total_lb=outputs[0],
    )
    V0 = X[1, 0] * np.cos(X[2, 0]) + X[0, 0] * np.sin(X[2, 0])
    return PointResult(
        status="verified" if ver.passed else "unverified",
        h0_ft=float(X[5, 0]), V0_kn=float(V0 * FT_S_TO_KN), rho=float(u.rho), tf_s=float(t[-1]),
        tf_at_bound=bool(u.tau_f > hi * (1 - 1e-4) or u.tau_f < lo * (1 + 1e-4)),
        max_interval_error=ver.max_interval_error, integrator_error=ver.integrator_error,
        worst_state=ver.worst_state, replay_departure_s=ver.replay_departure_s, replay_final=ver.replay_final,
        ground_margin_ft=ver.ground_margin_ft, inflow_error=ver.inflow_error, path_error=ver.path_error,
        path_worst=ver.path_worst,
        max_violation=out.max_violation, ipopt_status=out.ipopt_status,
        mesh={"nodes": cand.structure.nodes, "delay_nodes": cand.structure.delay_nodes,
              "grading": cand.structure.grading, "tf_free_s": tf_free_s},
        trajectory=traj, warm=WarmStart(cand.structure, out.w, out.lam_x, out.lam_g), **common,
    )


def failure_message(result: PointResult, budget_s: float) -> str:
    """Why a point has no verified answer, in one line ('' when it has one): the outcome of the attempt the
    result reports (IPOPT's return status and the constraint violation of its last iterate), or the check a
    converged answer failed, or the spent wall-time budget; and how many attempts the ladder made."""
    if result.status in ("verified", "ground"):
        return ""
    attempts = len(result.attempts)
    tried = f"{attempts} attempt{'s' * (attempts != 1)}"
    ipopt = result.ipopt_status or "no IPOPT status"
    violation = (f"constraint violation {result.max_violation:.3g}" if np.isfinite(result.max_violation)
                 else "constraint violation not finite")
    if result.status == "unverified":
        failed = [f"interval error {result.max_interval_error:.3g} of tolerance (worst {result.worst_state})"
                  if not result.max_interval_error <= 1 else "",
                  f"inflow error {result.inflow_error:.3g} of tolerance" if not result.inflow_error <= 1 else "",
                  f"ground margin {result.ground_margin_ft:.3g} ft"
                  if result.ground_margin_ft < -GROUND_TOLERANCE_FT else ""]
        return (f"converged ({ipopt}) but failed the interval check: "
                f"{', '.join(f for f in failed if f) or 'see max_interval_error'}; {tried}")
    if result.status == "time_limit":
        return f"wall-time budget of {budget_s:g} s spent after {tried} without a verified answer; last {ipopt}"
    return f"{ipopt} ({result.status}) after {tried}; last iterate's {violation}"


def _conditions(vehicle: Vehicle, cond: Conditions) -> dict:
    return dataclasses.asdict(cond) | {"weight_lb": vehicle["weight_lb"], "omega_min": vehicle["Omega_bar_min"]}
