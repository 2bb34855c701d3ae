"""H-V boundaries and characteristic points from a store's kappa rays: an xarray Dataset in, a Dataset out.

Per diagram (every combination of the store's axes but kappa) the rays' boundary points become one ordered
curve in (V0 kn, h0 ft), from the high-hover end (V = 0, top) over the knee to the low-hover end (V = 0,
bottom), closed along the V = 0 axis. Between rays the curve follows a smooth interpolation in the ray
angle: each ray leaves the reference point (V_c, h_c) along a straight line, so a boundary point is a ray
angle phi and a distance r, and r(phi) is a natural cubic spline through the rays (linear with two). The
rays are straight in the store's normalized coordinates, in which one knot is a fixed number of feet; that
scale is read off the rays themselves (every ray's h0 - h_c = c tan(kappa) (V0 - V_c)), so nothing here knows
the model's normalization. A ray whose boundary lies on the ground (status `ground`) is drawn on the ground,
and so is the curve between two such rays; nowhere does the curve go below it.

The ends: at V = 0 the curve is closed through the reference search's hover interval where the store has one
(its ends are boundary points on the vertical rays), otherwise by extrapolating r(phi) to +-90 deg from rays
within `max_extrapolation_deg` of it (a high hover at most `max_extrapolation_growth` above the highest
height seen: boundary points, the hover search's); an end that is neither is left open (no hover height, no
area). The
knee is the curve's largest speed (found on the spline between the outermost rays, not the largest sample),
the area the polygon's (shapely).

Points left out of a boundary, each counted under its first reason: a status other than verified and ground
(failures, not run, no region), then the quality flags backward, ground_contact and spike, and
reference_safe (rho = 0: the reference point itself is safe, so the ray says nothing about the boundary).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np
import shapely
import xarray as xr

from pipeline.errors import AnalysisError
from pipeline.store.schema import BOUNDARY
from pipeline.values import flag_codes, json_value

RAY = "kappa_deg"
BOUNDARY_STATUSES = ("not_run", "closed", "open", "too_few_rays", "no_region", "reference_failed")
HOVER_SOURCES = ("none", "hover_check", "ray", "extrapolated")
LEFT_OUT_FLAGS = ("backward", "ground_contact", "spike", "reference_safe")
KEPT_STATUSES = BOUNDARY  # the statuses whose h0/V0 are a boundary point (pipeline/store/schema.py)
# What the analysis reads from a store: never the trajectories or warm starts.
POINT_VARS = ("h0_ft", "V0_kn", "status", "quality")
DIAGRAM_VARS = ("h_c_ft", "V_c_kn", "h_low_ft", "h_high_ft", "h_high_open", "reference_status", "probe_shift_ft")


@dataclass(frozen=True)
class BoundaryOptions:
    """step_deg: spacing of the curve in ray angle; max_extrapolation_deg: how far beyond the outermost ray an
    end may be extrapolated to the V = 0 axis, max_extrapolation_growth: how far (relative) an extrapolated
    high hover may lie above the highest height seen; use_hover_checks: close the curve through the store's hover
    interval (h_low_ft, h_high_ft) where it has one."""

    step_deg: float = 0.5
    max_extrapolation_deg: float = 20.0
    use_hover_checks: bool = True
    max_extrapolation_growth: float = 0.1  # an extrapolated high hover at most this much above all seen


DEFAULT_OPTIONS = BoundaryOptions()


@dataclass
class Rays:
    """One diagram's rays as the analysis sees them (arrays along kappa)."""

    kappa_deg: np.ndarray
    V_kn: np.ndarray
    h_ft: np.ndarray
    usable: np.ndarray  # bool: carries boundary information
    ground: np.ndarray  # bool: the boundary on this ray lies on the ground
    V_c_kn: float
    h_c_ft: float
    h_low_ft: float = float("nan")  # the reference search's unsafe hover interval (NaN: none)
    h_high_ft: float = float("nan")
    high_open: bool = False  # unsafe up to the highest height searched: h_high is only a lower bound


