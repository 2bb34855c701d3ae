"""Synthetic sweep stores in the real store's layout, from known boundary curves (for tests and benchmarks).

A curve is the boundary's upper/outer part as a polyline in (V kn, h ft) from the high-hover point (V = 0)
to the low-hover point (V = 0); the unsafe region is the polygon it makes with the V = 0 axis. Each ray of
angle kappa leaves the reference point (V_c, h_c) in the direction (cos kappa, c sin kappa), c the store's
ft-per-kn scale of its normalized coordinates, and its boundary point is where it leaves the region; a ray
that leaves it below the ground has its boundary on the ground (status `ground`, h0 = 0), as the solver
reports such rays. No solves: every number is geometry.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import shapely
import xarray as xr

from pipeline.store.schema import CODE, FLAGS, QUALITY_FLAGS, QUALITY_MASKS, REFERENCE_FLAGS

BASE_DIMS = ("case", "weight_lb", "omega_min", "delay_s", "nodes")
SCALE_FT_PER_KN = 2.736  # 100 * 1.6878 / Omega_0 of the XV-15 model: h_bar = h / R, V_bar = 100 V / (Omega_0 R)
# The trajectory variables in this module's own order (the order the synthetic datasets hold them).
TRAJECTORY = ("t_s", "h_ft", "x_ft", "u_ft_s", "w_ft_s", "theta_deg", "q_deg_s", "Omega_bar", "C_T", "stick",
              "i_n_deg", "inflow_bar", "power_required_hp", "power_available_hp", "thrust_total_lb")
KN_TO_FT_S = 1.6878098571

Curve = tuple[np.ndarray, np.ndarray]


def ellipse(V_max_kn: float, h_center_ft: float, h_half_ft: float, n: int = 721) -> Curve:
    """The right half of an ellipse centred on the V = 0 axis: hovers at h_center -+ h_half, knee (V_max,
    h_center), area pi V_max h_half / 2."""
    t = np.linspace(0.5 * np.pi, -0.5 * np.pi, n)
    return V_max_kn * np.cos(t), h_center_ft + h_half_ft * np.sin(t)


def bell(h_low_ft: float, h_high_ft: float, V_knee_kn: float, s_knee: float = 0.15, sharpness: float = 1.3,
         n: int = 1201) -> Curve:
    """A bell like the paper's Fig. 3: V(h) = V_knee (s/s_k)^a ((1-s)/(1-s_k))^b with s the height's fraction
    of [h_low, h_high], a = m s_k, b = m (1 - s_k): zero at both hovers, largest (the knee) at s = s_k."""
    s = np.linspace(1.0, 0.0, n)
    a, b = sharpness * s_knee, sharpness * (1.0 - s_knee)
    with np.errstate(divide="ignore", invalid="ignore"):
        V = V_knee_kn * (s / s_knee) ** a * ((1.0 - s) / (1.0 - s_knee)) ** b
    V = np.nan_to_num(V, nan=0.0)
    V[0] = V[-1] = 0.0
    return V, h_low_ft + s * (h_high_ft - h_low_ft)


def region(curve: Curve) -> shapely.Polygon:
    """The unsafe region of a curve (closed along the V = 0 axis)."""
    V, h = curve
    return shapely.Polygon(np.column_stack([V, h]))


def truth(curve: Curve) -> dict[str, float]:
    """The characteristic points of a curve, exactly (on its polyline), as the ground clips them."""
    V, h = curve
    poly = region(curve).intersection(shapely.box(-1e-9, 0.0, 1e9, 1e9))
    above = np.maximum(h, 0.0)
    k = int(np.argmax(V))
    return {"high_hover_ft": float(above[0]), "low_hover_ft": float(above[-1]), "knee_speed_kn": float(V[k]),
            "knee_height_ft": float(above[k]), "area_ft_kn": float(poly.area)}


def ray_points(curve: Curve, kappa_deg: Sequence[float], V_c_kn: float, h_c_ft: float,
               scale_ft_per_kn: float = SCALE_FT_PER_KN) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each ray's boundary point (V0, h0) and whether it lies on the ground."""
    V, h = curve
    # Widen the region a little past V = 0 so that a vertical ray leaves it at the curve's end, not along
    # the closing edge.
    ring = shapely.LineString(np.column_stack([np.r_[-1.0, V, -1.0], np.r_[h[0], h, h[-1]]]))
    V0, h0, ground = [], [], []
    for kappa in kappa_deg:
        c, s = np.cos(np.radians(kappa)), np.sin(np.radians(kappa))
        if abs(c) < 1e-12:
            c = 0.0
        far = 1e4
        ray = shapely.LineString([(V_c_kn, h_c_ft), (V_c_kn + far * c, h_c_ft + far * scale_ft_per_kn * s)])
        hit = ray.intersection(ring)
        pts = np.array([p.coords[0] for p in getattr(hit, "geoms", [hit]) if not p.is_empty
                        for p in ([p] if p.geom_type == "Point" else [shapely.Point(xy) for xy in p.coords])])
        d = np.hypot(pts[:, 0] - V_c_kn, (pts[:, 1] - h_c_ft) / scale_ft_per_kn)
        v, y = pts[np.argmin(np.where(d > 1e-9, d, np.inf))]
        if y < 0.0:  # it leaves the region below the ground: the ground bounds it first
            t = -h_c_ft / (scale_ft_per_kn * s)
            v, y = V_c_kn + t * c, 0.0
        V0.append(float(v))
        h0.append(float(y))
        ground.append(y == 0.0)
    return np.array(V0), np.array(h0), np.array(ground)


