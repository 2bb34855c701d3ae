"""The boundary of a margin field: the contour m = 0 over (speed, height) per diagram (contourpy), as a polygon
with the ray analysis's characteristic points under the same names; the margin at a start (bilinear).

Only verified margins enter (any other start is masked, never counted as safe or unsafe). The contour runs
from the V = 0 axis at the high hover over the knee back to the axis at the low hover (marching squares:
linear between grid starts, so it is exact to the grid's resolution); the region it closes along the axis is
the unsafe one. A contour that leaves the grid other than through the V = 0 edge (the region reaches the top,
the bottom or the largest speed of the grid) is `open`: no hover height or area is claimed there.
"""

from __future__ import annotations

import json

import contourpy
import numpy as np
import shapely
import xarray as xr

from pipeline.analysis.boundary import BOUNDARY_STATUSES, Boundary, _flags, boundary_arrays
from pipeline.errors import AnalysisError
from pipeline.store.schema import FIELD_DIMS, FIELD_KIND
from pipeline.values import flag_codes

SPEED, HEIGHT = FIELD_DIMS
FIELD_HOVER_SOURCES = ("none", "contour")
FIELD_REASONS = ("not_verified",)


def is_field(ds: xr.Dataset) -> bool:
    """Whether a dataset is a margin-field store (its `store_kind`, or a margin along speed and height)."""
    return ds.attrs.get("store_kind") == FIELD_KIND or (
        "margin" in ds and SPEED in ds["margin"].dims and HEIGHT in ds["margin"].dims)


def verified_margin(ds: xr.Dataset) -> xr.DataArray:
    """The margin where it verified, NaN elsewhere, dims (heads..., speed_kn, height_ft)."""
    codes = flag_codes(ds["status"], "flag_values")
    m = ds["margin"].where(ds["status"] == codes.get("verified", 1))
    heads = tuple(d for d in m.dims if d not in FIELD_DIMS)
    return m.transpose(*heads, SPEED, HEIGHT)


def field_boundary(V_kn: np.ndarray, h_ft: np.ndarray, m: np.ndarray) -> Boundary:
    """One diagram's boundary from its margin m[speed, height] (NaN: no verified margin there)."""
    V_kn, h_ft, m = np.asarray(V_kn, float), np.asarray(h_ft, float), np.asarray(m, float)
    used = int(np.isfinite(m).sum())
    if used == 0:
        return Boundary("not_run")
    if np.nanmax(m) <= 0.0:
        return Boundary("no_region", area_ft_kn=0.0, rays_used=used)
    z = np.ma.masked_invalid(m.T)  # contourpy: z[y, x]
    gen = contourpy.contour_generator(V_kn, h_ft, z, name="serial", line_type=contourpy.LineType.Separate)
    lines = [np.asarray(seg, float) for seg in gen.lines(0.0) if len(seg) >= 2]
    if not lines:
        return Boundary("open", rays_used=used)
    tol_V = 1e-6 * max(1.0, float(V_kn[-1] - V_kn[0]))
    on_axis = abs(V_kn[0]) < 1e-9

    def at_axis(p) -> bool:
        return on_axis and abs(p[0] - V_kn[0]) <= tol_V

    # The boundary: the line with both ends on the V = 0 edge enclosing the largest area; else the longest.
    candidates = [seg for seg in lines if at_axis(seg[0]) and at_axis(seg[-1])]
    if candidates:
        seg = max(candidates, key=lambda s: abs(shapely.Polygon(s).area) if len(s) >= 3 else 0.0)
        if seg[0][1] < seg[-1][1]:
            seg = seg[::-1]
        status = "closed"
    else:
        seg = max(lines, key=lambda s: float(np.sum(np.hypot(*np.diff(s, axis=0).T))))
        status = "open"
    V, h = seg[:, 0].copy(), seg[:, 1].copy()
    out = Boundary(status, V, h, *knee(V, h), rays_used=used)
    if status == "closed":
        out.high_hover_ft, out.low_hover_ft = float(h[0]), float(h[-1])
        out.high_hover_source = out.low_hover_source = "contour"
        poly = out.polygon()
        out.area_ft_kn = float(poly.area) if poly is not None else float("nan")
    return out


