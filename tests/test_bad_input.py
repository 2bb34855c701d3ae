"""The bad-input corpus: every case exits 2 with one line on stderr naming the option, key or file, prints
nothing on stdout, and creates or changes nothing. Each is refused before any solve or cluster start, so the
cases run in-process through the real `main` (a few ms each); a few run the installed `hv` script.

Add a case by appending to CASES: (id, argv, what the one line must contain). In argv, {name} is a path in
the case's scratch directory (see `corpus`), {bad:...} a sweep spec written from BAD_SPECS."""

from __future__ import annotations

import hashlib
import os
import random
import time
from pathlib import Path

import pytest
import yaml
from helpers import hv, run_main

from model.paths import CONFIG_DIR, VEHICLE_CONFIG
from pipeline.cli.main import EXIT_SCHEDULER

pytestmark = pytest.mark.reliability


# A sweep that would run in seconds, were it valid: the bad specs are edits of it.
GOOD_SPEC = {
    "name": "bad",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [30, 40]},
    "reference": {"h_c_ft": 40.0},
}

# name -> an edit of GOOD_SPEC (a function of the spec dict) or the file's whole text.
BAD_SPECS = {
    "seed": lambda s: s.update(monte_carlo={"samples": 2, "seed": -1, "parameters": {
        "K_ind": {"distribution": "uniform", "low": 1.1, "high": 1.2}}}),
    "stop_batch": lambda s: s.update(monte_carlo={"samples": 10, "parameters": {
        "K_ind": {"distribution": "uniform", "low": 1.1, "high": 1.2}},
        "stop_when_stable": {"batch": 6, "tolerance_ft": 1.0, "tolerance_kn": 1.0}}),
    "stop_tolerance": lambda s: s.update(monte_carlo={"samples": 10, "parameters": {
        "K_ind": {"distribution": "uniform", "low": 1.1, "high": 1.2}},
        "stop_when_stable": {"batch": 5, "tolerance_ft": -1.0, "tolerance_kn": 1.0}}),
    "stop_unknown": lambda s: s.update(monte_carlo={"samples": 10, "parameters": {
        "K_ind": {"distribution": "uniform", "low": 1.1, "high": 1.2}},
        "stop_when_stable": {"batch": 5, "tolerance_ft": 1.0, "tolerance_kn": 1.0, "patience": 3}}),
    "in_flight_zero": lambda s: s.update(continuation={"max_points_in_flight": 0}),
    "axis_twice": "name: bad\naxes:\n  case: [oei]\n  weight_lb: [13000]\n  weight_lb: [14000]\n"
                  "  omega_min: [0.78]\n  kappa_deg: [30, 40]\n",
    "weight_huge": lambda s: s["axes"].update(weight_lb=[1.0e300]),
    "weight_negative": lambda s: s["axes"].update(weight_lb=[-14000.0]),
    "hc_negative": lambda s: s["reference"].update(h_c_ft=-1.0e6),
    "vc_huge": lambda s: s["reference"].update(V_c_kn=1.0e9),
    "nodes_huge": lambda s: s["axes"].update(nodes=[10000]),
    "delay_nan": lambda s: s["axes"].update(delay_s=[float("nan")]),
    "delay_huge": lambda s: s["axes"].update(delay_s=[1000.0]),
    "tf_max_negative": lambda s: s.update(problem={"tf_max_s": -5.0}),
    "rate_scale_zero": lambda s: s.update(problem={"rate_scale": 0.0}),
    "nacelle_sideways": lambda s: s.update(problem={"nacelle_at_failure_deg": "sideways"}),
    "nacelle_999": lambda s: s.update(problem={"nacelle_at_failure_deg": 999.0}),
    "trim_speed_inf": lambda s: s.update(trim={"speeds_kn": [0.0, float("inf")]}),
    "unknown_key": lambda s: s.update(solvr={"max_iter": 10}),
    "python_tag": "name: !!python/object/apply:os.system ['touch pwned']\naxes: {case: [oei]}\n",
    "vehicle_dup": lambda s: s.update(vehicle="dup_vehicle.yaml"),
    "vehicle_garbage": lambda s: s.update(vehicle="garbage.bin"),
}

