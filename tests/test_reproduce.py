"""`hv reproduce`: a small real plan swept on an embedded cluster, its report, and a warm rerun that solves nothing."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import hv, run_main
from matplotlib.image import imread

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "tests" / "specs"


def _plan(tmp: Path, **extra) -> Path:
    plan = {
        "specs": ["report_small"],
        "spec_dir": str(SPECS),
        "studies": {"one_diagram": {"title": "One diagram", "paper": "a claim",
                                    "curves": [{"label": "nominal", "store": "report_small"},
                                               {"label": "not there", "store": "report_small",
                                                "at": {"weight_lb": 12345}}]}},
        # OEI at 13,000 lb and up has an unsafe hover height (its safe-VTOL weight is about 11,900 lb): the search
        # ends after the first weight's checks, so this exercises the cluster task and the cache cheaply (11 s of
        # solves, where AEI's long descents took 19 s).
        "safe_weight": {"range_lb": [13000, 15000], "tolerance_lb": 500, "cases": [{"case": "oei", "omega_min": 0.78}]},
    } | extra
    path = tmp / "plan.yaml"
    path.write_text(json.dumps(plan))  # JSON is YAML
    return path


def _hv(*args: str) -> subprocess.CompletedProcess:
    return hv(*args, installed=True, env={"PYTHONPATH": str(ROOT)}, cwd=ROOT, timeout=900)


@pytest.mark.e2e
@pytest.mark.solver
@pytest.mark.cluster
def test_reproduce_cold_then_warm(tmp_path):
    out = tmp_path / "paper"
    plan = _plan(tmp_path)
    cold = _hv("reproduce", "--out", str(out), "--plan", str(plan), "--workers", "2", "--no-progress", "--json")
    assert cold.returncode == 0, cold.stderr
    assert "dashboard: http://127.0.0.1" in cold.stderr  # the embedded cluster, started for the solves
    done = json.loads(cold.stdout)
    assert done["sweeps"]["report_small"]["computed"] == 4
    assert done["safe_weight"][0]["status"] == "unsafe_throughout"
    assert done["safe_weight_reused"] == 0

    ds = xr.open_zarr(out / "stores" / "report_small.zarr")
    assert int((ds["status"] == 1).sum()) >= 3  # verified rays
    bds = xr.open_zarr(out / "stores" / "report_small.zarr", group="boundary")
    assert "knee_speed_kn" in bds

    report = (out / "report.md").read_text()
    for heading in ("Table 1", "Table 2", "Table 3", "Table 4", "Section VIII studies", "One diagram",
                    "Safe-VTOL weight", "What was left out"):
        assert heading in report, heading
    assert "Not in the stores: not there" in report
    png = imread(out / "study_one_diagram.png")
    assert png[..., :3].std() > 0.01  # not blank
    assert (out / "study_one_diagram.pdf").stat().st_size > 1000
    assert (out / "study_one_diagram.csv").read_text().count("\n") == 2  # header + the one curve found
    assert json.loads((out / "safe_weight.json").read_text())[0]["case"] == "oei"
    # What the report reuses (pipeline/report/landings.py, drawn.py): the landings solved on the cluster, the
    # figures with the inputs they were drawn from.
    assert set(json.loads((out / "landings.json").read_text())["landings"]) or done["landings_solved"] == 0
    drawn = json.loads((out / "figures.json").read_text())["figures"]
    assert "report_small_hv" in drawn and "study_one_diagram" in drawn
    figures = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.p[nd][gf]")}

    warm = _hv("reproduce", "--out", str(out), "--plan", str(plan), "--workers", "2", "--no-progress", "--json")
    assert warm.returncode == 0, warm.stderr
    assert "dashboard:" not in warm.stderr  # nothing to solve: no cluster started (pipeline/sweep/cluster.py)
    again = json.loads(warm.stdout)
    assert again["sweeps"]["report_small"]["computed"] == 0
    assert again["sweeps"]["report_small"]["reused"] == 4
    assert again["safe_weight_reused"] == 1
    assert again["landings_solved"] == 0
    assert (out / "report.md").read_text() == report  # deterministic for the same stores
    kept = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.p[nd][gf]")}
    recorded = {f for r in drawn.values() for f in r["files"]}
    assert {n: kept[n] for n in recorded} == {n: figures[n] for n in recorded}  # not drawn again
    assert {n: v[1] for n, v in kept.items()} == {n: v[1] for n, v in figures.items()}  # and every file the same


@pytest.mark.parametrize("extra, key", [
    ({"specs": ["report_small", "nope"]}, "nope"),
    ({"studies": {"s": {"title": "t", "curves": [{"label": "x", "store": "elsewhere"}]}}}, "elsewhere"),
    ({"safe_weight": {"range_lb": [15000, 11000]}}, "range_lb"),
    ({"spec": ["report_small"]}, "spec"),
])
def test_bad_plan_is_refused_before_anything_is_written(tmp_path, extra, key, capsys):
    out = tmp_path / "paper"
    code, _out, err = run_main(["reproduce", "--out", out, "--plan", _plan(tmp_path, **extra), "--workers", "1"],
                               capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], err
    assert not out.exists()


def test_default_plan_names_every_paper_spec():
    from pipeline.studies.reproduce import DEFAULT_PLAN, load_plan, spec_paths

    plan = load_plan()
    paths = spec_paths(plan, DEFAULT_PLAN)
    for name in ("fig4_oei", "fig7_aei", "table2_nodes", "table3_delay", "table4_parameters", "monte_carlo"):
        assert name in paths
    assert {"pilot_delay", "omega_min", "constant_nacelle", "rate_limits"} <= set(plan.studies)
    assert np.all([p.is_file() for p in paths.values()])
