"""The sweep's Zarr (v3) store: the xarray layout, creation, compatibility, point-by-point writes, read-back.

One store per sweep. The client process is its only writer, so no chunk ever has two writers; a chunk holds
whole chains (every kappa of some combinations of the other axes), as many as fit in about 4 MB. Plain
`xarray.open_zarr(path)` reads the results; the solver state the sweep keeps for warm starts (the NLP
solutions, most of a store's bytes) is a group of its own, `warm`. The store is data only: nothing read from
it (arrays, attributes, the journal) is ever executed, so opening a store from someone else is safe.
"""

from __future__ import annotations

import asyncio
import fcntl
import json
import logging
import math
import os
import re
import shutil
import socket
import struct
import time
import uuid
import warnings
import zlib
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import NoReturn, Self

import dask.array
import numpy as np
import xarray as xr
import zarr
from zarr.core.sync import sync as zarr_sync

from model.atmosphere import power_available_aeo_hp
from model.ocp.problem import Structure
from model.ocp.result import STATUSES, WarmStart
from model.ocp.sensitivity import PARAMETERS as SENSITIVITY_PARAMETERS
from model.ocp.sensitivity import SENSITIVITY_STATUS
from model.ocp.sensitivity import UNITS as SENSITIVITY_UNITS
from model.ocp.transcription import nlp_dimensions
from pipeline.analysis.quality import QUALITY_FLAGS, QUALITY_MASKS, quality_flags
from pipeline.errors import SpecError
from pipeline.store.integrity import Problem, arrays_under, chunk_problems, metadata_problems, read_nodes
from pipeline.sweep.grid import NOMINAL_SAMPLE, Grid

log = logging.getLogger(__name__)

# The store's layout, recorded as the root attribute `layout_version` (stores without it are layout 1). 2: the
# warm starts in their own group, hashes as hex strings, finished_unix_s a CF time. Bump on any change a
# writer of the previous layout could not read or write.
LAYOUT_VERSION = 2
WARM_GROUP = "warm"
# Content hashes (64 bits) are stored as 16 lowercase hex digits ('' for none): uint64 has no netCDF-3 type,
# so `ds.to_netcdf` of a store would fail, and strings compare exactly in any tool.
HASHES = ("point_hash", "reference_hash", "trim_hash", "active_set")
STR = np.dtypes.StringDType()  # variable-length UTF-8 in Zarr v3 (a data type with a specification)

# Status codes: 0 (the fill) is not_run; the rest follow the solver's vocabulary.
FLAGS = ("not_run",) + tuple(s for s in STATUSES if s != "not_run")
CODE = {name: i for i, name in enumerate(FLAGS)}
TRIM_FLAGS = ("not_run", "trimmed", "out_of_limits", "not_converged", "crashed")
# Per diagram: how its reference point was set. fixed: from the spec; hover / off_hover / no_region: the search's
# outcome (model.ocp.reference); crashed: the search task died.
REFERENCE_FLAGS = ("not_run", "fixed", "hover", "off_hover", "no_region", "crashed")
REFERENCE_CODE = {name: i for i, name in enumerate(REFERENCE_FLAGS)}
# Which start won a point (the part of the attempt's label that names it; see model.ocp.solve).
START_KINDS = ("none", "prev", "next", "nominal", "weight", "warm", "seed", "cold", "rescue", "coarse_to_fine",
               "from_ground_check", "ground_check", "fixed")
START_CODE = {name: i for i, name in enumerate(START_KINDS)}
TRIM_CODE = {name: i for i, name in enumerate(TRIM_FLAGS)}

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
    "fine_mesh_change": ("1", "relative change of h0 or V0 on a mesh of 2N-1 nodes (NaN: not checked)", "f8"),
    "improved": ("1", "1 where a neighbour's solution or another start beat a plain chain's answer", "i1"),
    "swept_back": ("1", "1 once the point's chain was swept back to its fixed point (no point improves)", "i1"),
}
# Per diagram (every point coordinate but kappa): the reference point and the unsafe hover interval.
REFERENCE_VARS = {
    "h_c_ft": ("ft", "reference height h_c (eq. 41)"),
    "V_c_kn": ("kn", "reference speed V_c (eq. 41)"),
    "h_low_ft": ("ft", "low end of the unsafe interval at V_c found by the reference search (low hover)"),
    "h_high_ft": ("ft", "high end of the unsafe interval at V_c found by the reference search (high hover)"),
}
# IPOPT's return statuses, stored as codes: string variables would break Dataset.where for users.
IPOPT_FLAGS = ("none", "Solve_Succeeded", "Solved_To_Acceptable_Level", "Infeasible_Problem_Detected",
               "Restoration_Failed", "Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded",
               "Maximum_WallTime_Exceeded", "Search_Direction_Becomes_Too_Small", "Error_In_Step_Computation",
               "Invalid_Number_Detected", "Not_Enough_Degrees_Of_Freedom", "Diverging_Iterates",
               "User_Requested_Stop", "Feasible_Point_Found", "Invalid_Option", "Internal_Error", "other")
IPOPT_CODE = {name: i for i, name in enumerate(IPOPT_FLAGS)}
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
SENSITIVITY_FLAGS = SENSITIVITY_STATUS  # none: not computed (point not verified); degenerate: see the variable
TRIM_VARS = {
    "theta_deg": ("degree", "trim pitch attitude"),
    "thrust_total_lb": ("lbf", "trim total thrust"),
    "stick": ("1", "trim stick"),
    "delta_e_deg": ("degree", "trim elevator"),
    "power_required_hp": ("hp", "trim power required"),
}
UNITS = {"weight_lb": "lbf", "omega_min": "1", "delay_s": "s", "nodes": "1", "kappa_deg": "degree",
         "trim_speed_kn": "kn"}
LONG = {"case": "engine failure case (oei: one engine inoperative, aei: all engines inoperative)",
        "weight_lb": "gross weight", "omega_min": "minimum rotor speed over nominal", "delay_s": "pilot delay",
        "nodes": "requested free-phase nodes", "kappa_deg": "ray angle from the reference point (eq. 41)",
        "perturbation": "one-at-a-time parameter perturbation", "sample": "Monte Carlo sample",
        "node": "collocation node", "trim_speed_kn": "trim ground speed"}


