"""Table 4 deltas and the Monte Carlo band on small synthetic stores (the store's layout, no solves), and
their figures."""

import numpy as np
import pytest
from matplotlib.image import imread

from pipeline.analysis.boundary import analyze
from pipeline.analysis.perturbation import monte_carlo_band, perturbation_table
from pipeline.analysis.quality import BIT
from pipeline.report.figures import monte_carlo_figure, tornado_figure
from pipeline.store.synthetic import CODE, ellipse, synthetic_store

LABELS = ["nominal", "K_ind=1.2", "K_ind=1.05", "eta_p=0.9", "eta_p=1"]
GROWTH = {"nominal": 1.0, "K_ind=1.2": 1.2, "K_ind=1.05": 0.9, "eta_p=0.9": 1.1, "eta_p=1": 0.97}


def not_blank(path) -> bool:
    img = imread(path)[..., :3]
    return float(img.var()) > 1e-3 and float((img.mean(axis=-1) < 0.9).mean()) > 0.01


def perturbation_store():
    def curve(at):
        g = GROWTH[at["perturbation"]]
        return ellipse(30.0 * g, 100.0, 80.0 * g)

    return synthetic_store(curve, {}, [20.0, 40.0, 60.0], 60.0, variant=("perturbation", LABELS),
                           vehicle={"K_ind": 1.15, "eta_p": 0.95})


def test_table4_deltas_from_the_nominal_point():
    ds = perturbation_store()
    ds.status.loc[{"perturbation": "eta_p=1", "kappa_deg": 40.0}] = CODE["infeasible"]
    rows = perturbation_table(ds, 40.0)
    by = {r.label: r for r in rows}
    assert [r.label for r in rows] == LABELS and all(r.kappa_deg == 40.0 for r in rows)
    nominal = float(ds.h0_ft.sel(perturbation="nominal", kappa_deg=40.0).squeeze())
    for lab in ("K_ind=1.2", "K_ind=1.05", "eta_p=0.9"):
        h = float(ds.h0_ft.sel(perturbation=lab, kappa_deg=40.0).squeeze())
        assert by[lab].dh0_ft == pytest.approx(h - nominal)
        assert (by[lab].dh0_ft > 0) == (GROWTH[lab] > 1)
    assert by["K_ind=1.2"].nominal_value == 1.15 and by["K_ind=1.2"].value == 1.2
    assert by["eta_p=1"].dh0_ft is None and by["eta_p=1"].status == "infeasible" and not by["eta_p=1"].used
    assert by["nominal"].dh0_ft == 0.0


def test_tornado_figure(tmp_path):
    ds = perturbation_store()
    paths = tornado_figure(perturbation_table(ds), ds, tmp_path / "tornado")
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert not_blank(paths[0]) and paths[1].stat().st_size > 5000


def sample_store(n=40):
    rng = np.random.default_rng(3)
    g = 1.0 + 0.1 * rng.standard_normal(n)
    ds = synthetic_store(lambda at: ellipse(30.0 * g[at["sample"]], 100.0, 80.0 * g[at["sample"]]), {},
                         [20.0, 40.0, 60.0], 60.0, variant=("sample", list(range(n))))
    return ds, g


def test_monte_carlo_band_quantiles_along_each_ray():
    ds, _ = sample_store()
    ds.quality.values[0, 0, 0, 0, 0, 5, 1] |= BIT["spike"]  # a spike: left out of its ray's quantiles
    band = monte_carlo_band(ds)
    one = band.isel(case=0, weight_lb=0, omega_min=0, delay_s=0, nodes=0)
    assert list(one.samples_used.values) == [40, 39, 40]
    for j, k in enumerate([20.0, 40.0, 60.0]):
        V = ds.V0_kn.sel(kappa_deg=k).values.ravel()
        if k == 40.0:
            V = np.delete(V, 5)
        assert one.V_kn.values[:, j] == pytest.approx(np.quantile(V, [0.05, 0.5, 0.95]), rel=1e-9)
        h = one.h_ft.values[:, j]
        assert h[0] < h[1] < h[2]  # rays point up: farther is higher
    # The curves run between the outermost rays and lie in the band's order everywhere.
    V05, V95 = one.curve_V_kn.values[0], one.curve_V_kn.values[2]
    keep = np.isfinite(V05) & np.isfinite(V95)
    assert keep.sum() > 50 and np.all(V95[keep] >= V05[keep])


def test_monte_carlo_figure_with_and_without_a_nominal_curve(tmp_path):
    ds, _ = sample_store()
    band = monte_carlo_band(ds)
    nominal = synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {}, np.linspace(-85, 85, 18), 90.0)
    b = analyze(nominal).isel(case=0, weight_lb=0, omega_min=0, delay_s=0, nodes=0)
    at = {"case": "oei", "weight_lb": 14000.0, "omega_min": 0.78, "delay_s": 0.0, "nodes": 11}
    for stem, nom in (("with", (b.curve_V_kn.values, b.curve_h_ft.values, "nominal")), ("without", None)):
        paths = monte_carlo_figure(band, ds, at, tmp_path / stem, nom)
        assert not_blank(paths[0]) and paths[1].exists()
