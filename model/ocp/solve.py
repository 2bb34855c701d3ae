"""One boundary point, robustly: warm start -> cold constant guess -> coarse mesh first, then verification and
mesh refinement until the interval check passes, within the point's wall-time budget. Always returns a
PointResult; never raises on a bad solve."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from model.dynamics import model_functions
from model.normalization import control_scale, seconds_per_tau, state_scale
from model.ocp.driver import SolverOptions, SolverOutcome, driver_for
from model.ocp.guess import constant_guess, interpolate
from model.ocp.problem import POINT_PARAMS, Conditions, Structure, bounds, point_parameters
from model.ocp.result import PointResult, Trajectory, WarmStart
from model.ocp.verify import DEFAULT_TOLERANCE, prepare_verification, verify
from model.params import SymParams, Vehicle
from model.units import FT_S_TO_KN, HP_TO_FT_LB_S


@dataclass(frozen=True)
class PointOptions:
    """How hard to try. Rungs: warm start, seeds, cold starts, coarse-to-fine; max_nodes caps refinement;
    exhaustive runs every rung even after a verified answer and keeps the best verified."""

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

    def largest_mesh(self, structure: Structure) -> Structure:
        """The finest mesh refinement can reach from `structure` (for sizing stored solutions)."""
        nodes = structure.nodes
        while self.refine and 2 * nodes - 1 <= self.max_nodes:
            nodes = 2 * nodes - 1
        return dataclasses.replace(structure, nodes=nodes)


@dataclass
class _Deadline:
    """A point's wall-time budget over all its attempts: SolverOptions.max_wall_time_s, which IPOPT also
    applies to each call (the solver is built with it), so a point ends at most one call past its budget.
    Solver builds (once per structure and process) do not count against it."""

    budget_s: float
    start: float = field(default_factory=time.perf_counter)

    def spent(self, build_s: float) -> bool:
        return time.perf_counter() - self.start - build_s >= self.budget_s


@dataclass
class _Candidate:
    structure: Structure
    outcome: SolverOutcome
    q: np.ndarray
    verification: object = None
    attempts: list = field(default_factory=list)


def solve_point(vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions = PointOptions(),
                warm: WarmStart | None = None, seeds: tuple[WarmStart, ...] = ()) -> PointResult:
    """Solve eqs. 41-47 for one ray; the result's status says what happened (see result.STATUSES).

    warm: a neighbour's solution on the same structure (primal and dual warm start). seeds: solutions on
    other meshes (same delay phase), interpolated onto this one as primal starts, tried after the warm start.
    """
    start = time.perf_counter()
    fns = model_functions()
    q = point_parameters(fns, vehicle, cond)
    b = bounds(vehicle, cond)
    attempts: list[dict] = []
    tried: list[_Candidate] = []
    best: _Candidate | None = None

    build_s = 0.0
    deadline = _Deadline(options.solver.max_wall_time_s)
    out_of_time = False  # an attempt was not started because the budget was spent

    def attempt(struct: Structure, label: str, w0, lam_x=None, lam_g=None, eligible: bool = True) -> _Candidate:
        nonlocal best, build_s, out_of_time
        if tried and deadline.spent(build_s):  # the first attempt always runs
            out_of_time = True
            return _Candidate(struct, _not_started(w0), q)  # not converged: no rung builds on it
        t0 = time.perf_counter()
        drv = driver_for(struct, options.solver)
        drv.solver(warm=lam_g is not None)  # built once per process; timed apart from the solve
        prepare_verification(fns)
        build_s += time.perf_counter() - t0
        lbx, ubx = drv.transcription.variable_bounds(b)
        out = drv.solve(np.clip(w0, lbx, ubx), q, lbx, ubx, lam_x, lam_g)
        cand = _Candidate(struct, out, q)
        record = {"strategy": label, "nodes": struct.nodes, "status": out.status, "iterations": out.iterations,
                  "solve_s": round(out.solve_s, 4)}
        if out.status == "converged":
            cand.verification = _verify(fns, drv.transcription, out.w, q, vehicle, options)
            record["max_interval_error"] = cand.verification.max_interval_error
            record["worst"] = f"{cand.verification.worst_state}@{cand.verification.worst_interval}"
            record["rho"] = float(out.w[-1])
            if eligible and cand.verification.passed and (best is None or out.w[-1] < best.outcome.w[-1]):
                best = cand
        attempts.append(record)
        tried.append(cand)
        return cand

    multistarting = False

    def done() -> bool:
        return out_of_time or (best is not None and not options.exhaustive and not multistarting)

    # Rung 1: warm start from a neighbour (same structure: primal and dual).
    if warm is not None and warm.structure == structure:
        cand = attempt(structure, "warm", warm.w, warm.lam_x, warm.lam_g)
        _refine(cand, attempt, options, done)
    for seed in seeds:
        if done():
            break
        if (seed.structure.delay_nodes > 0) != (structure.delay_nodes > 0):
            continue
        src = driver_for(seed.structure, options.solver).transcription
        dst = driver_for(structure, options.solver).transcription
        cand = attempt(structure, "seed", interpolate(src, seed.w, dst))
        _refine(cand, attempt, options, done)
    # Rung 2: the paper's constant guess, once per guessed flight time. Cold solves land on different local
    # minima (short flights that land fast, long ones that fly on), so with multistart every guess is run and
    # the best verified kept.
    if not done():
        multistarting = options.multistart
        tr = driver_for(structure, options.solver).transcription
        for tf_guess in options.tf_guesses_s or ((6.0,) if not tried else ()):
            cand = attempt(structure, "cold", constant_guess(tr, fns, vehicle, cond, options.rho_guess, tf_guess))
            _refine(cand, attempt, options, done)
            if done():
                break
        multistarting = False
    # Rung 3: a coarse mesh first, interpolated up.
    if not done() and options.coarse_first and structure.nodes > options.coarse_nodes:
        coarse = dataclasses.replace(structure, nodes=options.coarse_nodes)
        tr_c = driver_for(coarse, options.solver).transcription
        c = attempt(coarse, "coarse", constant_guess(tr_c, fns, vehicle, cond, options.rho_guess,
                                                     (*options.tf_guesses_s, 6.0)[0]), eligible=False)
        if c.outcome.status == "converged":
            tr = driver_for(structure, options.solver).transcription
            cand = attempt(structure, "coarse_to_fine", interpolate(tr_c, c.outcome.w, tr))
            _refine(cand, attempt, options, done)

    chosen = best or _best_converged(tried) or tried[-1]
    result = _result(fns, vehicle, cond, structure, chosen, attempts, q, b, time.perf_counter() - start - build_s,
                     build_s)
    if out_of_time and best is None:  # the ladder was cut short: its outcome says nothing about the point
        result = PointResult(status="time_limit", ipopt_status=result.ipopt_status, iterations=result.iterations,
                             solve_s=result.solve_s, build_s=result.build_s, attempts=result.attempts,
                             nodes_requested=result.nodes_requested, conditions=result.conditions)
    return result


def prepare_solvers(structures, options: PointOptions = PointOptions()) -> float:
    """Build the cold and warm solvers of these structures and their first refinement (node clustering) in
    this process now, rather than on first use; returns the seconds it took."""
    start = time.perf_counter()
    for structure in structures:
        for s in {structure, dataclasses.replace(structure, grading=options.cluster_grading)}:
            for warm in (False, True):
                driver_for(s, options.solver).solver(warm=warm)
    prepare_verification(model_functions())
    return time.perf_counter() - start


def _refine(cand: _Candidate, attempt, options: PointOptions, done) -> None:
    """Converged but not verified: first the same nodes clustered toward the failure (where the power decays
    with t_p = 0.2 s, far faster than the node spacing), then more nodes (2N-1), each warm from the
    interpolated solution, up to max_nodes."""
    while (options.refine and cand.outcome.status == "converged" and not cand.verification.passed
           and not done()):
        s = cand.structure
        if s.grading < options.cluster_grading:
            finer = dataclasses.replace(s, grading=options.cluster_grading)
        elif 2 * s.nodes - 1 <= options.max_nodes:
            finer = dataclasses.replace(s, nodes=2 * s.nodes - 1)
        else:
            return
        src = driver_for(cand.structure, options.solver).transcription
        dst = driver_for(finer, options.solver).transcription
        cand = attempt(finer, "refine", interpolate(src, cand.outcome.w, dst))


def _not_started(w0) -> SolverOutcome:
    """The outcome of an attempt the budget did not allow (never recorded as an attempt)."""
    w = np.asarray(w0, float)
    return SolverOutcome("time_limit", "", w, np.zeros_like(w), np.zeros(0), 0, 0.0, np.inf)


def _best_converged(cands: list) -> _Candidate | None:
    ok = [c for c in cands if c is not None and c.outcome.status == "converged"]
    return min(ok, key=lambda c: c.outcome.w[-1]) if ok else None


def _verify(fns, tr, w, q, vehicle, options):
    X, C, _V, t, P_r0 = _physical(fns, tr, w, q)
    P_case = q[fns.n_p + POINT_PARAMS.index("P_case_ft_lb_s")]
    return verify(fns, X, C, t, P_r0, P_case, q[:fns.n_p], np.asarray(options.tolerance))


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
    if out.status != "converged":
        return PointResult(status=out.status, ipopt_status=out.ipopt_status, **common)
    drv = driver_for(cand.structure)
    tr = drv.transcription
    X, C, V, t, P_r0 = _physical(fns, tr, out.w, q)
    p = q[:fns.n_p]
    P = SymParams(p)
    P_case = q[fns.n_p + POINT_PARAMS.index("P_case_ft_lb_s")]
    outputs = np.asarray(fns.outputs.map(tr.M)(X, C, V[None, :], p))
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
        max_violation=out.max_violation, ipopt_status=out.ipopt_status,
        mesh={"nodes": cand.structure.nodes, "delay_nodes": cand.structure.delay_nodes,
              "grading": cand.structure.grading, "tf_free_s": tf_free_s},
        trajectory=traj, warm=WarmStart(cand.structure, out.w, out.lam_x, out.lam_g), **common,
    )


def _conditions(vehicle: Vehicle, cond: Conditions) -> dict:
    return dataclasses.asdict(cond) | {"weight_lb": vehicle["weight_lb"], "omega_min": vehicle["Omega_bar_min"]}
