"""Monte Carlo at scale: the nominal member, chunks along `sample` (a store readable while it grows), the band's
convergence and the linearized band (synthetic stores), the early stop and the bounded window (a real sweep)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from helpers import cheap_solver

from model.ocp.result import PointResult
from pipeline.analysis.bands import (
    band_dataset,
    band_moves,
    convergence,
    convergence_steps,
    linearized_band,
    moments,
)
from pipeline.analysis.perturbation import monte_carlo_band
from pipeline.store.compat import prepare
from pipeline.store.layout import SAMPLE_CHUNK, store_attrs
from pipeline.store.synthetic import SCALE_FT_PER_KN, ellipse, ray_points, synthetic_store
from pipeline.store.writer import StoreWriter
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import PointOutput

ROOT = Path(__file__).resolve().parents[1]
AXES = {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [30, 40], "nodes": [11]}
PARAMS = {"K_ind": {"distribution": "triangular", "low": 1.05, "mode": 1.15, "high": 1.2},
          "eta_p": {"distribution": "uniform", "low": 0.9, "high": 1.0}}


def mc_grid(tmp_path, samples, **extra):
    path = tmp_path / "mc.yaml"
    path.write_text(yaml.safe_dump({"name": "mc", "axes": AXES, "reference": {"h_c_ft": 40.0},
                                    "monte_carlo": {"samples": samples, "seed": 5, "parameters": PARAMS}, **extra}))
    return build_grid(load_spec(path), path), path


def test_sample_zero_is_the_nominal_set_and_the_draws_follow(tmp_path):
    grid, _ = mc_grid(tmp_path, 4)
    assert grid.coords["sample"] == [0, 1, 2, 3, 4]
    assert grid.variants[0].label == "nominal"
    assert grid.variants[0].overrides == {"K_ind": grid.vehicle.values["K_ind"], "eta_p": grid.vehicle.values["eta_p"]}
    rng = np.random.default_rng(5)  # the draws as before: K_ind's column, then eta_p's
    k, e = rng.triangular(1.05, 1.15, 1.2, 4), rng.uniform(0.9, 1.0, 4)
    assert [v.overrides["K_ind"] for v in grid.variants[1:]] == list(k)
    assert [v.overrides["eta_p"] for v in grid.variants[1:]] == list(e)
    # Every sample's chain seeds from the nominal chain's start.
    nominal = [c for c in grid.chains if c.root is None]
    assert len(nominal) == 1 and all(c.root == nominal[0].start for c in grid.chains if c.root is not None)


def _output(idx, h0):
    return PointOutput(idx, 1, PointResult(status="verified", h0_ft=h0, V0_kn=10.0, rho=0.3), None, "w")


def test_store_chunks_along_sample_and_reads_while_it_grows(tmp_path):
    """Chunks of SAMPLE_CHUNK samples: a batch of samples in order touches one chunk per variable; the store
    reads with plain xarray.open_zarr while the writer holds it open, and after an interrupted run (results only
    journalled) it still reads, the next writer replaying the journal."""
    grid, _ = mc_grid(tmp_path, 2 * SAMPLE_CHUNK + 1)
    store = tmp_path / "mc.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    ds = xr.open_zarr(store)
    assert ds.h0_ft.encoding["chunks"] == (1, 1, 1, 1, 1, SAMPLE_CHUNK, 2)
    assert ds.h_ft.encoding["chunks"][5] == SAMPLE_CHUNK
    assert xr.open_zarr(store, group="warm").warm_w.encoding["chunks"][5] <= SAMPLE_CHUNK

    writer = StoreWriter(store)
    for s in range(10):  # samples 0..9, both rays: one chunk
        for k in range(2):
            writer.write_point(_output((0, 0, 0, 0, 0, s, k), 50.0 + s))
    writer.flush()
    chunk_files = sorted(p.relative_to(store / "h0_ft").as_posix() for p in (store / "h0_ft").rglob("*")
                         if p.is_file() and p.name != "zarr.json")
    assert chunk_files == ["c/0/0/0/0/0/0/0"]
    mid = xr.open_zarr(store)  # while the writer is open
    assert mid.h0_ft.isel(sample=slice(0, 10), kappa_deg=0).squeeze().values.tolist() == [50.0 + s for s in range(10)]
    assert int((mid.status == 1).sum()) == 20

    for s in range(60, 70):  # across the chunk boundary, journalled only: the run is 'interrupted' here
        writer.write_point(_output((0, 0, 0, 0, 0, s, 0), 1.0))
    writer._journal.close()  # a crash: no flush
    partial = xr.open_zarr(store)
    assert int((partial.status == 1).sum()) == 20 and np.isnan(partial.h0_ft.isel(sample=65).values).all()
    StoreWriter(store).close()  # the next writer replays the journal
    assert int((xr.open_zarr(store).status == 1).sum()) == 30


# A synthetic Monte Carlo store whose boundary scales with a known linear function of two parameters.
A, B = 0.8, 0.6  # the boundary's scale g = 1 + A (K_ind - 1.15) / 1.15 + B (eta_p - 0.95) / 0.95


def _scale(k_ind, eta_p):
    return 1.0 + A * (k_ind - 1.15) / 1.15 + B * (eta_p - 0.95) / 0.95


def synthetic_mc(n=400, kappa=(20.0, 40.0, 60.0), sensitivities=True, nominal_outlier=False):
    rng = np.random.default_rng(11)
    k = np.r_[1.15, rng.triangular(1.05, 1.15, 1.2, n)]
    e = np.r_[0.95, rng.uniform(0.9, 1.0, n)]
    g = _scale(k, e)
    if nominal_outlier:
        g[0] = 3.0
    ds = synthetic_store(lambda at: ellipse(30.0 * g[at["sample"]], 100.0, 80.0 * g[at["sample"]]), {}, list(kappa),
                         60.0, variant=("sample", list(range(n + 1))))
    ds = ds.assign_coords(sample_is_nominal=("sample", (np.arange(n + 1) == 0).astype(np.int8)))
    ds["sample_K_ind"], ds["sample_eta_p"] = ("sample", k), ("sample", e)
    ds.attrs["spec"] = json.dumps({"monte_carlo": {"parameters": {
        "K_ind": PARAMS["K_ind"], "eta_p": {"distribution": "uniform", "low": 0.9, "high": 1.0}}}})
    if sensitivities:  # the nominal point's derivatives, by central differences of the geometry
        shape = ds.h0_ft.shape + (3,)
        dh, dV = np.full(shape, np.nan), np.full(shape, np.nan)
        eps = 1e-4
        for j, (name, dg) in enumerate((("K_ind", A / 1.15), ("eta_p", B / 0.95))):
            up = ray_points(ellipse(30.0 * (1 + eps), 100.0, 80.0 * (1 + eps)), kappa, 0.0, 60.0)
            dn = ray_points(ellipse(30.0 * (1 - eps), 100.0, 80.0 * (1 - eps)), kappa, 0.0, 60.0)
            dV[0, 0, 0, 0, 0, 0, :, j] = (up[0] - dn[0]) / (2 * eps) * dg
            dh[0, 0, 0, 0, 0, 0, :, j] = (up[1] - dn[1]) / (2 * eps) * dg
        dims = (*ds.h0_ft.dims, "parameter")
        ds = ds.assign_coords(parameter=("parameter", ["K_ind", "eta_p", "c_d"]))
        ds["dh0_dp"], ds["dV0_dp"] = (dims, dh), (dims, dV)
        status = np.zeros(ds.h0_ft.shape, np.int8)
        status[..., 0, :] = 1
        ds["sensitivity_status"] = (ds.h0_ft.dims, status)
    return ds


def test_the_band_leaves_the_nominal_member_out():
    ds = synthetic_mc(n=40, nominal_outlier=True, sensitivities=False)
    band = monte_carlo_band(ds)
    plain = monte_carlo_band(ds.isel(sample=slice(1, None)).drop_vars("sample_is_nominal"))
    assert band.attrs["samples"] == 40
    xr.testing.assert_allclose(band.V_kn, plain.V_kn)
    assert int(band.samples_used.max()) == 40


def test_convergence_of_the_quantiles_with_the_number_of_samples():
    ds = synthetic_mc(n=400, sensitivities=False)
    assert convergence_steps(400) == [25, 50, 100, 200, 400] and convergence_steps(10) == [10]
    conv = convergence(ds)
    assert list(conv.n_samples.values) == [25, 50, 100, 200, 400]
    assert conv.conv_V_kn.dims[0] == "n_samples"
    xr.testing.assert_allclose(conv.conv_V_kn.sel(n_samples=400, drop=True), monte_carlo_band(ds).V_kn)
    # The quantiles settle: the last doubling moves them less than the first.
    step = np.abs(conv.conv_h_ft.diff("n_samples")).max(dim=[d for d in conv.conv_h_ft.dims if d != "n_samples"])
    assert float(step[-1]) < float(step[0])
    a, b = (monte_carlo_band(ds.isel(sample=slice(0, n + 1))) for n in (200, 400))
    moved_ft, moved_kn = band_moves(a, b)
    assert 0 < moved_ft < 10 and 0 < moved_kn < 3


@pytest.mark.parametrize("dist", [{"distribution": "uniform", "low": 0.9, "high": 1.0},
                                  {"distribution": "triangular", "low": 1.05, "mode": 1.15, "high": 1.2},
                                  {"distribution": "normal", "mean": 0.015, "std": 0.005, "low": 0.01, "high": 0.03},
                                  {"distribution": "normal", "mean": 0.015, "std": 0.005}])
def test_moments_of_the_spec_distributions(dist):
    from pipeline.sweep.grid import _draw
    from pipeline.sweep.spec import Distribution

    x = _draw(Distribution(**dist), 400_000, np.random.default_rng(1))
    mean, var = moments(dist)
    assert mean == pytest.approx(x.mean(), abs=3 * x.std() / np.sqrt(x.size))
    assert var == pytest.approx(x.var(), rel=0.01)


def test_linearized_band_predicts_a_nearly_linear_monte_carlo_band():
    ds = synthetic_mc(n=400)
    lin = linearized_band(ds)
    assert (lin.lin_status.values == 1).all()
    out = band_dataset(ds)
    c = SCALE_FT_PER_KN  # distances along the rays in kn, heights scaled

    def along(V, h):
        return np.hypot(V, h / c)

    width = along(out.V_kn.sel(quantile=0.95) - out.V_kn.sel(quantile=0.05),
                  out.h_ft.sel(quantile=0.95) - out.h_ft.sel(quantile=0.05))
    assert float(width.min()) > 2.5  # a band worth predicting (kn along the ray)
    assert float((along(out.diff_V_kn, out.diff_h_ft) / width).max()) < 0.15  # every quantile within 15 %
    assert np.all(np.abs(out.width_ratio.values - 1.0) < 0.05)
    # The mean shift is there: the triangular K_ind has E[p] = 1.1333 < 1.15, eta_p's uniform is centred.
    r_nom = np.hypot(ds.V0_kn.isel(sample=0), (ds.h0_ft.isel(sample=0) - 60.0) / SCALE_FT_PER_KN)
    assert np.all(out.lin_r_mean.values < r_nom.values)


def test_linearized_band_without_sensitivities_or_nominal_says_so():
    ds = synthetic_mc(n=20, sensitivities=False)
    assert (linearized_band(ds).lin_status.values == 0).all()
    ds = synthetic_mc(n=20)
    ds["sensitivity_status"][...] = 2  # degenerate at the nominal point: no band rather than a wrong one
    lin = linearized_band(ds)
    assert (lin.lin_status.values == 2).all() and np.isnan(lin.lin_h_ft.values).all()
    from pipeline.errors import AnalysisError
    with pytest.raises(AnalysisError, match="no nominal member"):
        linearized_band(ds.drop_vars("sample_is_nominal"))


@pytest.mark.solver
def test_a_real_sweep_stops_once_the_band_is_stable(tmp_path, cluster):
    """11 nodes, one ray, 20 draws judged every 5 with a wide tolerance, one point in flight at a time: the
    sweep stops after 10 draws (two batches), records where, leaves the rest not run, and writes the band."""
    from pipeline.sweep.run import run_sweep

    spec = tmp_path / "stop.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "stop", "vehicle": str(ROOT / "configs" / "xv15.yaml"),
        "axes": dict(AXES, kappa_deg=[40]), "reference": {"h_c_ft": 40.0},
        "monte_carlo": {"samples": 20, "seed": 5, "parameters": PARAMS,
                        "stop_when_stable": {"batch": 5, "tolerance_ft": 1000.0, "tolerance_kn": 1000.0}},
        "solver": cheap_solver(branch_search=False),
        "continuation": {"sweep_back": False, "max_points_in_flight": 1}, "trim": {"speeds_kn": [0]}}))
    store = tmp_path / "stop.zarr"
    client = cluster  # the session's shared LocalCluster (tests/conftest.py)
    summary = run_sweep(spec, store, client, progress=False)
    assert summary.stopped_early["samples"] == 10 and summary.stopped_early["compared_with"] == 5
    assert summary.stopped_early["not_submitted"] >= 9  # one chain (sample 11) may have been in flight
    ds = xr.open_zarr(store)
    assert (ds.status.isel(sample=slice(0, 11)) == 1).all()
    assert int((ds.status == 0).sum()) == summary.stopped_early["not_submitted"]
    assert json.loads(ds.attrs["runs"])[-1]["stopped_early"]["samples"] == 10
    band = xr.open_zarr(store, group="band")
    assert band.attrs["samples"] == 20 and int(band.samples_used.max()) >= 10
    assert "stopped early" in summary.text()
