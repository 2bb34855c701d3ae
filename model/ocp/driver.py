"""IPOPT on a transcribed NLP: built once per structure and process, solved many times, outcome read from stats.

CasADi's compiled solver does not raise when IPOPT fails; the return status is read after every solve and
mapped onto a fixed vocabulary, so a numerical failure is a value, never an exception.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from model.compiled import Deferred
from model.dynamics import ModelFunctions, model_functions
from model.ocp.derivatives import (
    constraint_parts,
    derivative_parts,
    model_key,
    nlp_constraints,
    nlp_derivatives,
)
from model.ocp.problem import Structure
from model.ocp.transcription import HermiteSimpson
from model.params import PAPER_MODEL, ModelFeatures

# IPOPT return statuses -> the solver part of the project's status vocabulary.
_STATUS = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "converged",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
}


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings that matter for reproducibility and for the cost of a failure."""

    max_iter: int = 500
    max_wall_time_s: float = 60.0
    tol: float = 1e-8
    acceptable_tol: float = 1e-5
    linear_solver: str = "mumps"
    # Derivatives of the NLP: "compiled" (per-evaluation C code, derivatives.py; falls back to "interpreted"
    # without a compiler), "interpreted" (same assembly, SX virtual machine) or "casadi" (nlpsol's own AD).
    derivatives: str = "compiled"
    # Adaptive barrier update: about 35% fewer cold iterations than monotone at N = 11-41, and from the
    # constant guesses it reaches the lower local minimum (the one FD SLSQP finds) more often.
    mu_strategy: str = "adaptive"
    # The least multiplier a warm start gives a bound (IPOPT's warm_start_mult_bound_push). At 1e-9 the inactive
    # bounds' multipliers start at ~1e-9, the adaptive barrier near 0, and a start that moved (the next kappa of a
    # chain, the margin 2 % either side of a ray point) crawls along its bounds: at 1e-5 fig7_aei's warm ray
    # solves took 1,272 iterations instead of 1,987 and its boundary checks' margins 1,573 instead of 4,053, every
    # answer within 1e-5 ft and every status and flag the same (at 1e-3 answers moved by 0.03 ft). The margin
    # searches along a line of starts keep 1e-9 (margin.SEARCH_MULT_BOUND_PUSH says why).
    warm_mult_bound_push: float = 1e-5
    # IPOPT's max_resto_iter: successive iterations in the restoration phase before a solve stops (at its
    # iteration limit). None: IPOPT's own (3,000,000). The margin problem sets one (margin.MARGIN_MAX_RESTO_ITER).
    max_resto_iter: int | None = None
    # IPOPT's max_hessian_perturbation: the largest multiple of the identity added to the Lagrangian's Hessian to
    # correct the KKT matrix's inertia; an iteration that needs more goes to the restoration phase, and one there
    # ends the solve as infeasible. None: IPOPT's own (1e20). The margin problem sets one
    # (margin.MARGIN_MAX_HESSIAN_PERTURBATION).
    max_hessian_perturbation: float | None = None

    def ipopt(self, warm: bool) -> dict:
        opts = {
            "ipopt.max_iter": self.max_iter,
            "ipopt.max_wall_time": self.max_wall_time_s,
            "ipopt.tol": self.tol,
            "ipopt.acceptable_tol": self.acceptable_tol,
            "ipopt.linear_solver": self.linear_solver,
            "ipopt.mu_strategy": self.mu_strategy,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
        }
        if self.max_resto_iter is not None:
            opts["ipopt.max_resto_iter"] = self.max_resto_iter
        if self.max_hessian_perturbation is not None:
            opts["ipopt.max_hessian_perturbation"] = self.max_hessian_perturbation
        if warm:  # start from the given primal and dual point, barely pushed off the bounds
            opts |= {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_bound_frac": 1e-9,
                "ipopt.warm_start_slack_bound_frac": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": self.warm_mult_bound_push,
                "ipopt.mu_init": 1e-6,
            }
        return opts


@dataclass
class SolverOutcome:
    status: str  # converged | infeasible | iteration_limit | time_limit | solver_error
    ipopt_status: str
    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    iterations: int
    solve_s: float
    max_violation: float
    extra: dict = field(default_factory=dict)


