"""Whether a failure at (speed, height) lies in an H-V diagram's unsafe region, answered from its boundary polygon."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import shapely
import xarray as xr

from pipeline.analysis.boundary import DEFAULT_OPTIONS, Boundary, BoundaryOptions, boundary_of
from pipeline.analysis.derived import boundary_for, open_store
from pipeline.analysis.field import is_field, margin_at
from pipeline.errors import AnalysisError

# The diagram's coordinates and the command-line option that chooses each.
OPTIONS = {"case": "--case", "weight_lb": "--weight", "omega_min": "--omega-min", "delay_s": "--delay",
           "nodes": "--nodes", "perturbation": "--variant", "sample": "--variant",
           "pressure_altitude_ft": "--pressure-altitude-ft", "oat_c": "--oat-c", "isa_dev_c": "--isa-dev-c"}


@dataclass
class Membership:
    """The answer and what it was answered from (the diagram's coordinates and characteristic points)."""

    inside: bool
    speed_kn: float
    height_ft: float
    diagram: dict
    boundary_status: str
    source: str  # 'boundary group' (the store's, current) or 'computed' (from the rays, now)
    store: str
    knee_speed_kn: float
    knee_height_ft: float
    high_hover_ft: float
    low_hover_ft: float
    area_ft_kn: float
    # A margin-field store's landing margin at the start (bilinear, NaN outside the grid); None: a ray store.
    margin: float | None = None

    def to_dict(self) -> dict:
        out = asdict(self)
        if self.margin is None:
            out.pop("margin")
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in out.items()}


def covers(boundary: Boundary, speed_kn, height_ft) -> np.ndarray:
    """Per point: inside the unsafe region or on its boundary (the boundary is the limit of a safe landing; at
    V = 0 the closing edge is the unsafe hover interval). A diagram without a region contains nothing."""
    V, h = np.broadcast_arrays(np.asarray(speed_kn, float), np.asarray(height_ft, float))
    if boundary.status == "no_region":
        return np.zeros(V.shape, bool)
    poly = boundary.polygon()
    if poly is None:
        raise AnalysisError(f"the diagram's boundary is {boundary.status.replace('_', ' ')} (no closed curve):"
                            " it cannot say what is inside")
    return shapely.covers(poly, shapely.points(V, h))


def select_diagram(bds: xr.Dataset, choices: Mapping[str, object]) -> dict:
    """The one diagram of `bds` the choices name: {dim: value}; a dimension with one value may be left out.
    AnalysisError naming the option for a value not in the store or a choice left open."""
    sel = {}
    for dim in bds["boundary_status"].dims:
        values = list(bds[dim].values)
        option = OPTIONS.get(dim, f"--{dim}")
        want = choices.get(dim)
        if want is None and dim == "perturbation" and "nominal" in values:
            want = "nominal"
        if want is None:
            if len(values) != 1:
                raise AnalysisError(f"{option}: the store has several ({_listing(values)}); choose one")
            sel[dim] = values[0]
            continue
        match = [v for v in values if _same(v, want)]
        if not match:
            raise AnalysisError(f"{option} {_fmt(want)}: not in the store (it has {_listing(values)})")
        sel[dim] = match[0]
    return sel


def inside(store: str | Path, weight_lb: float, speed_kn: float, height_ft: float, case: str | None = None,
           omega_min: float | None = None, delay_s: float | None = None, nodes: int | None = None,
           variant: str | None = None, options: BoundaryOptions = DEFAULT_OPTIONS,
           ambient: Mapping[str, float | None] | None = None) -> Membership:
    """Is an engine failure at (speed_kn, height_ft) inside the unsafe region of the store's diagram for these
    coordinates? From the store's `boundary` group when it is current, else from its rays. `ambient`: values
    of the store's ambient axes (pressure_altitude_ft, oat_c or isa_dev_c), where it has several."""
    bds, source = boundary_for(store, options)
    choices = {"case": case, "weight_lb": weight_lb, "omega_min": omega_min, "delay_s": delay_s, "nodes": nodes,
               "perturbation": variant, "sample": _sample(variant)} | dict(ambient or {})
    sel = select_diagram(bds, choices)
    b = boundary_of(bds, **sel)
    answer = bool(covers(b, speed_kn, height_ft))
    diagram = {k: (v.item() if hasattr(v, "item") else v) for k, v in sel.items()}
    diagram = {k: (str(v) if isinstance(v, np.str_ | str) else v) for k, v in diagram.items()}
    margin = None
    ds = open_store(store, field=True)
    if is_field(ds):
        margin = margin_at(ds, sel, speed_kn, height_ft)
    return Membership(answer, float(speed_kn), float(height_ft), diagram, b.status, source, str(store),
                      b.knee_speed_kn, b.knee_height_ft, b.high_hover_ft, b.low_hover_ft, b.area_ft_kn, margin)


def _sample(variant):
    if variant is None:
        return None
    try:
        return int(variant)
    except ValueError:
        return variant


def _same(value, want) -> bool:
    if isinstance(want, str) or isinstance(value, str | np.str_):
        return str(value) == str(want)
    return bool(np.isclose(float(value), float(want), rtol=0, atol=1e-9 * max(1.0, abs(float(want)))))


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float | int | np.floating | np.integer) else str(v)


def _listing(values) -> str:
    return ", ".join(_fmt(v.item() if hasattr(v, "item") else v) for v in values)
