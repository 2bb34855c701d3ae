"""The closing summary of a sweep says what a user needs once each (issue 20): its wall time split into setup,
reference search, solves and writing that add up to it, the efficiency over all the work the workers did, each
count once with its meaning, plurals right."""

from __future__ import annotations

import dataclasses
import json

import pytest

from pipeline.sweep.run import wall_phases
from pipeline.sweep.summary import SweepSummary, plural


def _summary(**kw) -> SweepSummary:
    phases = {"setup_s": 1.0, "reference_search_s": 8.0, "solves_s": 9.0, "writing_s": 2.0}
    base = SweepSummary("s.zarr", points=9, reused=0, computed=9, counts={"verified": 9}, computed_counts={},
                        trims=1, wall_s=20.0, solve_s=4.0, build_s=2.0, workers=2, parallel_efficiency=0.2,
                        quality={"improved": 1}, improved=0, rescued=0, references=1, reference_s=2.0, check_s=1.5,
                        phases=phases)
    return dataclasses.replace(base, **kw)


def test_the_main_jobs_summary_adds_up(main_job_out):
    s = json.loads((main_job_out / "sweep_summary.json").read_text())
    phases = s["phases"]
    assert set(phases) == {"setup_s", "reference_search_s", "solves_s", "writing_s"}
    assert all(v >= 0 for v in phases.values()), phases
    assert sum(phases.values()) == pytest.approx(s["wall_s"], rel=1e-9)
    assert phases["reference_search_s"] > 0 and phases["solves_s"] > 0 and phases["writing_s"] > 0  # h_c auto
    assert s["references"] == 1 and s["reference_s"] > 0
    work = s["solve_s"] + s["build_s"] + s["reference_s"] + s["check_s"]
    assert s["check_s"] > 0  # the margins either side of each point are work too
    assert s["parallel_efficiency"] == pytest.approx(work / (s["wall_s"] * s["workers"]))
    assert 0 < s["parallel_efficiency"] <= 1


def test_wall_phases_take_writing_out_of_the_phase_it_happened_in():
    # start 0; collecting from 1 (writer busy 0.0); last reference at 5 (busy 0.5 by then); all results at 9
    # (busy 1.5); the end at 10.
    p = wall_phases(0.0, 1.0, 0.0, (5.0, 0.5), 9.0, 1.5, 10.0)
    assert p == pytest.approx({"setup_s": 1.0, "reference_search_s": 3.5, "solves_s": 3.0, "writing_s": 2.5})
    assert sum(p.values()) == pytest.approx(10.0)
    none = wall_phases(0.0, 1.0, 0.0, None, 9.0, 1.5, 10.0)  # a fixed h_c: no reference search
    assert none["reference_search_s"] == 0 and sum(none.values()) == pytest.approx(10.0)


def test_the_text_says_each_count_once_with_its_meaning_and_plurals_right():
    text = _summary().text()
    assert "9 points: 9 solved by this run, 0 reused from the store" in text
    assert "status of every point now: 9 verified" in text
    assert "1 improved (another start beat the chain's first answer)" in text
    assert "1 reference search, 1 trim; the sweep back improved 0 points" in text
    assert "wall 20.0 s: setup 1.0 s, reference search 8.0 s, solves 9.0 s, writing 2.0 s" in text
    assert ("work 9.5 s on 2 worker threads (solves 4.0 s, solver builds 2.0 s, reference searches 2.0 s, margin"
            " checks and sweeps back 1.5 s)") in text
    one = _summary(points=1, computed=1, workers=1, references=2, trims=3, improved=1, rescued=1).text()
    assert "1 point: 1 solved" in one and "1 worker thread " in one and "2 reference searches, 3 trims" in one
    assert "improved 1 point," in one and "solved 1 failed point" in one
    for wrong in ("1 points", "1 chains", "1 worker threads", "1 reference searches", "1 trims"):
        assert wrong not in one and wrong not in text
    assert plural(0, "chain") == "0 chains" and plural(1, "chain") == "1 chain"
