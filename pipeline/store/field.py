"""A margin-field store: its layout (xarray.open_zarr reads it), the writes of solved columns, what it holds.

A field store holds one landing margin per fixed start over dims (case, weight_lb, omega_min, delay_s, nodes,
speed_kn, height_ft), with `status` (FLAGS), `safe`, `tf_s`, the point's content hash and, in the `warm` group,
the verified margin solution each start's neighbour above is warm-started from on a resumed run. The store
imports nothing of model/: the sweep layer hands it plain data (FieldInputs).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from pipeline.errors import SpecError
from pipeline.store.schema import (
    CODE,
    FIELD_KIND,
    FIELD_LONG,
    FIELD_SCALARS,
    FIELD_UNITS,
    FLAGS,
    LONG,
    SAFE_FLAGS,
    STR,
    UNITS,
    WARM_GROUP,
    hash_hex,
    hash_ints,
    text_coordinates,
)

# 2: `across`, the pass across speeds (a layout-1 store is refused: it has no place for it).
FIELD_LAYOUT_VERSION = 2


@dataclass(frozen=True)
class FieldInputs:
    """What the layout needs: the dims in order, their coordinate values, the warm vector's length, attrs."""

    dims: tuple[str, ...]
    coords: dict[str, list]
    n_w: int
    attrs: dict


@dataclass
class FieldPoint:
    """One start's stored values (what a column task returns and a resumed run reads back)."""

    index: tuple[int, ...]
    point_hash: int
    status: str
    safe: bool | None
    margin: float
    tf_s: float
    iterations: int
    solve_s: float
    warm_w: np.ndarray | None = None
    warm_nodes: int = 0
    warm_grading: float = float("nan")
    across: int = 0  # the pass across: 0 not tried, 1 tried and kept, 2 improved by a neighbour's landing


def _attrs(dim: str) -> dict:
    out = {"long_name": FIELD_LONG.get(dim, LONG.get(dim, dim))}
    units = FIELD_UNITS.get(dim, UNITS.get(dim))
    if units:
        out["units"] = units
    return out


