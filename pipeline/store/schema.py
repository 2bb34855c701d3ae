"""Every name the store records: statuses and their groups, flag vocabularies, variables, units, hash text.

Stored codes are a file format: each vocabulary below is spelled out here, in its stored order, and never
derived from the solver's own tuples (a reordering there must not renumber every store). The sweep layer checks
the solver's vocabularies against these (pipeline/sweep/grid.py, `store_inputs`), so a new solver status fails
loudly instead of being written as a code no `flag_meanings` explains.
"""

from __future__ import annotations

import re

import numpy as np

WARM_GROUP = "warm"
# Content hashes (64 bits) are stored as 16 lowercase hex digits ('' for none): uint64 has no netCDF-3 type,
# so `ds.to_netcdf` of a store would fail, and strings compare exactly in any tool. They are coordinates, not data
# variables (text_coordinates): the store's results are then all numbers, as `ds.where` and arithmetic need.
HASHES = ("point_hash", "reference_hash", "trim_hash", "active_set")
STR = np.dtypes.StringDType()  # variable-length UTF-8 in Zarr v3 (a data type with a specification)

# Status codes: 0 (the fill) is not_run; the rest in the order of the solver's vocabulary (model.ocp.result.STATUSES).
FLAGS = ("not_run", "verified", "unverified", "infeasible", "iteration_limit", "time_limit", "solver_error",
         "crashed", "ground", "no_region")
CODE = {name: i for i, name in enumerate(FLAGS)}

# Status groups, defined once. A point is *answered* when its status settles it: a boundary point (verified),
# a ray unsafe down to the ground (ground), or a diagram with no unsafe region at all (no_region: there is
# nothing to bound, which is an answer, not a failure). Every other status is *failed*: no answer, not_run
# included (a point the run should have solved). `hv sweep --fail-on failed`, the sweep's one-line log and its
# `failures`, the rescue in weight and the quality flag not_verified all use this one meaning.
ANSWERED = ("verified", "ground", "no_region")
FAILED = tuple(s for s in FLAGS if s not in ANSWERED)
# Answers that are a boundary point (h0, V0): what the boundary analysis keeps and what a rescue must reach.
BOUNDARY = ("verified", "ground")
# Statuses that may hold boundary values (h0_ft, V0_kn): the answers with a boundary point, and unverified (the
# NLP's answer, which failed the check); any other status holding one is a fault (`hv verify`).
HOLDS_BOUNDARY = ("verified", "unverified", "ground")

TRIM_FLAGS = ("not_run", "trimmed", "out_of_limits", "not_converged", "crashed")
TRIM_CODE = {name: i for i, name in enumerate(TRIM_FLAGS)}
# Per diagram: how its reference point was set. fixed: from the spec; hover / off_hover / no_region: the search's
# outcome (model.ocp.reference); crashed: the search task died; unresolved: no verified unsafe start and some
# start's margin did not verify (no verdict: the diagram's points are not solved, and count as failed).
REFERENCE_FLAGS = ("not_run", "fixed", "hover", "off_hover", "no_region", "crashed", "unresolved")
REFERENCE_CODE = {name: i for i, name in enumerate(REFERENCE_FLAGS)}
# Which start won a point (the part of the attempt's label that names it: pipeline/store/labels.py).
START_KINDS = ("none", "prev", "next", "nominal", "weight", "warm", "seed", "cold", "rescue", "coarse_to_fine",
               "from_ground_check", "ground_check", "fixed", "margin")
START_CODE = {name: i for i, name in enumerate(START_KINDS)}
# IPOPT's return statuses, stored as codes: string variables would break Dataset.where for users.
IPOPT_FLAGS = ("none", "Solve_Succeeded", "Solved_To_Acceptable_Level", "Infeasible_Problem_Detected",
               "Restoration_Failed", "Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded",
               "Maximum_WallTime_Exceeded", "Search_Direction_Becomes_Too_Small", "Error_In_Step_Computation",
               "Invalid_Number_Detected", "Not_Enough_Degrees_Of_Freedom", "Diverging_Iterates",
               "User_Requested_Stop", "Feasible_Point_Found", "Invalid_Option", "Internal_Error", "other")
