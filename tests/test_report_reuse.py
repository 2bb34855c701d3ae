"""What a report reuses from its directory: the landings solved at the characteristic points (landings.json) and
the figures drawn from unchanged inputs (figures.json). Both are plain JSON, read as data; anything that does not
match is solved or drawn again, never trusted."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from model.ocp.problem import Conditions, Structure
from model.params import load_vehicle
from pipeline.report.drawn import DrawnFigures, store_key
from pipeline.report.landings import CACHE_FILE, LANDING_VARS, LandingCache, LandingJob


def _record(n: int = 5) -> dict:
    rng = np.random.default_rng(3)
    return {"status": "verified", "kappa": 37.123456789, "V0": 0.1 + 0.2, "h0": 412.0 / 3.0,
            **{v: [float(x) for x in rng.normal(size=n)] + [math.nan] for v in LANDING_VARS}}


def test_a_cached_landing_reads_back_bit_for_bit_and_only_used_ones_are_kept(tmp_path):
    path = tmp_path / CACHE_FILE
    cache = LandingCache(path)
    cache.put("a", _record())
    cache.put("b", {"status": "unverified", "kappa": 90.0})
    cache.save()
    again = LandingCache(path)
    got = again.get("a")
    want = _record()
    assert got["V0"] == want["V0"] and got["h0"] == want["h0"] and got["kappa"] == want["kappa"]
    for v in LANDING_VARS:
        assert np.array_equal(np.asarray(got[v]), np.asarray(want[v]), equal_nan=True), v
    again.save()  # "b" was not asked for: it leaves the file
    assert set(json.loads(path.read_text())["landings"]) == {"a"}


@pytest.mark.parametrize("body", ["not json", json.dumps([1, 2]), json.dumps({"version": 99, "landings": {}}),
                                  json.dumps({"version": 1, "landings": {"a": {"status": "verified", "kappa": 1.0}}}),
                                  json.dumps({"version": 1, "landings": {"a": {"status": "verified", "kappa": 1.0,
                                                                             "V0": 1.0, "h0": "__import__('os')",
                                                                             **{v: [1.0] for v in LANDING_VARS}}}})])
def test_a_garbled_landing_cache_is_ignored(tmp_path, body):
    path = tmp_path / CACHE_FILE
    path.write_text(body)
    assert LandingCache(path).get("a") is None


def test_a_landing_key_names_everything_that_decides_the_solve():
    v = load_vehicle()
    cond, structure = Conditions(case="oei", kappa_deg=90.0, h_c_ft=40.0), Structure(nodes=11)
    key = LandingJob("high hover", v, cond, structure).key
    assert key == LandingJob("high hover", v, cond, structure).key
    assert key != LandingJob("high hover", v.with_weight(14001.0), cond, structure).key
    assert key != LandingJob("high hover", v, Conditions(case="oei", kappa_deg=90.0, h_c_ft=40.001), structure).key
    assert key != LandingJob("high hover", v, cond, Structure(nodes=21)).key


def _draw(out, name, calls):
    def draw():
        calls.append(name)
        paths = [out / f"{name}.png", out / f"{name}.pdf"]
        for p in paths:
            p.write_bytes(f"{name} {p.suffix}".encode())
        return paths
    return draw


def test_a_figure_is_drawn_again_only_when_its_inputs_or_files_change(tmp_path):
    calls = []
    first = DrawnFigures(tmp_path)
    first.figure("hv", {"store": "s1", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    first.save()
    assert calls == ["hv"]

    same = DrawnFigures(tmp_path)  # the same inputs, the files as written: kept
    paths = same.figure("hv", {"store": "s1", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    assert calls == ["hv"] and [p.name for p in paths] == ["hv.png", "hv.pdf"] and same.kept == 1
    same.save()

    DrawnFigures(tmp_path).figure("hv", {"store": "s2", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    assert calls == ["hv", "hv"]  # another store state: drawn

    (tmp_path / "hv.png").write_bytes(b"edited")
    DrawnFigures(tmp_path).figure("hv", {"store": "s1", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    assert calls == ["hv", "hv", "hv"]  # a file that is not the one recorded: drawn

    (tmp_path / "hv.pdf").unlink()
    DrawnFigures(tmp_path).figure("hv", {"store": "s1", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    assert len(calls) == 4  # a missing file: drawn

    (tmp_path / "figures.json").write_text("{garbled")
    DrawnFigures(tmp_path).figure("hv", {"store": "s1", "fixed": {"case": "oei"}}, _draw(tmp_path, "hv", calls))
    assert len(calls) == 5  # an unreadable record: drawn


def test_a_store_key_follows_the_points_not_the_run_log():
    ds = xr.Dataset({"h0_ft": (("weight_lb", "kappa_deg"), np.arange(6.0).reshape(2, 3)),
                     "t_s": (("weight_lb", "kappa_deg", "node"), np.zeros((2, 3, 4)))},
                    coords={"weight_lb": [13000.0, 14000.0], "kappa_deg": [-90.0, 0.0, 90.0]},
                    attrs={"sweep_hash": "abc", "runs": "[]", "spec": "{}"})
    key = store_key(ds)
    assert store_key(ds.assign_attrs(runs='[{"id": "x"}]')) == key  # a rerun that solved nothing
    moved = ds.copy(deep=True)
    moved["h0_ft"][0, 1] = 1.5
    assert store_key(moved) != key
    assert store_key(ds.assign_attrs(spec='{"name": "other"}')) != key