class Driver:
    """The transcription of one Structure and its IPOPT solvers (a cold one, and a warm one on demand)."""

    def __init__(self, structure: Structure, fns: ModelFunctions, options: SolverOptions, margin: bool = False,
                 earth_sink: bool = False):
        # Drivers of one structure that differ only in their IPOPT options (an iteration cap) share the NLP and
        # its derivative functions, the expensive part of a build.
        self._nlp = nlp_for(structure, fns, margin, earth_sink)
        self.transcription = self._nlp.transcription
        self.options = options
        self._solvers: dict[bool, ca.Function] = {}
        self._generation = self._nlp.generation  # of the NLP's oracle the solvers were built on
        self._g = self._nlp.g

    def solver(self, warm: bool) -> ca.Function:
        # The compiled assembly, once built, replaces the SX one (the same values to the last bit): the solvers
        # are rebuilt on it, in about a millisecond each.
        if self._nlp.upgrade() or self._generation != self._nlp.generation:
            self._solvers.clear()
            self._generation = self._nlp.generation
        if warm not in self._solvers:
            oracle, derivatives = self._nlp.oracle(self.options.derivatives)
            kind = ("margin_" if self.transcription.margin else "") + ("warm" if warm else "cold")
            # show_eval_warnings off: an evaluation that gives NaN (a trial step IPOPT then cuts back) is part of
            # its line search, not news; printed, it is hundreds of lines from the workers of a hard sweep. Display
            # only, so it stays out of SolverOptions and the code fingerprint (no stored answer depends on it).
            self._solvers[warm] = ca.nlpsol(f"hv_{kind}", "ipopt", oracle,
                                            self.options.ipopt(warm) | derivatives | {"show_eval_warnings": False})
        return self._solvers[warm]

    def solve(self, w0, q, lbx, ubx, lam_x0=None, lam_g0=None) -> SolverOutcome:
        warm = lam_g0 is not None
        solver = self.solver(warm)
        args = {"x0": w0, "p": q, "lbx": lbx, "ubx": ubx, "lbg": self.transcription.lbg,
                "ubg": self.transcription.ubg}
        if warm:
            args |= {"lam_x0": lam_x0, "lam_g0": lam_g0}
        start = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # evaluation errors (NaN in a function) surface here in some builds
            return SolverOutcome("solver_error", str(exc).splitlines()[0], np.asarray(w0, float),
                                 np.zeros_like(lbx), np.zeros_like(self.transcription.lbg), 0,
                                 time.perf_counter() - start, np.inf)
        elapsed = time.perf_counter() - start
        stats = solver.stats()
        ipopt_status = str(stats.get("return_status", "unknown"))
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(self._g(w, q)).ravel()
        violation = float(max(np.max(self.transcription.lbg - g, initial=0), np.max(g - self.transcription.ubg,
                                                                                       initial=0),
                              np.max(lbx - w, initial=0), np.max(w - ubx, initial=0)))
        status = _STATUS.get(ipopt_status, "solver_error")
        if status == "converged" and not np.isfinite(violation):
            status = "solver_error"
        return SolverOutcome(status, ipopt_status, w, np.asarray(sol["lam_x"]).ravel(),
                             np.asarray(sol["lam_g"]).ravel(), int(stats.get("iter_count", 0)), elapsed, violation)