IPOPT_CODE = {name: i for i, name in enumerate(IPOPT_FLAGS)}
# The state of a point's sensitivities (model.ocp.sensitivity.SENSITIVITY_STATUS). none: not computed (point not
# verified); degenerate: see the variable.
SENSITIVITY_FLAGS = ("none", "ok", "degenerate")

# Quality flags (`quality`, CF flag_masks), judged by pipeline/analysis/quality.py.
QUALITY_FLAGS = (
    "reference_safe",  # rho = 0: the reference point itself can land on this ray (no boundary found on it)
    "tf_at_bound",  # the free flight time sits on a bound: t_f carries no meaning, and may shape the answer
    "improved",  # a neighbour's solution or another start beat the plain chain's answer
    "mesh_dependent",  # the answer moves more than 2 % on the finer mesh (stored where the check ran)
    "on_ground",  # the ray is unsafe down to the ground: the boundary lies on the ground (status 'ground')
    "family_change",  # t_f differs by more than 2x from a verified neighbour's: another solution family
    "spike",  # V0 more than 8 kn above both verified neighbours
    "ground_contact",  # an interior node below 0.5 ft (the first ground contact is not the touchdown)
    "backward",  # touchdown moving backward (u_f < -1 ft/s)
    "not_verified",  # no verified answer (a status not in ANSWERED)
    "no_region",  # the reference search found no unsafe start: nothing to bound
    "over_power",  # the start needs more power than both engines give there: not a flight condition
    "not_boundary",  # the landing margin contradicts the point: safe just inside or unsafe just outside it
    # Between the nodes the integrated flight passes a path limit the NLP holds at the nodes only (Omega_bar_min,
    # the theta bounds, C_T_max) by more than its tolerance (path_error > 1: model/ocp/verify.py). The point
    # still verifies: the landing needs a finer mesh, or a little more margin, to honour the limit throughout.
    "between_nodes",
)
# int16: 15 flags at most (bit 15 is the sign); 14 used.
QUALITY_MASKS = np.array([1 << i for i in range(len(QUALITY_FLAGS))], dtype=np.int16)

