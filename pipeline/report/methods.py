"""The report's comparison of the two H-V methods: each margin field's contour m = 0 drawn over the rays'
boundary of the same diagram, with the distances `hv boundary RAY --compare FIELD` prints (issue 18)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from pipeline.analysis.boundary import boundary_of
from pipeline.analysis.compare import compare, compare_text
from pipeline.analysis.derived import boundary_for, open_store
from pipeline.analysis.field import is_field, verified_margin
from pipeline.analysis.membership import select_diagram
from pipeline.errors import AnalysisError
from pipeline.report.figures import save
from pipeline.report.inputs import StoreInfo
from pipeline.values import plain


def open_field(path: str | Path) -> tuple[xr.Dataset, xr.Dataset]:
    """A margin-field store and its boundaries (AnalysisError where it is no field store)."""
    ds = open_store(path, field=True)
    if not is_field(ds):
        raise AnalysisError(f"{path}: not a margin-field store (hv sweep of a spec with axes speed_kn x height_ft)")
    return ds, boundary_for(path)[0]


def overlay_figure(ray_bds: xr.Dataset, sel: dict, field: xr.Dataset, field_bds: xr.Dataset, fsel: dict,
                   title: str, stem: Path) -> list[Path]:
    """The rays' boundary and the field's contour m = 0 over the field's margin (shaded
    where unsafe) for one diagram."""
    ray, fld = boundary_of(ray_bds, **sel), boundary_of(field_bds, **fsel)
    fig = Figure(figsize=(6.4, 4.8))  # the object API, as figures.py: no pyplot state
    ax = fig.add_subplot()
    m = verified_margin(field).sel(fsel) if fsel else verified_margin(field)
    V, h = np.asarray(field["speed_kn"].values, float), np.asarray(field["height_ft"].values, float)
    values = np.asarray(m.transpose("speed_kn", "height_ft").values, float).T
    ax.contourf(V, h, values, levels=[0.0, max(np.nanmax(values), 1e-9)], colors=["#f4b6b6"], alpha=0.6)
    ax.plot(ray.V_kn, ray.h_ft, "-", color="tab:blue", lw=3.0, alpha=0.7, label="rays: boundary")
    ax.plot(fld.V_kn, fld.h_ft, "--", color="tab:red", lw=1.4, label="margin field: m = 0 (unsafe shaded)")
    ax.set(xlabel="speed at the failure V0, kn", ylabel="height at the failure h0, ft", title=title)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return save(fig, stem)


def methods_section(out: Path, infos: Sequence[StoreInfo], field_paths: Sequence[str | Path]) -> tuple[list[str],
                                                                                                    list[str]]:
    """Per field store and diagram, the overlay on the first ray store that has the diagram, and the table of
    distances; (Markdown lines, figure lines). Nothing without field stores."""
    if not field_paths:
        return [], []
    md = ["## Two methods: the rays against the margin field", "",
          ("The rays' boundary (the lowest safe start along each ray) and the contour m = 0 of the landing margin"
           " solved on a grid of starts (docs/margin.md) are independent answers to the same question; the targets"
           " are hover heights within 3 %, the knee within 1 kn and the area within 5 %."), ""]
    shown: list[str] = []
    rays = [i for i in infos if i.bds is not None and not is_field(i.ds)]
    for path in field_paths:
        field, field_bds = open_field(path)
        heads = list(field_bds["boundary_status"].dims)
        for idx in np.ndindex(field_bds["boundary_status"].shape):
            fsel = {d: field_bds[d].values[i] for d, i in zip(heads, idx, strict=True)}
            at = {d: plain(v) for d, v in fsel.items()}
            ray = _first_with(rays, at)
            where = ", ".join(f"{k} {v}" for k, v in at.items())
            if ray is None:
                md += [f"- {path} ({where}): no report store has this diagram; nothing to compare.", ""]
                continue
            info, sel = ray
            rows = compare(info.bds, field_bds.sel({d: [v] for d, v in fsel.items()}))
            stem = out / f"methods_{Path(path).name.removesuffix('.zarr')}_{_slug(at)}"
            title = f"{str(at.get('case', '')).upper()} {float(at.get('weight_lb', np.nan)):,.0f} lb: rays and field"
            paths = overlay_figure(info.bds, sel, field, field_bds, fsel, title, stem)
            md += [f"### {where}: {info.name} (rays) against {path} (field)", "",
                   f"![rays against the margin field]({paths[0].name})", "", compare_text(rows), ""]
            shown.append(f"- {paths[0].name}: {where}, {info.name} (rays) and {path} (field)")
    return md, shown


def _first_with(rays: Sequence[StoreInfo], at: dict) -> tuple[StoreInfo, dict] | None:
    for info in rays:
        try:
            return info, select_diagram(info.bds, at)
        except AnalysisError:
            continue
    return None


def _slug(at: dict) -> str:
    return "_".join(f"{k.split('_')[0]}{v}".replace(".", "p") for k, v in at.items())
