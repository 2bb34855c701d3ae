"""The `hv` command as a user runs it: JSON keys, readable tables, one-line errors with exit code 2. Most run
the real `main` in this process (tests/helpers.py run_main); the main job and --version run the `hv`
console script as a process of its own."""

import json
import subprocess
import sys

import pytest
import xarray as xr
from helpers import hv, run_main

from model.paths import CONFIG_DIR
from pipeline.verify import verify

REQUIRED = {"speed_kn", "w_kn", "theta_deg", "thrust_total_lb", "stick", "power_required_hp", "status"}


@pytest.mark.solver
def test_trim_json(capsys):
    code, out, err = run_main(["trim", "--weight", "13000", "--speeds", "0,10,20,40", "--json"], capsys)
    assert code == 0, err
    rows = json.loads(out)
    assert [row["speed_kn"] for row in rows] == pytest.approx([0, 10, 20, 40])
    assert all(REQUIRED <= set(row) for row in rows)
    assert all(row["status"] == "trimmed" for row in rows)


@pytest.mark.solver
def test_trim_table_shows_the_computed_trim_and_table1_beside(capsys, vehicle):
    """Each row: the trim this model computes (which differs from the paper's), then Table 1's published row."""
    from model.trim import trim_sweep
    from pipeline.studies.targets import paper_targets

    code, out, err = run_main(["trim", "--speeds", "0,20"], capsys)
    assert code == 0, err
    points = trim_sweep(vehicle.with_weight(13000), [0.0, 20.0], 90.0)
    published = paper_targets()["table1"]["rows"]
    lines = out.splitlines()
    assert len(points) == 2 and all(p.status == "trimmed" for p in points)
    for p in points:
        (line,) = [ln for ln in lines if ln.split()[:1] == [f"{p.speed_kn:.1f}"]]
        ours, sep, theirs = line.partition("| T1")
        assert sep, line
        # u, w, theta, 2T, stick, P_req, status: the model's numbers as the table rounds them
        assert ours.split() == [f"{p.speed_kn:.1f}", f"{p.w_kn:.2f}", f"{p.theta_deg:.2f}",
                                f"{p.thrust_total_lb:.0f}", f"{p.stick:.3f}", f"{p.power_required_hp:.0f}",
                                "trimmed"], line
        (paper,) = [r for r in published if abs(r["speed_kn"] - p.speed_kn) < 1e-9]
        assert [float(x) for x in theirs.split()] == pytest.approx(
            [paper["w_kn"], paper["theta_deg"], paper["thrust_total_lb"], paper["stick"]]), line
        # The computed trim is the model's own, not the paper's: a table echoing Table 1 on both sides fails.
        assert abs(p.thrust_total_lb - paper["thrust_total_lb"]) > 1 or abs(p.theta_deg - paper["theta_deg"]) > 0.005
    assert "all-engines power available 2,920 hp" in out


@pytest.mark.reliability
@pytest.mark.parametrize(
    "args, expected",
    [
        (("trim", "--set", "K_indd=1.2"), "unknown parameter 'K_indd'"),
        (("trim", "--set", "sigma=1.5"), "sigma: must be < 1"),
        (("trim", "--speeds", "a,b"), "--speeds"),
        (("trim", "--weight", "-3"), "--weight -3: must be > 0 lb"),
        (("trim", "--config", "/nonexistent/x.yaml"), "/nonexistent/x.yaml: file not found"),
        (("point", "--nodes", "1000"), "--nodes 1000: must be <= 161"),
        (("point", "--delay", "0.5", "--delay-nodes", "500"), "--delay-nodes 500: must be <= 161"),
    ],
)
def test_errors_are_one_line_exit_2(args, expected, capsys):
    code, out, err = run_main(list(args), capsys)
    assert code == 2
    assert expected in err
    assert len(err.strip().splitlines()) == 1
    assert out == ""


@pytest.mark.e2e
@pytest.mark.solver
@pytest.mark.cluster
def test_main_job_leaves_the_trim_table_the_figure_and_a_verified_quick_sweep(tmp_path):
    out = tmp_path / "out"
    proc = hv("run", "--out", out, "--workers", "2", installed=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| T1" in proc.stdout  # the trim table beside Table 1
    assert (out / "aero_fits.png").stat().st_size > 10_000 and (out / "trim.json").exists()
    ds = xr.open_zarr(out / "quick.zarr")
    assert ds.sizes["kappa_deg"] == 9 and int((ds.status == 1).sum()) == 9  # every ray verified
    assert json.loads((out / "sweep_summary.json").read_text())["computed"] == 9
    # It ends with the H-V figure and the characteristic points (pipeline/report/build.py run_products).
    assert (out / "hv_diagram.png").stat().st_size > 20_000 and (out / "hv_diagram.pdf").exists()
    points = json.loads((out / "characteristic_points.json").read_text())
    assert points[0]["boundary_status"] == "closed" and points[0]["low_hover_ft"] < points[0]["high_hover_ft"]
    assert xr.open_zarr(out / "quick.zarr", group="boundary").knee_speed_kn.size == 1
    # The store the main job leaves (an 'auto' reference, a boundary group written after the run) verifies clean.
    report = verify(out / "quick.zarr")
    assert report.clean and not report.skipped, report.text()


def test_fits_figure_says_what_it_wrote(tmp_path, capsys):
    code, out, err = run_main(["fits-figure", "--out", tmp_path / "fits.svg"], capsys)
    assert code == 0, err
    assert out.strip() == f"wrote {tmp_path / 'fits.svg'}"
    assert (tmp_path / "fits.svg").stat().st_size > 10_000


def test_the_installed_command_exits_without_the_interpreters_last_collections(tmp_path):
    """The console script runs `entry`: main's exit code, then the objects frozen (gc.freeze), so that the exit
    does not collect through a sweep's driver heap (pipeline/cli/main.py entry)."""
    from importlib.metadata import entry_points

    (script,) = [ep for ep in entry_points(group="console_scripts") if ep.name == "hv"]
    assert script.value == "pipeline.cli.main:entry"
    read = ("import gc, sys, pipeline.cli.main as m; code = m.entry(sys.argv[1:]);"
            " print(code, gc.get_freeze_count() > 0, file=sys.stderr)")
    args = ["sweep", CONFIG_DIR / "sweeps" / "quick.yaml", "--store", tmp_path / "q.zarr", "--dry-run"]
    r = subprocess.run([sys.executable, "-c", read, *map(str, args)], capture_output=True, text=True, check=True)
    assert r.stderr.split() == ["0", "True"], r.stderr
    assert not (tmp_path / "q.zarr").exists()


def test_the_command_silences_zarrs_consolidated_metadata_warning_for_the_whole_run(tmp_path, capsys):
    """Not only around each write: a Ctrl-C that unwinds a write's own filter while zarr's I/O thread finishes
    the write let it through (pipeline/cli/main.py CONSOLIDATED_WARNING)."""
    import warnings

    from pipeline.cli.main import CONSOLIDATED_WARNING

    with warnings.catch_warnings():
        code, _, err = run_main(["sweep", CONFIG_DIR / "sweeps" / "quick.yaml", "--store", tmp_path / "q.zarr",
                                 "--dry-run"], capsys)
        assert code == 0, err
        installed = [f for f in warnings.filters if f[0] == "ignore" and f[1] is not None
                     and f[1].pattern == CONSOLIDATED_WARNING]
    assert installed


def test_version_names_the_package_and_the_model_code():
    from model.version import code_fingerprint

    r = hv("--version", installed=True)  # the console script pyproject installs
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.startswith("hv ") and f"model code {code_fingerprint()[:12]}" in r.stdout
