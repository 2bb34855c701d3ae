"""Quality flags judged against the diagram, on a synthetic store-shaped Dataset (no solves)."""

import numpy as np
import xarray as xr

from pipeline.analysis.quality import BIT, quality_counts, quality_flags
from pipeline.store.schema import CODE, FLAGS

KAPPA = np.array([-60.0, -30.0, 0.0, 30.0, 60.0, 90.0])


def diagram(V0, tf, status=None, h_last=None, u_last=None, rho=None):
    n, nodes = len(KAPPA), 5
    status = np.full(n, CODE["verified"], np.int8) if status is None else np.asarray(status, np.int8)
    h = np.tile(np.linspace(50.0, 0.0, nodes), (n, 1))
    u = np.full((n, nodes), 20.0)
    if h_last is not None:
        for k, hv in h_last.items():
            h[k, 2] = hv
    if u_last is not None:
        for k, uv in u_last.items():
            u[k, -1] = uv
    dims = ("weight_lb", "kappa_deg")
    data = {
        "status": (dims, status[None], {"flag_values": np.arange(len(FLAGS), dtype=np.int8),
                                        "flag_meanings": " ".join(FLAGS)}),
        "V0_kn": (dims, np.asarray(V0, float)[None]), "tf_s": (dims, np.asarray(tf, float)[None]),
        "rho": (dims, (np.ones(n) if rho is None else np.asarray(rho, float))[None]),
        "tf_at_bound": (dims, np.zeros((1, n), np.int8)), "improved": (dims, np.zeros((1, n), np.int8)),
        "fine_mesh_change": (dims, np.full((1, n), 0.01)),
        "h_ft": (dims + ("node",), h[None]), "u_ft_s": (dims + ("node",), u[None]),
    }
    return xr.Dataset(data, coords={"weight_lb": [14000.0], "kappa_deg": KAPPA})


def flags_at(q, k):
    return {name for name, bit in BIT.items() if q[0, k] & bit}


def test_a_clean_diagram_has_no_flags():
    q = quality_flags(diagram([5, 10, 14, 12, 8, 2], [3, 4, 5, 6, 7, 8]))
    assert not q.any()


def test_spike_family_change_ground_contact_backward_and_reference_safe_are_flagged():
    ds = diagram([5, 10, 30, 12, 8, 2], [3, 4, 5, 6, 15, 16], h_last={1: 0.2}, u_last={3: -5.0},
                 rho=[1, 1, 1, 1, 1, 0])
    q = quality_flags(ds)
    assert "spike" in flags_at(q, 2)
    assert "family_change" in flags_at(q, 3) and "family_change" in flags_at(q, 4)
    assert "ground_contact" in flags_at(q, 1)
    assert "backward" in flags_at(q, 3)
    assert "reference_safe" in flags_at(q, 5)
    counts = quality_counts(q)
    assert counts["spike"] == 1 and counts["family_change"] == 2 and counts["backward"] == 1


def test_failed_ground_and_no_region_points():
    status = [CODE["ground"], CODE["infeasible"], CODE["verified"], CODE["verified"], CODE["verified"],
              CODE["no_region"]]
    q = quality_flags(diagram([40, np.nan, 14, 12, 8, np.nan], [1, 1, 5, 6, 7, 1], status=status))
    assert flags_at(q, 0) == {"on_ground"}
    assert flags_at(q, 1) == {"not_verified"}
    assert flags_at(q, 5) == {"no_region"}
    # Failed neighbours are not neighbours: the verified rays are judged among themselves.
    assert not q[0, 2:5].any()


def test_mesh_dependence_beyond_two_percent():
    ds = diagram([5, 10, 14, 12, 8, 2], [3, 4, 5, 6, 7, 8])
    ds["fine_mesh_change"][0, 2] = 0.05
    q = quality_flags(ds)
    assert flags_at(q, 2) == {"mesh_dependent"}


def test_a_start_needing_more_power_than_both_engines_give_is_flagged():
    ds = diagram([5, 10, 14, 12, 8, 2], [3, 4, 5, 6, 7, 8])
    power = np.tile(np.linspace(2000.0, 500.0, 5), (6, 1))
    power[:, 0] = [2500, 2300, 2100, 1900, 2300, 2600]  # node 0: level flight at (V0, h0) before the failure
    ds["power_required_hp"] = (("weight_lb", "kappa_deg", "node"), power[None])
    assert not quality_counts(quality_flags(ds))["over_power"]  # a store without the power available: no flag
    ds["power_available_aeo_hp"] = (("weight_lb",), [2200.0])
    q = quality_flags(ds)
    assert [("over_power" in flags_at(q, k)) for k in range(6)] == [True, True, False, False, True, True]


def test_the_report_says_which_diagrams_start_beyond_the_power_available():
    from pipeline.analysis.quality import QUALITY_FLAGS
    from pipeline.report.sections import over_power_lines

    q = np.zeros((2, 3), np.int16)
    q[1, :] = BIT["over_power"]
    q[0, 0] = BIT["over_power"] | BIT["family_change"]
    ds = xr.Dataset({"quality": (("weight_lb", "kappa_deg"), q, {"flag_meanings": " ".join(QUALITY_FLAGS)})},
                    coords={"weight_lb": [14000.0, 15000.0], "kappa_deg": [-40.0, 0.0, 40.0]})
    lines = over_power_lines(ds, {})
    assert len(lines) == 2 and "14,000 lb: 1 of 3" in lines[0] and "kept and marked" in lines[0]
    assert "15,000 lb: 3 of 3" in lines[1] and "no part of this diagram" in lines[1]


def test_a_diagram_whose_every_start_is_over_power_is_no_flight_condition_on_the_manual_chart():
    from pipeline.analysis.quality import QUALITY_FLAGS
    from pipeline.report.figures import _no_flight_condition

    q = np.full((2, 3), BIT["over_power"], np.int16)
    q[0, 1] = 0
    ds = xr.Dataset({"quality": (("weight_lb", "kappa_deg"), q, {"flag_meanings": " ".join(QUALITY_FLAGS)})},
                    coords={"weight_lb": [14000.0, 15000.0], "kappa_deg": [-40.0, 0.0, 40.0]})
    assert not _no_flight_condition(ds, {"weight_lb": 14000.0}) and _no_flight_condition(ds, {"weight_lb": 15000.0})
