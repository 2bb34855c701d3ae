"""StoreWriter: results into the store as they arrive (journalled at once, moved into the arrays in batches).

Public Zarr API only (`zarr.Array` indexing): no zarr internals. Quality flags arrive computed (the caller
judges the stored results: pipeline/analysis/quality.py), so the store imports nothing of the analysis.
"""

from __future__ import annotations

import functools
import json
import logging
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr
import zarr

from pipeline import kill_at
from pipeline.store.journal import JOURNAL, LEGACY_JOURNAL, encode_record, journal_layout, read_journal
from pipeline.store.labels import start_kind
from pipeline.store.layout import open_arrays
from pipeline.store.schema import (
    CODE,
    HASHES,
    IPOPT_CODE,
    QUALITY_FLAGS,
    QUALITY_MASKS,
    REFERENCE_CODE,
    REFERENCE_VARS,
    SCALARS,
    SENSITIVITY_FLAGS,
    SENSITIVITY_VARS,
    START_CODE,
    STR,
    TRAJECTORY,
    TRIM_CODE,
    TRIM_VARS,
    WARM,
    hash_hex,
)

if TYPE_CHECKING:
    from pipeline.sweep.grid import Grid

log = logging.getLogger(__name__)

# Chunk read-modify-writes of one flush run concurrently (each a blocking call of Zarr's public API, which does
# its I/O on Zarr's own event loop), as many at a time as this.
FLUSH_THREADS = 8



def _timed(method):
    """Adds the method's wall time to the writer's `busy_s`, once however the writer's methods nest (write_point
    flushes): the run's summary splits its wall time into the client's writing and the rest."""

    @functools.wraps(method)
    def timed(self, *args, **kwargs):
        if self._timing:
            return method(self, *args, **kwargs)
        self._timing, start = True, time.perf_counter()
        try:
            return method(self, *args, **kwargs)
        finally:
            self.busy_s += time.perf_counter() - start
            self._timing = False

    return timed

