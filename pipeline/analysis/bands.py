"""A Monte Carlo store's uncertainty as data: the band's convergence with the number of samples, the linearized
band from the nominal sample's sensitivities and the parameters' covariance, and how the two compare.

Written by a Monte Carlo sweep as the store's `band` group (`xr.open_zarr(path, group="band")`):

- `V_kn`, `h_ft` (diagram dims, quantile, kappa_deg): the Monte Carlo band of the drawn samples
  (pipeline/analysis/perturbation.py `monte_carlo_band`; the nominal sample 0 left out), `samples_used`, `curve_*`;
- `conv_V_kn`, `conv_h_ft` (…, n_samples, quantile, kappa_deg): the same quantiles from the first n draws, for
  n = 25, 50, 100, … and all of them: where they stop moving, more samples buy nothing;
- `lin_V_kn`, `lin_h_ft`, `lin_status` (1 ok, 0 no sensitivities, 2 degenerate or not usable): the first-order
  band. Along each ray the boundary moves by dr/dp = cos(phi) dV0/dp + sin(phi) dh0/dp / c (c the store's
  ft-per-kn scale, phi the nominal point's direction), the parameters are independent, so
  r ~ N(r_nom + J (E[p] - p_nom), sum J_i^2 Var p_i) with the distributions' exact means and variances
  (uniform, triangular, truncated normal), and its quantiles are normal quantiles;
- `diff_V_kn`, `diff_h_ft` (linearized minus Monte Carlo, per quantile) and `width_ratio` (the linearized
  5-95 % width over the Monte Carlo one, along the ray).

Only plain xarray and numpy: no Dask, no solver.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from pipeline.analysis.boundary import RAY, Rays, point_reasons, ray_scale
from pipeline.analysis.derived import stamped
from pipeline.analysis.perturbation import QUANTILES, monte_carlo_band
from pipeline.analysis.quality import QUALITY_FLAGS, QUALITY_MASKS, quality_flags
from pipeline.errors import AnalysisError

GROUP = "band"
SENSITIVITY_OK = 1  # sensitivity_status: 0 none, 1 ok, 2 degenerate (an active-set change is near)
_BAND_VARS = ("h0_ft", "V0_kn", "status", "quality", "h_c_ft", "V_c_kn", "rho", "tf_s", "tf_at_bound", "improved",
              "fine_mesh_change", "h_ft", "u_ft_s")


def drawn(ds: xr.Dataset) -> np.ndarray:
    """Indices along `sample` of the drawn members (all of them in a store without a nominal member)."""
    if "sample_is_nominal" not in ds.coords:
        return np.arange(ds.sizes["sample"])
    return np.flatnonzero(np.asarray(ds["sample_is_nominal"].values) == 0)


def nominal_index(ds: xr.Dataset) -> int | None:
    if "sample_is_nominal" not in ds.coords:
        return None
    hit = np.flatnonzero(np.asarray(ds["sample_is_nominal"].values) == 1)
    return int(hit[0]) if hit.size else None


def open_for_band(path: str | Path, samples: slice | None = None) -> xr.Dataset:
    """What the band needs of a store (of `samples` positions along `sample`, default all), loaded, with the
    quality flags judged now (a store being written has none stored yet); readable while a sweep writes it
    (the writer's flushed chunks)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = xr.open_zarr(path, chunks=None)
    ds = ds[[n for n in ds.data_vars if n in _BAND_VARS or n.startswith("sample_")]]
    if samples is not None:
        ds = ds.isel(sample=samples)
    ds = ds.load()
    return ds.assign(quality=(ds["status"].dims, quality_flags(ds),
                              {"flag_masks": QUALITY_MASKS, "flag_meanings": " ".join(QUALITY_FLAGS)}))


class GrowingBand:
    """The band of the first n drawn samples of a store that a sweep is still writing, for
    monte_carlo.stop_when_stable: each sample is read from the store once (reading the whole store at every
    batch would cost the square of the samples). The same band as band_of_first(open_for_band(path), n):
    quality flags are judged per diagram, along kappa, so a sample's flags do not depend on the others."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._parts: list[xr.Dataset] = []
        self._read = 0  # positions along `sample` read so far (a prefix)

    def band_of_first(self, n: int, quantiles: tuple[float, ...] = QUANTILES) -> xr.Dataset:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            layout = xr.open_zarr(self.path, chunks=None)  # metadata and coordinates only
        end = int(drawn(layout)[:n][-1]) + 1
        if end > self._read:
            self._parts.append(open_for_band(self.path, slice(self._read, end)))
            self._read = end
        ds = self._parts[0] if len(self._parts) == 1 else xr.concat(
            self._parts, "sample", data_vars="minimal", coords="minimal", compat="override", join="override")
        return band_of_first(ds, n, quantiles)


def band_of_first(ds: xr.Dataset, n: int, quantiles: tuple[float, ...] = QUANTILES) -> xr.Dataset:
    """The Monte Carlo band of the first n drawn samples."""
    keep = drawn(ds)[:n]
    return monte_carlo_band(ds.isel(sample=keep).drop_vars("sample_is_nominal", errors="ignore"), quantiles)


def band_moves(a: xr.Dataset, b: xr.Dataset) -> tuple[float, float]:
    """The largest change of any quantile from band a to band b: (height ft, speed kn); infinite where a ray
    has a quantile in one and not the other."""
    out = []
    for name in ("h_ft", "V_kn"):
        x, y = np.asarray(a[name].values, float), np.asarray(b[name].values, float)
        if np.any(np.isfinite(x) != np.isfinite(y)):
            out.append(float("inf"))
            continue
        both = np.isfinite(x) & np.isfinite(y)
        out.append(float(np.max(np.abs(x[both] - y[both]), initial=0.0)))
    return out[0], out[1]


def convergence_steps(n: int, first: int = 25) -> list[int]:
    """25, 50, 100, 200, ... below n, then n."""
    steps, k = [], first
    while k < n:
        steps.append(k)
        k *= 2
    return steps + [n]


def convergence(ds: xr.Dataset, steps: list[int] | None = None,
                quantiles: tuple[float, ...] = QUANTILES) -> xr.Dataset:
    """The band's quantiles from the first n draws, for each n of `steps` (default convergence_steps)."""
    n = drawn(ds).size
    steps = steps or convergence_steps(n)
    bands = [band_of_first(ds, k, quantiles) for k in steps]
    out = xr.Dataset({
        "conv_V_kn": xr.concat([b["V_kn"] for b in bands], "n_samples"),
        "conv_h_ft": xr.concat([b["h_ft"] for b in bands], "n_samples"),
        "conv_samples_used": xr.concat([b["samples_used"] for b in bands], "n_samples"),
    })
    out["conv_V_kn"].attrs = {"units": "kn", "long_name": "quantile of the boundary speed from the first n draws"}
    out["conv_h_ft"].attrs = {"units": "ft", "long_name": "quantile of the boundary height from the first n draws"}
    out["conv_samples_used"].attrs = {"units": "1", "long_name": "draws that entered the quantiles"}
    return out.assign_coords(n_samples=("n_samples", np.asarray(steps), {"long_name": "draws used (the first n)"}))


def moments(d: dict) -> tuple[float, float]:
    """Mean and variance of a spec distribution (monte_carlo.parameters entry, as the store's spec holds it)."""
    kind, lo, hi = d["distribution"], d.get("low"), d.get("high")
    if kind == "uniform":
        return 0.5 * (lo + hi), (hi - lo) ** 2 / 12.0
    if kind == "triangular":
        c = d["mode"]
        return (lo + c + hi) / 3.0, (lo * lo + c * c + hi * hi - lo * c - lo * hi - c * hi) / 18.0
    mean, std = d["mean"], d["std"]
    a = -np.inf if lo is None else (lo - mean) / std
    b = np.inf if hi is None else (hi - mean) / std
    from scipy import stats  # imported where used: about 0.6 s, and every hv process imports this module

    dist = stats.truncnorm(a, b, loc=mean, scale=std)
    return float(dist.mean()), float(dist.var())


def linearized_band(ds: xr.Dataset, quantiles: tuple[float, ...] = QUANTILES) -> xr.Dataset:
    """The first-order band per diagram and ray from the nominal sample's dh0_dp and dV0_dp (see the module
    docstring). lin_status: 1 ok; 0 the store has no sensitivities; 2 the nominal point is not usable (left
    out of the boundary, or its sensitivity is not ok: none, or degenerate near an active-set change)."""
    if "sample" not in ds.dims:
        raise AnalysisError("not a Monte Carlo store (no 'sample' dimension)")
    nom = nominal_index(ds)
    if nom is None:
        raise AnalysisError("the Monte Carlo store has no nominal member (sample_is_nominal): no expansion point")
    try:
        spec = json.loads(ds.attrs["spec"])
        dists = spec["monte_carlo"]["parameters"]
    except (KeyError, TypeError, ValueError):
        raise AnalysisError("the store's spec attribute names no monte_carlo.parameters") from None
    names = sorted(dists)
    heads = tuple(d for d in ds["status"].dims if d not in ("sample", RAY))
    shape = tuple(ds.sizes[d] for d in heads)
    kappa = ds[RAY].values.astype(float)
    nq, nk = len(quantiles), kappa.size
    V_q, h_q = np.full(shape + (nq, nk), np.nan), np.full(shape + (nq, nk), np.nan)
    mean_r, std_r = np.full(shape + (nk,), np.nan), np.full(shape + (nk,), np.nan)
    lin_status = np.zeros(shape + (nk,), np.int8)
    have = all(n in ds for n in ("dh0_dp", "dV0_dp", "sensitivity_status"))
    if have:
        params = [str(p) for p in ds["parameter"].values]
        missing = [n for n in names if n not in params]
        if missing:
            raise AnalysisError(f"the store's sensitivities have no parameter '{missing[0]}'")
        p_nom = np.array([float(ds[f"sample_{n}"].values[nom]) for n in names])
        mean_p, var_p = np.array([moments(dists[n]) for n in names]).T
        from scipy import stats  # imported where used (moments)

        z = stats.norm.ppf(np.asarray(quantiles, float))
        one = ds.isel(sample=[nom]).transpose(*heads, "sample", RAY, ...)
        reasons, _ = point_reasons(one)
        ground_code = dict(zip(one["status"].attrs["flag_meanings"].split(),
                               (int(v) for v in one["status"].attrs["flag_values"]))).get("ground", -1)
        dh = one["dh0_dp"].sel(parameter=names).transpose(*heads, "sample", RAY, "parameter").values[..., 0, :, :]
        dV = one["dV0_dp"].sel(parameter=names).transpose(*heads, "sample", RAY, "parameter").values[..., 0, :, :]
        sens = one["sensitivity_status"].transpose(*heads, "sample", RAY).values[..., 0, :]
        for idx in np.ndindex(shape):
            o = one.isel(dict(zip(heads, idx)))
            hc = float(np.nanmean(o["h_c_ft"].values))
            Vc = float(np.nanmean(o["V_c_kn"].values)) if "V_c_kn" in o else 0.0
            st = o["status"].values[0]
            V = o["V0_kn"].values[0].astype(float)
            h = np.where(st == ground_code, 0.0, o["h0_ft"].values[0].astype(float))
            ok = reasons[idx][0] == 0
            c = ray_scale(Rays(kappa, V, h, ok, st == ground_code, Vc, hc))
            c = c if np.isfinite(c) else 1.0
            for j in range(nk):
                if not (ok[j] and sens[idx + (j,)] == SENSITIVITY_OK and st[j] != ground_code):
                    lin_status[idx + (j,)] = 2
                    continue
                phi = np.arctan2((h[j] - hc) / c, V[j] - Vc)
                J = np.cos(phi) * dV[idx + (j,)] + np.sin(phi) * dh[idx + (j,)] / c
                r0 = np.hypot(V[j] - Vc, (h[j] - hc) / c)
                mu = r0 + float(J @ (mean_p - p_nom))
                sd = float(np.sqrt(J * J @ var_p))
                rq = np.maximum(mu + z * sd, 0.0)
                V_q[idx + (slice(None), j)] = Vc + rq * np.cos(phi)
                h_q[idx + (slice(None), j)] = np.maximum(hc + c * rq * np.sin(phi), 0.0)
                mean_r[idx + (j,)], std_r[idx + (j,)] = mu, sd
                lin_status[idx + (j,)] = 1
    coords = {d: ds[d] for d in heads if d in ds.coords}
    coords[RAY] = ds[RAY]
    coords["quantile"] = ("quantile", np.asarray(quantiles, float), {"long_name": "quantile"})
    dims_q = (*heads, "quantile", RAY)
    return xr.Dataset({
        "lin_V_kn": (dims_q, V_q, {"units": "kn", "long_name": "linearized quantile of the boundary speed"}),
        "lin_h_ft": (dims_q, h_q, {"units": "ft", "long_name": "linearized quantile of the boundary height"}),
        "lin_r_mean": ((*heads, RAY), mean_r, {"units": "kn", "long_name": "linearized mean distance along the ray"
                                                                          " (kn, heights scaled by c)"}),
        "lin_r_std": ((*heads, RAY), std_r, {"units": "kn", "long_name": "linearized standard deviation along the"
                                                                        " ray"}),
        "lin_status": ((*heads, RAY), lin_status, {
            "long_name": "linearized band status", "flag_values": np.array([0, 1, 2], np.int8),
            "flag_meanings": "no_sensitivities ok not_usable"}),
    }, coords=coords, attrs={"parameters": json.dumps(names)})


def compare(mc: xr.Dataset, lin: xr.Dataset, scale_ft_per_kn: float | None = None) -> xr.Dataset:
    """How well the linearized band predicts the Monte Carlo one: per quantile the differences (linearized minus
    Monte Carlo) and, per ray, the ratio of the 5-95 % (outermost quantiles') widths along the ray."""
    dV = lin["lin_V_kn"] - mc["V_kn"]
    dh = lin["lin_h_ft"] - mc["h_ft"]
    c = scale_ft_per_kn or 1.0
    q = mc["quantile"].values

    def width(V, h):
        lo, hi = V.sel(quantile=q[0]), V.sel(quantile=q[-1])
        return np.hypot(hi - lo, (h.sel(quantile=q[-1]) - h.sel(quantile=q[0])) / c)

    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = width(lin["lin_V_kn"], lin["lin_h_ft"]) / width(mc["V_kn"], mc["h_ft"])
    return xr.Dataset({
        "diff_V_kn": dV.assign_attrs(units="kn", long_name="linearized minus Monte Carlo quantile speed"),
        "diff_h_ft": dh.assign_attrs(units="ft", long_name="linearized minus Monte Carlo quantile height"),
        "width_ratio": ratio.assign_attrs(units="1", long_name="linearized over Monte Carlo band width along"
                                                              " the ray (outermost quantiles)"),
    })


def band_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Everything of the `band` group from a store's data (open_for_band, or a synthetic store)."""
    mc = band_of_first(ds, drawn(ds).size)
    out = xr.merge([mc, convergence(ds)], combine_attrs="drop_conflicts")
    if nominal_index(ds) is not None:
        lin = linearized_band(ds)
        out = xr.merge([out, lin, compare(mc, lin, _scale(ds))], combine_attrs="drop_conflicts")
    out.attrs.update({"samples": int(drawn(ds).size), "runs": _runs(ds),
                      "comment": "Monte Carlo band of the drawn samples (nominal left out), its convergence, the"
                                 " linearized band and their comparison; see pipeline/analysis/bands.py"})
    return out


def _scale(ds: xr.Dataset) -> float:
    st = ds["status"].values
    ok = np.isfinite(ds["h0_ft"].values) & np.isfinite(ds["V0_kn"].values)
    k = np.broadcast_to(ds[RAY].values.astype(float), st.shape)
    hc = float(np.nanmean(ds["h_c_ft"].values))
    Vc = float(np.nanmean(ds["V_c_kn"].values)) if "V_c_kn" in ds else 0.0
    c = ray_scale(Rays(k.ravel(), ds["V0_kn"].values.ravel(), ds["h0_ft"].values.ravel(), ok.ravel(),
                       np.zeros(st.size, bool), Vc, hc))
    return c if np.isfinite(c) else 1.0


def _runs(ds: xr.Dataset) -> int:
    try:
        return len(json.loads(ds.attrs.get("runs", "[]")))
    except (TypeError, ValueError):
        return 0


def write_band(path: str | Path) -> Path:
    """Compute the band group from the store and write it (replacing an earlier one); the caller holds the
    store's lock (the sweep at its end)."""
    p = Path(path)
    ds = open_for_band(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = xr.open_zarr(p, chunks=None)
        ds.attrs = dict(full.attrs)
        for name in ("dh0_dp", "dV0_dp", "sensitivity_status"):
            if name in full:
                ds[name] = full[name].load()
        out = stamped(band_dataset(ds))
        enc = {name: {"fill_value": None} for name in out.data_vars if out[name].dtype.kind == "f"}
        out.to_zarr(p, group=GROUP, mode="w", zarr_format=3, consolidated=True, encoding=enc)
        zarr.consolidate_metadata(p)
    return p / GROUP
