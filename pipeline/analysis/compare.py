"""Two H-V methods side by side: a ray store's boundary against a margin field's contour m = 0, per diagram.

Per characteristic point the two values, their difference and its ratio to the ray value; and the largest gap
between the two curves: the Hausdorff distance between them (without the closing edge along V = 0), measured in
feet with a knot counted as the ray store's scale_ft_per_kn feet (its normalized coordinates, in which the
rays are straight: h_bar = h / R, V_bar = 100 V / (Omega_0 R)), and also given in knots of that scale.
"""

from __future__ import annotations

import numpy as np
import shapely
import xarray as xr

from pipeline.analysis.boundary import boundary_of
from pipeline.analysis.membership import select_diagram
from pipeline.values import json_value

POINTS = ("knee_speed_kn", "knee_height_ft", "high_hover_ft", "low_hover_ft", "area_ft_kn")
# The agreement asked of the two methods (issue 18): hover heights within 3 %, knee speed within 1 kn, area 5 %.
TARGETS = {"high_hover_ft": ("relative", 0.03), "low_hover_ft": ("relative", 0.03),
           "knee_speed_kn": ("absolute", 1.0), "area_ft_kn": ("relative", 0.05)}
DEFAULT_SCALE_FT_PER_KN = 2.736  # the XV-15 model's normalization, where the ray store gives none


def largest_gap_ft(a_V, a_h, b_V, b_h, scale_ft_per_kn: float) -> float:
    """The Hausdorff distance between two curves in (V, h), a knot counted as scale_ft_per_kn feet."""
    a = np.column_stack([np.asarray(a_V, float) * scale_ft_per_kn, np.asarray(a_h, float)])
    b = np.column_stack([np.asarray(b_V, float) * scale_ft_per_kn, np.asarray(b_h, float)])
    a, b = a[np.all(np.isfinite(a), axis=1)], b[np.all(np.isfinite(b), axis=1)]
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    return float(shapely.hausdorff_distance(shapely.LineString(a), shapely.LineString(b), densify=0.02))


def compare(ray_bds: xr.Dataset, field_bds: xr.Dataset) -> list[dict]:
    """One record per diagram of the field: the two methods' characteristic points, differences, largest gap."""
    heads = field_bds["boundary_status"].dims
    rows = []
    for idx in np.ndindex(field_bds["boundary_status"].shape):
        at = {d: json_value(field_bds[d].values[i]) for d, i in zip(heads, idx)}
        sel = select_diagram(ray_bds, at)
        ray = boundary_of(ray_bds, **sel)
        fld = boundary_of(field_bds, **dict(zip(heads, (field_bds[d].values[i] for d, i in zip(heads, idx)))))
        scale = ray.scale_ft_per_kn if np.isfinite(ray.scale_ft_per_kn) else DEFAULT_SCALE_FT_PER_KN
        row: dict = dict(at) | {"ray_status": ray.status, "field_status": fld.status}
        agrees = {}
        for name in POINTS:
            r, f = getattr(ray, name), getattr(fld, name)
            d = f - r
            rel = d / r if np.isfinite(r) and r != 0 else float("nan")
            row[name] = {"ray": json_value(r), "field": json_value(f), "difference": json_value(d),
                         "relative": json_value(rel)}
            if name in TARGETS:
                kind, tol = TARGETS[name]
                value = abs(rel) if kind == "relative" else abs(d)
                agrees[name] = bool(np.isfinite(value) and value <= tol)
        gap = largest_gap_ft(ray.V_kn, ray.h_ft, fld.V_kn, fld.h_ft, scale)
        row["largest_gap_ft"] = json_value(gap)
        row["largest_gap_kn"] = json_value(gap / scale)
        row["gap_scale_ft_per_kn"] = json_value(scale)
        row["agrees"] = agrees
        row["agree"] = all(agrees.values())
        rows.append(row)
    return rows


def compare_text(rows: list[dict]) -> str:
    """The comparison as a Markdown table per diagram."""
    out = []
    for row in rows:
        where = ", ".join(f"{k} {v}" for k, v in row.items() if not isinstance(v, dict | list | bool)
                          and k not in ("ray_status", "field_status", "largest_gap_ft", "largest_gap_kn",
                                        "gap_scale_ft_per_kn"))
        lines = [f"{where} (rays: {row['ray_status']}, field: {row['field_status']})", "",
                 "| | rays | field | difference | relative |", "|---|---|---|---|---|"]
        for name in POINTS:
            v = row[name]
            lines.append(f"| {name} | {_f(v['ray'])} | {_f(v['field'])} | {_f(v['difference'])} | "
                         f"{_f(v['relative'], pct=True)} |")
        met = "all" if row["agree"] else ", ".join(k for k, ok in row["agrees"].items() if ok) or "none"
        lines.append(f"\nlargest gap between the curves: {_f(row['largest_gap_ft'])} ft "
                     f"({_f(row['largest_gap_kn'])} kn at {_f(row['gap_scale_ft_per_kn'])} ft/kn); targets met: {met}")
        out.append("\n".join(lines))
    return "\n\n".join(out)


def _f(v, pct: bool = False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:+.1f} %" if pct else f"{v:.4g}" if abs(v) < 1e4 else f"{v:,.0f}"