def _trajectory(h0: float, V0: float, n_node: int, n_total: int) -> dict[str, np.ndarray]:
    """A plausible landing: height falling to 0 over t_f, speed traded down; NaN past the last node."""
    tf = 4.0 + h0 / 25.0
    t = np.linspace(0.0, tf, n_node)
    f = t / tf
    u = V0 * KN_TO_FT_S * (1.0 - 0.4 * f) + 20.0 * f
    out = {"t_s": t, "h_ft": h0 * (1.0 - f ** 2), "u_ft_s": u, "w_ft_s": 10.0 * np.sin(np.pi * f),
           "theta_deg": -5.0 * np.sin(np.pi * f), "q_deg_s": -5.0 * np.cos(np.pi * f), "Omega_bar": 1.0 - 0.22 * f,
           "C_T": 0.012 + 0.004 * f, "stick": -0.2 + 0.3 * f, "i_n_deg": 90.0 - 10.0 * np.sin(np.pi * f),
           "inflow_bar": 0.8 + 0.1 * f, "power_required_hp": 2000.0 - 600.0 * f,
           "power_available_hp": 1250.0 * (1.0 + np.exp(-t / 0.2)),
           "thrust_total_lb": 14000.0 * (1.0 + 0.1 * f)}
    out["x_ft"] = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(t))])
    pad = n_total - n_node
    return {k: np.concatenate([v, np.full(pad, np.nan)]) for k, v in out.items()}