def create_field_store(path: Path, inputs: FieldInputs) -> None:
    """A new, empty field store at `path` (every start not run)."""
    shape = tuple(len(inputs.coords[d]) for d in inputs.dims)
    coords = {d: (d, np.array(inputs.coords[d], dtype=object if d == "case" else None), _attrs(d))
              for d in inputs.dims}
    data = {}
    for name, (units, long_name, dtype) in FIELD_SCALARS.items():
        fill = np.nan if dtype == "f8" else 0
        extra = {"calendar": "proleptic_gregorian"} if units.startswith("seconds since") else {}
        data[name] = (inputs.dims, np.full(shape, fill, dtype=dtype), {"units": units, "long_name": long_name} | extra)
    data["status"] = (inputs.dims, np.zeros(shape, np.int8), {
        "long_name": "outcome of the margin solve", "flag_values": np.arange(len(FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(FLAGS), "comment": "0 (the fill value) means not run"})
    data["safe"] = (inputs.dims, np.zeros(shape, np.int8), {
        "long_name": "verdict of the start (verified margin <= 0: safe)",
        "flag_values": np.arange(len(SAFE_FLAGS), dtype=np.int8), "flag_meanings": " ".join(SAFE_FLAGS)})
    data["point_hash"] = (inputs.dims, np.full(shape, "", dtype=STR),
                          {"long_name": "content hash of everything that determines the point (16 hex digits)"})
    attrs = inputs.attrs | {"store_kind": FIELD_KIND, "field_layout_version": FIELD_LAYOUT_VERSION,
                            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "runs": "[]"}
    ds = xr.Dataset(data, coords=coords | text_coordinates(data), attrs=attrs)
    enc = {"point_hash": {"fill_value": ""}, "status": {"fill_value": 0}, "safe": {"fill_value": 0}}
    warm = xr.Dataset({"warm_w": ((*inputs.dims, "nlp_w"), np.full(shape + (inputs.n_w,), np.nan),
                                  {"long_name": "verified margin NLP solution (primal), NaN-padded"})})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds.to_zarr(path, mode="w-", zarr_format=3, consolidated=False, encoding=enc)
        warm.to_zarr(path, group=WARM_GROUP, mode="w", zarr_format=3, consolidated=False)
        zarr.consolidate_metadata(path)


def is_field_store(path: Path) -> bool:
    """Whether the Zarr store at `path` is a margin-field store (its root attribute `store_kind`)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return zarr.open_group(path, mode="r").attrs.get("store_kind") == FIELD_KIND
    except Exception:  # noqa: BLE001 - not a readable Zarr group: not a field store
        return False


def check_field_store(path: Path, inputs: FieldInputs) -> None:
    """SpecError (one line) unless the store at `path` is a field store of the same grid."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            group = zarr.open_group(path, mode="r")
            kind = group.attrs.get("store_kind")
            if kind != FIELD_KIND:
                raise SpecError(f"{path}: not a margin-field store (a ray store?); give another --store")
            layout = group.attrs.get("field_layout_version", 1)
            if layout != FIELD_LAYOUT_VERSION:
                raise SpecError(f"{path}: a margin-field store of layout {layout} (this version writes layout "
                                f"{FIELD_LAYOUT_VERSION}); give another --store")
            for d in inputs.dims:
                stored = np.asarray(group[d][...])
                want = list(inputs.coords[d])
                same = stored.shape == (len(want),) and (
                    [str(x) for x in stored] == [str(x) for x in want] if d == "case"
                    else np.allclose(stored.astype(float), np.asarray(want, float), rtol=0, atol=1e-9))
                if not same:
                    raise SpecError(f"{path}: holds another grid (axis {d} differs); give another --store")
            if group[WARM_GROUP]["warm_w"].shape[-1] != inputs.n_w:
                raise SpecError(f"{path}: its warm starts have another size; give another --store")
    except SpecError:
        raise
    except Exception as exc:  # noqa: BLE001 - any unreadable store is the same user error
        raise SpecError(f"{path}: not a readable margin-field store ({type(exc).__name__})") from None


def read_field_points(path: Path) -> dict[tuple[int, ...], FieldPoint]:
    """Every start the store holds an outcome for (status not not_run), with its warm solution."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        group = zarr.open_group(path, mode="r")
        status = np.asarray(group["status"][...])
        hashes = hash_ints(np.asarray(group["point_hash"][...], dtype=object))
        values = {n: np.asarray(group[n][...]) for n in ("margin", "tf_s", "iterations", "solve_s", "safe",
                                                           "warm_nodes", "warm_grading")}
        across = np.asarray(group["across"][...]) if "across" in group else np.zeros(status.shape, np.int8)
        warm = np.asarray(group[WARM_GROUP]["warm_w"][...])
    out = {}
    for idx in zip(*np.nonzero(status != CODE["not_run"])):
        idx = tuple(int(i) for i in idx)
        w = warm[idx]
        n = int(values["warm_nodes"][idx])
        out[idx] = FieldPoint(idx, int(hashes[idx]), FLAGS[int(status[idx])],
                              {0: None, 1: True, 2: False}[int(values["safe"][idx])], float(values["margin"][idx]),
                              float(values["tf_s"][idx]), int(values["iterations"][idx]), float(values["solve_s"][idx]),
                              w[np.isfinite(w)] if n else None, n, float(values["warm_grading"][idx]),
                              int(across[idx]))
    return out


class FieldWriter:
    """Writes solved points into the store (values first, hash and status last: a start whose status is written
    is whole); the client is the only writer."""

    def __init__(self, path: Path):
        self.path = Path(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.group = zarr.open_group(self.path, mode="r+")
            self.arrays = {n: self.group[n] for n in self.group.array_keys()}
            self.warm = self.group[WARM_GROUP]["warm_w"]

    def write(self, points: list[FieldPoint]) -> None:
        """Write points, one read-modify-write per column (fixed head and speed) and variable."""
        columns: dict[tuple[int, ...], list[FieldPoint]] = {}
        for p in points:
            columns.setdefault(p.index[:-1], []).append(p)
        now = time.time()
        order = ("margin", "tf_s", "solve_s", "warm_grading", "iterations", "finished_unix_s", "warm_nodes",
                 "across", "safe", "point_hash", "status")
        for head, col in columns.items():
            values = {
                "margin": [p.margin for p in col], "tf_s": [p.tf_s for p in col], "solve_s": [p.solve_s for p in col],
                "warm_grading": [p.warm_grading for p in col], "iterations": [p.iterations for p in col],
                "finished_unix_s": [now] * len(col),
                "warm_nodes": [p.warm_nodes if p.warm_w is not None else 0 for p in col],
                "across": [p.across for p in col],
                "safe": [0 if p.safe is None else 1 if p.safe else 2 for p in col],
                "point_hash": [hash_hex(p.point_hash) for p in col], "status": [CODE[p.status] for p in col]}
            rows = [p.index[-1] for p in col]
            block = np.array(self.warm[head])
            for k, p in zip(rows, col):
                block[k] = np.nan
                if p.warm_w is not None:
                    block[k, :p.warm_w.size] = p.warm_w
            self.warm[head] = block
            for name in order:  # the status last: a start whose status is written is whole
                arr = self.arrays[name]
                line = np.array(arr[head], dtype=object if name == "point_hash" else arr.dtype)
                for k, v in zip(rows, values[name]):
                    line[k] = v
                arr[head] = line.astype(STR) if name == "point_hash" else line

    def finish(self, run: dict, attrs: dict) -> None:
        """Record the run, refresh the provenance attributes, consolidate the metadata."""
        runs = json.loads(self.group.attrs.get("runs", "[]"))
        runs.append(run)
        self.group.update_attributes({k: v for k, v in attrs.items() if k != "created"} | {"runs": json.dumps(runs)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            zarr.consolidate_metadata(self.path)
