"""Scheduled regeneration: the cron line of docs/store.md, run as written, solves only stale points and says what
it did; a comment edit to the model keeps a store current, a changed coefficient makes it stale."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
import zarr
from helpers import HV, cheap_solver

pytestmark = [pytest.mark.reliability, pytest.mark.e2e, pytest.mark.solver, pytest.mark.cluster,
              pytest.mark.xdist_group("regeneration")]  # one worker sweeps the module's store once

ROOT = Path(__file__).resolve().parents[1]
SPEC = {
    "name": "regeneration",
    "axes": {"case": ["oei"], "weight_lb": [14000], "omega_min": [0.78], "kappa_deg": [40, 50], "nodes": [11]},
    "reference": {"V_c_kn": 0, "h_c_ft": 40},
    # the cheapest real solves: one cold start, no branch search, no sweep back or rescue
    "solver": cheap_solver(tf_guesses_s=[8.0], max_iter=150, branch_search=False),
    "continuation": {"sweep_back": False, "weight_rescue": False},
    "trim": {"speeds_kn": [0]},
}
LINE = re.compile(r"^(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ) (\S+): (\d+) stale, (\d+) reused, (\d+) solved, (\d+) failed "
                  r"in [\d.]+ s \(\+[\d.]+ s starting the cluster\)$")


def cron_command(spec: Path, store: Path, log: Path) -> str:
    """docs/store.md's cron line without its schedule, pointed at this checkout, a test spec, store and log."""
    text = (ROOT / "docs" / "store.md").read_text()
    (block,) = re.findall(r"```cron\n(.*?)```", text, re.DOTALL)
    (line,) = [ln for ln in block.splitlines() if ln.strip() and not ln.startswith("#")]
    command = line.split(None, 5)[5]  # minute hour day month weekday command
    hv = ROOT / ".venv" / "bin" / "hv"
    if not hv.exists():  # another environment than the checkout's own .venv: its hv
        command = command.replace(".venv/bin/hv", str(HV))
    for old, new in (("/opt/tiltrotor-hv", ROOT), ("configs/sweeps/fig4_oei.yaml", spec),
                     ("/data/hv/fig4.zarr", store), ("/var/log/hv-fig4.log", log)):
        assert old in command, old
        command = command.replace(old, str(new))
    return command


def log_lines(log: Path) -> list[re.Match]:
    """The run lines of the log (anything else there, such as a dashboard port warning, is left aside)."""
    return [m for m in map(LINE.match, log.read_text().splitlines()) if m]


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("regeneration")
    spec, store, log = tmp / "spec.yaml", tmp / "small.zarr", tmp / "hv.log"
    spec.write_text(yaml.safe_dump(SPEC))
    command = cron_command(spec, store, log)

    def run():
        proc = subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=600, check=False)
        assert proc.returncode == 0, log.read_text()
        return xr.open_zarr(store).load()

    new = run()
    complete = run()
    stale = (0, 0, 0, 0, 0, 1)  # as a changed parameter or code would leave it
    zarr.open_group(store, mode="r+")["point_hash"][stale] = 12345
    after_stale = run()
    return {"spec": spec, "store": store, "log": log, "new": new, "complete": complete,
            "after_stale": after_stale, "stale": stale}


def test_each_run_is_one_line_in_the_log_and_one_record_in_the_store(regenerated):
    lines = log_lines(regenerated["log"])
    counts = [tuple(int(m.group(i)) for i in range(3, 7)) for m in lines]  # stale, reused, solved, failed
    assert counts == [(0, 0, 2, 0), (0, 2, 0, 0), (1, 1, 1, 0)]
    assert all(m.group(2) == str(regenerated["store"]) for m in lines)
    runs = json.loads(regenerated["after_stale"].attrs["runs"])
    assert [(r["stale"], r["reused"], r["computed"], r["failed"]) for r in runs] == counts
    for record, line in zip(runs, lines):  # the record holds the same line, less the cluster's start
        assert line.group(0).startswith(record["summary"] + " (+")
        assert record["finished"] == line.group(1)


def test_a_rerun_of_a_complete_store_solves_nothing_and_changes_no_point(regenerated):
    new, complete = regenerated["new"], regenerated["complete"]
    assert np.all(complete.status.values == 1)  # verified
    for name in ("finished_unix_s", "h0_ft", "V0_kn", "point_hash"):
        assert np.array_equal(new[name].values, complete[name].values), name


def test_only_the_stale_point_is_solved_again(regenerated):
    complete, after = regenerated["complete"], regenerated["after_stale"]
    changed = np.argwhere(complete.finished_unix_s.values != after.finished_unix_s.values)
    assert [tuple(i) for i in changed] == [regenerated["stale"]]
    assert np.array_equal(complete.point_hash.values, after.point_hash.values)  # its hash restored
    assert after.h0_ft.values[regenerated["stale"]] == pytest.approx(complete.h0_ft.values[regenerated["stale"]])


def _copy(tmp: Path, name: str) -> Path:
    dst = tmp / name
    for part in ("model", "pipeline", "configs"):
        shutil.copytree(ROOT / part, dst / part, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


RUN_CLI = "import sys, pipeline.cli.main as c; print(c.__file__, file=sys.stderr); sys.exit(c.main())"


def test_a_comment_edit_keeps_the_store_current_and_a_coefficient_makes_it_stale(regenerated, tmp_path):
    cosmetic, changed = _copy(tmp_path, "cosmetic"), _copy(tmp_path, "changed")
    _edit(cosmetic / "model" / "dynamics.py", "    P = SymParams(p)\n    w, u, theta, q, Omega",
          "    P = SymParams(p)\n    # reworded: a comment changes no solve\n    w, u, theta, q, Omega")
    _edit(changed / "model" / "dynamics.py", "mu = U_t * ca.sqrt(C_T / 2.0)", "mu = U_t * ca.sqrt(C_T / 2.01)")
    mtime = (regenerated["store"] / "zarr.json").stat().st_mtime_ns
    procs = {}
    for tree in (cosmetic, changed):  # the copy's own code, fingerprint computed afresh (its own cache)
        env = dict(os.environ, PYTHONPATH=str(tree), HV_CACHE_DIR=str(tmp_path / f"cache_{tree.name}"))
        procs[tree.name] = subprocess.Popen(
            [sys.executable, "-c", RUN_CLI, "sweep", str(regenerated["spec"]), "--store", str(regenerated["store"]),
             "--dry-run", "--json"], cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    plans = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert str(tmp_path / name) in err  # the copy ran
        plans[name] = json.loads(out)
    assert (plans["cosmetic"]["to_reuse"], plans["cosmetic"]["to_solve"], plans["cosmetic"]["stale"]) == (2, 0, 0)
    assert (plans["changed"]["to_reuse"], plans["changed"]["to_solve"], plans["changed"]["stale"]) == (0, 2, 2)
    assert (regenerated["store"] / "zarr.json").stat().st_mtime_ns == mtime