def synthetic_store(curve: Callable[[Mapping], Curve | None], axes: Mapping[str, Sequence], kappa_deg: Sequence[float],
                    h_c_ft: float | Callable[[Mapping], float], *, V_c_kn: float = 0.0,
                    scale_ft_per_kn: float = SCALE_FT_PER_KN, n_node: int = 11, node_size: int | None = None,
                    hover_checks: bool = False, variant: tuple[str, Sequence[str]] | None = None,
                    name: str = "synthetic", trajectories: Sequence[str] = TRAJECTORY,
                    vehicle: Mapping[str, float] | None = None) -> xr.Dataset:
    """A store of every diagram of `axes` (case, weight_lb, omega_min, delay_s, nodes; missing ones get one
    default value) x `variant` (name, labels), every ray verified (or ground). curve(coords) gives each
    diagram's curve (None: no unsafe region, status no_region); h_c_ft a number or a function of coords.
    hover_checks: store the curve's hover heights as the reference search's interval (h_low_ft, h_high_ft);
    vehicle: the nominal parameter values (the store's `vehicle` attribute)."""
    defaults = {"case": ["oei"], "weight_lb": [14000.0], "omega_min": [0.78], "delay_s": [0.0], "nodes": [11]}
    coords = {d: list(axes.get(d, defaults[d])) for d in BASE_DIMS}
    dims = list(BASE_DIMS)
    if variant:
        dims.append(variant[0])
        coords[variant[0]] = list(variant[1])
    heads = tuple(len(coords[d]) for d in dims)
    kappa = np.asarray(kappa_deg, float)
    shape = heads + (kappa.size,)
    node_size = node_size or n_node
    point = {n: np.full(shape, np.nan) for n in ("h0_ft", "V0_kn", "rho", "tf_s")}
    status = np.zeros(shape, np.int8)
    traj = {n: np.full(shape + (node_size,), np.nan) for n in trajectories}
    head = {n: np.full(heads, np.nan) for n in ("h_c_ft", "V_c_kn", "h_low_ft", "h_high_ft")}
    ref_status = np.zeros(heads, np.int8)
    for idx in np.ndindex(heads):
        at = {d: coords[d][i] for d, i in zip(dims, idx)}
        hc = float(h_c_ft(at) if callable(h_c_ft) else h_c_ft)
        head["h_c_ft"][idx], head["V_c_kn"][idx] = hc, V_c_kn
        c = curve(at)
        if c is None:
            status[idx] = CODE["no_region"]
            ref_status[idx] = REFERENCE_FLAGS.index("no_region")
            continue
        ref_status[idx] = REFERENCE_FLAGS.index("hover" if hover_checks else "fixed")
        if hover_checks:
            head["h_high_ft"][idx], head["h_low_ft"][idx] = max(c[1][0], 0.0), max(c[1][-1], 0.0)
        V0, h0, ground = ray_points(c, kappa, V_c_kn, hc, scale_ft_per_kn)
        point["V0_kn"][idx], point["h0_ft"][idx] = V0, h0
        point["rho"][idx] = np.hypot(V0 - V_c_kn, (h0 - hc) / scale_ft_per_kn) / 10.0
        point["tf_s"][idx] = 4.0 + h0 / 25.0
        status[idx] = np.where(ground, CODE["ground"], CODE["verified"])
        for k in range(kappa.size):
            if not ground[k]:
                for n, v in _trajectory(h0[k], V0[k], n_node, node_size).items():
                    if n in traj:
                        traj[n][idx + (k,)] = v
    pdims = tuple(dims) + ("kappa_deg",)
    quality = np.where(status == CODE["ground"], 1 << QUALITY_FLAGS.index("on_ground"), 0).astype(np.int16)
    quality |= np.where(status == CODE["no_region"], 1 << QUALITY_FLAGS.index("no_region"), 0).astype(np.int16)
    units = {"h0_ft": "ft", "V0_kn": "kn", "rho": "1", "tf_s": "s", "h_c_ft": "ft", "V_c_kn": "kn", "h_low_ft": "ft",
             "h_high_ft": "ft", "t_s": "s", "h_ft": "ft", "x_ft": "ft", "u_ft_s": "ft/s", "w_ft_s": "ft/s",
             "theta_deg": "degree", "q_deg_s": "degree/s", "Omega_bar": "1", "C_T": "1", "stick": "1",
             "i_n_deg": "degree", "inflow_bar": "1", "power_required_hp": "hp", "power_available_hp": "hp",
             "thrust_total_lb": "lbf"}
    data = {n: (pdims, v, {"units": units[n], "long_name": n}) for n, v in point.items()}
    data["tf_at_bound"] = (pdims, np.zeros(shape, np.int8), {"units": "1"})
    data["status"] = (pdims, status, {"long_name": "outcome of the point",
                                      "flag_values": np.arange(len(FLAGS), dtype=np.int8),
                                      "flag_meanings": " ".join(FLAGS)})
    data["quality"] = (pdims, quality, {"long_name": "quality flags of the point", "flag_masks": QUALITY_MASKS,
                                        "flag_meanings": " ".join(QUALITY_FLAGS)})
    for n, v in traj.items():
        data[n] = (pdims + ("node",), v, {"units": units[n], "long_name": n})
    for n, v in head.items():
        data[n] = (tuple(dims), v, {"units": units[n], "long_name": n})
    data["reference_status"] = (tuple(dims), ref_status, {
        "long_name": "how the reference point was set", "flag_values": np.arange(len(REFERENCE_FLAGS), dtype=np.int8),
        "flag_meanings": " ".join(REFERENCE_FLAGS)})
    data["h_high_open"] = (tuple(dims), np.zeros(heads, np.int8), {"long_name": "unsafe up to the top"})
    cs = {d: (d, np.array(coords[d], dtype=object if d in ("case", "perturbation") else None)) for d in dims}
    cs["kappa_deg"] = ("kappa_deg", kappa, {"units": "degree"})
    cs["node"] = ("node", np.arange(node_size))
    if variant and variant[0] == "perturbation":
        labels = list(variant[1])
        cs["perturbation_parameter"] = ("perturbation", np.array(
            [lab.split("=")[0] if "=" in lab else "none" for lab in labels], dtype=object))
        cs["perturbation_value"] = ("perturbation", np.array(
            [float(lab.split("=")[1]) if "=" in lab else np.nan for lab in labels]))
    spec = {"name": name, "description": f"synthetic store {name}", "axes": {}}
    attrs = {"title": f"H-V boundary points: {name}", "spec": json.dumps(spec), "runs": "[]", "sweep_hash": "synthetic",
             "vehicle": json.dumps(dict(vehicle or {}), sort_keys=True)}
    return xr.Dataset(data, coords=cs, attrs=attrs)