# name: (units, long_name, dtype)
SCALARS = {
    "h0_ft": ("ft", "height at engine failure on the H-V boundary", "f8"),
    "V0_kn": ("kn", "speed at engine failure on the H-V boundary", "f8"),
    "rho": ("1", "distance along the ray from the reference point, normalized (eq. 41)", "f8"),
    "tf_s": ("s", "flight time from failure to touchdown", "f8"),
    "tf_at_bound": ("1", "1 where the free final time sits on a bound (t_f then carries no meaning)", "i1"),
    "iterations": ("1", "IPOPT iterations, all attempts", "i4"),
    "solve_s": ("s", "wall time of the solves and verifications, excluding solver builds", "f8"),
    "build_s": ("s", "wall time spent building solvers in this task (once per structure and worker)", "f8"),
    "max_interval_error": ("1", "worst per-interval integration error over tolerance (pass: <= 1)", "f8"),
    "integrator_error": ("1", "integrator self-check error over tolerance", "f8"),
    "max_violation": ("1", "largest constraint violation of the NLP solution", "f8"),
    "replay_departure_s": ("s", "time at which the open-loop replay leaves the tolerance band (NaN: never)", "f8"),
    "mesh_nodes": ("1", "free-phase nodes of the mesh that passed", "i4"),
    "mesh_delay_nodes": ("1", "pilot-delay nodes of the mesh that passed", "i4"),
    "mesh_grading": ("1", "node clustering exponent of the mesh that passed (1: equally spaced)", "f8"),
    "point_hash": ("1", "content hash of everything that determines the point (16 hex digits; '': none)", "u8"),
    "finished_unix_s": ("seconds since 1970-01-01", "when the point was written (UTC)", "f8"),
    "ground_margin_ft": ("ft", "lowest height before touchdown, interpolated between nodes", "f8"),
    "inflow_error": ("1", "worst difference of the NLP's and the simulation's inflow over tolerance (pass: <= 1)",
                     "f8"),
    "path_error": ("1", ("worst excess over a path limit between the nodes (Omega_bar_min, theta bounds, C_T_max)"
                         " along the integrated flight, over its tolerance (flag between_nodes: > 1)"), "f8"),
    "fine_mesh_change": ("1", "relative change of h0 or V0 on a mesh of 2N-1 nodes (NaN: not checked)", "f8"),
    "improved": ("1", "1 where a neighbour's solution or another start beat a plain chain's answer", "i1"),
    "swept_back": ("1", ("1 once the point's chain is complete: swept back to its fixed point (no point improves)"
                         " where the spec sweeps back, its rescues in weight done; a later run reuses complete"
                         " chains only"), "i1"),
    "margin_inside": ("1", ("landing margin just inside the boundary, at rho (1 - 0.02): > 0 expected (NaN: not"
                            " checked or not verified)"), "f8"),
    "margin_outside": ("1", ("landing margin just outside the boundary, at rho (1 + 0.02): <= 0 expected (NaN: not"
                             " checked or not verified)"), "f8"),
}
# Per diagram (every point coordinate but kappa): the reference point and the unsafe hover interval.
REFERENCE_VARS = {
    "h_c_ft": ("ft", "reference height h_c (eq. 41)"),
    "V_c_kn": ("kn", "reference speed V_c (eq. 41)"),
    "h_low_ft": ("ft", "low end of the unsafe interval at V_c found by the reference search (low hover)"),
    "h_high_ft": ("ft", "high end of the unsafe interval at V_c found by the reference search (high hover)"),
    "probe_shift_ft": ("ft", ("how far the probes of the reference search moved the ends of the unsafe interval (0:"
                              " as the chain of warm starts found them; > 0: another family of landings is safe"
                              " there, and the end rests on it)")),
}
TRAJECTORY = {
    "t_s": ("s", "time after the failure"),
    "w_ft_s": ("ft/s", "body-axis normal velocity"),
    "u_ft_s": ("ft/s", "body-axis longitudinal velocity"),
    "theta_deg": ("degree", "pitch attitude"),
    "q_deg_s": ("degree/s", "pitch rate"),
    "Omega_bar": ("1", "rotor speed over nominal"),
    "h_ft": ("ft", "height"),
    "x_ft": ("ft", "horizontal distance"),
    "C_T": ("1", "thrust coefficient"),
    "stick": ("1", "longitudinal stick, normalized"),
    "i_n_deg": ("degree", "nacelle angle"),
    "inflow_bar": ("1", "normalized induced inflow"),
    "power_required_hp": ("hp", "power required"),
    "power_available_hp": ("hp", "power available (eq. 17)"),
    "thrust_total_lb": ("lbf", "total rotor thrust"),
}
# The `warm` group's variables: name -> the NLP dimension it runs along.
WARM = {"warm_w": "nlp_w", "warm_lam_x": "nlp_w", "warm_lam_g": "nlp_g"}
# With `sensitivities: true`: per point and parameter of configs/xv15.yaml (model/ocp/sensitivity.py).
# name: (what one unit of the derivative is, long_name)
SENSITIVITY_VARS = {
    "drho_dp": ("1 per unit of the parameter (parameter_unit)", "derivative of the normalized ray distance rho"),
    "dh0_dp": ("ft per unit of the parameter (parameter_unit)", "derivative of the boundary height h0 along the ray"),
    "dV0_dp": ("kn per unit of the parameter (parameter_unit)", "derivative of the boundary speed V0 along the ray"),
    "h0_elasticity": ("1", "percent change of h0 per percent change of the parameter (NaN where h0 < 1 ft)"),
    "V0_elasticity": ("1", "percent change of V0 per percent change of the parameter (NaN where V0 < 1 kn)"),
}
TRIM_VARS = {
    "theta_deg": ("degree", "trim pitch attitude"),
    "thrust_total_lb": ("lbf", "trim total thrust"),
    "stick": ("1", "trim stick"),
    "delta_e_deg": ("degree", "trim elevator"),
    "power_required_hp": ("hp", "trim power required"),
}
AMBIENT_COORDS = {"pressure_altitude_ft": ("ft", "pressure altitude"),
                  "oat_c": ("degC", "outside air temperature"),
                  "isa_dev_c": ("K", "deviation from the ISA temperature"),
                  "density_altitude_ft": ("ft", "density altitude (derived from the pressure altitude and OAT)")}
