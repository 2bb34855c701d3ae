"""`hv report`, `hv boundary` and `hv inside`: on synthetic stores in the store's layout (a diagram store, a
perturbation store, a Monte Carlo store: fast), on a small real store (tests/specs/report_small.yaml: four rays
of the OEI 14,000 lb diagram from h_c = 40 ft, solved on a 1-worker LocalCluster: slow), and their errors."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.image import imread

from pipeline.analysis.quality import BIT
from pipeline.cli.main import main
from pipeline.store.synthetic import bell, ellipse, synthetic_store, write_store

pytestmark = pytest.mark.xdist_group("report")  # one worker sweeps the module's store once

SPEC = Path(__file__).parent / "specs" / "report_small.yaml"
AXES = {"weight_lb": [13000.0, 14000.0, 15000.0]}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A diagram store (three weights, one flagged and one failed ray), a Table 4 store, a Monte Carlo store."""
    tmp = tmp_path_factory.mktemp("synthetic")

    def grow(w):
        return (w - 12000.0) / 2000.0

    diag = synthetic_store(lambda at: bell(20.0 - 5 * grow(at["weight_lb"]), 100 + 120 * grow(at["weight_lb"]),
                                           5 + 25 * grow(at["weight_lb"]), 0.2, 1.0),
                           AXES, np.linspace(-85, 85, 18), lambda at: 60 + 60 * grow(at["weight_lb"]),
                           hover_checks=True, name="fig4_like", node_size=16)
    diag.quality.values[0, 1, 0, 0, 0, 4] |= BIT["tf_at_bound"]
    diag.status.values[0, 2, 0, 0, 0, 6] = 3  # infeasible
    labels = ["nominal", "K_ind=1.2", "K_ind=1.05", "eta_p=0.9"]
    pert = synthetic_store(lambda at: ellipse(30.0 * (1 + 0.1 * labels.index(at["perturbation"])), 100.0, 80.0), {},
                           [40.0], 40.0, variant=("perturbation", labels), vehicle={"K_ind": 1.15, "eta_p": 0.95},
                           name="table4_like")
    g = 1.0 + 0.05 * np.sin(np.arange(12))
    mc = synthetic_store(lambda at: bell(17.0, 160.0, 14.0 * g[at["sample"]], 0.2, 1.0), {"weight_lb": [14000.0]},
                         [20.0, 40.0, 60.0], 40.0, variant=("sample", list(range(12))), name="mc_like")
    return {name: write_store(ds, tmp / f"{name}.zarr") for name, ds in
            (("diagrams", diag), ("table4", pert), ("mc", mc))}