def knee(V: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """The largest speed of the contour and its height: the parabola V(h) through the largest vertex and its two
    neighbours, where it bends back between them (the vertices lie on grid lines; the knee between them)."""
    k = int(np.argmax(V))
    if 0 < k < V.size - 1:
        hs, Vs = h[k - 1:k + 2], V[k - 1:k + 2]
        if np.all(np.diff(hs) < 0) or np.all(np.diff(hs) > 0):
            a, b, c = np.polyfit(hs, Vs, 2)
            top = -b / (2 * a) if a < 0 else np.nan
            if np.isfinite(top) and hs.min() <= top <= hs.max():
                return float(max(np.polyval([a, b, c], top), V[k])), float(top)
    return float(V[k]), float(h[k])


def analyze_field(ds: xr.Dataset) -> xr.Dataset:
    """The boundary group of a field store: per diagram the contour m = 0 and its characteristic points, in the
    ray analysis's variable names (pipeline/analysis/boundary.py) so that the same readers serve both."""
    for name in ("margin", "status"):
        if name not in ds:
            raise AnalysisError(f"no '{name}' variable: not a margin-field store")
    m = verified_margin(ds).load()
    heads = m.dims[:-2]
    shape = tuple(m.sizes[d] for d in heads)
    V, h = ds[SPEED].values.astype(float), ds[HEIGHT].values.astype(float)
    results = {idx: field_boundary(V, h, m.values[idx]) for idx in np.ndindex(shape)}
    data, status, hs, used, curve_V, curve_h = boundary_arrays(heads, shape, results, FIELD_HOVER_SOURCES)
    data["boundary_status"] = (heads, status, _flags("outcome of the boundary extraction", BOUNDARY_STATUSES,
        "closed: the contour m = 0 meets the V = 0 axis at both ends; open: it leaves the grid elsewhere"))
    for e in ("high", "low"):
        data[f"{e}_hover_source"] = (heads, hs[e], _flags(f"where the {e}-hover height comes from",
                                                           FIELD_HOVER_SOURCES, "contour: where m = 0 meets V = 0"))
    data["rays_used"] = (heads, used, {"units": "1",
                                       "long_name": "starts with a verified margin (a field has no rays)"})
    total = int(np.prod([m.sizes[d] for d in FIELD_DIMS]))
    data["left_out"] = ((*heads, "reason"), (total - used)[..., None].astype(np.int32),
                        {"units": "1", "long_name": "starts left out of the contour, by reason"})
    doc = ("the contour m = 0, ordered from the high-hover end (V = 0, top) over the knee to the low-hover end; the"
           " closing edge along V = 0 is implied; NaN past the curve's last point")
    data["curve_V_kn"] = ((*heads, "curve_point"), curve_V, {"units": "kn", "long_name": "speed along the H-V"
                                                             " boundary", "comment": doc})
    data["curve_h_ft"] = ((*heads, "curve_point"), curve_h, {"units": "ft", "long_name": "height along the H-V"
                                                             " boundary", "comment": doc})
    coords = {d: ds[d] for d in heads}
    coords["reason"] = ("reason", np.array(FIELD_REASONS, dtype=object), {"long_name": "why starts were left out"})
    attrs = ds.attrs
    try:
        run_list = json.loads(attrs.get("runs", "[]"))
    except (TypeError, ValueError):
        run_list = []
    out_attrs = {
        "title": f"H-V boundaries of a margin field ({attrs.get('title', 'field store')})",
        "Conventions": "CF-1.10", "source_kind": FIELD_KIND,
        "source_sweep_hash": str(attrs.get("sweep_hash", "")), "source_runs": len(run_list),
        "source_last_run": str(run_list[-1].get("id", "")) if run_list and isinstance(run_list[-1], dict) else "",
        "options": "{}",
        "method": "contour m = 0 of the verified margins (contourpy, marching squares); pipeline/analysis/field.py",
    }
    return xr.Dataset(data, coords=coords, attrs=out_attrs)


def margin_at(ds: xr.Dataset, sel: dict, speed_kn: float, height_ft: float) -> float:
    """The verified margin at (speed, height), bilinear between the grid's starts (NaN outside the grid, or
    where a corner's margin did not verify)."""
    m = verified_margin(ds).sel(sel)
    V, h = m[SPEED].values.astype(float), m[HEIGHT].values.astype(float)
    values = np.asarray(m.values, float).reshape(V.size, h.size)
    if V.size < 2 or h.size < 2:
        return float("nan")
    from scipy.interpolate import RegularGridInterpolator  # here, not at the top: a sweep's client never needs it

    f = RegularGridInterpolator((V, h), values, method="linear", bounds_error=False, fill_value=np.nan)
    return float(f([[float(speed_kn), float(height_ft)]])[0])
