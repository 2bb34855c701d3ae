"""The store's layout: the empty results and warm-start datasets (variables, coordinates, attributes, chunks).

One store per sweep. A chunk holds whole chains (every kappa of some combinations of the other axes), as many
as fit in about 4 MB (in the warm group, 256 kB). Plain `xarray.open_zarr(path)` reads the results; the solver
state the sweep keeps for warm starts (the NLP solutions, most of a store's bytes) is a group of its own, `warm`.
What the layout needs from the solver and the vehicle model (NLP sizes, parameter names, the all-engines power)
comes as plain data, `StoreInputs`, built by the sweep layer (pipeline/sweep/grid.py): the store imports nothing
of model/.
"""

from __future__ import annotations

import json
import time
import uuid
import warnings
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import dask.array
import numpy as np
import xarray as xr
import zarr

from pipeline.store.schema import (
    AMBIENT_COORDS,
    FLAGS,
    HASHES,
    IPOPT_FLAGS,
    LONG,
    QUALITY_FLAGS,
    QUALITY_MASKS,
    REFERENCE_CODE,
    REFERENCE_FLAGS,
    REFERENCE_VARS,
    SCALARS,
    SENSITIVITY_FLAGS,
    SENSITIVITY_VARS,
    START_KINDS,
    STR,
    TRAJECTORY,
    TRIM_FLAGS,
    TRIM_VARS,
    UNITS,
    WARM,
    WARM_GROUP,
    text_coordinates,
)

if TYPE_CHECKING:
    from pipeline.sweep.grid import Grid

# The store's layout, recorded as the root attribute `layout_version` (stores without it are layout 1). 2: the
# warm starts in their own group, hashes as hex strings, finished_unix_s a CF time. 3: the landing margin either
# side of each point (margin_inside, margin_outside), the quality flag not_boundary. 4: the path limits between
# the nodes (path_error), the quality flag between_nodes. Bump on any change a writer of the previous layout
# could not read or write. 5: how far the reference search's probes moved its ends (probe_shift_ft).
LAYOUT_VERSION = 5
CHUNK_BYTES = 4 << 20
# The warm group's chunks hold fewer chains (at least one): a point's NLP solution is ~800-1,000 numbers a row,
# so at CHUNK_BYTES a certification store's warm rows were one 4-5 MB chunk per array, read, decompressed and
# written again at every flush (each chain's completion flushes). A chain's own chunk is a few hundred kB: on
# certification_oei's 45 flushes the client's time went from 6.0 to 5.3 s (the rest is Zarr's per-array cost).
WARM_CHUNK_BYTES = 256 << 10
# Along a Monte Carlo store's `sample` dimension at most this many samples a chunk: samples are solved in
# order, so a batch of writes touches a chunk or two per variable instead of rewriting one chunk that holds
# every sample, and the chunks of finished samples are final while the store grows.
SAMPLE_CHUNK = 64


@dataclass(frozen=True)
class StoreInputs:
    """What the layout takes from the solver and the vehicle model, as plain data (`Grid.store_inputs`).

    n_node, n_w, n_g: trajectory nodes, NLP variables and NLP constraints of the sweep's largest NLP (the stored
    trajectories and warm starts are padded to them); parameters, parameter_units: the vehicle parameters a
    sensitivity is taken over, in order; power_available_aeo_hp: the all-engines power available per trim
    (over the grid's trim dimensions but the speed); nominal_sample: the Monte Carlo member that is the nominal
    parameter set."""

    n_node: int
    n_w: int
    n_g: int
    parameters: tuple[str, ...]
    parameter_units: tuple[str, ...]
    power_available_aeo_hp: np.ndarray
    nominal_sample: int = 0


