"""A sweep store opened for analysis (plain xarray, no Dask) and its `boundary` group: write, read, currency."""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import DEFAULT_OPTIONS, RAY, BoundaryOptions, analyze
from pipeline.analysis.field import analyze_field, is_field
from pipeline.errors import AnalysisError

GROUP = "boundary"
DIGEST = "content_sha256"  # a derived group's attribute: the digest of its own values, checked before it answers


def content_digest(group: xr.Dataset) -> str:
    """sha256 over a derived group's variables and coordinates (names, dtypes, shapes, values): a group edited
    or damaged after it was written no longer matches the digest it was written with."""
    digest = hashlib.sha256()
    for name in sorted(map(str, group.variables)):
        values = np.asarray(group[name].values)
        if values.dtype.kind in "biufcmM":
            digest.update(f"{name}|{values.dtype.str}|{values.shape}|".encode())
            digest.update(np.ascontiguousarray(values).tobytes())
        else:  # text: its characters (fixed-width, object or StringDType alike: a round trip may change which)
            digest.update(f"{name}|text|{values.shape}|".encode())
            digest.update("\x1f".join(map(str, values.ravel())).encode())
    return digest.hexdigest()


def intact(group: xr.Dataset) -> bool:
    """Whether a derived group's values are those it was written with (False for one written without a digest)."""
    try:
        return group.attrs.get(DIGEST) == content_digest(group)
    except Exception:  # noqa: BLE001 - an array that cannot be read is not intact, whatever the codec raises
        return False


def stamped(group: xr.Dataset) -> xr.Dataset:
    """The group with its content digest as an attribute, ready to write."""
    out = group.copy()
    out.attrs = {k: v for k, v in group.attrs.items() if k != DIGEST} | {DIGEST: content_digest(group)}
    return out


def _open(p: Path, group: str | None = None) -> xr.Dataset:
    """A store (or one of its groups), lazily and quietly; AnalysisError if the path does not exist."""
    if not p.exists():
        raise AnalysisError(f"{p}: no such store")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return xr.open_zarr(p, group=group, chunks=None)


def open_store(path: str | Path, field: bool = False) -> xr.Dataset:
    """The sweep store at `path`, lazily (chunks=None: nothing is read until a variable is used, and then only
    that variable's chunks; no Dask graph). With `field`, a margin-field store is accepted too."""
    p = Path(path)
    try:
        ds = _open(p)
    except AnalysisError:
        raise
    except Exception as exc:  # noqa: BLE001 - any unreadable path is the same user error
        raise AnalysisError(f"{path}: not a Zarr sweep store ({type(exc).__name__})") from None
    if is_field(ds):
        if field:
            return ds
        raise AnalysisError(f"{path}: a margin-field store (no rays): this reads ray stores only")
    if "status" not in ds or RAY not in ds["status"].dims:
        if p.name == GROUP and (p.parent / "zarr.json").exists():
            raise AnalysisError(f"{path}: is the '{GROUP}' group of a store, not a store: give {p.parent}")
        raise AnalysisError(f"{path}: not a sweep store (no 'status' along {RAY})")
    return ds


def open_boundary(path: str | Path) -> xr.Dataset:
    """The store's `boundary` group as written by write_boundary (AnalysisError naming the store if it has none)."""
    try:
        return _open(Path(path), GROUP)
    except AnalysisError:
        raise
    except Exception:  # noqa: BLE001 - a missing group reads as several exception types
        raise AnalysisError(f"{path}: has no '{GROUP}' group (run: hv boundary {path})") from None


def is_current(bds: xr.Dataset, ds: xr.Dataset) -> bool:
    """Whether a boundary group was computed from the store as it is now (same sweep, same runs) and its values
    are those it was written with (its content digest)."""
    try:
        runs = json.loads(ds.attrs.get("runs", "[]"))
    except (TypeError, ValueError):
        runs = []
    last = str(runs[-1].get("id", "")) if runs and isinstance(runs[-1], dict) else ""
    return (bds.attrs.get("source_sweep_hash") == str(ds.attrs.get("sweep_hash", ""))
            and str(bds.attrs.get("source_runs", "")) == str(len(runs)) and bds.attrs.get("source_last_run") == last
            and intact(bds))


def boundary_for(path: str | Path, options: BoundaryOptions = DEFAULT_OPTIONS) -> tuple[xr.Dataset, str]:
    """The store's boundaries: its `boundary` group when current (and computed with these options), else computed
    now; and which ('boundary group' or 'computed')."""
    ds = open_store(path, field=True)
    try:
        bds = open_boundary(path)
    except AnalysisError:
        bds = None
    options_json = "{}" if is_field(ds) else _options_json(options)
    if bds is not None and is_current(bds, ds) and bds.attrs.get("options") == options_json:
        return bds, "boundary group"
    return _analyze(ds, options), "computed"


def _analyze(ds: xr.Dataset, options: BoundaryOptions) -> xr.Dataset:
    """The boundary group of a ray store (its rays) or of a margin-field store (the contour m = 0)."""
    return analyze_field(ds) if is_field(ds) else analyze(ds, options)


def _options_json(options: BoundaryOptions) -> str:
    from dataclasses import asdict

    return json.dumps(asdict(options), sort_keys=True)


def write_boundary(path: str | Path, bds: xr.Dataset) -> Path:
    """Write the analysis into the store as its `boundary` group (replacing an earlier one), under the store's
    lock so that no sweep writes meanwhile, and refresh the consolidated metadata."""
    import zarr

    from pipeline.store.lock import StoreLock

    p = Path(path)
    open_store(p, field=True)
    out = stamped(bds)
    enc = {name: {"fill_value": None} for name in out.data_vars if out[name].dtype.kind == "f"}
    try:
        with StoreLock(p), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.to_zarr(p, group=GROUP, mode="w", zarr_format=3, consolidated=True, encoding=enc)
            zarr.consolidate_metadata(p)
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot write its '{GROUP}' group ({exc.strerror or exc});"
                            " use --no-write") from None
    return p / GROUP


def refresh_boundary(path: str | Path, bds: xr.Dataset) -> bool:
    """Where the store's `boundary` group already holds exactly `bds`'s values (a rerun that changed no point
    makes it stale by the run log alone), bring its provenance attributes up to `bds`'s instead of writing the
    group again; True if so. Else nothing is changed (the caller writes it: write_boundary)."""
    import zarr

    from pipeline.store.lock import StoreLock

    p = Path(path)
    try:
        old = open_boundary(p)
        same = intact(old) and old.attrs.get(DIGEST) == content_digest(bds) and set(old.variables) == set(
            bds.variables)
    except Exception:  # noqa: BLE001 - an unreadable group is simply written again
        return False
    if not same:
        return False
    try:
        with StoreLock(p), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            group = zarr.open_group(p, path=GROUP, mode="r+")
            group.update_attributes(dict(stamped(bds).attrs))  # one metadata write
            zarr.consolidate_metadata(p)
    except OSError:
        return False
    return True


def analyze_store(path: str | Path, options: BoundaryOptions = DEFAULT_OPTIONS, write: bool = True) -> xr.Dataset:
    """Analyse a store and (by default) write the result back as its `boundary` group."""
    bds = _analyze(open_store(path, field=True), options)
    if write:
        write_boundary(path, bds)
    return bds

