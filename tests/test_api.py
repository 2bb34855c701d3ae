"""pipeline.api, the notebook entry point, on synthetic stores of known curves and margins (no solves): the
boundaries it returns, inside against the known region, margins of a field store, refusals naming the choice."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from matplotlib.figure import Figure

from pipeline import api
from pipeline.errors import AnalysisError
from pipeline.store.synthetic import ellipse, region, synthetic_field, synthetic_store, write_store

KAPPA = [-80.0, -60.0, -40.0, -20.0, 0.0, 20.0, 40.0, 60.0, 80.0]


@pytest.fixture
def two_weights(tmp_path):
    curves = {13000.0: ellipse(20.0, 90.0, 60.0), 14000.0: ellipse(30.0, 100.0, 80.0)}
    ds = synthetic_store(lambda at: curves[float(at["weight_lb"])], {"weight_lb": list(curves)}, KAPPA, 95.0)
    return write_store(ds, tmp_path / "s.zarr"), curves


def test_boundaries_inside_and_the_figure_follow_the_known_curves(two_weights):
    path, curves = two_weights
    diagrams = list(api.boundaries(path))
    assert [d.coords["weight_lb"] for d in diagrams] == [13000.0, 14000.0]
    for d in diagrams:
        truth = region(curves[d.coords["weight_lb"]])
        assert d.boundary.knee_speed_kn == pytest.approx(truth.bounds[2], rel=0.01)
        outline = d.outline()
        assert outline.shape[1] == 2 and np.allclose(outline[0], outline[-1])
        assert shapely.Polygon(outline).area == pytest.approx(truth.area, rel=0.02)
    V, h = np.array([5.0, 25.0, 25.0]), np.array([100.0, 100.0, 300.0])
    assert list(api.inside(path, V, h, weight_lb=14000)) == [True, True, False]
    assert list(api.inside(path, V, h, weight_lb=13000)) == [True, False, False]
    with pytest.raises(AnalysisError, match="--weight"):
        api.inside(path, 5.0, 100.0)  # two weights: the choice is left open
    with pytest.raises(AnalysisError, match="15000"):
        api.diagram(path, weight_lb=15000)
    def legend(ax) -> list[str]:
        return [t.get_text() for t in ax.get_legend().get_texts()]

    one = legend(api.plot_diagram(Figure().add_subplot(), path, weight_lb=14000))
    assert "14,000 lb" in one and "13,000 lb" not in one
    assert {"13,000 lb", "14,000 lb"} <= set(legend(api.plot_diagram(Figure().add_subplot(), path)))
    assert api.open_results(path).status.attrs["flag_values"].dtype == np.int8


def test_margin_reads_a_field_store_and_refuses_a_ray_store(two_weights, tmp_path):
    path, _ = two_weights
    field = synthetic_field(tmp_path / "f.zarr", lambda V, h: 0.01 * (V - 10.0) + 0.001 * h, [0.0, 10.0, 20.0],
                            [0.0, 50.0, 100.0])
    assert api.margin(field, 5.0, 50.0) == pytest.approx(0.01 * (5.0 - 10.0) + 0.05)
    assert np.isnan(api.margin(field, 50.0, 50.0))  # outside the grid
    with pytest.raises(ValueError, match="holds no margins"):
        api.margin(path, 5.0, 50.0, weight_lb=14000)