def write_store(ds: xr.Dataset, path: Path, chains_per_chunk: int = 64) -> Path:
    """Write a synthetic store as Zarr v3, chunked as the sweep chunks (whole kappa axes, many chains a chunk)."""
    enc = {}
    for name, var in ds.data_vars.items():
        if "kappa_deg" in var.dims:
            chunks = [1] * var.ndim
            k = var.dims.index("kappa_deg")
            chunks[k:] = var.shape[k:]
            room = chains_per_chunk
            for i in reversed(range(k)):
                chunks[i] = max(1, min(var.shape[i], room))
                room = max(1, room // chunks[i])
            enc[name] = {"chunks": tuple(chunks)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zarr: consolidated metadata is not part of the v3 spec (the sweep's too)
        ds.to_zarr(path, mode="w", zarr_format=3, consolidated=True, encoding=enc)
    return Path(path)


def synthetic_field(path: Path, margin: Callable[[np.ndarray, np.ndarray], np.ndarray], speeds_kn: Sequence[float],
                    heights_ft: Sequence[float], weight_lb: float = 14000.0, name: str = "synthetic_field") -> Path:
    """A margin-field store (one OEI diagram) whose margin is the known m(V, h): every start verified, no solves."""
    from pipeline.store.field import FieldInputs, FieldPoint, FieldWriter, create_field_store

    coords = {"case": ["oei"], "weight_lb": [float(weight_lb)], "omega_min": [0.78], "delay_s": [0.0], "nodes": [11],
              "speed_kn": [float(v) for v in speeds_kn], "height_ft": [float(h) for h in heights_ft]}
    dims = tuple(coords)
    attrs = {"title": f"H-V margin field: {name}", "spec": json.dumps({"name": name}), "sweep_hash": "synthetic"}
    create_field_store(Path(path), FieldInputs(dims, coords, 1, attrs))
    V, h = np.meshgrid(coords["speed_kn"], coords["height_ft"], indexing="ij")
    m = np.asarray(margin(V, h), float)
    points = [FieldPoint((0, 0, 0, 0, 0, i, j), 1, "verified", bool(m[i, j] <= 0), float(m[i, j]), float("nan"), 0,
                         0.0) for i in range(V.shape[0]) for j in range(V.shape[1])]
    writer = FieldWriter(Path(path))
    writer.write(points)
    writer.finish({"id": "synthetic"}, {})
    return Path(path)