CASES = [
    # hv trim
    ("trim-weight-1e308", ["trim", "--weight", "1e308"], "--weight"),
    ("trim-weight-zero", ["trim", "--weight", "0"], "--weight"),
    ("trim-weight-text", ["trim", "--weight", "heavy"], "--weight"),
    ("trim-speeds-nan", ["trim", "--speeds", "0,nan"], "--speeds"),
    ("trim-speeds-inf", ["trim", "--speeds", "inf"], "--speeds"),
    ("trim-speeds-text", ["trim", "--speeds", "0,fast"], "--speeds"),
    ("trim-speeds-empty", ["trim", "--speeds", ","], "--speeds"),
    ("trim-nacelle-nan", ["trim", "--nacelle", "nan"], "--nacelle"),
    ("trim-nacelle-999", ["trim", "--nacelle", "999"], "--nacelle"),
    ("trim-unknown-option", ["trim", "--wieght", "13000"], "--wieght"),
    ("trim-set-weight-1e300", ["trim", "--set", "weight_lb=1e300"], "weight_lb"),
    ("trim-set-nan", ["trim", "--set", "K_ind=nan"], "K_ind"),
    ("trim-set-unknown", ["trim", "--set", "K_indd=1.2"], "K_indd"),
    # vehicle files
    ("config-directory", ["trim", "--config", "{adir}"], "is a directory"),
    ("config-garbage", ["trim", "--config", "{garbage.bin}"], "not a text file"),
    ("config-duplicated-key", ["trim", "--config", "{dup_vehicle.yaml}"], "duplicated key 'weight_lb'"),
    ("config-missing", ["trim", "--config", "{missing.yaml}"], "file not found"),
    # hv point
    ("point-hc-nan", ["point", "--hc", "nan"], "--hc"),
    ("point-hc-negative", ["point", "--hc", "-1e6"], "--hc"),
    ("point-vc-inf", ["point", "--vc", "inf"], "--vc"),
    ("point-delay-nan", ["point", "--delay", "nan"], "--delay"),
    ("point-delay-negative", ["point", "--delay", "-1"], "--delay -1: must be >= 0 s"),
    ("point-rate-scale-nan", ["point", "--rate-scale", "nan"], "--rate-scale"),
    ("point-rate-scale-zero", ["point", "--rate-scale", "0"], "--rate-scale 0: must be > 0"),
    ("point-tf-max-negative", ["point", "--tf-max", "-5"], "--tf-max -5: must be > 1 s"),
    ("point-nodes-10000", ["point", "--nodes", "10000"], "--nodes 10000: must be <= 161"),
    ("point-nodes-2", ["point", "--nodes", "2"], "--nodes 2: must be >= 3"),
    ("point-nodes-fraction", ["point", "--nodes", "11.5"], "--nodes"),
    ("point-delay-nodes-1", ["point", "--delay", "0.5", "--delay-nodes", "1"], "--delay-nodes"),
    ("point-kappa-91", ["point", "--kappa", "91"], "--kappa"),
    ("point-omega-min-1.5", ["point", "--omega-min", "1.5"], "--omega-min"),
    ("point-weight-inf", ["point", "--weight", "inf"], "--weight"),
    ("point-case-unknown", ["point", "--case", "three-engines"], "--case"),
    ("point-nacelle-sideways", ["point", "--nacelle-at-failure", "sideways"], "--nacelle-at-failure"),
    ("point-nacelle-999", ["point", "--nacelle-at-failure", "999"], "--nacelle-at-failure"),
    # hv run
    ("run-out-file", ["run", "--out", "{regular.txt}"], "--out"),
    ("run-out-under-file", ["run", "--out", "{regular.txt}/out"], "is not a directory"),
    ("run-workers-negative", ["run", "--out", "{out}", "--workers", "-1"], "--workers"),
    ("run-weight-1e308", ["run", "--out", "{out}", "--weight", "1e308"], "--weight"),
    ("run-spec-garbage", ["run", "--out", "{out}", "--spec", "{garbage.bin}"], "garbage.bin"),
    ("run-dashboard-bad", ["run", "--out", "{out}", "--dashboard-address", "everywhere"], "--dashboard-address"),
    # hv fits-figure
    ("fits-figure-out-dir", ["fits-figure", "--out", "{adir}"], "is a directory"),
    ("fits-figure-out-suffix", ["fits-figure", "--out", "{adir}/fits.xyz"], "--out"),
    ("fits-figure-out-no-suffix", ["fits-figure", "--out", "{adir}/fits"], "--out"),
    ("fits-figure-under-file", ["fits-figure", "--out", "{regular.txt}/fits.png"], "is not a directory"),
    # hv sweep: the spec
    ("sweep-spec-garbage", ["sweep", "{garbage.bin}", "--store", "{s.zarr}"], "garbage.bin: not a text file"),
    ("sweep-spec-directory", ["sweep", "{adir}", "--store", "{s.zarr}"], "is a directory"),
    ("sweep-spec-missing", ["sweep", "{missing.yaml}", "--store", "{s.zarr}"], "file not found"),
    ("sweep-seed-negative", ["sweep", "{bad:seed}", "--store", "{s.zarr}"], "monte_carlo.seed"),
    ("sweep-stop-batch", ["sweep", "{bad:stop_batch}", "--store", "{s.zarr}"],
     "monte_carlo: stop_when_stable.batch: 6 leaves fewer than two batches in 10 samples"),
    ("sweep-stop-tolerance", ["sweep", "{bad:stop_tolerance}", "--store", "{s.zarr}"],
     "monte_carlo.stop_when_stable.tolerance_ft"),
    ("sweep-stop-unknown", ["sweep", "{bad:stop_unknown}", "--store", "{s.zarr}"],
     "monte_carlo.stop_when_stable.patience: unknown key"),
    ("sweep-in-flight-zero", ["sweep", "{bad:in_flight_zero}", "--store", "{s.zarr}"],
     "continuation.max_points_in_flight"),
    ("sweep-axis-twice", ["sweep", "{bad:axis_twice}", "--store", "{s.zarr}"], "duplicated key 'weight_lb'"),
    ("sweep-weight-1e300", ["sweep", "{bad:weight_huge}", "--store", "{s.zarr}"], "axes.weight_lb"),
    ("sweep-weight-negative", ["sweep", "{bad:weight_negative}", "--store", "{s.zarr}"], "axes.weight_lb"),
    ("sweep-hc-negative", ["sweep", "{bad:hc_negative}", "--store", "{s.zarr}"], "reference.h_c_ft"),
    ("sweep-vc-huge", ["sweep", "{bad:vc_huge}", "--store", "{s.zarr}"], "reference.V_c_kn"),
    ("sweep-nodes-10000", ["sweep", "{bad:nodes_huge}", "--store", "{s.zarr}"], "axes.nodes"),
    ("sweep-delay-nan", ["sweep", "{bad:delay_nan}", "--store", "{s.zarr}"], "axes.delay_s"),
    ("sweep-delay-huge", ["sweep", "{bad:delay_huge}", "--store", "{s.zarr}"], "axes.delay_s"),
    ("sweep-tf-max-negative", ["sweep", "{bad:tf_max_negative}", "--store", "{s.zarr}"], "problem.tf_max_s"),
    ("sweep-rate-scale-zero", ["sweep", "{bad:rate_scale_zero}", "--store", "{s.zarr}"], "problem.rate_scale"),
    ("sweep-nacelle-sideways", ["sweep", "{bad:nacelle_sideways}", "--store", "{s.zarr}"],
     "problem.nacelle_at_failure_deg"),
    ("sweep-nacelle-999", ["sweep", "{bad:nacelle_999}", "--store", "{s.zarr}"], "problem.nacelle_at_failure_deg"),
    ("sweep-trim-speed-inf", ["sweep", "{bad:trim_speed_inf}", "--store", "{s.zarr}"], "trim.speeds_kn"),
    ("sweep-unknown-key", ["sweep", "{bad:unknown_key}", "--store", "{s.zarr}"], "solvr: unknown key"),
    ("sweep-python-tag", ["sweep", "{bad:python_tag}", "--store", "{s.zarr}"], "python/object/apply:os.system"),
    ("sweep-vehicle-duplicated", ["sweep", "{bad:vehicle_dup}", "--store", "{s.zarr}"], "duplicated key"),
    ("sweep-vehicle-garbage", ["sweep", "{bad:vehicle_garbage}", "--store", "{s.zarr}"], "garbage.bin"),
    # hv sweep: the store and the engine
    ("sweep-store-file", ["sweep", "{good.yaml}", "--store", "{regular.txt}"], "--store"),
    ("sweep-store-no-parent", ["sweep", "{good.yaml}", "--store", "{missing}/s.zarr"], "does not exist"),
    ("sweep-store-under-file", ["sweep", "{good.yaml}", "--store", "{regular.txt}/s.zarr"], "is not a directory"),
    ("sweep-workers-zero", ["sweep", "{good.yaml}", "--store", "{s.zarr}", "--workers", "0"], "--workers"),
    ("sweep-workers-text", ["sweep", "{good.yaml}", "--store", "{s.zarr}", "--workers", "two"], "--workers"),
    ("sweep-connect-timeout-zero", ["sweep", "{good.yaml}", "--store", "{s.zarr}", "--scheduler",
                                    "tcp://127.0.0.1:9", "--connect-timeout", "0"], "--connect-timeout"),
    ("sweep-scheduler-malformed", ["sweep", "{good.yaml}", "--store", "{s.zarr}", "--scheduler", "nonsense"],
     "--scheduler nonsense"),
    ("sweep-set-unknown", ["sweep", "{good.yaml}", "--store", "{s.zarr}", "--set", "K_indd=1"], "K_indd"),
    ("sweep-no-store", ["sweep", "{good.yaml}"], "--store"),
    # the other commands
    ("inside-weight-nan", ["inside", "{s.zarr}", "--weight", "nan", "--speed", "10", "--height", "50"], "--weight"),
    ("inside-height-inf", ["inside", "{s.zarr}", "--weight", "14000", "--speed", "10", "--height", "inf"],
     "--height"),
    ("safe-weight-low-nan", ["safe-weight", "--low", "nan"], "--low"),
    ("safe-weight-tolerance-inf", ["safe-weight", "--tolerance", "inf"], "--tolerance"),
    ("wat-delay-negative", ["wat", "--out", "{wat_out}", "--delay", "-1"], "--delay"),
    ("wat-delay-nan", ["wat", "--out", "{wat_out}", "--delay", "nan"], "--delay"),
    ("inside-altitude-text", ["inside", "{s.zarr}", "--weight", "14000", "--speed", "10", "--height", "50",
                              "--pressure-altitude-ft", "high"], "--pressure-altitude-ft"),
    ("report-out-file", ["report", "{s.zarr}", "--out", "{regular.txt}"], "--out"),
    ("tables-csv-file", ["tables", "--csv", "{regular.txt}"], "--csv"),
    ("calibration-study-garbage", ["calibration-study", "{garbage.bin}"], "garbage.bin"),
    ("calibration-study-timeout-nan", ["calibration-study", "{good.yaml}", "--connect-timeout", "nan"],
     "--connect-timeout"),
    ("no-command", [], "command"),
    ("unknown-command", ["swep"], "swep"),
]


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under root: its kind, mode, and for files size, mtime and content hash."""
    out = {}
    for path in sorted(root.rglob("*")):
        st = path.lstat()
        rel = str(path.relative_to(root))
        if path.is_file():
            out[rel] = ("file", st.st_mode, st.st_size, st.st_mtime_ns, hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            out[rel] = ("dir" if path.is_dir() else "other", st.st_mode)
    return out


def _write_spec(path: Path, edit) -> None:
    if isinstance(edit, str):
        path.write_text(edit)
        return
    spec = yaml.safe_load(yaml.safe_dump(GOOD_SPEC))
    edit(spec)
    path.write_text(yaml.safe_dump(spec))


@pytest.fixture
def corpus(tmp_path, monkeypatch):
    """A scratch directory (also the working directory) holding the files the cases name."""
    (tmp_path / "adir").mkdir()
    (tmp_path / "regular.txt").write_text("not a directory\n")
    rng = random.Random(10)
    (tmp_path / "garbage.bin").write_bytes(b"\xff\xfe\x00" + bytes(rng.randrange(256) for _ in range(2000)))
    text = VEHICLE_CONFIG.read_text()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("weight_lb:"))
    (tmp_path / "dup_vehicle.yaml").write_text(text.replace(line, line + "\n" + line.replace("13000.0", "14000.0")))
    (tmp_path / "good.yaml").write_text(yaml.safe_dump(GOOD_SPEC))
    for name, edit in BAD_SPECS.items():
        _write_spec(tmp_path / f"bad_{name}.yaml", edit)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def expand(argv: list[str], root: Path) -> list[str]:
    out = []
    for arg in argv:
        if arg.startswith("{bad:"):
            name, _, rest = arg[5:].partition("}")
            out.append(str(root / f"bad_{name}.yaml") + rest)
        elif arg.startswith("{"):
            name, _, rest = arg[1:].partition("}")
            out.append(str(root / name) + rest)
        else:
            out.append(arg)
    return out


def assert_refused(code: int, out: str, err: str, expected: str) -> None:
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert expected in lines[0], lines[0]
    assert out == ""


@pytest.mark.parametrize("argv, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_refused_in_one_line_and_changes_nothing(corpus, capsys, argv, expected):
    before = snapshot(corpus)
    configs_before = snapshot(CONFIG_DIR)
    code, out, err = run_main(expand(argv, corpus), capsys)
    assert_refused(code, out, err, expected)
    assert snapshot(corpus) == before
    assert snapshot(CONFIG_DIR) == configs_before
    assert not (corpus / "pwned").exists()  # a YAML tag is data, never a call


def test_the_corpus_is_large_and_names_each_case_once():
    assert len(CASES) >= 40
    assert len({c[0] for c in CASES}) == len(CASES)


@pytest.fixture
def readonly_dir(corpus):
    """A directory without write permission; skipped where mode bits do not bind (root)."""
    path = corpus / "readonly"
    path.mkdir()
    path.chmod(0o555)
    yield path
    path.chmod(0o755)


def _skip_if_writable(path: Path) -> None:
    if os.access(path, os.W_OK):
        pytest.skip(f"{path} is writable despite mode 555 (root): run as another user, or as root under"
                    " 'unshare --user' (no capabilities over mode bits)")


@pytest.mark.parametrize("argv, expected", [
    (["run", "--out", "{readonly}/out"], "--out"),
    (["run", "--out", "{readonly}"], "--out"),
    (["sweep", "{good.yaml}", "--store", "{readonly}/s.zarr"], "not writable"),
    (["fits-figure", "--out", "{readonly}/fits.png"], "not writable"),
    (["report", "{s.zarr}", "--out", "{readonly}/report"], "--out"),
], ids=["run-out-in-readonly", "run-out-readonly", "sweep-store-in-readonly", "fits-figure-in-readonly",
        "report-out-in-readonly"])
def test_read_only_directories_are_refused(corpus, readonly_dir, capsys, argv, expected):
    _skip_if_writable(readonly_dir)
    before = snapshot(corpus)
    code, out, err = run_main(expand(argv, corpus), capsys)
    assert_refused(code, out, err, expected)
    assert snapshot(corpus) == before


def test_dry_run_previews_a_store_in_a_read_only_directory(corpus, readonly_dir, capsys):
    """--dry-run writes nothing, so a directory it cannot write is no reason to refuse it."""
    code, out, err = run_main(["sweep", str(corpus / "good.yaml"), "--store", str(readonly_dir / "s.zarr"),
                               "--dry-run", "--json"], capsys)
    assert code == 0, err
    assert '"to_solve": 2' in out


def test_non_numeric_value_from_the_installed_script_is_one_line():
    """argparse prints a usage block and the error (three lines); hv prints the error alone."""
    r = hv("point", "--nodes", "eleven", installed=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "hv point: error: argument --nodes: invalid int value: 'eleven' (see hv point --help)"]
    assert r.stdout == ""


def test_an_unreachable_scheduler_is_one_line_and_its_own_exit_code(corpus):
    """No scheduler at the address: one line, exit 3 (not 1, a crashed point), after --connect-timeout."""
    before = snapshot(corpus)
    t0 = time.perf_counter()
    r = hv("sweep", corpus / "good.yaml", "--store", corpus / "s.zarr", "--scheduler", "tcp://127.0.0.1:9",
           "--connect-timeout", "1", installed=True, timeout=120, cwd=corpus)
    elapsed = time.perf_counter() - t0
    assert r.returncode == EXIT_SCHEDULER == 3, r.stderr
    assert r.stderr.strip().splitlines() == [
        "hv: error: --scheduler tcp://127.0.0.1:9: no scheduler answered within 1 s (--connect-timeout; OSError)"]
    assert elapsed < 60  # the 1 s timeout, plus the start of the command on a loaded machine
    assert snapshot(corpus) == before


def test_exit_codes_and_the_connect_timeout_are_in_the_help(capsys):
    code, out, _ = run_main(["sweep", "--help"], capsys)
    assert code == 0
    flat = " ".join(out.split())
    assert "3 no scheduler answered at --scheduler (with --slurm: no sbatch, or no worker joined)" in flat
    assert "130 interrupted" in flat
    assert "--connect-timeout S" in out and "(default: 5.0)" in flat


def test_python_tags_are_never_evaluated(tmp_path):
    """Also through the library call, not only the command line."""
    from pipeline.errors import SpecError
    from pipeline.sweep.spec import load_spec

    (tmp_path / "tag.yaml").write_text(f"name: !!python/object/apply:os.system ['touch {tmp_path}/pwned']\n")
    with pytest.raises(SpecError, match="tag.yaml: not valid YAML"):
        load_spec(tmp_path / "tag.yaml")
    assert not (tmp_path / "pwned").exists()


def test_shipped_configs_have_no_duplicated_keys():
    from model.yamlfile import read_yaml

    for path in sorted(CONFIG_DIR.rglob("*.yaml")):
        read_yaml(path)