def versions() -> dict[str, str]:
    out = {}
    for dist in ("tiltrotor-hv", "casadi", "numpy", "scipy", "dask", "distributed", "xarray", "zarr"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "unknown"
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


def skeleton(grid: Grid, attrs: dict) -> tuple[xr.Dataset, dict]:
    """The empty results dataset (everything not run) and its Zarr encoding; `warm_skeleton` is the rest."""
    inputs = grid.store_inputs
    coords = _coordinates(grid, inputs.n_node)
    data: dict = {}
    enc: dict = {}
    chunk = _chunks(grid.shape, 8, _caps(grid))
    _point_variables(grid, inputs.n_node, chunk, data, enc)
    _diagram_variables(grid, data, enc)
    _trim_variables(grid, inputs, coords, data, enc)
    if grid.spec.sensitivities:
        _sensitivity_variables(grid, inputs, chunk, coords, data, enc)
    _ambient_coordinates(grid, coords)
    _delay_rule_coordinate(grid, coords)
    if grid.variant_dim == "sample":
        _sample_variables(grid, inputs, coords, data)
    return xr.Dataset(data, coords=coords | text_coordinates(data), attrs=attrs), enc



def _point_coords(grid: Grid) -> dict:
    return {d: (d, np.array(grid.coords[d], dtype=object if d in ("case", "perturbation") else None), _attrs(d))
            for d in grid.dims}


def _coordinates(grid: Grid, n_node: int) -> dict:
    """The point dimensions' coordinates (and a perturbation's parameter and value), nodes, trim speeds."""
    coords = _point_coords(grid)
    if grid.variant_dim == "perturbation":
        names = np.array([v.parameter or "none" for v in grid.variants], dtype=object)
        coords["perturbation_parameter"] = ("perturbation", names, {"long_name": "perturbed parameter"})
        coords["perturbation_value"] = ("perturbation", np.array([v.value for v in grid.variants]),
                                        {"long_name": "value of the perturbed parameter"})
    coords["node"] = ("node", np.arange(n_node), {"long_name": LONG["node"]})
    speeds = list(grid.spec.trim.speeds_kn)
    coords["trim_speed_kn"] = ("trim_speed_kn", np.array(speeds), _attrs("trim_speed_kn"))
    return coords


def _flag_attrs(long_name: str, flags: tuple[str, ...], **extra) -> dict:
    return {"long_name": long_name, "flag_values": np.arange(len(flags), dtype=np.int8),
            "flag_meanings": " ".join(flags)} | extra


def _point_variables(grid: Grid, n_node: int, chunk: tuple, data: dict, enc: dict) -> None:
    """Per point: the scalars, the status codes, the trajectory over the nodes, the winning start, quality."""
    dims, shape = grid.dims, grid.shape
    for name, (units, long_name, dtype) in SCALARS.items():
        if name in HASHES:
            data[name] = (dims, _empty(shape, "", STR, chunk), {"long_name": long_name})
            enc[name] = {"chunks": chunk, "fill_value": ""}
            continue
        fill = np.nan if dtype == "f8" else 0
        extra = {"calendar": "proleptic_gregorian"} if units.startswith("seconds since") else {}
        data[name] = (dims, _empty(shape, fill, dtype, chunk), {"units": units, "long_name": long_name} | extra)
        enc[name] = {"chunks": chunk}
    data["status"] = (dims, _empty(shape, 0, np.int8, chunk), _flag_attrs(
        "outcome of the point", FLAGS, comment="0 (the fill value) means not run"))
    enc["status"] = {"chunks": chunk, "fill_value": 0}
    data["ipopt_status"] = (dims, _empty(shape, 0, np.int8, chunk), _flag_attrs(
        "IPOPT return status of the chosen attempt", IPOPT_FLAGS))
    enc["ipopt_status"] = {"chunks": chunk, "fill_value": 0}
    for name, (units, long_name) in TRAJECTORY.items():
        rows = _chunks(shape, 8 * n_node, _caps(grid)) + (n_node,)
        data[name] = (dims + ("node",), _empty(shape + (n_node,), np.nan, "f8", rows),
                      {"units": units, "long_name": long_name})
        enc[name] = {"chunks": rows}
    data["start"] = (dims, _empty(shape, 0, np.int8, chunk), _flag_attrs(
        "which start won the point", START_KINDS,
        comment="prev/next/nominal/weight: a neighbour's solution (along kappa, from the nominal chain, in "
                "weight); cold/rescue: constant guesses; see model/ocp/solve.py"))
    enc["start"] = {"chunks": chunk, "fill_value": 0}
    data["quality"] = (dims, _empty(shape, 0, np.int16, chunk), {
        "long_name": "quality flags of the point, judged against its diagram", "flag_masks": QUALITY_MASKS,
        "flag_meanings": " ".join(QUALITY_FLAGS), "comment": "0: no flag; see pipeline/analysis/quality.py"})
    enc["quality"] = {"chunks": chunk, "fill_value": 0}


def _diagram_variables(grid: Grid, data: dict, enc: dict) -> None:
    """Per diagram (every point dimension but kappa): the reference point, its search's outcome and interval."""
    heads = grid.dims[:-1]
    hshape = grid.shape[:-1]
    h_c = np.broadcast_to(grid.h_c_ft.reshape(grid.h_c_ft.shape + (1,) * (len(hshape) - 2)), hshape).copy()
    for name, (units, long_name) in REFERENCE_VARS.items():
        data[name] = (heads, h_c if name == "h_c_ft" else
                      np.full(hshape, grid.spec.reference.V_c_kn if name == "V_c_kn" else np.nan),
                      {"units": units, "long_name": long_name})
    data["reference_status"] = (heads, np.full(hshape, REFERENCE_CODE["not_run" if grid.spec.reference.auto
                                                                      else "fixed"], np.int8),
                                _flag_attrs("how the reference point was set", REFERENCE_FLAGS))
    data["reference_hash"] = (heads, np.full(hshape, "", dtype=STR),
                              {"long_name": "content hash of the reference search (16 hex digits; '': none or fixed)"})
    enc["reference_hash"] = {"fill_value": ""}
    data["h_high_open"] = (heads, np.zeros(hshape, np.int8),
                           {"long_name": "1 where unsafe up to the highest height searched (h_high a lower bound)"})


def _trim_variables(grid: Grid, inputs: StoreInputs, coords: dict, data: dict, enc: dict) -> None:
    """Per trim (weight, ambient axes, variant) and speed: the level-flight trim; the all-engines power."""
    tdims = grid.trim_dims + ("trim_speed_kn",)
    tshape = tuple(len(coords[d][1]) for d in tdims)
    for name, (units, long_name) in TRIM_VARS.items():
        data[f"trim_{name}"] = (tdims, np.full(tshape, np.nan), {"units": units, "long_name": long_name})
    data["trim_status"] = (tdims, np.zeros(tshape, np.int8), _flag_attrs("outcome of the trim", TRIM_FLAGS))
    enc["trim_status"] = {"fill_value": 0}
    aeo = np.asarray(inputs.power_available_aeo_hp, float)
    if aeo.shape != tshape[:-1]:
        raise ValueError(f"power_available_aeo_hp: shape {aeo.shape}, the trims are {tshape[:-1]}")
    data["power_available_aeo_hp"] = (tdims[:-1], aeo.copy(), {
        "units": "hp", "long_name": "all-engines power available before the failure (takeoff rating, lapsed)",
        "comment": "a start needing more (power_required_hp at node 0) is flagged over_power in `quality`"})
    data["trim_hash"] = (tdims[:-1], np.full(tshape[:-1], "", dtype=STR),
                         {"long_name": "content hash of the trim's parameters and speeds (16 hex digits; '': none)"})
    enc["trim_hash"] = {"fill_value": ""}


def _sensitivity_variables(grid: Grid, inputs: StoreInputs, chunk: tuple, coords: dict, data: dict,
                           enc: dict) -> None:
    """The sensitivity variables: a `parameter` dimension over every parameter of the vehicle file."""
    dims, shape = grid.dims, grid.shape
    n = len(inputs.parameters)
    coords["parameter"] = ("parameter", np.array(inputs.parameters, dtype=object),
                           {"long_name": "vehicle parameter (configs/xv15.yaml)"})
    coords["parameter_unit"] = ("parameter", np.array(inputs.parameter_units, dtype=object),
                                {"long_name": "unit of the parameter"})
    rows = _chunks(shape, 8 * n, _caps(grid)) + (n,)
    for name, (per, long_name) in SENSITIVITY_VARS.items():
        attrs = {"long_name": long_name} | ({"units": "1"} if per == "1" else {"comment": f"in {per}"})
        data[name] = (dims + ("parameter",), _empty(shape + (n,), np.nan, "f8", rows), attrs)
        enc[name] = {"chunks": rows}
    data["sensitivity_status"] = (dims, _empty(shape, 0, np.int8, chunk), _flag_attrs(
        "state of the point's sensitivities", SENSITIVITY_FLAGS,
        comment="degenerate: a constraint sits at its bound without a multiplier, so a perturbation of one sign "
                "changes the active set and the derivative holds one way at most; none: not verified"))
    enc["sensitivity_status"] = {"chunks": chunk, "fill_value": 0}
    data["active_set"] = (dims, _empty(shape, "", STR, chunk), {
        "long_name": "digest of the constraints the solution holds on (16 hex digits; '': none)",
        "comment": "two points of one mesh with different digests sit on different active sets: a first-order "
                   "prediction from one does not reach the other"})
    enc["active_set"] = {"chunks": chunk, "fill_value": ""}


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


def _delay_rule_coordinate(grid: Grid, coords: dict) -> None:
    """With a delay rule, the delay each ray was solved with (the delay_s dimension holds 0)."""
    rule = grid.spec.problem.delay_rule
    if rule is None:
        return
    coords["pilot_delay_s"] = ("kappa_deg", np.array([rule.delay_s(k) for k in grid.coords["kappa_deg"]]),
                               {"units": "s", "long_name": "pilot delay of the ray's branch (problem.delay_rule)",
                                "comment": f"upper branch (kappa >= {rule.split_kappa_deg:g} deg) {rule.upper_s:g} s,"
                                           f" lower {rule.lower_s:g} s; basis: {rule.basis}"})


def _sample_variables(grid: Grid, inputs: StoreInputs, coords: dict, data: dict) -> None:
    """A Monte Carlo store's draws per sample, and which sample is the nominal parameter set."""
    for name in sorted(grid.variants[-1].overrides):
        data[f"sample_{name}"] = ("sample", np.array([v.overrides[name] for v in grid.variants]),
                                  {"long_name": f"Monte Carlo value of {name}"})
    nominal = (np.arange(len(grid.variants)) == inputs.nominal_sample).astype(np.int8)
    coords["sample_is_nominal"] = ("sample", nominal,
                                   {"long_name": "1 for the nominal parameter set (sample 0), 0 for a draw",
                                    "comment": "the nominal member seeds every chain and is the expansion point"
                                               " of the linearized band; the Monte Carlo quantiles leave it out"})


def warm_skeleton(grid: Grid) -> tuple[xr.Dataset, dict]:
    """The `warm` group, empty: each point's chosen NLP solution (primal, bound and constraint multipliers),
    padded with NaN to the sweep's largest NLP, so a resumed run still warm-starts from stored neighbours."""
    dims, shape = grid.dims, grid.shape
    inputs = grid.store_inputs
    coords = _point_coords(grid)
    data, enc = {}, {}
    for name, dim in WARM.items():
        n = inputs.n_w if dim == "nlp_w" else inputs.n_g
        rows = _chunks(shape, 8 * n, _caps(grid), WARM_CHUNK_BYTES) + (n,)
        data[name] = (dims + (dim,), _empty(shape + (n,), np.nan, "f8", rows),
                      {"long_name": f"solution of the chosen NLP for warm starts ({name[5:]})"})
        enc[name] = {"chunks": rows}
    attrs = {"title": f"solver state of {grid.spec.name}: warm starts (not results)",
             "comment": "read by the sweep only; the results are the store's root group"}
    return xr.Dataset(data, coords=coords, attrs=attrs), enc


def _chunks(shape: tuple[int, ...], bytes_per_point: int, caps: dict[int, int] | None = None,
            budget: int = CHUNK_BYTES) -> tuple[int, ...]:
    """Chunk shape over the point dimensions: the whole kappa axis, then as many chains as fit in `budget` bytes,
    filling the innermost dimensions first (at most caps[axis] along an axis). Few, larger chunks keep each
    batch of writes to a few operations per variable (each Zarr chunk operation costs the client about a
    millisecond)."""
    room = max(1, budget // max(1, bytes_per_point * shape[-1]))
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


def open_arrays(path: Path, mode: str, consolidated: bool | None = None) -> dict:
    """The arrays a sweep reads and writes, by variable name: the results' and the warm group's."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)  # the journal file in the store
        group = zarr.open_group(path, mode=mode, use_consolidated=consolidated)
        arrays = {name: group[name] for name in group.array_keys()}
        warm = group[WARM_GROUP]
        return arrays | {name: warm[name] for name in warm.array_keys()}
