"""Sensitivity of the boundary as data: Table 4's one-at-a-time deltas and the Monte Carlo band along each ray."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import RAY, Rays, point_reasons, ray_scale, smooth_curve
from pipeline.errors import AnalysisError
from pipeline.values import flag_codes, plain

QUANTILES = (0.05, 0.5, 0.95)


@dataclass
class PerturbationRow:
    """One row of Table 4: a parameter set to `value` (nominal value beside it), its boundary point on the ray,
    and the change from the nominal point (None where either point is left out)."""

    diagram: dict
    kappa_deg: float
    label: str
    parameter: str
    nominal_value: float | None
    value: float | None
    h0_ft: float | None
    V0_kn: float | None
    dh0_ft: float | None
    dV0_kn: float | None
    status: str
    used: bool
    # Table 4 from one solve (stores with `sensitivities: true`): the nominal point's first-order prediction of
    # the change, and whether this perturbed solution holds on other constraints than the nominal one (then
    # the prediction does not reach it, however close its numbers).
    predicted_dh0_ft: float | None = None
    predicted_dV0_kn: float | None = None
    active_set_changed: bool | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _none(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _heads(ds: xr.Dataset, variant: str) -> tuple[str, ...]:
    return tuple(d for d in ds["status"].dims if d not in (variant, RAY))


def _nearest(values, target: float) -> int:
    return int(np.argmin(np.abs(np.asarray(values, float) - target)))


def perturbation_table(ds: xr.Dataset, kappa_deg: float = 40.0) -> list[PerturbationRow]:
    """Table 4 from a perturbation store, on the ray nearest kappa_deg (the paper's sensitivity ray is 40 deg),
    for every diagram of the other axes: each perturbation's point and its change from the nominal one."""
    if "perturbation" not in ds.dims:
        raise AnalysisError("not a perturbation store (no 'perturbation' dimension)")
    labels = [str(v) for v in ds["perturbation"].values]
    if "nominal" not in labels:
        raise AnalysisError("the perturbation store has no 'nominal' member")
    k = _nearest(ds[RAY].values, kappa_deg)
    sensitive = "dh0_dp" in ds
    names = ["h0_ft", "V0_kn", "status", "quality"] + (["dh0_dp", "dV0_dp", "active_set"] if sensitive else [])
    sub = ds[names].isel({RAY: [k]}).load()
    codes = {v: k for k, v in flag_codes(sub["status"]).items()}
    params = ([str(p) for p in ds["perturbation_parameter"].values] if "perturbation_parameter" in ds.coords
              else [lab.split("=")[0] if "=" in lab else "none" for lab in labels])
    values = (ds["perturbation_value"].values if "perturbation_value" in ds.coords
              else [float(lab.split("=")[1]) if "=" in lab else np.nan for lab in labels])
    try:
        vehicle = json.loads(ds.attrs.get("vehicle", "{}"))
    except (TypeError, ValueError):
        vehicle = {}
    heads = _heads(ds, "perturbation")
    sub = sub.transpose(*heads, "perturbation", RAY, ...)
    reasons, _ = point_reasons(sub)
    h_all, V_all, st_all = sub["h0_ft"].values, sub["V0_kn"].values, sub["status"].values
    n = labels.index("nominal")
    rows = []
    if sensitive:
        par = [str(x) for x in ds["parameter"].values]
        dh_all, dV_all = sub["dh0_dp"].values, sub["dV0_dp"].values
        act_all = sub["active_set"].values
    for idx in np.ndindex(tuple(ds.sizes[d] for d in heads)):
        at = {d: plain(ds[d].values[i]) for d, i in zip(heads, idx)}
        ok = reasons[idx][:, 0] == 0
        h, V = h_all[idx][:, 0], V_all[idx][:, 0]
        for j, lab in enumerate(labels):
            both = ok[j] and ok[n]
            param = params[j]
            nominal_value = _none(vehicle[param]) if param in vehicle else None
            row = PerturbationRow(
                at, float(ds[RAY].values[k]), lab, param, nominal_value, _none(values[j]),
                _none(h[j]) if ok[j] else None, _none(V[j]) if ok[j] else None,
                _none(h[j] - h[n]) if both else None, _none(V[j] - V[n]) if both else None,
                codes.get(int(st_all[idx][j, 0]), "?"), bool(ok[j]))
            if sensitive and ok[n] and param in par and nominal_value is not None:
                step = float(values[j]) - nominal_value
                row.predicted_dh0_ft = _none(dh_all[idx][n, 0, par.index(param)] * step)
                row.predicted_dV0_kn = _none(dV_all[idx][n, 0, par.index(param)] * step)
                if ok[j]:
                    row.active_set_changed = bool(act_all[idx][j, 0] != act_all[idx][n, 0])
            rows.append(row)
    return rows


def monte_carlo_band(ds: xr.Dataset, quantiles: tuple[float, ...] = QUANTILES) -> xr.Dataset:
    """Per diagram and ray of a Monte Carlo store: the quantiles of the samples' boundary points along the ray
    (by distance from the reference point; the points left out of a boundary are left out here too, and so is
    the nominal member where the store marks one, `sample_is_nominal`), and the
    smooth curves through them between the outermost rays (curve_V_kn / curve_h_ft per quantile)."""
    if "sample" not in ds.dims:
        raise AnalysisError("not a Monte Carlo store (no 'sample' dimension)")
    if "sample_is_nominal" in ds.coords:  # the nominal member (sample 0) is no draw: left out of the quantiles
        ds = ds.isel(sample=np.flatnonzero(np.asarray(ds["sample_is_nominal"].values) == 0))
        if ds.sizes["sample"] == 0:
            raise AnalysisError("the Monte Carlo store holds no drawn sample")
    heads = _heads(ds, "sample")
    sub = ds[[n for n in ("h0_ft", "V0_kn", "status", "quality", "h_c_ft", "V_c_kn") if n in ds]]
    sub = sub.transpose(*heads, "sample", RAY, ...).load()
    reasons, _ = point_reasons(sub)
    ground_code = dict(zip(sub["status"].attrs["flag_meanings"].split(),
                           (int(v) for v in sub["status"].attrs["flag_values"]))).get("ground", -1)
    kappa = sub[RAY].values.astype(float)
    shape = tuple(sub.sizes[d] for d in heads)
    nq, nk = len(quantiles), kappa.size
    V_q, h_q = np.full(shape + (nq, nk), np.nan), np.full(shape + (nq, nk), np.nan)
    used = np.zeros(shape + (nk,), np.int32)
    curves: dict = {}
    for idx in np.ndindex(shape):
        one = sub.isel(dict(zip(heads, idx)))
        hc = float(np.nanmean(one["h_c_ft"].values))
        Vc = float(np.nanmean(one["V_c_kn"].values)) if "V_c_kn" in one else 0.0
        st = one["status"].values
        V = one["V0_kn"].values.astype(float)
        h = np.where(st == ground_code, 0.0, one["h0_ft"].values.astype(float))
        ok = reasons[idx] == 0
        rays = Rays(np.tile(kappa, V.shape[0]), V.ravel(), h.ravel(), ok.ravel(), (st == ground_code).ravel(), Vc, hc)
        c = ray_scale(rays)
        c = c if np.isfinite(c) else 1.0
        dV, dh = V - Vc, (h - hc) / c
        r = np.where(ok, np.hypot(dV, dh), np.nan)
        phi = np.where(ok, np.degrees(np.arctan2(dh, dV)), np.nan)
        used[idx] = ok.sum(axis=0)
        phi_k = np.full(nk, np.nan)
        for j in range(nk):
            if used[idx + (j,)]:
                phi_k[j] = np.nanmedian(phi[:, j])
                rq = np.nanquantile(r[:, j], quantiles)
                V_q[idx + (slice(None), j)] = Vc + rq * np.cos(np.radians(phi_k[j]))
                h_q[idx + (slice(None), j)] = np.maximum(hc + c * rq * np.sin(np.radians(phi_k[j])), 0.0)
        have = np.isfinite(phi_k)
        for q in range(nq):
            rq = np.hypot(V_q[idx + (q,)] - Vc, (h_q[idx + (q,)] - hc) / c)
            curves[idx + (q,)] = smooth_curve(phi_k[have], rq[have], h_q[idx + (q,)][have] <= 0.0, Vc, hc, c)
    n_curve = max((v[0].size for v in curves.values()), default=0)
    cV, ch = np.full(shape + (nq, n_curve), np.nan), np.full(shape + (nq, n_curve), np.nan)
    for key, (v, y) in curves.items():
        cV[key + (slice(0, v.size),)] = v
        ch[key + (slice(0, y.size),)] = y
    coords = {d: sub[d] for d in heads if d in sub.coords}
    coords[RAY] = sub[RAY]
    coords["quantile"] = ("quantile", np.asarray(quantiles, float), {"long_name": "quantile over the samples"})
    data = {
        "V_kn": ((*heads, "quantile", RAY), V_q,
                 {"units": "kn", "long_name": "quantile of the boundary speed on the ray"}),
        "h_ft": ((*heads, "quantile", RAY), h_q,
                 {"units": "ft", "long_name": "quantile of the boundary height on the ray"}),
        "samples_used": ((*heads, RAY), used, {"units": "1", "long_name": "samples that entered the quantiles"}),
        "curve_V_kn": ((*heads, "quantile", "curve_point"), cV, {"units": "kn", "long_name": "quantile curve speed"}),
        "curve_h_ft": ((*heads, "quantile", "curve_point"), ch, {"units": "ft", "long_name": "quantile curve height"}),
    }
    return xr.Dataset(data, coords=coords, attrs={"samples": int(ds.sizes["sample"])})


def elasticity_ranking(ds: xr.Dataset, top: int = 8) -> list[dict]:
    """Per diagram of a store with sensitivities: the parameters that move its boundary most, ranked by the
    largest |elasticity of h0| over its rays (of the nominal member where the store has variants), with the ray
    where it peaks and its range of dh0/dp. Points without sensitivities are left out."""
    if "dh0_dp" not in ds:
        raise AnalysisError("the store has no sensitivities (spec: sensitivities: true)")
    sub = ds[["h0_elasticity", "dh0_dp", "sensitivity_status"]]
    for variant in ("perturbation", "sample"):
        if variant in sub.dims:
            sub = sub.isel({variant: 0})
    heads = [d for d in sub["sensitivity_status"].dims if d != RAY]
    sub = sub.transpose(*heads, RAY, "parameter").load()
    params = [str(p) for p in ds["parameter"].values]
    units = [str(u) for u in ds["parameter_unit"].values] if "parameter_unit" in ds.coords else [""] * len(params)
    kappa = sub[RAY].values.astype(float)
    rows = []
    for idx in np.ndindex(tuple(sub.sizes[d] for d in heads)):
        at = {d: plain(sub[d].values[i]) for d, i in zip(heads, idx)}
        ok = sub["sensitivity_status"].values[idx] > 0
        if not ok.any():
            continue
        e = np.abs(np.where(ok[:, None], sub["h0_elasticity"].values[idx], np.nan))
        d = np.where(ok[:, None], sub["dh0_dp"].values[idx], np.nan)
        peak = np.nanmax(np.where(np.isfinite(e), e, -1.0), axis=0)
        for j in np.argsort(-peak)[:top]:
            if peak[j] <= 0:
                continue
            k = int(np.nanargmax(np.where(np.isfinite(e[:, j]), e[:, j], -1.0)))
            rows.append({**at, "parameter": params[j], "unit": units[j], "max_abs_elasticity": float(peak[j]),
                         "at_kappa_deg": float(kappa[k]), "dh0_dp_min": float(np.nanmin(d[:, j])),
                         "dh0_dp_max": float(np.nanmax(d[:, j])), "rays": int(ok.sum())})
    return rows