class StoreWriter:
    """Writes results into the store as they arrive; the client is the only writer.

    Each result is appended to a journal inside the store at once (well under a millisecond) and moved into
    the Zarr arrays in batches, one read-modify-write per chunk and variable, every `flush_interval_s`: a
    point touches ~40 arrays, and writing them per point cost the client ~40 ms of CPU per point, more than
    the solve itself. A crash loses only the solves in flight: the next writer replays the journal first.

    The journal is data only (pipeline/store/journal.py): per result a JSON header naming each variable's dtype
    and shape, the raw bytes, and a CRC-32, checked against the store's own layout before any of it is written.
    """

    JOURNAL = JOURNAL
    LEGACY_JOURNAL = LEGACY_JOURNAL

    def __init__(self, path: Path, flush_interval_s: float = 10.0, max_pending: int = 2048):
        self.path = Path(path)
        self.busy_s, self._timing = 0.0, False  # the client's time in this writer's writes (_timed)
        self.group = zarr.open_group(path, mode="r+")
        self._arrays = open_arrays(self.path, "r+")
        self._layout = journal_layout(self._arrays)
        self.n_node = self._arrays["t_s"].shape[-1]
        # The parameters a point's sensitivities must be over: the store's own `parameter` coordinate.
        self._parameters = (tuple(str(p) for p in self._arrays["parameter"][...])
                            if "dh0_dp" in self._arrays else ())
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

    @_timed
    def write_point(self, out) -> None:
        values = self.point_values(out)
        self._journal.write(encode_record(out.index, values, self._layout))
        self._journal.flush()
        self._pending.append((out.index, values))
        if len(self._pending) >= self.max_pending or time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def point_values(self, out) -> dict[str, object]:
        """A point's stored variables from its PointOutput (model/ocp/result.py's PointResult in `out.result`)."""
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
            values |= sensitivity_values(getattr(out, "sensitivity", None), self._parameters)
        return values

    @_timed
    def flush(self) -> None:
        """Move the journalled results into the arrays, then empty the journal."""
        self._flush_arrays()
        self._journal.seek(0)
        self._journal.truncate()
        self._journal.flush()

    @_timed
    def close(self) -> None:
        """Flush, then remove the journal. Where the flush fails (a full disk) the journal stays as it is, every
        result in it, and the next writer replays it."""
        try:
            self.flush()
        finally:
            self._journal.close()
        self._journal_path.unlink(missing_ok=True)

    def _flush_arrays(self) -> None:
        self._last_flush = time.monotonic()
        if not self._pending:
            return
        latest: dict[tuple[int, ...], dict] = {}
        for idx, values in self._pending:  # a later result for the same point wins
            latest[idx] = dict(values)  # a copy: the pending results stay as journalled until written
        for values in latest.values():  # journalled as integers (raw bytes), stored as hex
            for name in HASHES:
                if name in values:
                    values[name] = hash_hex(values[name])
        writes = [w for name in next(iter(latest.values())) for w in self._chunk_writes(name, latest)]
        with ThreadPoolExecutor(max_workers=min(FLUSH_THREADS, len(writes))) as pool:
            for k, done in enumerate([pool.submit(_write_block, *w) for w in writes]):
                done.result()  # the first error, if any, once every write has ended
                if k == len(writes) // 2:
                    kill_at.reached("flush")  # tests only: a kill with the arrays half written
        # Only now: a write that failed (ENOSPC) leaves them pending and in the journal, for the next flush or
        # the next writer's replay.
        self._pending = []

    def _chunk_writes(self, name: str, latest: dict):
        """The pending points of one variable grouped by the chunk that holds them: (array, region, origin,
        [(index, value), ...]) per chunk."""
        arr = self._arrays[name]
        grid = arr.chunks[:len(next(iter(latest)))]
        out: dict = {}
        for idx, values in latest.items():
            out.setdefault(tuple(i // c for i, c in zip(idx, grid)), []).append((idx, values[name]))
        for key, points in out.items():
            lo = [k * c for k, c in zip(key, grid)]
            region = tuple(slice(a, min(a + c, n)) for a, c, n in zip(lo, grid, arr.shape))
            yield arr, region, lo, points

    @_timed
    def write_reference(self, out, status: str | None = None) -> None:
        """A diagram's reference point (and the unsafe hover interval the search found)."""
        a, ref, idx = self._arrays, out.reference, out.index
        for name in REFERENCE_VARS:
            a[name][idx] = float(getattr(ref, name))
        a["reference_status"][idx] = REFERENCE_CODE[status or ref.status]
        a["reference_hash"][idx] = hash_hex(out.reference_hash)
        a["h_high_open"][idx] = int(ref.open_top)

    @_timed
    def write_fixed_references(self, grid: Grid) -> None:
        """Diagrams whose h_c the spec fixes: the spec's reference as it is now (it may have changed since the
        store was made; the points solved against it carry it in their hashes), no search, no interval."""
        if grid.spec.reference.auto:
            return
        a = self._arrays
        heads = a["h_c_ft"].shape
        a["h_c_ft"][...] = np.broadcast_to(grid.h_c_ft.reshape(grid.h_c_ft.shape + (1,) * (len(heads) - 2)), heads)
        a["V_c_kn"][...] = np.full(heads, float(grid.spec.reference.V_c_kn))
        for name in ("h_low_ft", "h_high_ft", "probe_shift_ft"):
            a[name][...] = np.full(heads, np.nan)
        a["reference_status"][...] = np.full(heads, REFERENCE_CODE["fixed"], np.int8)
        a["reference_hash"][...] = np.full(heads, "", dtype=STR)
        a["h_high_open"][...] = np.zeros(heads, np.int8)

    @_timed
    def mark_swept_back(self, indices) -> None:
        """A chain complete (swept back to its fixed point, its rescues done): flag its points (written
        directly; a handful of chunk writes). The pending results go into the arrays first: one of these points
        still pending would otherwise carry its unflagged value over the flag at the next flush (issue 22, item
        2). One read-modify-write per chunk the chain's points lie in (one point at a time, a 640-point store
        spent 2.4 s of the client's time here); a kill between the writes leaves the chain partly flagged, and a
        partly flagged chain is not complete: the next run solves it again whole (pipeline/sweep/run.py,
        complete_chains)."""
        self.flush()
        flags = {tuple(int(i) for i in idx): {"swept_back": np.int8(1)} for idx in indices}
        if not flags:
            return
        for w in self._chunk_writes("swept_back", flags):
            _write_block(*w)
            kill_at.reached("mark")  # tests only: a kill with the chain partly flagged

    def results(self) -> xr.Dataset:
        """The results as stored, every journalled one moved in first (lazy): what the quality flags judge."""
        self.flush()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)  # the journal file beside
            # chunks=None: lazy numpy arrays. Dask arrays would be computed on the sweep's cluster (the default
            # scheduler while a Client is open): a round trip per variable for what a local read does.
            return xr.open_zarr(self.path, consolidated=False, chunks=None)

    @_timed
    def write_quality(self, q: np.ndarray) -> dict[str, int]:
        """Store the quality flags of every point (int16, the shape of `status`), judged by the caller from
        `results()` (pipeline.analysis.quality.quality_flags); returns how many points carry each flag."""
        q = np.asarray(q)
        if q.shape != self._arrays["quality"].shape:
            raise ValueError(f"quality: shape {q.shape}, the store holds {self._arrays['quality'].shape}")
        self.flush()
        self._arrays["quality"][...] = q
        self._arrays["quality"].update_attributes({"flag_masks": QUALITY_MASKS.tolist(),  # older stores: new flags
                                                   "flag_meanings": " ".join(QUALITY_FLAGS)})
        return {name: int(np.count_nonzero(q & mask)) for name, mask in zip(QUALITY_FLAGS, QUALITY_MASKS)}

    @_timed
    def write_trim(self, out) -> None:
        a = self._arrays
        idx = out.index  # (weight, ambient axes, variant): the store's trim dimensions
        a["trim_hash"][idx] = hash_hex(out.trim_hash)
        for name in TRIM_VARS:
            a[f"trim_{name}"][idx] = [getattr(p, name) for p in out.points] if out.points else np.nan
        a["trim_status"][idx] = ([TRIM_CODE.get(p.status, TRIM_CODE["not_converged"]) for p in out.points]
                                 if out.points else TRIM_CODE["crashed"])

    @_timed
    def finish(self, run: dict, attrs: dict) -> None:
        """Record the run, refresh the provenance attributes, consolidate the metadata."""
        self.close()
        runs = json.loads(self.group.attrs.get("runs", "[]"))
        runs.append(run)
        # One metadata write (attrs.update writes the group's zarr.json once per key).
        self.group.update_attributes({k: v for k, v in attrs.items() if k != "created"} | {"runs": json.dumps(runs)})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=zarr.errors.ZarrUserWarning)
            zarr.consolidate_metadata(self.path)


