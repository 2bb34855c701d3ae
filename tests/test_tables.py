"""The paper's Tables 2 and 3 recomputed within the issue's targets (about ten IPOPT multi-starts each, ~10 s)."""

import pytest

from pipeline.studies.tables import table2, table3

pytestmark = pytest.mark.solver  # real IPOPT solves


def test_table2_node_count(vehicle):
    rows = table2(vehicle)
    for r in rows:
        assert r.status == "verified"
        assert abs(r.h0_rel) <= 0.10 and abs(r.V0_rel) <= 0.20, r
    # More nodes converge: the change from 16 to 21 nodes is smaller than from 11 to 16 (or both tiny).
    d1, d2 = abs(rows[1].h0_ft - rows[0].h0_ft), abs(rows[2].h0_ft - rows[1].h0_ft)
    assert d2 <= max(d1, 0.02 * rows[2].h0_ft)


def test_table3_pilot_delay(vehicle):
    rows = table3(vehicle)
    for r in rows:
        assert r.status == "verified"
        assert abs(r.h0_rel) <= 0.10 and abs(r.V0_rel) <= 0.20, r
    # A longer delay enlarges the diagram.
    assert rows[0].h0_ft < rows[1].h0_ft < rows[2].h0_ft
    assert rows[0].V0_kn < rows[1].V0_kn < rows[2].V0_kn