def test_report_on_synthetic_stores(synthetic, tmp_path):
    out = tmp_path / "report"
    stores = [str(synthetic[k]) for k in ("diagrams", "table4", "mc")]
    assert main(["report", *stores, "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    for table in ("Table 1", "Table 2", "Table 3", "Table 4"):
        assert f"### {table}:" in md
    for csv in ("table1.csv", "table2.csv", "table3.csv", "table4_table4.csv", "characteristic_points.csv"):
        assert (out / csv).stat().st_size > 50 and f"]({csv})" in md
    pngs = re.findall(r"\]\(([^)]+\.png)\)", md)
    assert set(pngs) == {"diagrams_hv.png", "diagrams_landings_path.png", "diagrams_landings_states.png",
                         "diagrams_manual.png", "table4_tornado.png", "mc_band.png"}
    for png in pngs:
        assert not_blank(out / png), png
        assert (out / png).with_suffix(".pdf").stat().st_size > 5000
    assert "infeasible 1" in md  # the failed ray is counted where left-out points are listed
    assert "| OEI | 15,000 |" in md and "table4" in md


def test_the_same_stores_give_the_same_report(synthetic, tmp_path):
    """Every file byte for byte (Markdown, CSV, PNG, PDF); the figure-light stores keep this test fast, the slow
    real-store test checks the diagram figures too."""
    stores = [str(synthetic[k]) for k in ("table4", "mc")]
    for out, flag in (("one", []), ("two", ["--no-write"])):  # --no-write: the default, kept for one release
        assert main(["report", *stores, "--out", str(tmp_path / out), *flag]) == 0
    files = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert len(files) >= 8 and files == sorted(p.name for p in (tmp_path / "two").iterdir())
    for name in files:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import run_sweep

    path = tmp_path_factory.mktemp("report") / "small.zarr"
    with connect(workers=1, dashboard_address="127.0.0.1:0") as client:
        summary = run_sweep(SPEC, path, client, progress=False)
    assert summary.counts.get("verified") == 4
    return path


def not_blank(path: Path) -> bool:
    img = imread(path)[..., :3]
    return float(img.var()) > 1e-3 and float((img.mean(axis=-1) < 0.9).mean()) > 0.01


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
@pytest.mark.solver
@pytest.mark.cluster
def test_report_from_a_small_real_store(store, tmp_path):
    out = tmp_path / "report"
    before = _files(store)
    assert main(["report", str(store), "--out", str(out)]) == 0
    assert _files(store) == before  # read only: no boundary group written, nothing else touched
    md = (out / "report.md").read_text()
    for table in ("Table 1", "Table 2", "Table 3", "Table 4"):
        assert f"### {table}:" in md
    for section in ("## Characteristic points", "## Safe-VTOL weight", "## What was left out and why", "## Figures"):
        assert section in md
    for csv in ("table1.csv", "table2.csv", "table3.csv", "characteristic_points.csv"):
        assert (out / csv).stat().st_size > 50 and f"]({csv})" in md
    pngs = re.findall(r"\]\(([^)]+\.png)\)", md)
    assert {"small_hv.png", "small_landings_path.png", "small_landings_states.png"} <= set(pngs)
    for png in pngs:
        assert not_blank(out / png), png
        assert (out / png).with_suffix(".pdf").stat().st_size > 5000
    # Table 2's N = 11 row is the store's kappa = 40 point, within the issue's targets of the paper's 72.9 ft.
    row = next(line for line in md.splitlines() if line.startswith("| 11 |"))
    h0 = float(row.split("|")[2])
    assert h0 == pytest.approx(72.9, rel=0.10) and "verified" in row and "small" in row
    # Table 1 from the vehicle the store recorded (the spec's file, no overrides).
    assert "recorded by small" in md and "Trimmed with vehicle V1 (" in md and "xv15.yaml, no overrides" in md
    # With --write-back the boundary group is written, and the diagram closes.
    assert main(["report", str(store), "--out", str(tmp_path / "written"), "--write-back"]) == 0
    assert "Written back (--write-back): small: boundary." in (tmp_path / "written" / "report.md").read_text()
    group = xr.open_zarr(store, group="boundary")
    assert int(group.boundary_status.squeeze()) == 1  # closed
    assert 10.0 < float(group.knee_speed_kn.squeeze()) < 20.0
    low, knee, high = (float(group[n].squeeze()) for n in ("low_hover_ft", "knee_height_ft", "high_hover_ft"))
    assert low < knee < high
    # The same store gives the same report; with its boundary group now current the report reads it, and
    # only the line that says so differs.
    again = tmp_path / "again"
    assert main(["report", str(store), "--out", str(again)]) == 0
    for f in sorted(out.iterdir()):
        want = f.read_bytes()
        if f.name == "report.md":
            want = want.replace(b"boundary: computed (no boundary group)", b"boundary: boundary group")
        assert (again / f.name).read_bytes() == want, f.name


def test_inside_and_boundary_commands(synthetic, capsys):
    store = synthetic["diagrams"]
    assert main(["boundary", str(store), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)[str(store)]
    assert [r["weight_lb"] for r in rows] == [13000.0, 14000.0, 15000.0]
    rows = rows[1:2]
    assert rows[0]["boundary_status"] == "closed" and rows[0]["rays_used"] == 18
    knee_V, knee_h = rows[0]["knee_speed_kn"], rows[0]["knee_height_ft"]
    for speed, height, want in ((0.5 * knee_V, knee_h, True), (knee_V + 5, knee_h, False), (2.0, 400.0, False),
                                (1.0, 2.0, False)):
        assert main(["inside", str(store), "--weight", "14000", "--speed", str(speed), "--height", str(height),
                     "--case", "oei", "--json"]) == 0
        answer = json.loads(capsys.readouterr().out)
        assert answer["inside"] is want and answer["source"] == "boundary group"


@pytest.mark.reliability
@pytest.mark.parametrize("args, expected", [
    (["inside", "{store}", "--weight", "14500", "--speed", "10", "--height", "50"], "--weight 14500: not in the store"),
    (["inside", "{store}", "--weight", "14000", "--speed", "10", "--height", "50", "--case", "aei"], "--case aei"),
    (["inside", "{missing}", "--weight", "14000", "--speed", "10", "--height", "50"], "no such store"),
    (["boundary", "{store}/boundary"], "is the 'boundary' group of a store"),
    (["boundary", "--read", "{bare}"], "has no 'boundary' group"),
    (["report", "{missing}", "--out", "{tmp}"], "no such store"),
    (["safe-weight", "--low", "13000", "--high", "12000"], "--low must be below --high"),
])
def test_bad_input_is_one_line_exit_2(synthetic, tmp_path, capsys, args, expected):
    store = synthetic["diagrams"]
    bare = tmp_path / "bare.zarr"
    xr.Dataset({"status": (("kappa_deg",), np.ones(2, np.int8), {"flag_values": [0, 1],
                                                                  "flag_meanings": "not_run verified"})},
               coords={"kappa_deg": [0.0, 10.0]}).to_zarr(bare, zarr_format=3, consolidated=False)
    fill = {"store": str(store), "missing": str(tmp_path / "missing.zarr"), "bare": str(bare), "tmp": str(tmp_path)}
    if not (store / "boundary").exists():  # written by the report test above, unless this test runs without it
        assert main(["boundary", str(store)]) == 0
        capsys.readouterr()
    assert main([a.format(**fill) for a in args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hv: error: ") and expected in err and len(err.splitlines()) == 1


@pytest.mark.slow
@pytest.mark.solver
@pytest.mark.cluster
def test_table4_and_monte_carlo_from_small_real_stores(store, tmp_path_factory, tmp_path):
    """Real perturbation and Monte Carlo stores (tests/specs/table4_small.yaml, monte_carlo_small.yaml): Table 4
    rows beside the nominal, the tornado, the band with the nominal curve of the diagram store."""
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import run_sweep

    tmp = tmp_path_factory.mktemp("variants")
    paths = {name: tmp / f"{name}.zarr" for name in ("table4_small", "monte_carlo_small")}
    with connect(workers=1, dashboard_address="127.0.0.1:0") as client:
        for name, path in paths.items():
            run_sweep(SPEC.parent / f"{name}.yaml", path, client, progress=False)
    out = tmp_path / "report"
    assert main(["report", str(store), *(str(p) for p in paths.values()), "--out", str(out), "--no-write"]) == 0
    md = (out / "report.md").read_text()
    assert "From table4_small" in md and "| K_ind=1.2 | 1.15 | 1.2 |" in md
    rows = list((out / "table4_table4_small.csv").read_text().splitlines())
    assert len(rows) == 1 + 5 and all(",True" in r for r in rows[1:])  # every perturbed point kept
    for png in ("table4_small_tornado.png", "monte_carlo_small_band.png"):
        assert f"({png})" in md and not_blank(out / png)