def _write_block(arr: zarr.Array, region: tuple[slice, ...], lo: list[int], points: list) -> None:
    """One chunk's read-modify-write: the whole block read, its pending points set, the block written back."""
    block = np.array(arr[region])
    for idx, value in points:
        block[tuple(i - a for i, a in zip(idx, lo))] = value
    arr[region] = block


def sensitivity_values(sens, parameters: tuple[str, ...]) -> dict[str, object]:
    """A point's sensitivity variables over the store's parameters (NaN and status 'none' without
    sensitivities); ValueError for sensitivities over other parameters."""
    n = len(parameters)
    values: dict[str, object] = {name: np.full(n, np.nan) for name in SENSITIVITY_VARS}
    if sens is None:
        return values | {"sensitivity_status": np.int8(0), "active_set": np.uint64(0)}
    if tuple(sens.parameters) != tuple(parameters):
        raise ValueError("sensitivities: not over the store's parameters")
    for name in SENSITIVITY_VARS:
        values[name] = np.asarray(getattr(sens, name), float)
    return values | {"sensitivity_status": np.int8(SENSITIVITY_FLAGS.index(sens.status)),
                     "active_set": np.uint64(int(sens.active.digest(), 16))}


def _scalar(value, dtype: str):
    if dtype == "f8":
        return np.nan if value is None else float(value)
    return 0 if value is None else int(value)
