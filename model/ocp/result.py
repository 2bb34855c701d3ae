"""The record every boundary-point solve returns, whatever happened: numbers, trajectory, verification, status."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np

# verified: converged and passed the interval check; unverified: converged, failed it; the rest: IPOPT
# outcomes. The pipeline adds not_run and crashed for points it never solved or whose task died.
# ground: no start on the ray can land, down to the ground itself; the boundary on that ray lies on the ground
# (h0 = 0 at the ray's ground speed), proven by the solver's infeasibility and a fixed start just above it.
# no_region: the diagram's reference search found no unsafe start, so there is no boundary to find (not solved).
STATUSES = ("verified", "unverified", "infeasible", "iteration_limit", "time_limit", "solver_error",
            "not_run", "crashed", "ground", "no_region")


@dataclass
class Trajectory:
    """Nodes of the solution in physical units (t from the failure, s)."""

    t_s: np.ndarray
    w_ft_s: np.ndarray
    u_ft_s: np.ndarray
    theta_deg: np.ndarray
    q_deg_s: np.ndarray
    Omega_bar: np.ndarray
    h_ft: np.ndarray
    x_ft: np.ndarray
    C_T: np.ndarray
    stick: np.ndarray
    i_n_deg: np.ndarray
    inflow_bar: np.ndarray
    power_required_hp: np.ndarray
    power_available_hp: np.ndarray
    thrust_total_lb: np.ndarray

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in asdict(self).items()}


@dataclass
class WarmStart:
    """What a neighbouring solve needs to start from this one (same structure only)."""

    structure: object
    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


@dataclass
class PointResult:
    status: str
    h0_ft: float = float("nan")
    V0_kn: float = float("nan")
    rho: float = float("nan")
    tf_s: float = float("nan")
    tf_at_bound: bool = False
    iterations: int = 0
    solve_s: float = 0.0  # wall time of the solves and verifications, excluding one-off solver builds
    build_s: float = 0.0  # time spent building NLP solvers (once per structure and process)
    check_s: float = 0.0  # wall time of the margins either side (model/ocp/consistency.py) and their re-solve
    max_interval_error: float = float("nan")
    integrator_error: float = float("nan")
    worst_state: str = ""
    replay_departure_s: float | None = None
    ground_margin_ft: float = float("nan")
    inflow_error: float = float("nan")
    # Worst path-limit excess between the nodes over its tolerance (model/ocp/verify.py path_limit_error; > 1:
    # the quality flag between_nodes), and where: a flag, not a failure (the NLP holds these at the nodes).
    path_error: float = float("nan")
    path_worst: str = ""
    replay_final: dict = field(default_factory=dict)
    max_violation: float = float("nan")
    ipopt_status: str = ""
    nodes_requested: int = 0
    mesh: dict = field(default_factory=dict)
    attempts: list = field(default_factory=list)
    conditions: dict = field(default_factory=dict)
    fine_mesh_change: float = float("nan")  # relative change of h0 or V0 on the finer mesh (NaN: not checked)
    start: str = ""  # the start that won: 'warm:prev', 'cold:tf=4,rho=4', 'rescue:...', '...+refine', ...
    improved: bool = False  # the lowest verified answer is not the first one verified (a plain chain's answer)
    trajectory: Trajectory | None = None
    warm: WarmStart | None = None
    families: list = field(default_factory=list)  # distinct verified solutions (WarmStart), lowest rho first
    # The margin either side of the point (model/ocp/consistency.py): just inside > 0, just outside <= 0 expected;
    # not_boundary: a verified margin contradicts that (NaN, False: not checked).
    margin_inside: float = float("nan")
    margin_outside: float = float("nan")
    not_boundary: bool = False
    message: str = ""  # why there is no verified answer: IPOPT's return status, the check that failed ('' if verified)

    @property
    def converged(self) -> bool:
        return self.status in ("verified", "unverified")

    def summary(self) -> dict:
        """Everything but the trajectory and the warm-start data, JSON-ready."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("trajectory", "warm")}
        return _jsonable(out)

    def to_dict(self) -> dict:
        out = self.summary()
        out["trajectory"] = self.trajectory.to_dict() if self.trajectory is not None else None
        return out


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj
