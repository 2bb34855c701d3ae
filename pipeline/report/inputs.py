"""What a report reads: its options, the stores and their derived groups.

A report only reads its stores. Of the derived groups it uses, `boundary` (pipeline/analysis/derived.py) and
`band` (pipeline/analysis/bands.py, Monte Carlo stores), it reads the stored one while it is current and
computes the group in memory only where it is missing or not current; with `write_back` (hv report
--write-back) it stores what it computed, and only then does it write into a store.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis import bands
from pipeline.analysis import boundary as boundary_analysis
from pipeline.analysis.boundary import BoundaryOptions
from pipeline.analysis.derived import intact, is_current, open_boundary, open_store, refresh_boundary, write_boundary
from pipeline.analysis.perturbation import monte_carlo_band
from pipeline.errors import AnalysisError
from pipeline.store.integrity import arrays_under, chunk_problems, read_nodes

BAND_QUANTILES = (0.05, 0.5, 0.95)
BAND_VARS = ("V_kn", "h_ft", "samples_used", "curve_V_kn", "curve_h_ft")  # what the report draws of the band


@dataclass(frozen=True)
class StudyCurve:
    """One curve of a study figure: the diagram of store `store` (a report store's name) picked by `at`."""

    label: str
    store: str
    at: Mapping[str, float | str] = field(default_factory=dict)


@dataclass(frozen=True)
class StudySpec:
    """A Section VIII study: the same diagram under several settings, drawn on one axes beside the paper's claim."""

    title: str
    curves: Sequence[StudyCurve]
    paper: str = ""


@dataclass
class ReportOptions:
    """solve_tables: solve the rows of Tables 2/3 no store holds (slow: multi-start solves); safe_weight: run the
    safe-VTOL search per case and Omega_min of the diagram stores; write_back: store the derived groups
    (boundary, band) the report had to compute in the stores (default: the stores are only read)."""

    solve_tables: bool = False
    safe_weight: bool = False
    safe_weight_range_lb: tuple[float, float] = (11000.0, 15000.0)
    safe_weight_tolerance_lb: float = 25.0
    write_back: bool = False
    boundary: BoundaryOptions = field(default_factory=BoundaryOptions)
    # Records computed elsewhere (hv reproduce runs the searches on the cluster): used instead of searching.
    safe_weight_records: Sequence[Mapping] | None = None
    studies: Mapping[str, StudySpec] = field(default_factory=dict)
    wat_paths: Sequence[str | Path] = ()  # WAT stores (hv wat): a table, and the chart beside each manual chart
    field_paths: Sequence[str | Path] = ()  # margin-field stores: each drawn over the rays' boundary (methods.py)


@dataclass
class StoreInfo:
    """A report's store: its data, its boundaries and (Monte Carlo) band, and where those came from."""

    name: str
    path: Path
    ds: xr.Dataset
    kind: str  # diagram | perturbation | monte_carlo
    bds: xr.Dataset | None = None
    boundary_source: str = ""  # "boundary group" or "computed (why)"
    band: xr.Dataset | None = None
    band_source: str = ""
    written: list[str] = field(default_factory=list)  # groups written back (write_back only)


def kind_of(ds: xr.Dataset) -> str:
    return "perturbation" if "perturbation" in ds.dims else "monte_carlo" if "sample" in ds.dims else "diagram"


def store_names(paths: Sequence[str | Path]) -> list[str]:
    stems = [Path(p).name.removesuffix(".zarr") for p in paths]
    return [s if stems.count(s) == 1 else f"{s}-{i + 1}" for i, s in enumerate(stems)]


def stored_boundary(path: Path, ds: xr.Dataset, options: BoundaryOptions) -> tuple[xr.Dataset | None, str]:
    """The store's boundary group if it is current and was computed with these options, else None and why."""
    try:
        bds = open_boundary(path)
    except AnalysisError:
        return None, "no boundary group"
    if not is_current(bds, ds):
        return None, "its boundary group is not current"
    if bds.attrs.get("options") != json.dumps(asdict(options), sort_keys=True):
        return None, "its boundary group was computed with other options"
    return bds, ""


def band_is_current(band: xr.Dataset, ds: xr.Dataset) -> bool:
    """Whether a band group was computed from the store as it is now: the same runs, the same drawn samples and
    the report's quantiles (the sweep writes it at its end, pipeline/sweep/run.py)."""
    try:
        runs = len(json.loads(ds.attrs.get("runs", "[]")))
    except (TypeError, ValueError):
        runs = 0
    return (all(v in band for v in BAND_VARS) and str(band.attrs.get("runs", "")) == str(runs)
            and str(band.attrs.get("samples", "")) == str(int(bands.drawn(ds).size))
            and np.array_equal(band["quantile"].values, np.asarray(BAND_QUANTILES)) and intact(band))


def stored_band(path: Path, ds: xr.Dataset) -> tuple[xr.Dataset | None, str]:
    """The band the report draws, from the store's band group while it is current, else None and why."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            group = xr.open_zarr(path, group=bands.GROUP, chunks=None)
    except Exception:  # noqa: BLE001 - a missing group reads as several exception types
        return None, "no band group"
    if not band_is_current(group, ds):
        return None, "its band group is not current"
    return group[list(BAND_VARS)], ""


def derive_boundary(info: StoreInfo, options: BoundaryOptions) -> None:
    """The store's boundaries: read while current, else computed now (in memory)."""
    bds, why = stored_boundary(info.path, info.ds, options)
    if bds is not None:
        info.bds, info.boundary_source = bds, "boundary group"
    else:
        info.bds, info.boundary_source = boundary_analysis.analyze(info.ds, options), f"computed ({why})"


def derive_band(info: StoreInfo) -> None:
    """A Monte Carlo store's band: read while current, else computed now (in memory)."""
    band, why = stored_band(info.path, info.ds)
    if band is not None:
        info.band, info.band_source = band, "band group"
    else:
        info.band, info.band_source = monte_carlo_band(info.ds, BAND_QUANTILES), f"computed ({why})"


def write_back(info: StoreInfo) -> None:
    """Store the groups the report computed (hv report --write-back)."""
    if info.boundary_source != "boundary group":
        if not refresh_boundary(info.path, info.bds):  # the same values: only its provenance brought up to date
            write_boundary(info.path, info.bds)
        info.written.append("boundary")
    if info.kind == "monte_carlo" and info.band_source != "band group":
        from pipeline.store.lock import StoreLock

        try:
            with StoreLock(info.path):
                bands.write_band(info.path)
        except OSError as exc:
            raise AnalysisError(f"{info.path}: cannot write its '{bands.GROUP}' group"
                                f" ({exc.strerror or exc})") from None
        info.written.append("band")


def _readable(path: Path) -> None:
    """Every chunk of the store's own arrays decoded (none kept): a damaged one is one line naming it, before the
    report reads anything, instead of a decoder's traceback halfway through."""
    nodes, _ = read_nodes(path)
    problems = chunk_problems(path, arrays_under(nodes, ("",)))
    if problems:
        p = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise AnalysisError(f"{path}: {p.file}: {p.message}{more}; `hv verify {path}` lists every fault")


def open_inputs(paths: Sequence[str | Path], options: ReportOptions, decode: bool = True) -> list[StoreInfo]:
    """Every store with its derived groups (read, or computed where missing or not current; stored only with
    options.write_back). decode=False leaves out decoding every chunk first (a caller that just did)."""
    infos = []
    for name, p in zip(store_names(paths), paths):  # every store opened before anything is computed
        ds = open_store(p)
        if decode:
            _readable(Path(p))
        infos.append(StoreInfo(name, Path(p), ds, kind_of(ds)))
    for info in infos:
        derive_boundary(info, options.boundary)
        if info.kind == "monte_carlo":
            derive_band(info)
        if options.write_back:
            write_back(info)
    return infos