def versions() -> dict[str, str]:
    out = {}
    for dist in ("tiltrotor-hv", "casadi", "numpy", "scipy", "dask", "distributed", "xarray", "zarr"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "unknown"
    return out


def _sizes(grid: Grid) -> tuple[int, int, int]:
    dims = [nlp_dimensions(s) for s in grid.largest.values()]
    return tuple(max(d[i] for d in dims) for i in range(3))


def skeleton(grid: Grid, attrs: dict) -> tuple[xr.Dataset, dict]:
    """The empty results dataset (everything not run) and its Zarr encoding; `warm_skeleton` is the rest."""
    dims, shape = grid.dims, grid.shape
    n_node = _sizes(grid)[0]
    coords: dict = {d: (d, np.array(grid.coords[d], dtype=object if d in ("case", "perturbation") else None),
                        _attrs(d)) for d in dims}
    if grid.variant_dim == "perturbation":
        coords["perturbation_parameter"] = ("perturbation", np.array([v.parameter or "none" for v in grid.variants],
                                                                      dtype=object), {"long_name": "perturbed parameter"})
        coords["perturbation_value"] = ("perturbation", np.array([v.value for v in grid.variants]),
                                        {"long_name": "value of the perturbed parameter"})
    coords["node"] = ("node", np.arange(n_node), {"long_name": LONG["node"]})
    speeds = list(grid.spec.trim.speeds_kn)
    coords["trim_speed_kn"] = ("trim_speed_kn", np.array(speeds), _attrs("trim_speed_kn"))
    data: dict = {}
    enc: dict = {}
    chunk = _chunks(shape, 8, _caps(grid))
    for name, (units, long_name, dtype) in SCALARS.items():
        if name in HASHES:
            data[name] = (dims, _empty(shape, "", STR, chunk), {"long_name": long_name})
            enc[name] = {"chunks": chunk, "fill_value": ""}
            continue
        fill = np.nan if dtype == "f8" else 0
        extra = {"calendar": "proleptic_gregorian"} if units.startswith("seconds since") else {}
        data[name] = (dims, _empty(shape, fill, dtype, chunk), {"units": units, "long_name": long_name} | extra)
        enc[name] = {"chunks": chunk}
    data["status"] = (dims, _empty(shape, 0, np.int8, chunk), {
        "long_name": "outcome of the point", "flag_values": np.arange(len(FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(FLAGS), "comment": "0 (the fill value) means not run"})
    enc["status"] = {"chunks": chunk, "fill_value": 0}
    data["ipopt_status"] = (dims, _empty(shape, 0, np.int8, chunk), {
        "long_name": "IPOPT return status of the chosen attempt",
        "flag_values": np.arange(len(IPOPT_FLAGS), dtype=np.int8), "flag_meanings": " ".join(IPOPT_FLAGS)})
    enc["ipopt_status"] = {"chunks": chunk, "fill_value": 0}
    for name, (units, long_name) in TRAJECTORY.items():
        rows = _chunks(shape, 8 * n_node, _caps(grid)) + (n_node,)
        data[name] = (dims + ("node",), _empty(shape + (n_node,), np.nan, "f8", rows),
                      {"units": units, "long_name": long_name})
        enc[name] = {"chunks": rows}
    data["start"] = (dims, _empty(shape, 0, np.int8, chunk), {
        "long_name": "which start won the point", "flag_values": np.arange(len(START_KINDS), dtype=np.int8),
        "flag_meanings": " ".join(START_KINDS),
        "comment": "prev/next/nominal/weight: a neighbour's solution (along kappa, from the nominal chain, in "
                   "weight); cold/rescue: constant guesses; see model/ocp/solve.py"})
    enc["start"] = {"chunks": chunk, "fill_value": 0}
    data["quality"] = (dims, _empty(shape, 0, np.int16, chunk), {
        "long_name": "quality flags of the point, judged against its diagram", "flag_masks": QUALITY_MASKS,
        "flag_meanings": " ".join(QUALITY_FLAGS), "comment": "0: no flag; see pipeline/analysis/quality.py"})
    enc["quality"] = {"chunks": chunk, "fill_value": 0}
    heads = dims[:-1]
    hshape = shape[:-1]
    h_c = np.broadcast_to(grid.h_c_ft.reshape(grid.h_c_ft.shape + (1,) * (len(hshape) - 2)), hshape).copy()
    for name, (units, long_name) in REFERENCE_VARS.items():
        data[name] = (heads, h_c if name == "h_c_ft" else
                      np.full(hshape, grid.spec.reference.V_c_kn if name == "V_c_kn" else np.nan),
                      {"units": units, "long_name": long_name})
    data["reference_status"] = (heads, np.full(hshape, REFERENCE_CODE["not_run" if grid.spec.reference.auto
                                                                      else "fixed"], np.int8), {
        "long_name": "how the reference point was set", "flag_values": np.arange(len(REFERENCE_FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(REFERENCE_FLAGS)})
    data["reference_hash"] = (heads, np.full(hshape, "", dtype=STR),
                              {"long_name": "content hash of the reference search (16 hex digits; '': none or fixed)"})
    enc["reference_hash"] = {"fill_value": ""}
    data["h_high_open"] = (heads, np.zeros(hshape, np.int8),
                           {"long_name": "1 where unsafe up to the highest height searched (h_high a lower bound)"})
    tdims = grid.trim_dims + ("trim_speed_kn",)
    tshape = tuple(len(coords[d][1]) for d in tdims)
    for name, (units, long_name) in TRIM_VARS.items():
        data[f"trim_{name}"] = (tdims, np.full(tshape, np.nan), {"units": units, "long_name": long_name})
    data["trim_status"] = (tdims, np.zeros(tshape, np.int8), {
        "long_name": "outcome of the trim", "flag_values": np.arange(len(TRIM_FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(TRIM_FLAGS)})
    enc["trim_status"] = {"fill_value": 0}
    aeo = np.full(tshape[:-1], np.nan)
    for job in grid.trims:
        aeo[job.index] = power_available_aeo_hp(job.vehicle)
    data["power_available_aeo_hp"] = (tdims[:-1], aeo, {
        "units": "hp", "long_name": "all-engines power available before the failure (takeoff rating, lapsed)",
        "comment": "a start needing more (power_required_hp at node 0) is flagged over_power in `quality`"})
    data["trim_hash"] = (tdims[:-1], np.full(tshape[:-1], "", dtype=STR),
                         {"long_name": "content hash of the trim's parameters and speeds (16 hex digits; '': none)"})
    enc["trim_hash"] = {"fill_value": ""}
    if grid.spec.sensitivities:
        _sensitivity_skeleton(data, enc, coords, dims, shape, chunk, _caps(grid))
    _ambient_coordinates(grid, coords)
    rule = grid.spec.problem.delay_rule
    if rule is not None:  # the delay each ray was solved with (the delay_s dimension holds 0)
        coords["pilot_delay_s"] = ("kappa_deg", np.array([rule.delay_s(k) for k in grid.coords["kappa_deg"]]),
                                   {"units": "s", "long_name": "pilot delay of the ray's branch (problem.delay_rule)",
                                    "comment": f"upper branch (kappa >= {rule.split_kappa_deg:g} deg) {rule.upper_s:g} s,"
                                               f" lower {rule.lower_s:g} s; basis: {rule.basis}"})
    if grid.variant_dim == "sample":
        for name in sorted(grid.variants[-1].overrides):
            data[f"sample_{name}"] = ("sample", np.array([v.overrides[name] for v in grid.variants]),
                                      {"long_name": f"Monte Carlo value of {name}"})
        coords["sample_is_nominal"] = ("sample", (np.arange(len(grid.variants)) == NOMINAL_SAMPLE).astype(np.int8),
                                       {"long_name": "1 for the nominal parameter set (sample 0), 0 for a draw",
                                        "comment": "the nominal member seeds every chain and is the expansion point"
                                                   " of the linearized band; the Monte Carlo quantiles leave it out"})
    return xr.Dataset(data, coords=coords, attrs=attrs), enc


AMBIENT_COORDS = {"pressure_altitude_ft": ("ft", "pressure altitude"),
                  "oat_c": ("degC", "outside air temperature"),
                  "isa_dev_c": ("K", "deviation from the ISA temperature"),
                  "density_altitude_ft": ("ft", "density altitude (derived from the pressure altitude and OAT)")}


def _ambient_coordinates(grid: Grid, coords: dict) -> None:
    """The air of the points: each ambient axis a dimension, the other ambient numbers coordinates over those
    axes (scalars for a spec's fixed `ambient`); nothing at all for a sea-level, standard sweep without one."""
    states = grid.ambient
    if not states or all(v is None for v in states.values()):
        return
    dims = grid.ambient_dims
    shape = tuple(len(grid.coords[d]) for d in dims)
    for name, (units, long_name) in AMBIENT_COORDS.items():
        if name in dims:
            coords[name] = (name, np.asarray(grid.coords[name], float), {"units": units, "long_name": long_name})
            continue
        values = np.empty(shape)
        for idx, state in states.items():
            values[idx] = getattr(state, name)
        coords[name] = (dims, values if dims else float(values), {"units": units, "long_name": long_name})


def _sensitivity_skeleton(data: dict, enc: dict, coords: dict, dims, shape, chunk, caps: dict) -> None:
    """The sensitivity variables: a `parameter` dimension over every parameter of the vehicle file."""
    n = len(SENSITIVITY_PARAMETERS)
    coords["parameter"] = ("parameter", np.array(SENSITIVITY_PARAMETERS, dtype=object),
                           {"long_name": "vehicle parameter (configs/xv15.yaml)"})
    coords["parameter_unit"] = ("parameter", np.array(SENSITIVITY_UNITS, dtype=object),
                                {"long_name": "unit of the parameter"})
    rows = _chunks(shape, 8 * n, caps) + (n,)
    for name, (per, long_name) in SENSITIVITY_VARS.items():
        attrs = {"long_name": long_name} | ({"units": "1"} if per == "1" else {"comment": f"in {per}"})
        data[name] = (dims + ("parameter",), _empty(shape + (n,), np.nan, "f8", rows), attrs)
        enc[name] = {"chunks": rows}
    data["sensitivity_status"] = (dims, _empty(shape, 0, np.int8, chunk), {
        "long_name": "state of the point's sensitivities", "flag_values": np.arange(len(SENSITIVITY_FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(SENSITIVITY_FLAGS),
        "comment": "degenerate: a constraint sits at its bound without a multiplier, so a perturbation of one sign "
                   "changes the active set and the derivative holds one way at most; none: not verified"})
    enc["sensitivity_status"] = {"chunks": chunk, "fill_value": 0}
    data["active_set"] = (dims, _empty(shape, "", STR, chunk), {
        "long_name": "digest of the constraints the solution holds on (16 hex digits; '': none)",
        "comment": "two points of one mesh with different digests sit on different active sets: a first-order "
                   "prediction from one does not reach the other"})
    enc["active_set"] = {"chunks": chunk, "fill_value": ""}


def warm_skeleton(grid: Grid) -> tuple[xr.Dataset, dict]:
    """The `warm` group, empty: each point's chosen NLP solution (primal, bound and constraint multipliers),
    padded with NaN to the sweep's largest NLP, so a resumed run still warm-starts from stored neighbours."""
    dims, shape = grid.dims, grid.shape
    _, n_w, n_g = _sizes(grid)
    coords = {d: (d, np.array(grid.coords[d], dtype=object if d in ("case", "perturbation") else None), _attrs(d))
              for d in dims}
    data, enc = {}, {}
    for name, dim in WARM.items():
        n = n_w if dim == "nlp_w" else n_g
        rows = _chunks(shape, 8 * n, _caps(grid)) + (n,)
        data[name] = (dims + (dim,), _empty(shape + (n,), np.nan, "f8", rows),
                      {"long_name": f"solution of the chosen NLP for warm starts ({name[5:]})"})
        enc[name] = {"chunks": rows}
    attrs = {"title": f"solver state of {grid.spec.name}: warm starts (not results)",
             "comment": "read by the sweep only; the results are the store's root group"}
    return xr.Dataset(data, coords=coords, attrs=attrs), enc


def hash_hex(value: int) -> str:
    """A content hash as stored: 16 lowercase hex digits ('' for 0, none)."""
    value = int(value)
    return f"{value:016x}" if value else ""


_HEX = re.compile(r"[0-9a-f]{16}")


def hash_ints(stored) -> np.ndarray:
    """Stored hashes back to integers (uint64); anything but 16 hex digits reads as 0 (none: recomputed)."""
    flat = np.asarray(stored, dtype=object).ravel()
    out = np.zeros(flat.size, np.uint64)
    for i, h in enumerate(flat):
        if isinstance(h, str) and _HEX.fullmatch(h):
            out[i] = int(h, 16)
    return out.reshape(np.shape(stored))


CHUNK_BYTES = 4 << 20
# Along a Monte Carlo store's `sample` dimension at most this many samples a chunk: samples are solved in
# order, so a batch of writes touches a chunk or two per variable instead of rewriting one chunk that holds
# every sample, and the chunks of finished samples are final while the store grows.
SAMPLE_CHUNK = 64


def _chunks(shape: tuple[int, ...], bytes_per_point: int, caps: dict[int, int] | None = None) -> tuple[int, ...]:
    """Chunk shape over the point dimensions: the whole kappa axis, then as many chains as fit in CHUNK_BYTES,
    filling the innermost dimensions first (at most caps[axis] along an axis). Few, larger chunks keep each
    batch of writes to a few operations per variable (each Zarr chunk operation costs the client about a
    millisecond)."""
    room = max(1, CHUNK_BYTES // max(1, bytes_per_point * shape[-1]))
    out = [shape[-1]]
    for axis in reversed(range(len(shape) - 1)):
        take = max(1, min(shape[axis], room, (caps or {}).get(axis, shape[axis])))
        out.append(take)
        room = max(1, room // take)
    return tuple(reversed(out))


def _caps(grid: Grid) -> dict[int, int]:
    return {grid.dims.index("sample"): SAMPLE_CHUNK} if grid.variant_dim == "sample" else {}


def _empty(shape, fill, dtype, chunks):
    """A lazy array of the fill value: the store gets its metadata, and no chunk is written until a result is
    (Zarr reads an unwritten chunk as the fill value). Named, not tokenized: hashing the arguments (dask
    pickles the fill function for it) cost ~20 ms an array, a second for every layout built."""
    return dask.array.full(shape, fill, dtype=dtype, chunks=chunks, name=f"hv-fill-{uuid.uuid4().hex}")


def _attrs(dim: str) -> dict:
    out = {"long_name": LONG.get(dim, dim)}
    if dim in UNITS:
        out["units"] = UNITS[dim]
    return out


def store_attrs(grid: Grid, fingerprint: str, sweep_hash: str) -> dict:
    return {
        "title": f"H-V boundary points: {grid.spec.name}",
        "Conventions": "CF-1.10",
        "description": grid.spec.description,
        "spec_file": str(grid.spec_path),
        "spec": json.dumps(grid.spec.model_dump(mode="json"), sort_keys=True),
        "vehicle_file": grid.vehicle.path,
        "vehicle": json.dumps(dict(grid.vehicle.values), sort_keys=True),
        "vehicle_sources": json.dumps(dict(grid.vehicle.sources), sort_keys=True),
        "code_fingerprint": fingerprint,
        "sweep_hash": sweep_hash,
        "versions": json.dumps(versions(), sort_keys=True),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "runs": "[]",
        "layout_version": LAYOUT_VERSION,
    }


def prepare(path: Path, grid: Grid, attrs: dict) -> bool:
    """Create the store, or check an existing one holds this grid. True if it was created."""
    if path.exists():
        check_compatible(path, grid, chunks=True)
        return False
    ds, enc = skeleton(grid, attrs)
    warm, warm_enc = warm_skeleton(grid)
    # Written beside the store and renamed into place: a store appears whole or not at all. Written in place,
    # a Ctrl-C or a full disk during the creation left a root group without arrays, refused by every later run.
    partial = path.with_name(f".{path.name}.creating")
    shutil.rmtree(partial, ignore_errors=True)  # left by a run killed while creating (it held the lock too)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)
            ds.to_zarr(partial, mode="w-", encoding=enc, zarr_format=3, consolidated=False, compute=False)
            warm.to_zarr(partial, group=WARM_GROUP, mode="w-", encoding=warm_enc, zarr_format=3,
                         consolidated=False, compute=False)
            zarr.consolidate_metadata(partial)
        os.rename(partial, path)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return True


def root_attributes(path: Path) -> dict:
    """The store's root attributes read from its zarr.json as JSON (SpecError if it is not a sweep store)."""
    meta = Path(path) / "zarr.json"
    if not Path(path).is_dir() or not meta.is_file():
        raise SpecError(f"{path}: exists but is not a sweep store (no zarr.json); use another --store")
    try:
        attrs = json.loads(meta.read_bytes()).get("attributes", {})
    except (ValueError, UnicodeDecodeError, AttributeError):
        raise SpecError(f"{meta}: not valid Zarr metadata; the store is damaged and was not changed"
                        f" (hv verify {path} lists every fault)") from None
    if not isinstance(attrs, dict) or "spec" not in attrs or "sweep_hash" not in attrs:
        raise SpecError(f"{path}: exists but is not a sweep store (no 'spec' attribute); use another --store")
    return attrs


def layout_of(attrs: dict) -> int | None:
    """The layout version a store's attributes record (1: before it was recorded; None: not a number)."""
    v = attrs.get("layout_version", 1)
    return v if type(v) is int else None


def check_compatible(path: Path, grid: Grid, chunks: bool = False) -> None:
    """Refuse (SpecError, one line naming the file) a store this sweep must not write into: not a sweep store,
    another layout or grid, damaged metadata (a node missing or unreadable on disk, or the consolidated copy
    the readers use saying otherwise), with `chunks` a chunk that cannot be decoded, or a journal the writer
    would refuse. Reads only; the checks run before any cluster starts and again under the store's lock."""
    path = Path(path)
    layout = layout_of(root_attributes(path))
    if layout != LAYOUT_VERSION:
        raise SpecError(f"{path}: a store of layout {layout} (an earlier version of this tool; this one writes layout"
                        f" {LAYOUT_VERSION}: warm starts in their own group); use another --store")
    nodes, unreadable = read_nodes(path)
    fresh, _ = skeleton(grid, {})
    warm, _ = warm_skeleton(grid)
    # A node on disk the consolidated copy lacks is harmless (the run's end consolidates again); anything else
    # would lose a variable or fail mid-run.
    problems = [p for p in metadata_problems(nodes, unreadable) if "not in the consolidated" not in p.message]
    reported = {p.file for p in problems}
    problems += [Problem("metadata", f, "missing") for f in (f"{WARM_GROUP}/{n}/zarr.json" for n in warm.variables)
                 if f.removesuffix("/zarr.json") not in nodes and f not in reported]
    if problems:
        _damaged(path, problems[0])
    try:
        old = xr.open_zarr(path)
        old_warm = xr.open_zarr(path, group=WARM_GROUP)
    except Exception as exc:  # noqa: BLE001 - any unreadable path is the same user error
        raise SpecError(f"{path}: exists but is not a sweep store ({type(exc).__name__}); use another --store") from None
    sizes, want = dict(old.sizes) | dict(old_warm.sizes), dict(fresh.sizes) | dict(warm.sizes)
    for dim in (*grid.dims, "node", "nlp_w", "nlp_g", "trim_speed_kn"):
        a = sizes.get(dim)
        if a != want.get(dim) or (dim in grid.coords and list(old[dim].values) != list(grid.coords[dim])):
            raise SpecError(f"{path}: holds a different grid ({dim} differs from the spec); use another --store")
    if set(sizes) != set(want):
        raise SpecError(f"{path}: holds a different grid (dimensions differ); use another --store")
    missing = sorted(set(fresh.variables) - set(old.variables))
    if missing:
        raise SpecError(f"{path}: written by another version of this tool (no '{missing[0]}'); use another --store")
    if chunks:  # every chunk the run may read or rewrite: a garbled one refuses the run before it writes anything
        bad = chunk_problems(path, arrays_under(nodes, ("", WARM_GROUP)))
        if bad:
            _damaged(path, bad[0])
    # A journal the next writer would refuse stops the sweep here, before any cluster starts.
    read_journal(path / StoreWriter.JOURNAL, journal_layout(open_arrays(path, "r")))


def _damaged(path: Path, problem: Problem) -> NoReturn:
    raise SpecError(f"{path / problem.file}: {problem.message}; the store is damaged and was not changed"
                    f" (hv verify {path} lists every fault)")


def open_arrays(path: Path, mode: str, consolidated: bool | None = None) -> dict:
    """The arrays a sweep reads and writes, by variable name: the results' and the warm group's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)  # the journal file in the store
        group = zarr.open_group(path, mode=mode, use_consolidated=consolidated)
        arrays = {name: group[name] for name in group.array_keys()}
        warm = group[WARM_GROUP]
        return arrays | {name: warm[name] for name in warm.array_keys()}


@dataclass
class StoredState:
    point_hash: np.ndarray
    status: np.ndarray  # codes
    trim_hash: np.ndarray  # (weight, ambient axes, variant if any)
    rho: np.ndarray
    swept_back: np.ndarray
    reference_hash: np.ndarray  # per diagram (point dimensions but kappa)
    reference_status: np.ndarray
    h_c_ft: np.ndarray
    V_c_kn: np.ndarray
    h_low_ft: np.ndarray
    h_high_ft: np.ndarray
    h_high_open: np.ndarray


def read_state(path: Path, journal: bool = False) -> StoredState:
    """What the store holds (hashes as uint64, 0 for none); with `journal`, as it will be once the writer has
    replayed the journal a crashed run left (what `--dry-run` must count)."""
    g = zarr.open_group(path, mode="r")
    trim = hash_ints(g["trim_hash"][...])

    def arr(name):
        return np.asarray(g[name][...])

    state = StoredState(hash_ints(g["point_hash"][...]), arr("status"), trim,
                        arr("rho"), arr("swept_back"), hash_ints(g["reference_hash"][...]), arr("reference_status"),
                        arr("h_c_ft"), arr("V_c_kn"), arr("h_low_ft"), arr("h_high_ft"), arr("h_high_open"))
    if journal:
        for idx, values in read_journal(Path(path) / StoreWriter.JOURNAL, journal_layout(open_arrays(path, "r"))):
            for name in ("point_hash", "status", "rho", "swept_back"):  # later records win, as in the replay
                getattr(state, name)[idx] = values[name]
    return state


def read_warm(path: Path, index: tuple[int, ...], constant_nacelle: bool) -> WarmStart | None:
    """The stored solution of a point as a warm start for its neighbour (None if it has none)."""
    g = zarr.open_group(path, mode="r")
    nodes = int(g["mesh_nodes"][index])
    if nodes < 3:
        return None
    structure = Structure(nodes=nodes, delay_nodes=int(g["mesh_delay_nodes"][index]),
                          grading=float(g["mesh_grading"][index]), constant_nacelle=constant_nacelle)
    _, n_w, n_g = nlp_dimensions(structure)
    warm = g[WARM_GROUP]
    w = np.asarray(warm["warm_w"][index][:n_w])
    if not np.all(np.isfinite(w)):
        return None
    return WarmStart(structure, w, np.asarray(warm["warm_lam_x"][index][:n_w]),
                     np.asarray(warm["warm_lam_g"][index][:n_g]))


class StoreWriter:
    """Writes results into the store as they arrive; the client is the only writer.

    Each result is appended to a journal inside the store at once (well under a millisecond) and moved into
    the Zarr arrays in batches, one read-modify-write per chunk and variable, every `flush_interval_s`: a
    point touches ~40 arrays, and writing them per point cost the client ~40 ms of CPU per point, more than
    the solve itself. A crash loses only the solves in flight: the next writer replays the journal first.

    The journal is data only (see `read_journal`): per result a JSON header naming each variable's dtype and
    shape, the raw bytes, and a CRC-32, checked against the store's own layout before any of it is written.
    """

    JOURNAL = "_journal.bin"
    # Journals of earlier versions were pickles: never read (unpickling runs code), only reported.
    LEGACY_JOURNAL = "_journal.pkl"

    def __init__(self, path: Path, flush_interval_s: float = 10.0, max_pending: int = 2048):
        self.path = Path(path)
        self.group = zarr.open_group(path, mode="r+")
        self._arrays = open_arrays(self.path, "r+")
        self._layout = journal_layout(self._arrays)
        self.n_node = self._arrays["t_s"].shape[-1]
        self.flush_interval_s, self.max_pending = flush_interval_s, max_pending
        self._pending: list[tuple[tuple[int, ...], dict]] = []
        self._last_flush = time.monotonic()
        legacy = self.path / self.LEGACY_JOURNAL
        if legacy.exists():
            log.warning("%s: a pickle journal of an earlier version, not read (unpickling can run code): its results,"
                        " if any, are not replayed; delete it once you no longer need it", legacy)
        self._journal_path = self.path / self.JOURNAL
        replayed = read_journal(self._journal_path, self._layout)  # refuses a bad journal before any write
        if replayed:  # the previous run stopped before moving these into the arrays
            self._pending = replayed
            self._flush_arrays()
        self._journal = open(self._journal_path, "wb")  # noqa: SIM115 - kept open for appends until close()
        self.replayed = len(replayed)

    def write_point(self, out) -> None:
        values = self.point_values(out)
        self._journal.write(encode_record(out.index, values, self._layout))
        self._journal.flush()
        self._pending.append((out.index, values))
        if len(self._pending) >= self.max_pending or time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def point_values(self, out) -> dict[str, object]:
        r = out.result
        values: dict[str, object] = {}
        for name, (_units, _long, dtype) in SCALARS.items():
            value = r.mesh.get(name[5:]) if name.startswith("mesh_") else getattr(r, name, None)
            values[name] = _scalar(value, dtype)
        values |= {"point_hash": np.uint64(out.point_hash), "finished_unix_s": time.time(),
                   "status": np.int8(CODE[r.status]), "start": np.int8(START_CODE.get(start_kind(r.start), 0)),
                   "improved": np.int8(bool(r.improved)), "swept_back": np.int8(bool(getattr(out, "swept_back", 0))),
                   "ipopt_status": np.int8(IPOPT_CODE.get(r.ipopt_status, IPOPT_CODE["other"])
                                           if r.ipopt_status else 0)}
        traj = r.trajectory
        for name in TRAJECTORY:
            row = np.full(self.n_node, np.nan)
            if traj is not None:
                v = np.asarray(getattr(traj, name), float)
                row[:v.size] = v
            values[name] = row
        for name in WARM:
            row = np.full(self._arrays[name].shape[-1], np.nan)
            if r.warm is not None:
                v = {"warm_w": r.warm.w, "warm_lam_x": r.warm.lam_x, "warm_lam_g": r.warm.lam_g}[name]
                row[:v.size] = v
            values[name] = row
        if "dh0_dp" in self._arrays:
            values |= sensitivity_values(getattr(out, "sensitivity", None), self._arrays["dh0_dp"].shape[-1])
        return values

    def flush(self) -> None:
        """Move the journalled results into the arrays, then empty the journal."""
        self._flush_arrays()
        self._journal.seek(0)
        self._journal.truncate()
        self._journal.flush()

    def close(self) -> None:
        self.flush()
        self._journal.close()
        self._journal_path.unlink(missing_ok=True)

    def _flush_arrays(self) -> None:
        self._last_flush = time.monotonic()
        if not self._pending:
            return
        latest: dict[tuple[int, ...], dict] = {}
        for idx, values in self._pending:  # a later result for the same point wins
            latest[idx] = values
        self._pending = []
        for values in latest.values():  # journalled as integers (raw bytes), stored as hex
            for name in HASHES:
                if name in values:
                    values[name] = hash_hex(values[name])
        names = list(next(iter(latest.values())))

        def regions(name):
            """The pending points of one variable grouped by the chunk that holds them."""
            arr = self._arrays[name]
            grid = arr.chunks[:len(next(iter(latest)))]
            out: dict = {}
            for idx, values in latest.items():
                out.setdefault(tuple(i // c for i, c in zip(idx, grid)), []).append((idx, values[name]))
            for key, points in out.items():
                lo = [k * c for k, c in zip(key, grid)]
                region = tuple(slice(a, min(a + c, n)) for a, c, n in zip(lo, grid, arr.shape))
                yield arr, region, lo, points

        async def write(arr, region, lo, points):
            block = np.array(await arr._async_array.getitem(region))
            for idx, value in points:
                block[tuple(i - a for i, a in zip(idx, lo))] = value
            await arr._async_array.setitem(region, block)

        async def all_writes():
            await asyncio.gather(*(write(*r) for n in names for r in regions(n)))

        try:
            zarr_sync(all_writes())
        except AttributeError:  # a zarr without the async internals: the plain, slower path
            for idx, values in latest.items():
                for name, value in values.items():
                    self._arrays[name][idx] = value

    def write_reference(self, out, status: str | None = None) -> None:
        """A diagram's reference point (and the unsafe hover interval the search found)."""
        a, ref, idx = self._arrays, out.reference, out.index
        for name in REFERENCE_VARS:
            a[name][idx] = float(getattr(ref, name))
        a["reference_status"][idx] = REFERENCE_CODE[status or ref.status]
        a["reference_hash"][idx] = hash_hex(out.reference_hash)
        a["h_high_open"][idx] = int(ref.open_top)

    def write_fixed_references(self, grid: Grid) -> None:
        """Diagrams whose h_c the spec fixes: the spec's reference as it is now (it may have changed since the
        store was made; the points solved against it carry it in their hashes), no search, no interval."""
        if grid.spec.reference.auto:
            return
        a = self._arrays
        heads = a["h_c_ft"].shape
        a["h_c_ft"][...] = np.broadcast_to(grid.h_c_ft.reshape(grid.h_c_ft.shape + (1,) * (len(heads) - 2)), heads)
        a["V_c_kn"][...] = np.full(heads, float(grid.spec.reference.V_c_kn))
        for name in ("h_low_ft", "h_high_ft"):
            a[name][...] = np.full(heads, np.nan)
        a["reference_status"][...] = np.full(heads, REFERENCE_CODE["fixed"], np.int8)
        a["reference_hash"][...] = np.full(heads, "", dtype=STR)
        a["h_high_open"][...] = np.zeros(heads, np.int8)

    def mark_swept_back(self, indices) -> None:
        """Chains at their fixed point: flag their points (written directly; a handful of chunk writes)."""
        arr = self._arrays["swept_back"]
        for idx in indices:
            arr[idx] = 1

    def write_quality(self) -> dict[str, int]:
        """Judge every point against its diagram (pipeline/analysis/quality.py) and store the flags; returns counts."""
        self.flush()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)  # the journal file beside
            ds = xr.open_zarr(self.path, consolidated=False)
            q = quality_flags(ds)
        self._arrays["quality"][...] = q
        self._arrays["quality"].attrs.update({"flag_masks": QUALITY_MASKS.tolist(),
                                              "flag_meanings": " ".join(QUALITY_FLAGS)})  # older stores: new flags
        return {name: int(np.count_nonzero(q & mask)) for name, mask in zip(QUALITY_FLAGS, QUALITY_MASKS)}

    def write_trim(self, out) -> None:
        a = self._arrays
        idx = out.index  # (weight, ambient axes, variant): the store's trim dimensions
        a["trim_hash"][idx] = hash_hex(out.trim_hash)
        for name in TRIM_VARS:
            a[f"trim_{name}"][idx] = [getattr(p, name) for p in out.points] if out.points else np.nan
        a["trim_status"][idx] = ([TRIM_CODE.get(p.status, TRIM_CODE["not_converged"]) for p in out.points]
                                 if out.points else TRIM_CODE["crashed"])

    def finish(self, run: dict, attrs: dict) -> None:
        """Record the run, refresh the provenance attributes, consolidate the metadata."""
        self.close()
        runs = json.loads(self.group.attrs.get("runs", "[]"))
        runs.append(run)
        self.group.attrs.update({k: v for k, v in attrs.items() if k != "created"} | {"runs": json.dumps(runs)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)
            zarr.consolidate_metadata(self.path)


class StoreLock:
    """One sweep at a time per store: a second writer would interleave chunk writes with the first.

    The lock is an exclusive flock(2) on a file beside the store (`PATH.lock`), which also holds the owner's
    host and pid for the error message. The kernel drops a flock when its process dies, however it dies, so
    a lock left by a dead process is free without anyone judging it stale, and taking it is one atomic call:
    of any number of processes racing for the same file, exactly one gets it. (The previous scheme read the
    pid, checked it was dead and replaced the file: two processes could both do that and both 'own' it.)
    flock works across hosts on NFSv4 and on local file systems; where the file system has no locks the
    sweep stops with one line saying so.
    """

    ATTEMPTS = 20

    def __init__(self, store: Path):
        self.store = Path(store)
        self.path = Path(f"{self.store.resolve()}.lock")
        self._fd: int | None = None

    @property
    def owned(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> Self:
        me = f"{socket.gethostname()} {os.getpid()}".encode()
        for _ in range(self.ATTEMPTS):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise SpecError(f"{self.store}: cannot create its lock file {self.path} ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read_owner(fd)
                os.close(fd)
                raise SpecError(f"{self.store}: in use by another sweep ({owner or 'unknown'}); wait for it to"
                                f" finish or use another --store") from None
            except OSError as exc:
                os.close(fd)
                raise SpecError(f"{self.store}: cannot lock {self.path} ({exc.strerror}); this file system may"
                                f" not support locks: put the store on a local disk") from None
            # The previous owner unlinks the file before it lets go: if that happened between our open() and
            # flock(), we hold a lock on a file nobody else will open. Only the file at the path counts.
            try:
                current = os.stat(self.path)
            except FileNotFoundError:
                current = None
            held = os.fstat(fd)
            if current is None or (current.st_dev, current.st_ino) != (held.st_dev, held.st_ino):
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, me, 0)
            self._fd = fd
            return self
        raise SpecError(f"{self.store}: could not take its lock {self.path} (it keeps being replaced)")

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            # Unlink while still holding the lock, then release: a waiter that opened this file sees it is no
            # longer at the path and starts over.
            self.path.unlink(missing_ok=True)
            os.close(self._fd)
            self._fd = None


def _read_owner(fd: int) -> str:
    """The 'host pid' a lock file holds (empty while its owner has not written it yet)."""
    try:
        return os.pread(fd, 256, 0).decode(errors="replace").strip()
    except OSError:
        return ""


def sensitivity_values(sens, n: int) -> dict[str, object]:
    """A point's sensitivity variables (NaN and status 'none' without sensitivities)."""
    values: dict[str, object] = {name: np.full(n, np.nan) for name in SENSITIVITY_VARS}
    if sens is None:
        return values | {"sensitivity_status": np.int8(0), "active_set": np.uint64(0)}
    if tuple(sens.parameters) != SENSITIVITY_PARAMETERS:
        raise ValueError("sensitivities: not over the store's parameters")
    for name in SENSITIVITY_VARS:
        values[name] = np.asarray(getattr(sens, name), float)
    return values | {"sensitivity_status": np.int8(SENSITIVITY_FLAGS.index(sens.status)),
                     "active_set": np.uint64(int(sens.active.digest(), 16))}


# What a journal record holds: every per-point variable the writer sets (trims are written directly); the
# sensitivity variables where the store has them.
SENSITIVITY_JOURNALLED = (*SENSITIVITY_VARS, "sensitivity_status", "active_set")
JOURNALLED = (*SCALARS, "status", "ipopt_status", "start", *TRAJECTORY, *WARM, *SENSITIVITY_JOURNALLED)
# Codes a replayed flag variable may hold: anything else would be a value no flag_meanings entry explains.
_FLAG_RANGE = {"status": len(FLAGS), "ipopt_status": len(IPOPT_FLAGS), "start": len(START_KINDS),
               "sensitivity_status": len(SENSITIVITY_FLAGS)}
# A record: magic, header and payload lengths, the JSON header, the payload, CRC-32 of header and payload.
# Raw bytes rather than JSON numbers or base64 text: a point with warm-start vectors of a few thousand floats
# appends in about 0.1 ms this way, against 1-2 ms through json.dumps of base64 strings.
_MAGIC = b"HVJ1"
_FRAME = struct.Struct("<4sIQ")
_CRC = struct.Struct("<I")
_MAX_HEADER = 1 << 20  # a real header is ~2 kB; a larger claim is not a record of ours
_MAX_REASON = 160


@dataclass(frozen=True)
class JournalLayout:
    """The shape of the point grid and, per journalled variable, its dtype string and per-point shape, taken
    from the store's own arrays: a record is accepted only if it matches them exactly."""

    grid: tuple[int, ...]
    variables: dict[str, tuple[str, tuple[int, ...]]]

    @property
    def payload_bytes(self) -> int:
        return sum(math.prod(shape) * np.dtype(dtype).itemsize for dtype, shape in self.variables.values())


def journal_layout(arrays: dict) -> JournalLayout:
    grid = tuple(arrays["status"].shape)
    # Hashes are journalled as the integers they are (raw bytes like every other value); the flush stores hex.
    return JournalLayout(grid, {name: ("<u8" if name in HASHES else np.dtype(arrays[name].dtype).str,
                                       tuple(arrays[name].shape[len(grid):])) for name in JOURNALLED
                                if name in arrays or name not in SENSITIVITY_JOURNALLED})


def encode_record(index: tuple[int, ...], values: dict, layout: JournalLayout) -> bytes:
    """One journal record: a JSON header (the point's index; each variable's name, dtype and shape) and the
    variables' raw bytes in that order (little-endian, as the dtype strings say), so every float round-trips
    exactly, NaN included."""
    names, parts = [], []
    for name, (dtype, shape) in layout.variables.items():
        a = np.asarray(values[name], dtype=dtype)
        if a.shape != shape:  # a writer bug: fail now, not when the journal is replayed after a crash
            raise ValueError(f"{name}: shape {a.shape}, the store holds {shape} per point")
        names.append([name, dtype, list(shape)])
        parts.append(a.tobytes())
    header = json.dumps({"index": [int(i) for i in index], "variables": names}, separators=(",", ":")).encode()
    body = header + b"".join(parts)
    return _FRAME.pack(_MAGIC, len(header), len(body) - len(header)) + body + _CRC.pack(zlib.crc32(body))


def decode_record(header: bytes | memoryview, payload: bytes | memoryview, layout: JournalLayout) -> tuple[tuple[int, ...], dict]:
    """A record's header and payload back into (index, values); ValueError (its reason) unless it is exactly a
    record of this layout. Only JSON and the raw bytes of the store's own numeric dtypes are read."""
    try:
        record = json.loads(bytes(header))
    except RecursionError:  # absurdly nested JSON: not ours
        raise ValueError("header nested too deeply") from None
    if not isinstance(record, dict) or set(record) != {"index", "variables"}:
        raise ValueError("expected a header with 'index' and 'variables'")
    index, variables = record["index"], record["variables"]
    if (not isinstance(index, list) or len(index) != len(layout.grid)
            or not all(type(i) is int and 0 <= i < n for i, n in zip(index, layout.grid))):
        raise ValueError(f"index is not a point of the {'x'.join(map(str, layout.grid))} grid")
    if not isinstance(variables, list) or not all(isinstance(v, list) and len(v) == 3 and isinstance(v[0], str)
                                                  for v in variables):
        raise ValueError("expected variables as [name, dtype, shape]")
    names = [v[0] for v in variables]
    if len(set(names)) != len(names) or set(names) != set(layout.variables):
        odd = sorted(set(names) - set(layout.variables)) or sorted(set(layout.variables) - set(names)) or names
        raise ValueError(f"variables differ from the store's (e.g. '{odd[0][:40]}')")
    values, offset = {}, 0
    for name, dtype, shape in variables:
        want_dtype, want_shape = layout.variables[name]
        if dtype != want_dtype or shape != list(want_shape):
            raise ValueError(f"{name}: expected {want_dtype} of shape {list(want_shape)}")
        count = math.prod(want_shape)
        values[name] = np.frombuffer(payload, dtype=want_dtype, count=count, offset=offset).reshape(want_shape)
        offset += count * np.dtype(want_dtype).itemsize
    for name, n in _FLAG_RANGE.items():
        if name in values and not 0 <= int(values[name]) < n:
            raise ValueError(f"{name}: code {int(values[name])} is not a flag value")
    return tuple(index), values


def read_journal(path: Path, layout: JournalLayout) -> list[tuple[tuple[int, ...], dict]]:
    """The results journalled at `path` (none if there is no journal), in order.

    A last record that ends early (the file stops inside it) was cut short by a crash mid-write: dropped.
    Anything else that is not exactly a record of this store's layout (no magic, a bad checksum, other names,
    dtypes or shapes, an index off the grid) refuses the whole journal with a SpecError naming the file and
    the record, before anything of it reaches the arrays; the file is left as it is for inspection.
    """
    try:
        data = memoryview(path.read_bytes())
    except FileNotFoundError:
        return []
    expected = layout.payload_bytes
    out: list = []
    pos = 0
    while pos < len(data):
        n = len(out) + 1
        if len(data) - pos < _FRAME.size:
            log.info("%s: dropped a last record cut short (%d bytes)", path, len(data) - pos)
            break
        magic, n_header, n_payload = _FRAME.unpack_from(data, pos)
        if magic != _MAGIC or n_header > _MAX_HEADER or n_payload != expected:
            _refuse(path, n, "not a record of this store's journal")
        body = pos + _FRAME.size
        end = body + n_header + n_payload + _CRC.size
        if end > len(data):
            log.info("%s: dropped a last record cut short (%d of %d bytes)", path, len(data) - pos, end - pos)
            break
        if zlib.crc32(data[body:end - _CRC.size]) != _CRC.unpack_from(data, end - _CRC.size)[0]:
            _refuse(path, n, "checksum mismatch")
        try:
            out.append(decode_record(data[body:body + n_header], data[body + n_header:end - _CRC.size], layout))
        except (ValueError, TypeError) as exc:  # also json.JSONDecodeError and UnicodeDecodeError
            _refuse(path, n, " ".join(str(exc).split())[:_MAX_REASON])
        pos = end
    return out


def _refuse(path: Path, record: int, reason: str) -> NoReturn:
    raise SpecError(f"{path}: record {record} is not a result of this store ({reason}); nothing was replayed:"
                    f" move the file out of the store to resume it without those results")


def start_kind(label: str) -> str:
    """'warm:prev+refine@pass2' -> 'prev', 'cold:tf=4,rho=4' -> 'cold', 'coarse_to_fine' -> 'coarse_to_fine'."""
    head = (label or "none").split("+")[0].split("@")[0]
    kind, _, rest = head.partition(":")
    return rest.split(":")[0] if kind in ("warm", "seed") and rest else kind


def _scalar(value, dtype: str):
    if dtype == "f8":
        return np.nan if value is None else float(value)
    return 0 if value is None else int(value)