UNITS = {"weight_lb": "lbf", "omega_min": "1", "delay_s": "s", "nodes": "1", "kappa_deg": "degree",
         "trim_speed_kn": "kn"}
LONG = {"case": "engine failure case (oei: one engine inoperative, aei: all engines inoperative)",
        "weight_lb": "gross weight", "omega_min": "minimum rotor speed over nominal", "delay_s": "pilot delay",
        "nodes": "requested free-phase nodes", "kappa_deg": "ray angle from the reference point (eq. 41)",
        "perturbation": "one-at-a-time parameter perturbation", "sample": "Monte Carlo sample",
        "node": "collocation node", "trim_speed_kn": "trim ground speed"}


def hash_hex(value: int) -> str:
    """A content hash as stored: 16 lowercase hex digits ('' for 0, none)."""
    value = int(value)
    return f"{value:016x}" if value else ""


def text_coordinates(data: dict) -> dict:
    """The hashes taken out of `data` as coordinates: a text data variable breaks a user's `ds.where(...)`
    (numpy cannot promote the StringDType xarray reads Zarr v3 text as) and any arithmetic on the dataset, while
    `where` and arithmetic leave coordinates alone. On disk they are the same arrays; xarray learns which are
    coordinates from each data variable's `coordinates` attribute."""
    return {name: data.pop(name) for name in HASHES if name in data}


_HEX = re.compile(r"[0-9a-f]{16}")


def hash_ints(stored) -> np.ndarray:
    """Stored hashes back to integers (uint64); anything but 16 hex digits reads as 0 (none: recomputed)."""
    flat = np.asarray(stored, dtype=object).ravel()
    out = np.zeros(flat.size, np.uint64)
    for i, h in enumerate(flat):
        if isinstance(h, str) and _HEX.fullmatch(h):
            out[i] = int(h, 16)
    return out.reshape(np.shape(stored))


# The margin field (a grid of fixed starts, speed_kn x height_ft, instead of rays): its own block, appended.
# A field store's root attribute `store_kind`; a ray store has none.
FIELD_KIND = "margin_field"
FIELD_DIMS = ("speed_kn", "height_ft")  # the last two point dimensions of a field store, in this order
# Per start: name -> (units, long_name, dtype). `status` (FLAGS) and `point_hash` (hex) as for a ray point.
FIELD_SCALARS = {
    "margin": ("1", "landing margin (<= 0 safe)", "f8"),
    "tf_s": ("s", "flight time from failure to touchdown of the margin's landing", "f8"),
    "iterations": ("1", "IPOPT iterations, all attempts", "i4"),
    "solve_s": ("s", "wall time of the margin solves and verifications", "f8"),
    "finished_unix_s": ("seconds since 1970-01-01", "when the point was written (UTC)", "f8"),
    "warm_nodes": ("1", "free-phase nodes of the verified margin's mesh (0: none stored)", "i4"),
    "warm_grading": ("1", "node clustering exponent of the verified margin's mesh", "f8"),
    # The pass across (pipeline/sweep/field.py): an unsafe start solved again from its safe neighbours' landings.
    "across": ("1", ("pass across: 0 not tried, 1 tried from its safe neighbours and kept, 2 a neighbour's "
                     "landing gave a lower verified margin (stored)"), "i1"),
}
# The verdict of a start: none where its margin did not verify (never counted as safe or unsafe).
SAFE_FLAGS = ("no_verdict", "safe", "unsafe")
FIELD_UNITS = {"speed_kn": "kn", "height_ft": "ft"}
FIELD_LONG = {"speed_kn": "level-flight speed at the failure (a fixed start)",
              "height_ft": "height at the failure (a fixed start)"}
