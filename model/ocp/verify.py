"""Independent check of a collocation solution: integrate the dynamics under its control interpolant.

The check uses f_sim (inflow by Newton on eq. 21 with the vortex-ring branch, not the NLP's algebraic
variable), controls linear between nodes (the interpolant Hermite-Simpson's midpoint rule assumes) and the
exact power-available history of eq. 17. Per interval, from each node state to the next node: the acceptance
test. Two more conditions pass or fail a solution: the height between nodes (cubic Hermite from the node heights
and climb rates, eq. 6) stays above the ground until touchdown, and the optimizer's inflow at every node is the
root the simulation's Newton finds (the same law, eq. 21/22, on the same branch). Whole flight, open loop from
the first node: information only, since the airframe is unstable. Between the nodes, along every RK4 substep
of the interval check, the path limits the NLP holds only at the nodes (Omega_bar >= Omega_bar_min, the theta
bounds, C_T <= C_T_max): a quality flag (path_error, between_nodes in the store), never a failure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from model.compiled import compiled_or_interpreted
from model.dynamics import OUTPUT_NAMES, ModelFunctions
from model.normalization import NU, NX
from model.params import PARAM_INDEX
from model.rotor import inflow_newton

# Per-state tolerance of the interval check: w, u (ft/s), theta (rad), q (rad/s), Omega (rad/s), h, x (ft).
DEFAULT_TOLERANCE = np.array([0.5, 0.5, np.radians(0.5), np.radians(2.0), 0.005 * 61.68, 0.5, 2.0])
INFLOW_TOLERANCE = 0.05  # |vbar_NLP - vbar_Newton| at a node, in units of v_h
GROUND_TOLERANCE_FT = 0.5  # how far below h = 0 the interpolated flight may dip before touchdown
# How far past C_T_max the path may go, relative to C_T_max. Controls are linear between nodes, so C_T can pass
# its limit between nodes only where a node does (IPOPT holds the nodes within 1e-8): 0.5 % marks a real
# excess, not roundoff. Omega_bar and theta use the interval check's own tolerances (DEFAULT_TOLERANCE: 0.5 %
# of Omega_0, 0.5 deg): a dip smaller than the integration error the check accepts at a node is not resolved.
CT_PATH_TOLERANCE = 0.005
PATH_LIMITS = ("Omega_bar_min", "theta_min", "theta_max", "C_T_max")


@dataclass(frozen=True)
class _Flight:
    """What the interval check integrated, kept for the replay and the self-check computed on demand."""

    fns: ModelFunctions
    X: np.ndarray
    t: np.ndarray
    aux: np.ndarray
    start: np.ndarray
    fine: np.ndarray
    p: np.ndarray
    tolerance: np.ndarray
    substeps: int


@dataclass
class Verification:
    """Interval errors are normalized by the tolerance: max_interval_error <= 1 passes. The open-loop replay and
    the integrator's self-check are information about a stored answer, not part of passing: they are computed
    when first read (most solves verified are attempts that do not win), from the same inputs."""

    max_interval_error: float
    interval_errors: np.ndarray  # (7, M-1) physical units
    worst_state: str
    worst_interval: int
    passed: bool
    ground_margin_ft: float = float("nan")  # lowest height before touchdown (interpolated between nodes)
    inflow_error: float = float("nan")  # worst |vbar_NLP - vbar_Newton| at the nodes, over INFLOW_TOLERANCE
    path_error: float = float("nan")  # worst path-limit excess between nodes over its tolerance (> 1: flagged)
    path_worst: str = ""  # which limit (PATH_LIMITS) and interval gave path_error, e.g. 'Omega_bar_min@9'
    _flight: _Flight | None = field(default=None, repr=False)

    @cached_property
    def integrator_error(self) -> float:
        """Normalized estimate of the RK4 error itself (step halving)."""
        f = self._flight
        coarse = np.asarray(mapped(interval_flow(f.fns, f.substeps // 2), f.X.shape[1] - 1)(f.start, f.aux, f.p))
        return float(np.max(np.abs(f.fine - coarse) / f.tolerance[:, None]))

    @cached_property
    def replay(self) -> np.ndarray:
        """(7, M) open-loop states at the node times."""
        f = self._flight
        replay = np.empty_like(f.X)
        replay[:, 0] = f.X[:, 0]
        if f.X.shape[1] > 1:
            replay[:, 1:] = np.asarray(open_loop(f.fns, f.substeps, f.X.shape[1] - 1)(f.X[:, 0], f.aux, f.p))
        return replay

    @property
    def replay_departure_s(self) -> float | None:
        """First node time where the replay leaves the tolerance band."""
        f = self._flight
        off = np.max(np.abs(self.replay - f.X) / f.tolerance[:, None], axis=0)
        departed = np.nonzero(off > 1.0)[0]
        return float(f.t[departed[0]]) if departed.size else None

    @property
    def replay_final(self) -> dict:
        r = self.replay
        return {"h_ft": float(r[5, -1]), "w_ft_s": float(r[0, -1]), "u_ft_s": float(r[1, -1]),
                "theta_deg": float(np.degrees(r[2, -1]))}


def rk4_step(fns: ModelFunctions, substeps: int) -> ca.Function:
    """One classical RK4 step of `substeps` on the unit interval, controls linear in time (symbolic, uncompiled:
    the code fingerprint hashes it)."""
    x, s = ca.SX.sym("x", NX), ca.SX.sym("s")
    c0, c1 = ca.SX.sym("c0", NU), ca.SX.sym("c1", NU)
    t0, dt, P_r0, P_case = ca.SX.sym("t0"), ca.SX.sym("dt"), ca.SX.sym("P_r0"), ca.SX.sym("P_case")
    p = ca.SX.sym("p", fns.n_p)
    t_p = p[PARAM_INDEX["t_p_s"]]

    def rhs(xx, ss):  # d x / d s on the unit interval s in [0, 1]
        P_a = (P_r0 - P_case) * ca.exp(-(t0 + ss * dt) / t_p) + P_case
        return fns.f_sim(xx, c0 + ss * (c1 - c0), P_a, p) * dt

    h = 1.0 / substeps
    k1 = rhs(x, s)
    k2 = rhs(x + h / 2 * k1, s + h / 2)
    k3 = rhs(x + h / 2 * k2, s + h / 2)
    k4 = rhs(x + h * k3, s + h)
    aux = ca.vertcat(c0, c1, t0, dt, P_r0, P_case)
    return ca.Function(f"hv_rk4_step_{substeps}", [ca.vertcat(x, s), aux, p],
                       [ca.vertcat(x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), s + h)])


@lru_cache(maxsize=128)
def mapped(f: ca.Function, n: int) -> ca.Function:
    """f mapped over n columns, built once per function and count (every check of a mesh maps the same ones)."""
    return f.map(n)


@lru_cache(maxsize=8)
def interval_flow(fns: ModelFunctions, substeps: int) -> ca.Function:
    """x(t_k) -> x(t_k+1) by classical RK4 with `substeps` steps, controls linear in time."""
    path = interval_path(fns, substeps)
    xs0, aux_in, p_in = (ca.MX.sym(path.name_in(k), path.size_in(k)) for k in range(3))
    return ca.Function("interval_flow", [xs0, aux_in, p_in], [path(xs0, aux_in, p_in)[:, -1]])


@lru_cache(maxsize=32)
def open_loop(fns: ModelFunctions, substeps: int, intervals: int) -> ca.Function:
    """x(t_0) -> x(t_1) ... x(t_n): interval_flow chained over `intervals` intervals in one call (one CasADi call
    instead of one per interval; the same arithmetic)."""
    flow = interval_flow(fns, substeps)
    x, aux_in, p_in = ca.MX.sym("x", NX), ca.MX.sym("aux", flow.size1_in(1)), ca.MX.sym("p", fns.n_p)
    step = ca.Function("replay_step", [x, aux_in, p_in], [flow(ca.vertcat(x, 0.0), aux_in, p_in)])
    return step.mapaccum("replay", intervals)


@lru_cache(maxsize=8)
def interval_path(fns: ModelFunctions, substeps: int) -> ca.Function:
    """x(t_k) -> the state after each of the `substeps` RK4 steps to t_k+1 (NX x substeps; the last is
    interval_flow's), controls linear in time."""
    from model.ocp.derivatives import model_key

    # The check runs after every solve: compiled (the library named by the model, found without generating C).
    (step,) = compiled_or_interpreted((rk4_step(fns, substeps),), key=f"rk4 step {substeps} {model_key(fns)}")
    many = step.mapaccum("rk4_steps", substeps)
    xs0, aux_in, p_in = ca.MX.sym("xs0", NX + 1), ca.MX.sym("aux", step.size1_in(1)), ca.MX.sym("p", fns.n_p)
    out = many(xs0, ca.repmat(aux_in, 1, substeps), ca.repmat(p_in, 1, substeps))
    return ca.Function("interval_path", [xs0, aux_in, p_in], [out[:NX, :]])


STATE_LABELS = ("w", "u", "theta", "q", "Omega", "h", "x")


def prepare_verification(fns: ModelFunctions, substeps: int = 16) -> None:
    """Build (and compile) the integrators `verify` uses, so their one-off cost is not counted as solve time."""
    interval_flow(fns, substeps)
    interval_flow(fns, substeps // 2)
    newton_inflow(fns)


@lru_cache(maxsize=8)
def newton_inflow(fns: ModelFunctions) -> ca.Function:
    """(x, c, p) -> the simulation's inflow vbar (Newton on the law f_sim uses), for comparison with the NLP's."""
    x, c, p = ca.SX.sym("x", NX), ca.SX.sym("c", NU), ca.SX.sym("p", fns.n_p)
    out = fns.outputs(x, c, 1.0, p)  # U_c and U_t do not depend on the inflow (normalized by v_h)
    v = inflow_newton(out[OUTPUT_NAMES.index("U_c")], out[OUTPUT_NAMES.index("U_t")], p[PARAM_INDEX["vrs_blend"]])
    return ca.Function("newton_inflow", [x, c, p], [v])


def path_limit_error(X_path: np.ndarray, C_path: np.ndarray, p: np.ndarray,
                     tolerance: np.ndarray = DEFAULT_TOLERANCE) -> tuple[float, int, int]:
    """The worst excess over the path limits the NLP holds at the nodes only, each over its tolerance, at
    states X_path (7, K) and controls C_path (3, K) in physical units (samples between the nodes): Omega_bar
    below Omega_bar_min and theta outside its bounds (over the interval check's tolerance for Omega and
    theta), C_T above C_T_max (over CT_PATH_TOLERANCE C_T_max). 0 within every limit; > 1 past a tolerance.
    Returns (error, the limit's index in PATH_LIMITS, the sample's index)."""
    def par(name: str) -> float:
        return float(p[PARAM_INDEX[name]])

    C_T_max = par("C_T_max")
    excess = np.vstack([
        (par("Omega_bar_min") * par("Omega0_rad_s") - X_path[4]) / tolerance[4],
        (np.radians(par("theta_min_deg")) - X_path[2]) / tolerance[2],
        (X_path[2] - np.radians(par("theta_max_deg"))) / tolerance[2],
        (C_path[0] - C_T_max) / (CT_PATH_TOLERANCE * C_T_max),
    ])
    if not excess.size:
        return 0.0, 0, 0
    limit, sample = np.unravel_index(np.argmax(excess), excess.shape)
    return max(float(excess[limit, sample]), 0.0), int(limit), int(sample)


def ground_margin(X: np.ndarray, t: np.ndarray, samples: int = 8, final_skip: float = 0.05) -> float:
    """Lowest height (ft) of the flight before touchdown: a cubic Hermite through each interval's node heights
    and climb rates (eq. 6), sampled; the last 5 % of the final interval (the touchdown itself) is left out."""
    h = X[5]
    hdot = X[1] * np.sin(X[2]) - X[0] * np.cos(X[2])
    s = np.linspace(0.0, 1.0, samples + 1)
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    dt = np.diff(t)[:, None]
    curve = (h00 * h[:-1, None] + h10 * dt * hdot[:-1, None] + h01 * h[1:, None] + h11 * dt * hdot[1:, None])
    keep = np.ones_like(curve, bool)
    keep[-1] = s < 1.0 - final_skip
    return float(np.min(curve[keep]))


def verify(fns: ModelFunctions, X: np.ndarray, C: np.ndarray, t: np.ndarray, P_r0: float, P_case: float,
           p: np.ndarray, tolerance: np.ndarray = DEFAULT_TOLERANCE, substeps: int = 16,
           V: np.ndarray | None = None) -> Verification:
    """X (7, M) and C (3, M) in physical units at node times t (s after the failure); V the NLP's inflow at the
    nodes (checked against the simulation's when given)."""
    M = X.shape[1]
    aux = np.vstack([C[:, :-1], C[:, 1:], t[None, :-1], np.diff(t)[None, :], np.full((1, M - 1), P_r0),
                     np.full((1, M - 1), P_case)])
    start = np.vstack([X[:, :-1], np.zeros((1, M - 1))])
    path = np.asarray(mapped(interval_path(fns, substeps), M - 1)(start, aux, p))  # (7, substeps (M-1)), by interval
    fine = path[:, substeps - 1::substeps]
    errors = np.abs(fine - X[:, 1:])
    scaled = errors / tolerance[:, None]
    worst = np.unravel_index(np.argmax(scaled), scaled.shape) if scaled.size else (0, 0)
    max_error = float(np.max(scaled)) if scaled.size else 0.0
    margin = ground_margin(X, t)
    s_frac = np.tile(np.arange(1, substeps + 1) / substeps, M - 1)  # each substep's place in its interval
    k_of = np.repeat(np.arange(M - 1), substeps)
    C_path = C[:, k_of] + s_frac * (C[:, k_of + 1] - C[:, k_of])
    path_err, limit, sample = path_limit_error(path, C_path, p, tolerance)
    inflow_err = 0.0
    if V is not None:
        v_sim = np.asarray(mapped(newton_inflow(fns), M)(X, C, p)).ravel()
        inflow_err = float(np.max(np.abs(v_sim - np.asarray(V).ravel())) / INFLOW_TOLERANCE)
    return Verification(
        max_interval_error=max_error,
        interval_errors=errors,
        worst_state=STATE_LABELS[worst[0]],
        worst_interval=int(worst[1]),
        passed=bool(np.isfinite(max_error) and max_error <= 1.0 and margin >= -GROUND_TOLERANCE_FT
                    and inflow_err <= 1.0),
        ground_margin_ft=margin,
        inflow_error=inflow_err,
        path_error=path_err,
        path_worst=f"{PATH_LIMITS[limit]}@{k_of[sample] if k_of.size else 0}",
        _flight=_Flight(fns, X, t, aux, start, fine, p, tolerance, substeps),
    )
