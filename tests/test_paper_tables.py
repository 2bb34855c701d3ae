"""Tables 1-3 beside the paper: Table 1 from a trim, Tables 2-3 read from stores that hold the sensitivity case
(and only those), rows of a solve in the same format, CSV files."""

import csv

import numpy as np
import pytest

from pipeline.report import paper_tables
from pipeline.store.synthetic import ellipse, synthetic_store
from pipeline.studies.tables import Row


@pytest.mark.solver
def test_table1_beside_the_paper(vehicle, tmp_path):
    rows = paper_tables.table1(vehicle)
    assert [r["speed_kn"] for r in rows] == [0.0, 10.0, 20.0, 40.0]
    for r in rows:
        assert r["status"] == "trimmed"
        assert r["theta_deg_diff"] == pytest.approx(r["theta_deg"] - r["theta_deg_paper"])
        assert abs(r["theta_deg_diff"]) < 1.0 and abs(r["thrust_rel_diff"]) < 0.03 and abs(r["stick_diff"]) < 0.1
    path = paper_tables.write_csv(rows, tmp_path / "table1.csv")
    back = list(csv.DictReader(path.open()))
    assert len(back) == 4 and float(back[2]["w_kn_paper"]) == -1.0 and back[0]["w_kn"] == "0"


def store(h_c, nodes=(11, 16), delay=(0.0,)):
    return synthetic_store(lambda at: ellipse(30.0, 100.0, 80.0), {"nodes": list(nodes), "delay_s": list(delay)},
                           [20.0, 40.0], h_c)


def test_tables_2_and_3_from_the_stores_that_hold_the_case():
    good, other = store(40.0), store(60.0, nodes=(21,))
    rows = paper_tables.table2([("other", other), ("good", good)])
    assert [r["nodes"] for r in rows] == [11, 16, 21]
    h0 = float(good.h0_ft.sel(nodes=11, kappa_deg=40.0).squeeze())
    assert rows[0]["h0_ft"] == pytest.approx(h0) and rows[0]["source"] == "good" and rows[0]["status"] == "verified"
    assert rows[0]["h0_rel_diff"] == pytest.approx(h0 / 72.9 - 1)
    assert rows[2]["h0_ft"] is None and rows[2]["status"] == "not in the stores"  # 'other' has h_c 60, not 40
    t3 = paper_tables.table3([("d", store(40.0, nodes=(16,), delay=(0.0, 0.5)))])
    assert [r["h0_ft"] is not None for r in t3] == [True, True, False]


def test_solved_rows_in_the_same_format():
    solved = [Row(11, 72.4, 14.1, "verified", 0.1, "11", 5.0, 30, 1.0, 72.9, 14.3),
              Row(16, np.nan, np.nan, "infeasible", np.nan, "-", np.nan, 99, 1.0, 71.6, 13.7)]
    rows = paper_tables.solved_rows(solved, "nodes")
    assert rows[0]["h0_rel_diff"] == pytest.approx(72.4 / 72.9 - 1) and rows[0]["source"] == "solved (hv tables)"
    assert rows[1]["h0_ft"] is None and rows[1]["status"] == "infeasible"
    md = paper_tables.markdown(rows, paper_tables.point_columns("nodes", "N"))
    assert "| 11 | 72.4 | 72.9 | -0.7 % |" in md and "| 16 | – |" in md