@dataclass
class Boundary:
    """One diagram's boundary: the ordered curve (top end to bottom end; the closing edge along V = V_c is
    implied) and its characteristic points."""

    status: str
    V_kn: np.ndarray = field(default_factory=lambda: np.zeros(0))
    h_ft: np.ndarray = field(default_factory=lambda: np.zeros(0))
    knee_speed_kn: float = float("nan")
    knee_height_ft: float = float("nan")
    knee_kappa_deg: float = float("nan")
    high_hover_ft: float = float("nan")
    low_hover_ft: float = float("nan")
    high_hover_source: str = "none"
    low_hover_source: str = "none"
    area_ft_kn: float = float("nan")
    rays_used: int = 0
    scale_ft_per_kn: float = float("nan")

    def polygon(self) -> shapely.Polygon | None:
        """The unsafe region (None unless the curve is closed)."""
        if self.status != "closed" or self.V_kn.size < 3:
            return None
        poly = shapely.Polygon(np.column_stack([self.V_kn, self.h_ft]))
        return poly if poly.is_valid else _largest(shapely.make_valid(poly))


def _largest(geom) -> shapely.Polygon | None:
    polys = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon"]
    return max(polys, key=lambda g: g.area) if polys else None


def ray_scale(rays: Rays) -> float:
    """Feet per knot of the rays' straight lines, the median over usable rays well away from the axes (NaN
    where there are none)."""
    k = np.radians(rays.kappa_deg)
    dV, dh = rays.V_kn - rays.V_c_kn, rays.h_ft - rays.h_c_ft
    ok = rays.usable & (np.abs(np.sin(k)) > 0.2) & (np.abs(np.cos(k)) > 0.2) & (np.abs(dV) > 1e-6)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = dh[ok] / (dV[ok] * np.tan(k[ok]))
    c = c[np.isfinite(c) & (c > 0)]
    return float(np.median(c)) if c.size else float("nan")


