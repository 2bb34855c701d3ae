"""The `hv` command as a user runs it: JSON keys, readable tables, one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest
import xarray as xr

from pipeline.verify import verify

REQUIRED = {"speed_kn", "w_kn", "theta_deg", "thrust_total_lb", "stick", "power_required_hp", "status"}


def hv(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline.cli.main", *args], capture_output=True, text=True, timeout=300,
                          check=False)


def test_trim_json():
    r = hv("trim", "--weight", "13000", "--speeds", "0,10,20,40", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [row["speed_kn"] for row in rows] == pytest.approx([0, 10, 20, 40])
    assert all(REQUIRED <= set(row) for row in rows)
    assert all(row["status"] == "trimmed" for row in rows)


def test_trim_table_shows_table1_beside():
    r = hv("trim", "--speeds", "0,20")
    assert r.returncode == 0, r.stderr
    assert "T1" in r.stdout and "13870" in r.stdout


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
def test_errors_are_one_line_exit_2(args, expected):
    r = hv(*args)
    assert r.returncode == 2
    assert expected in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert r.stdout == ""


def test_main_job_leaves_the_trim_table_the_figure_and_a_verified_quick_sweep(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli.main", "run", "--out", str(out), "--workers", "2"],
                          capture_output=True, text=True, timeout=600, check=False)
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


def test_fits_figure_says_what_it_wrote(tmp_path):
    r = hv("fits-figure", "--out", str(tmp_path / "fits.svg"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"wrote {tmp_path / 'fits.svg'}"
    assert (tmp_path / "fits.svg").stat().st_size > 10_000


def test_version_names_the_package_and_the_model_code():
    from model.version import code_fingerprint

    r = hv("--version")
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.startswith("hv ") and f"model code {code_fingerprint()[:12]}" in r.stdout
