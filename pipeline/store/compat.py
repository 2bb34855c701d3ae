"""Whether a sweep may write a store: its layout version, its grid, its files undamaged; creating a new one.

Reads only (but `prepare`'s creation): the checks run before any cluster starts and again under the store's lock.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

import xarray as xr
import zarr

from pipeline.store.errors import refusal
from pipeline.store.integrity import (
    Problem,
    arrays_under,
    chunk_problems,
    metadata_problems,
    read_nodes,
    read_regular,
    tree_problems,
)
from pipeline.store.journal import JOURNAL, journal_layout, read_journal
from pipeline.store.layout import LAYOUT_VERSION, open_arrays, skeleton, warm_skeleton
from pipeline.store.schema import WARM_GROUP

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from pipeline.sweep.grid import Grid


def root_attributes(path: Path) -> dict:
    """The store's root attributes read from its zarr.json as JSON (SpecError if it is not a sweep store)."""
    meta = Path(path) / "zarr.json"
    if not Path(path).is_dir() or not meta.is_file():
        raise refusal(f"{path}: exists but is not a sweep store (no zarr.json); use another --store")
    try:
        attrs = json.loads(read_regular(meta)).get("attributes", {})
    except (OSError, ValueError, UnicodeDecodeError, AttributeError):
        raise refusal(f"{meta}: not valid Zarr metadata; the store is damaged and was not changed"
                      f" (hv verify {path} lists every fault)") from None
    if not isinstance(attrs, dict) or "spec" not in attrs or "sweep_hash" not in attrs:
        raise refusal(f"{path}: exists but is not a sweep store (no 'spec' attribute); use another --store")
    return attrs


def layout_of(attrs: dict) -> int | None:
    """The layout version a store's attributes record (1: before it was recorded; None: not a number)."""
    v = attrs.get("layout_version", 1)
    return v if type(v) is int else None


def _layout_words(layout: int | None) -> str:
    if layout is None:
        return "a store whose layout_version is not a number"
    when = "an earlier" if layout < LAYOUT_VERSION else "a newer"
    return f"a store of layout {layout} (written by {when} version of this tool)"


# The groups computed from the rays (pipeline/analysis: the boundary, the Monte Carlo bands): recomputed on
# demand, so a damaged one is a finding for hv verify and is dropped by the next sweep, never a reason to refuse
# the store (issue 22).
DERIVED_GROUPS = ("boundary", "band")


def _in_derived(file: str) -> bool:
    return "/" in file and file.split("/", 1)[0] in DERIVED_GROUPS


def drop_damaged_derived(path: Path) -> list[str]:
    """Remove the derived groups whose metadata or chunks cannot be read (they are recomputed when needed) and
    consolidate the metadata again; the groups removed. Runs under the store's lock, before a sweep writes."""
    nodes, unreadable = read_nodes(path)
    damaged = {p.file.split("/", 1)[0] for p in metadata_problems(nodes, unreadable)
               if _in_derived(p.file) and "not in the consolidated" not in p.message}
    damaged |= {p.file.split("/", 1)[0] for p in chunk_problems(path, arrays_under(nodes, DERIVED_GROUPS))}
    for group in sorted(damaged):
        shutil.rmtree(path / group)
    if damaged:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            zarr.consolidate_metadata(path)
    return sorted(damaged)


def prepare(path: Path, grid: Grid, attrs: dict, chunks: bool = True) -> bool:
    """Create the store, or check an existing one holds this grid (with `chunks`, every chunk decoded too) and
    drop its damaged derived groups. True if it was created."""
    if path.exists():
        check_compatible(path, grid, chunks=chunks)
        for group in drop_damaged_derived(path):
            log.warning("%s: its '%s' group was damaged and is removed (it is computed again when needed)",
                        path, group)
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


def check_compatible(path: Path, grid: Grid, chunks: bool = False) -> None:
    """Refuse (SpecError, one line naming the file) a store this sweep must not write into: not a sweep store,
    another layout or grid, damaged metadata (a node missing or unreadable on disk, or the consolidated copy
    the readers use saying otherwise), with `chunks` a chunk that cannot be decoded, or a journal the writer
    would refuse. Reads only; the checks run before any cluster starts and again under the store's lock."""
    path = Path(path)
    odd = tree_problems(path)  # before anything in the store is opened: nothing in it can make a read hang
    if odd:
        _damaged(path, odd[0])
    layout = layout_of(root_attributes(path))
    if layout != LAYOUT_VERSION:
        raise refusal(f"{path}: {_layout_words(layout)} (this version writes layout {LAYOUT_VERSION}); use another"
                      " --store")
    nodes, unreadable = read_nodes(path)
    fresh, _ = skeleton(grid, {})
    warm, _ = warm_skeleton(grid)
    _check_metadata(path, nodes, unreadable, warm)
    _check_grid(path, grid, fresh, warm)
    if chunks:  # every chunk the run may read or rewrite: a garbled one refuses the run before it writes anything
        bad = chunk_problems(path, arrays_under(nodes, ("", WARM_GROUP)))
        if bad:
            _damaged(path, bad[0])
    # A journal the next writer would refuse stops the sweep here, before any cluster starts.
    read_journal(path / JOURNAL, journal_layout(open_arrays(path, "r")))


def _check_metadata(path: Path, nodes: dict, unreadable: list[Problem], warm: xr.Dataset) -> None:
    # A node on disk the consolidated copy lacks is harmless (the run's end consolidates again); anything else
    # would lose a variable or fail mid-run.
    problems = [p for p in metadata_problems(nodes, unreadable)
                if "not in the consolidated" not in p.message and not _in_derived(p.file)]
    reported = {p.file for p in problems}
    problems += [Problem("metadata", f, "missing") for f in (f"{WARM_GROUP}/{n}/zarr.json" for n in warm.variables)
                 if f.removesuffix("/zarr.json") not in nodes and f not in reported]
    if problems:
        _damaged(path, problems[0])


def _check_grid(path: Path, grid: Grid, fresh: xr.Dataset, warm: xr.Dataset) -> None:
    """The store's dimensions, coordinates and variables against the layout this grid makes."""
    try:
        old = xr.open_zarr(path, chunks=None)  # numpy-backed and lazy: no Dask graph for a check of coordinates
        old_warm = xr.open_zarr(path, group=WARM_GROUP, chunks=None)
    except Exception as exc:  # noqa: BLE001 - any unreadable path is the same user error
        raise refusal(f"{path}: exists but is not a sweep store ({type(exc).__name__}); use another --store") from None
    sizes, want = dict(old.sizes) | dict(old_warm.sizes), dict(fresh.sizes) | dict(warm.sizes)
    for dim in (*grid.dims, "node", "nlp_w", "nlp_g", "trim_speed_kn"):
        a = sizes.get(dim)
        if a != want.get(dim) or (dim in grid.coords and list(old[dim].values) != list(grid.coords[dim])):
            raise refusal(f"{path}: holds a different grid ({dim} differs from the spec); use another --store")
    if set(sizes) != set(want):
        raise refusal(f"{path}: holds a different grid (dimensions differ); use another --store")
    missing = sorted(set(fresh.variables) - set(old.variables))
    if missing:
        raise refusal(f"{path}: written by another version of this tool (no '{missing[0]}'); use another --store")


def _damaged(path: Path, problem: Problem) -> NoReturn:
    raise refusal(f"{path / problem.file}: {problem.message}; the store is damaged and was not changed"
                  f" (hv verify {path} lists every fault)")