def diagram_boundary(rays: Rays, options: BoundaryOptions = DEFAULT_OPTIONS,
                     scale_ft_per_kn: float | None = None) -> Boundary:
    """The boundary of one diagram from its usable rays (see the module docstring)."""
    c = scale_ft_per_kn if scale_ft_per_kn and np.isfinite(scale_ft_per_kn) else ray_scale(rays)
    c = c if np.isfinite(c) and c > 0 else 1.0
    Vc, hc = float(rays.V_c_kn), float(rays.h_c_ft)
    use = rays.usable & np.isfinite(rays.V_kn) & np.isfinite(rays.h_ft)
    n_rays = int(use.sum())
    if n_rays < 2:
        return Boundary("too_few_rays", rays_used=n_rays, scale_ft_per_kn=c)
    dV, dh = rays.V_kn[use] - Vc, (rays.h_ft[use] - hc) / c
    phi = np.clip(np.degrees(np.arctan2(dh, dV)), -90.0, 90.0)
    r = np.hypot(dV, dh)
    ground = rays.ground[use].copy()
    ray_lo, ray_hi = float(phi.min()), float(phi.max())

    # The ends at V = 0 (only where V_c = 0: elsewhere the vertical rays do not reach the axis).
    on_axis = abs(Vc) < 1e-9
    sources = {}
    for end, sign in (("high", 1.0), ("low", -1.0)):
        target = 90.0 * sign
        h_check = rays.h_high_ft if end == "high" else rays.h_low_ft
        check_ok = (options.use_hover_checks and on_axis and np.isfinite(h_check)
                    and sign * (h_check - hc) > 0 and not (end == "high" and rays.high_open))
        if np.any(np.abs(phi - target) < 1e-6):
            sources[end] = "ray"
        elif check_ok:
            phi, r = np.append(phi, target), np.append(r, abs(h_check - hc) / c)
            ground = np.append(ground, end == "low" and h_check <= 0.0)
            sources[end] = "hover_check"
        elif 90.0 - sign * (ray_hi if end == "high" else ray_lo) <= options.max_extrapolation_deg:
            sources[end] = "extrapolated"
        else:
            sources[end] = "none"
    order = np.argsort(phi)
    phi, r, ground = phi[order], r[order], ground[order]
    keep = np.r_[True, np.diff(phi) > 1e-9]
    phi, r, ground = phi[keep], r[keep], ground[keep]
    radius = _radius_function(phi, r, ground, hc, c)
    # An extrapolated high hover well above everything seen (the highest boundary point, the hover search's
    # highest unsafe height) is the spline running away, as where the upper boundary stands vertical: a guess
    # the rays do not support, so that end stays open.
    if sources["high"] == "extrapolated":
        seen = np.nanmax(np.r_[rays.h_ft[use], rays.h_high_ft if rays.high_open else np.nan])
        if not hc + c * float(radius(np.array([90.0]))[0]) <= (1.0 + options.max_extrapolation_growth) * seen:
            sources["high"] = "none"

    top = 90.0 if sources["high"] != "none" else float(phi.max())
    bottom = -90.0 if sources["low"] != "none" else float(phi.min())
    n = int(np.ceil((top - bottom) / options.step_deg)) + 1
    grid = np.unique(np.r_[np.linspace(bottom, top, n), phi[(phi >= bottom) & (phi <= top)]])[::-1]
    rg = radius(grid)
    V = Vc + rg * np.cos(np.radians(grid))
    h = hc + c * rg * np.sin(np.radians(grid))
    h[h < 1e-9 * max(abs(hc), 1.0)] = 0.0  # on the ground exactly (rounding of h_c - h_c)
    if on_axis:
        V[np.abs(grid) >= 90.0 - 1e-12] = 0.0

    # The knee: the largest speed between the outermost rays, refined off the grid.
    def speed(p: float) -> float:
        return float(Vc + radius(np.array([p]))[0] * np.cos(np.radians(p)))

    inner = (grid >= ray_lo) & (grid <= ray_hi)
    k = int(np.argmax(np.where(inner, V, -np.inf)))
    lo, hi = max(ray_lo, grid[k] - options.step_deg), min(ray_hi, grid[k] + options.step_deg)
    p_knee = float(grid[k])
    if hi > lo:
        from scipy.optimize import minimize_scalar  # here, not at the top: a sweep's client never needs it

        res = minimize_scalar(lambda p: -speed(p), bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
        if -res.fun >= speed(p_knee):
            p_knee = float(res.x)
    r_knee = float(radius(np.array([p_knee]))[0])
    knee_V = Vc + r_knee * np.cos(np.radians(p_knee))
    knee_h = max(hc + c * r_knee * np.sin(np.radians(p_knee)), 0.0)

    closed = sources["high"] != "none" and sources["low"] != "none"
    out = Boundary("closed" if closed else "open", V, h, float(knee_V), float(knee_h), p_knee,
                   rays_used=n_rays, scale_ft_per_kn=float(c))
    if on_axis:
        if sources["high"] != "none":
            out.high_hover_ft, out.high_hover_source = float(h[0]), sources["high"]
        if sources["low"] != "none":
            out.low_hover_ft, out.low_hover_source = float(h[-1]), sources["low"]
    poly = out.polygon()
    out.area_ft_kn = float(poly.area) if poly is not None else float("nan")
    return out


def smooth_curve(phi_deg: np.ndarray, r: np.ndarray, ground: np.ndarray, V_c_kn: float, h_c_ft: float,
                 scale_ft_per_kn: float, step_deg: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The curve through boundary points given as ray angles and distances (feet-per-knot scaled) about
    (V_c, h_c), between the outermost of them, in the same interpolation as a diagram's boundary; ordered from
    the largest angle down."""
    order = np.argsort(phi_deg)
    phi, r, ground = np.asarray(phi_deg, float)[order], np.asarray(r, float)[order], np.asarray(ground, bool)[order]
    if phi.size < 2:
        return np.zeros(0), np.zeros(0)
    radius = _radius_function(phi, r, ground, h_c_ft, scale_ft_per_kn)
    n = int(np.ceil((phi[-1] - phi[0]) / step_deg)) + 1
    grid = np.unique(np.r_[np.linspace(phi[0], phi[-1], n), phi])[::-1]
    rg = radius(grid)
    V = V_c_kn + rg * np.cos(np.radians(grid))
    return V, np.maximum(h_c_ft + scale_ft_per_kn * rg * np.sin(np.radians(grid)), 0.0)


def _radius_function(phi: np.ndarray, r: np.ndarray, ground: np.ndarray, h_c: float, c: float):
    """r(phi): the spline through the points, never below the ground, on the ground between ground points and
    below the lowest one when it is on the ground."""
    if phi.size >= 3:
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(phi, r, bc_type="natural", extrapolate=True)
    else:
        slope = (r[1] - r[0]) / (phi[1] - phi[0])

        def spline(p):
            return r[0] + slope * (np.asarray(p) - phi[0])
    segments = [(phi[i], phi[i + 1]) for i in range(phi.size - 1) if ground[i] and ground[i + 1]]
    if ground[0]:
        segments.append((-90.0, phi[0]))

    def radius(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        s = np.sin(np.radians(p))
        with np.errstate(divide="ignore", invalid="ignore"):
            rg = np.where((s < -1e-12) & (h_c > 0), h_c / (c * np.abs(s)), np.inf)
        on = np.zeros(p.shape, bool)
        for a, b in segments:
            on |= (p >= a - 1e-9) & (p <= b + 1e-9)
        out = np.where(on, rg, np.minimum(spline(p), rg))
        return np.maximum(out, 0.0)

    return radius


def left_out_reasons(ds: xr.Dataset) -> tuple[str, ...]:
    """The reasons a point can be left out, in the order they are tested: the store's statuses other than
    verified and ground, the flags, and missing values."""
    statuses = [s for s in flag_codes(ds["status"], "flag_values") if s not in KEPT_STATUSES]
    return (*statuses, *LEFT_OUT_FLAGS, "no_values")


def point_reasons(ds: xr.Dataset) -> tuple[np.ndarray, tuple[str, ...]]:
    """Per point 0 (used) or 1 + the index of its first reason in `left_out_reasons`; and those reasons."""
    reasons = left_out_reasons(ds)
    status = np.asarray(ds["status"].values)
    quality = np.asarray(ds["quality"].values) if "quality" in ds else np.zeros(status.shape, np.int16)
    s_codes = flag_codes(ds["status"], "flag_values")
    q_masks = flag_codes(ds["quality"], "flag_masks") if "quality" in ds else {}
    out = np.zeros(status.shape, np.int8)

    def mark(mask: np.ndarray, reason: str) -> None:
        out[(out == 0) & mask] = reasons.index(reason) + 1

    for name, code in s_codes.items():
        if name not in KEPT_STATUSES:
            mark(status == code, name)
    for flag in LEFT_OUT_FLAGS:
        if flag in q_masks:
            mark((quality & q_masks[flag]) != 0, flag)
    values = np.isfinite(ds["h0_ft"].values) & np.isfinite(ds["V0_kn"].values)
    ground = status == s_codes.get("ground", -1)
    mark(~values & ~ground, "no_values")
    return out, reasons


def _diagram_value(ds: xr.Dataset, name: str, heads: tuple[str, ...], default: float) -> np.ndarray:
    shape = tuple(ds.sizes[d] for d in heads)
    if name not in ds:
        return np.full(shape, default)
    return np.broadcast_to(ds[name].transpose(*[d for d in heads if d in ds[name].dims]).values
                           .reshape([ds.sizes[d] if d in ds[name].dims else 1 for d in heads]), shape)


def analyze(ds: xr.Dataset, options: BoundaryOptions = DEFAULT_OPTIONS) -> xr.Dataset:
    """The boundary and characteristic points of every diagram of a sweep store (dims: the store's but
    kappa), with the points left out counted by reason. Reads only the variables it needs."""
    for name in ("h0_ft", "V0_kn", "status", "h_c_ft"):
        if name not in ds:
            raise AnalysisError(f"no '{name}' variable: not a sweep store")
    if RAY not in ds["status"].dims:
        raise AnalysisError(f"no '{RAY}' dimension: not a sweep store")
    heads = tuple(d for d in ds["status"].dims if d != RAY)
    sub = ds[[n for n in (*POINT_VARS, *DIAGRAM_VARS) if n in ds]].transpose(*heads, RAY, ...).load()
    reasons_code, reasons = point_reasons(sub)
    s_codes = flag_codes(sub["status"], "flag_values")
    status = sub["status"].values
    V, h = sub["V0_kn"].values.astype(float), sub["h0_ft"].values.astype(float)
    ground = status == s_codes.get("ground", -1)
    h = np.where(ground, 0.0, h)
    kappa = sub[RAY].values.astype(float)
    Vc = _diagram_value(sub, "V_c_kn", heads, 0.0)
    hc = _diagram_value(sub, "h_c_ft", heads, np.nan)
    h_low = _diagram_value(sub, "h_low_ft", heads, np.nan)
    h_high = _diagram_value(sub, "h_high_ft", heads, np.nan)
    h_open = _diagram_value(sub, "h_high_open", heads, 0)
    ref = _diagram_value(sub, "reference_status", heads, 0)
    ref_codes = flag_codes(sub["reference_status"], "flag_values") if "reference_status" in sub else {}
    no_region_code, not_run_code = s_codes.get("no_region", -1), s_codes.get("not_run", 0)

    shape = tuple(sub.sizes[d] for d in heads)
    rays_of = {}
    for idx in np.ndindex(shape):
        usable = reasons_code[idx] == 0
        # A ground ray the solver stored without a speed: where the ray meets the ground.
        V_idx = V[idx].copy()
        missing = ground[idx] & ~np.isfinite(V_idx)
        if missing.any():
            usable = usable & ~missing
        rays_of[idx] = Rays(kappa, V_idx, h[idx], usable, ground[idx], float(Vc[idx]), float(hc[idx]),
                            float(h_low[idx]), float(h_high[idx]), bool(h_open[idx]))
    scales = [ray_scale(r) for r in rays_of.values()]
    scales = [s for s in scales if np.isfinite(s)]
    store_scale = float(np.median(scales)) if scales else float("nan")

    results: dict[tuple, Boundary] = {}
    for idx, rays in rays_of.items():
        st = status[idx]
        if ref_codes and int(ref[idx]) == ref_codes.get("crashed", -1):
            results[idx] = Boundary("reference_failed")
        elif np.all(st == no_region_code) or (ref_codes and int(ref[idx]) == ref_codes.get("no_region", -1)):
            results[idx] = Boundary("no_region", area_ft_kn=0.0)
        elif np.all(st == not_run_code):
            results[idx] = Boundary("not_run")
        else:
            own = ray_scale(rays)
            results[idx] = diagram_boundary(rays, options, own if np.isfinite(own) else store_scale)
    return _to_dataset(sub, heads, results, reasons_code, reasons, options, ds.attrs)


VALUES = {  # name: (units, long_name)
    "knee_speed_kn": ("kn", "knee of the H-V boundary: its largest speed (on the interpolated curve)"),
    "knee_height_ft": ("ft", "height of the knee of the H-V boundary"),
    "knee_kappa_deg": ("degree", "ray angle of the knee from the reference point"),
    "high_hover_ft": ("ft", "high-hover point: upper end of the unsafe region at V = 0"),
    "low_hover_ft": ("ft", "low-hover point: lower end of the unsafe region at V = 0"),
    "area_ft_kn": ("ft kn", "area of the unsafe region of the H-V diagram"),
    "scale_ft_per_kn": ("ft/kn", "feet per knot of the rays' straight lines (the store's normalization)"),
}


def boundary_arrays(heads: tuple, shape: tuple, results: dict, hover_sources: tuple) -> tuple:
    """The per-diagram arrays of Boundary results (the ray analysis's and the margin field's alike): the VALUES
    as data variables, and the status, hover-source, rays-used and curve arrays to be documented by the caller."""
    n_curve = max((b.V_kn.size for b in results.values()), default=0)
    data: dict = {}
    for name, (units, long_name) in VALUES.items():
        arr = np.full(shape, np.nan)
        for idx, b in results.items():
            arr[idx] = getattr(b, name)
        data[name] = (heads, arr, {"units": units, "long_name": long_name})
    status = np.zeros(shape, np.int8)
    hs = {e: np.zeros(shape, np.int8) for e in ("high", "low")}
    used = np.zeros(shape, np.int32)
    curve_V, curve_h = np.full(shape + (n_curve,), np.nan), np.full(shape + (n_curve,), np.nan)
    for idx, b in results.items():
        status[idx] = BOUNDARY_STATUSES.index(b.status)
        hs["high"][idx] = hover_sources.index(b.high_hover_source)
        hs["low"][idx] = hover_sources.index(b.low_hover_source)
        used[idx] = b.rays_used
        curve_V[idx + (slice(0, b.V_kn.size),)] = b.V_kn
        curve_h[idx + (slice(0, b.h_ft.size),)] = b.h_ft
    return data, status, hs, used, curve_V, curve_h


def _to_dataset(sub: xr.Dataset, heads, results, reasons_code, reasons, options, attrs) -> xr.Dataset:
    shape = tuple(sub.sizes[d] for d in heads)
    data, status, hs, used, curve_V, curve_h = boundary_arrays(heads, shape, results, HOVER_SOURCES)
    data["boundary_status"] = (heads, status, _flags("outcome of the boundary extraction", BOUNDARY_STATUSES,
        "closed: both ends on the V = 0 axis; open: an end too far from the axis (no hover height, no area)"))
    for e in ("high", "low"):
        data[f"{e}_hover_source"] = (heads, hs[e], _flags(f"where the {e}-hover height comes from", HOVER_SOURCES,
            "hover_check: the reference search's hover interval; ray: a ray at +-90 deg; extrapolated: the"
            " spline beyond the outermost ray"))
    data["rays_used"] = (heads, used, {"units": "1", "long_name": "rays that entered the boundary"})
    if "probe_shift_ft" in sub:  # the reference search's, carried along: where the hover heights rest on a probe
        data["probe_shift_ft"] = (heads, _diagram_value(sub, "probe_shift_ft", heads, np.nan).astype(float),
                                  dict(sub["probe_shift_ft"].attrs))
    counts = np.stack([(reasons_code == i + 1).sum(axis=-1) for i in range(len(reasons))], axis=-1)
    data["left_out"] = ((*heads, "reason"), counts.astype(np.int32),
                        {"units": "1", "long_name": "points left out of the boundary, by first reason"})
    data["ray_reason"] = ((*heads, RAY), reasons_code, _flags("why the ray was left out (0: used)",
                                                              ("used", *reasons)))
    curve_doc = ("ordered from the high-hover end (top, V = 0) over the knee to the low-hover end; the closing edge"
                 " along V = V_c is implied; NaN past the curve's last point")
    data["curve_V_kn"] = ((*heads, "curve_point"), curve_V,
                          {"units": "kn", "long_name": "speed along the H-V boundary", "comment": curve_doc})
    data["curve_h_ft"] = ((*heads, "curve_point"), curve_h,
                          {"units": "ft", "long_name": "height along the H-V boundary", "comment": curve_doc})
    coords = {d: sub[d] for d in (*heads, RAY) if d in sub.coords}
    coords.update({c: sub[c] for c in sub.coords if c not in coords and set(sub[c].dims) <= set(heads)})
    coords["reason"] = ("reason", np.array(reasons, dtype=object), {"long_name": "why points were left out"})
    runs = attrs.get("runs", "[]")
    try:
        run_list = json.loads(runs)
    except (TypeError, ValueError):
        run_list = []
    out_attrs = {
        "title": f"H-V boundaries and characteristic points ({attrs.get('title', 'sweep store')})",
        "Conventions": "CF-1.10",
        "source_sweep_hash": str(attrs.get("sweep_hash", "")),
        "source_runs": len(run_list),
        "source_last_run": str(run_list[-1].get("id", "")) if run_list and isinstance(run_list[-1], dict) else "",
        "options": json.dumps(asdict(options), sort_keys=True),
        "method": "r(phi) natural cubic spline about (V_c, h_c) through the usable rays; pipeline/analysis/boundary.py",
    }
    return xr.Dataset(data, coords=coords, attrs=out_attrs)


def _flags(long_name: str, names: tuple[str, ...], comment: str = "") -> dict:
    out = {"long_name": long_name, "flag_values": np.arange(len(names), dtype=np.int8),
           "flag_meanings": " ".join(names)}
    if comment:
        out["comment"] = comment
    return out


def flag_name(var: xr.DataArray, value: int) -> str:
    """The flag_meanings word of a code."""
    return dict(zip((int(v) for v in np.atleast_1d(var.attrs["flag_values"])),
                    str(var.attrs["flag_meanings"]).split())).get(int(value), str(value))


def boundary_of(bds: xr.Dataset, **sel) -> Boundary:
    """One diagram's Boundary back from an analysis Dataset (sel: one value per non-kappa dimension)."""
    one = bds.sel(sel) if sel else bds
    if any(one[d].size > 1 for d in one["boundary_status"].dims):
        raise AnalysisError(f"several diagrams match {sel}")
    one = one.squeeze()
    V, h = one["curve_V_kn"].values, one["curve_h_ft"].values
    keep = np.isfinite(V) & np.isfinite(h)
    b = Boundary(flag_name(one["boundary_status"], int(one["boundary_status"])), V[keep], h[keep])
    for name in VALUES:
        setattr(b, name, float(one[name]))
    b.high_hover_source = flag_name(one["high_hover_source"], int(one["high_hover_source"]))
    b.low_hover_source = flag_name(one["low_hover_source"], int(one["low_hover_source"]))
    b.rays_used = int(one["rays_used"])
    return b


def characteristic_rows(bds: xr.Dataset) -> list[dict]:
    """One JSON-ready record per diagram: its coordinates, status, characteristic points and left-out counts."""
    heads = bds["boundary_status"].dims
    rows = []
    for idx in np.ndindex(bds["boundary_status"].shape):
        at = {d: json_value(bds[d].values[i]) for d, i in zip(heads, idx)}
        one = bds.isel(dict(zip(heads, idx)))
        row = dict(at)
        row["boundary_status"] = flag_name(one["boundary_status"], int(one["boundary_status"]))
        for name in VALUES:
            row[name] = json_value(one[name].values)
        row["high_hover_source"] = flag_name(one["high_hover_source"], int(one["high_hover_source"]))
        row["low_hover_source"] = flag_name(one["low_hover_source"], int(one["low_hover_source"]))
        row["rays_used"] = int(one["rays_used"])
        if "probe_shift_ft" in one:  # how far the probes moved the hover interval's ends (store layout 5 on)
            row["probe_shift_ft"] = json_value(one["probe_shift_ft"].values)
        row["left_out"] = {str(r): int(n) for r, n in zip(bds["reason"].values, one["left_out"].values) if n}
        rows.append(row)
    return rows