class _NLP:
    """One structure's transcription, its constraint function and its derivative functions (built on demand)."""

    # Meshes from this many nodes (the paper's N = 11 up) get their assembly compiled: each library takes 8-110 s
    # of a core to build, once per machine, and the small meshes of tests and coarse first tries would each need
    # their own. (Not a module constant: it decides no answer, so it stays out of the code fingerprint.)
    assembly_min_nodes = 11
    # The compiled assembly's functions (derivatives.constraint_parts, then derivative_parts), by name in its library.
    assembly_names = ("hv_inputs_g", "hv_g_parts", "hv_hess_parts", "hv_jac_parts", "hv_inputs", "hv_inputs_j")

    def __init__(self, structure: Structure, fns: ModelFunctions, margin: bool, earth_sink: bool = False):
        self.transcription = HermiteSimpson(structure, fns, margin, earth_sink)
        self.fns = fns
        self.g = ca.Function("g", [self.transcription.w, self.transcription.nlp["p"]], [self.transcription.nlp["g"]])
        self._oracles: dict[str, tuple[ca.Function, dict]] = {}  # derivative kind -> (NLP function, nlpsol options)
        self._assembly: Deferred | None = None  # the compiled kind's SX assembly, compiled in the background
        self.generation = 0  # bumped when the oracle is rebuilt on the compiled assembly
        self.compiled_assembly = False  # whether the compiled kind's oracle runs the assembly as C

    def oracle(self, kind: str) -> tuple[dict | ca.Function, dict]:
        """What nlpsol is given for derivatives of `kind`: the NLP and the derivative options. With every
        derivative supplied (objective gradient, constraint Jacobian, Lagrangian Hessian), the NLP is an MX
        function calling f and g (g with f_bar compiled per evaluation: derivatives.nlp_constraints, bitwise the SX
        expression's values at a third of its cost), so nlpsol differentiates nothing: a solver for another
        iteration cap or warm start builds in about a millisecond instead of 0.15-0.4 s, and iterates the same.
        The compiled kind's assembly around the per-evaluation functions starts on the SX virtual machine and
        moves to C once its library is built (upgrade(); compiled.Deferred): the same values to the last bit."""
        if kind == "casadi":  # nlpsol's own AD needs the expressions
            return self.transcription.nlp, {}
        if kind not in self._oracles:
            parts = None
            if kind == "compiled" and self.transcription.M >= self.assembly_min_nodes:
                self._assembly = self._deferred_assembly()
                parts = self._accepted(self._assembly.ready())
                if parts is not None:
                    self._assembly = None  # nothing to wait for
                    self.compiled_assembly = True
                else:
                    parts = self._assembly.sx()
            self._oracles[kind] = self._build(kind, parts)
        return self._oracles[kind]

    def upgrade(self) -> bool:
        """Rebuild the compiled kind's oracle on the compiled assembly once it is ready; True when it was."""
        if self._assembly is None or "compiled" not in self._oracles:
            return False
        parts = self._accepted(self._assembly.ready())
        if parts is None:
            return False
        self._oracles["compiled"] = self._build("compiled", parts)
        self._assembly = None  # done: nothing more to check
        self.compiled_assembly = True
        self.generation += 1
        return True

    def _deferred_assembly(self) -> Deferred:
        tr, fns = self.transcription, self.fns  # the model's code and graphs, and the mesh, determine the assembly
        key = f"assembly {model_key(fns)} {tr.structure!r} margin={tr.margin} earth_sink={tr.earth_sink}"
        return Deferred(key, lambda: constraint_parts(tr, fns) + derivative_parts(tr, fns), self.assembly_names)

    def _accepted(self, parts: tuple[ca.Function, ...] | None) -> tuple[ca.Function, ...] | None:
        """The compiled assembly if it gives g bitwise as the SX expression does on a probe (through both the
        constraint parts and the Jacobian's); else None, and the library is never used."""
        if parts is None:
            return None
        rng = np.random.default_rng(20261218)
        w = rng.uniform(0.1, 1.1, self.transcription.n_w)
        q = rng.uniform(0.1, 1.1, self.transcription.nlp["p"].numel())
        tr, fns = self.transcription, self.fns
        reference = np.asarray(self.g(w, q)).ravel()
        try:
            via = [np.asarray(nlp_constraints(tr, fns, True, parts[:2])(w, q)).ravel(),
                   np.asarray(nlp_derivatives(tr, fns, True, parts[2:])["jac_g"](w, q)[0]).ravel()]
        except RuntimeError:  # a library of other shapes
            via = [np.array([np.inf])]
        if not all(np.array_equal(reference, v, equal_nan=True) for v in via):
            self._assembly.reject()
            return None
        return parts

    def _build(self, kind: str, parts: tuple[ca.Function, ...] | None) -> tuple[ca.Function, dict]:
        tr = self.transcription
        x, p = tr.w, tr.nlp["p"]
        # f and g as separate calls: IPOPT evaluates the objective alone, and it must not cost a g.
        f = ca.Function("hv_f", [x, p], [tr.nlp["f"]])
        grad_f = ca.Function("hv_grad_f", [x, p], [tr.nlp["f"], ca.gradient(tr.nlp["f"], x)], ["x", "p"],
                             ["f", "grad_f_x"])
        X, P = ca.MX.sym("x", x.numel()), ca.MX.sym("p", p.numel())
        compiled = kind == "compiled"
        g = nlp_constraints(tr, self.fns, compiled, parts[:2] if parts else None)
        oracle = ca.Function("hv_oracle", [X, P], [f(X, P), g(X, P)], ["x", "p"], ["f", "g"])
        # No Lagrangian gradient (nlp_grad, built at init by default): it serves only the parameters'
        # multipliers, which nothing reads, and it needs reverse derivatives of g that the compiled node
        # function does not have.
        options = {"grad_f": grad_f, "calc_lam_p": False, "no_nlp_grad": True}
        return oracle, options | nlp_derivatives(tr, self.fns, compiled, parts[2:] if parts else None)


def nlp_for(structure: Structure, fns: ModelFunctions, margin: bool, earth_sink: bool = False) -> _NLP:
    """The process-wide NLP of a structure (transcription, constraint and derivative functions), shared by
    every driver of it, however the arguments are spelled."""
    return _nlp(structure, fns, bool(margin), bool(earth_sink))


@lru_cache(maxsize=32)
def _nlp(structure: Structure, fns: ModelFunctions, margin: bool, earth_sink: bool) -> _NLP:
    return _NLP(structure, fns, margin, earth_sink)


@lru_cache(maxsize=32)
def driver_for(structure: Structure, options: SolverOptions = SolverOptions(), margin: bool = False,
               features: ModelFeatures = PAPER_MODEL, earth_sink: bool = False) -> Driver:
    """The process-wide Driver of a structure (of the ray problem, or of the margin problem): the NLP and its
    solvers are built once, then reused. features: the optional terms of the vehicle's model
    (Vehicle.features(); the paper's vehicle has none); earth_sink: the vehicle's touchdown_sink_earth
    (model/params.py)."""
    return Driver(structure, model_functions(features=features), options, margin, earth_sink)
