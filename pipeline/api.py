"""The Python entry point for notebooks: a store's results, its diagrams' boundaries, inside queries, figures.

Everything here reads stores and never writes them (the boundaries come from the store's `boundary` group while
it is current, else they are computed in memory), and nothing needs Dask or a solver. docs/python.md shows it
in use; tests/test_docs_examples.py runs that example on the main job's store.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import Boundary, boundary_of
from pipeline.analysis.derived import boundary_for, open_store
from pipeline.analysis.field import is_field, margin_at
from pipeline.analysis.membership import covers, select_diagram
from pipeline.store.cf import typed_flags

__all__ = ["Diagram", "boundaries", "diagram", "inside", "margin", "open_results", "plot_diagram"]


@dataclass(frozen=True)
class Diagram:
    """One diagram of a store: its coordinates (every dimension but the ray angle) and its Boundary (the curve
    from the high hover over the knee to the low hover as arrays `V_kn`, `h_ft`, closed along V = V_c; the
    characteristic points; `polygon()` the unsafe region as a shapely Polygon)."""

    coords: dict
    boundary: Boundary

    def outline(self) -> np.ndarray:
        """The unsafe region's outline as an (n, 2) array of (V kn, h ft), closed (first point repeated)."""
        b = self.boundary
        if b.V_kn.size == 0:
            return np.zeros((0, 2))
        return np.column_stack([np.append(b.V_kn, b.V_kn[0]), np.append(b.h_ft, b.h_ft[0])])


def open_results(path: str | Path) -> xr.Dataset:
    """A sweep store's results (lazily, no Dask), flag attributes in their variables' types (CF-ready for
    netCDF and cf_xarray). A margin-field store is opened too."""
    return typed_flags(open_store(path, field=True))


def _plain(value):
    value = value.item() if hasattr(value, "item") else value
    return str(value) if isinstance(value, np.str_) else value


def boundaries(path: str | Path) -> Iterator[Diagram]:
    """Every diagram of the store, in the store's order."""
    bds, _ = boundary_for(path)
    heads = bds["boundary_status"].dims
    for idx in np.ndindex(bds["boundary_status"].shape):
        sel = {d: _plain(bds[d].values[i]) for d, i in zip(heads, idx)}
        yield Diagram(sel, boundary_of(bds, **sel))


def diagram(path: str | Path, **choices) -> Diagram:
    """The one diagram the choices name (weight_lb=14000, case="oei", ...; a dimension with one value may be
    left out). AnalysisError, naming the choice, for a value the store does not hold or one left open."""
    bds, _ = boundary_for(path)
    sel = {k: _plain(v) for k, v in select_diagram(bds, choices).items()}
    return Diagram(sel, boundary_of(bds, **sel))


def inside(path: str | Path, speed_kn, height_ft, **choices) -> np.ndarray:
    """Per (speed, height) (numbers or arrays): inside the diagram's unsafe region, or on its boundary."""
    return covers(diagram(path, **choices).boundary, speed_kn, height_ft)


def margin(path: str | Path, speed_kn: float, height_ft: float, **choices) -> float:
    """A margin-field store's landing margin at (speed, height), bilinear between its starts (<= 0 safe; NaN
    outside the grid). ValueError for a ray store, which holds boundary points, not margins."""
    ds = open_store(path, field=True)
    if not is_field(ds):
        raise ValueError(f"{path}: a ray store holds no margins (a margin-field store does: docs/margin.md)")
    return margin_at(ds, diagram(path, **choices).coords, speed_kn, height_ft)


def plot_diagram(ax, path: str | Path, **choices):
    """The standard H-V figure of the store's diagram(s) drawn on a Matplotlib Axes (the avoid region shaded,
    the curve, the points, knee and reference point, the legend; hv run's figure). Without weight_lb, every
    weight of the diagram's other coordinates on the one axes. Returns the Axes."""
    from pipeline.report.figures import diagram_axes, diagram_title

    bds, _ = boundary_for(path)
    weight = choices.pop("weight_lb", None)
    fixed = {k: v for k, v in select_diagram(bds, {"weight_lb": bds["weight_lb"].values[0]} | choices).items()
             if k != "weight_lb"}
    if weight is not None:
        bds = bds.sel(weight_lb=[select_diagram(bds, {**fixed, "weight_lb": weight})["weight_lb"]])
    ds = open_store(path)
    diagram_axes(ax, ds, bds, fixed)
    ax.set_title(diagram_title(ds, bds, fixed), fontsize=10)
    return ax
