"""The embedded cluster listens on loopback only, and the dashboard opens wider only when asked to."""

import gc
import os
import signal
from urllib.parse import urlparse

import psutil
import pytest
from helpers import run_main

from model.paths import CONFIG_DIR
from pipeline.sweep.cluster import DEFAULT_DASHBOARD, _frozen_exit, connect, dashboard_address

pytestmark = pytest.mark.reliability

LOOPBACK = {"127.0.0.1", "::1"}


def listening() -> set[tuple[str, int]]:
    """(address, port) of every listening socket of this process and its children."""
    me = psutil.Process()
    out = set()
    for proc in [me, *me.children(recursive=True)]:
        for conn in proc.net_connections(kind="inet"):
            if conn.status == psutil.CONN_LISTEN:
                out.add((conn.laddr.ip, conn.laddr.port))
    return out


@pytest.mark.cluster
def test_an_embedded_cluster_listens_on_loopback_only():
    """Its own cluster: connect's defaults (the dashboard on 127.0.0.1:8787), not the session's."""
    before = listening()
    with connect(workers=1) as client:  # connect's defaults, as hv sweep and hv run use them
        opened = listening() - before
        scheduler = urlparse(client.scheduler.address)
        dashboard = urlparse(client.dashboard_link)
    assert scheduler.hostname == "127.0.0.1" and dashboard.hostname == "127.0.0.1"
    assert ("127.0.0.1", scheduler.port) in opened and ("127.0.0.1", dashboard.port) in opened
    assert len(opened) >= 4  # scheduler, dashboard, nanny, worker
    assert {ip for ip, _ in opened} <= LOOPBACK, opened


@pytest.mark.cluster
def test_an_embedded_clusters_workers_run_single_threaded_math_on_glibcs_own_allocator_and_exit_frozen():
    """THREAD_ENV, and no MALLOC_TRIM_THRESHOLD_: distributed's nanny sets one by default, which fixes glibc's
    mmap threshold and costs every solve about 30 % in page faults (pipeline/sweep/cluster.py NATIVE_MALLOC)."""
    names = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    with connect(workers=1, dashboard_address=None) as client:
        (env,) = client.run(lambda: {k: os.environ.get(k) for k in names}).values()
        _frozen_exit(client)  # what the close of a finished run does first
        (frozen,) = client.run(gc.get_freeze_count).values()
    assert env == {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                   "MKL_NUM_THREADS": "1"}
    assert frozen > 0


@pytest.mark.cluster
def test_a_ctrl_c_while_a_finished_runs_cluster_closes_is_ignored(monkeypatch):
    """Every result is written by then: an interrupt would only break distributed's close mid-way, which then
    prints its traceback (seen in CI's end-to-end stage)."""
    from pipeline.sweep import cluster

    freeze = cluster._frozen_exit

    def interrupted(client):  # a Ctrl-C arrives as the close begins
        os.kill(os.getpid(), signal.SIGINT)
        freeze(client)

    monkeypatch.setattr(cluster, "_frozen_exit", interrupted)
    # Python's own handler, as in a terminal (an xdist worker runs with SIGINT ignored: the test would pass anyway)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with connect(workers=1, dashboard_address=None) as client:
            assert client.submit(sum, [1, 2]).result() == 3
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored after the close
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped the close of a finished run")
    finally:
        signal.signal(signal.SIGINT, previous)


def _heavy_modules() -> list[str]:
    import sys

    return sorted(m for m in ("xarray", "zarr", "pandas", "dask.array", "scipy.optimize") if m in sys.modules)


@pytest.mark.cluster
def test_a_worker_imports_the_solver_and_not_the_store():
    """A sweep's worker starts (the client's checks on it) and solves (pipeline/sweep/tasks.py) without
    importing the store's stack (xarray, zarr, pandas) or scipy.optimize: 1-1.5 s of each worker's start on 2
    cores (docs/measurements.md, session 21). The driver alone writes the store."""
    from model.params import load_vehicle
    from pipeline.sweep.grid import TrimJob
    from pipeline.sweep.run import _allocator_hint, _same_code
    from pipeline.sweep.tasks import trim_task

    with connect(workers=1, dashboard_address=None) as client:
        _same_code(client)
        _allocator_hint(client)
        out = client.submit(trim_task, TrimJob((0,), load_vehicle().with_weight(13000.0), (0.0, 40.0))).result()
        assert len(out.points) == 2 and all(p.residual < 1e-6 for p in out.points)
        (loaded,) = client.run(_heavy_modules).values()
    assert loaded == []


@pytest.mark.cluster
def test_workers_with_a_trim_threshold_get_a_one_line_hint(caplog, shared_cluster, monkeypatch):
    """hv's own workers run without MALLOC_TRIM_THRESHOLD_ and get no hint; workers that inherit one (a shell
    that exports it; `dask worker`'s nanny sets it by default, and in its own process too, so it is not started
    here) get one line."""
    import logging

    from pipeline.sweep.run import _allocator_hint

    with caplog.at_level(logging.WARNING, logger="pipeline.sweep.run"):
        _allocator_hint(shared_cluster)
        assert not caplog.records
        monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # restored when the test ends
        with connect(workers=1, dashboard_address=None) as client:
            _allocator_hint(client)
    (record,) = caplog.records
    assert record.getMessage().startswith("hv: note: 1 worker(s) run with MALLOC_TRIM_THRESHOLD_ set")
    assert "docs/clusters.md" in record.getMessage()


@pytest.mark.parametrize("text, expected", [
    (DEFAULT_DASHBOARD, "127.0.0.1:8787"), ("localhost:0", "localhost:0"), ("0.0.0.0:8790", "0.0.0.0:8790"),
    ("[::1]:8787", "[::1]:8787"),
])
def test_dashboard_addresses_name_host_and_port(text, expected):
    assert dashboard_address(text) == expected


@pytest.mark.parametrize("text, message", [
    (":8787", "name the host: 127.0.0.1:8787 (this machine only) or 0.0.0.0:8787 (every interface)"),
    ("8787", "expected HOST:PORT"), ("127.0.0.1:http", "expected HOST:PORT"), ("127.0.0.1:70000", "expected HOST:PORT"),
])
def test_bad_dashboard_addresses_are_refused(text, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        dashboard_address(text)


@pytest.mark.parametrize("command", ["sweep", "run"])
def test_cli_refuses_a_bare_port_in_one_line_before_anything_starts(command, tmp_path, capsys):
    args = (["sweep", CONFIG_DIR / "sweeps" / "quick.yaml", "--store", tmp_path / "q.zarr"] if command == "sweep"
            else ["run", "--out", tmp_path / "out"])
    code, out, err = run_main([*args, "--dashboard-address", ":8787"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "--dashboard-address ':8787': name the host" in err
    assert not any(tmp_path.iterdir())


@pytest.mark.cluster
def test_an_on_demand_cluster_starts_at_its_first_use_and_tells_its_callbacks_first():
    """hv sweep's, hv run's and hv reproduce's embedded cluster (connect(on_demand=True)): no process and no
    socket until a task is submitted, then the same loopback cluster as ever, its callbacks run once before."""
    before, seen = listening(), []
    with connect(workers=1, dashboard_address="127.0.0.1:0", on_demand=True,
                 on_start=lambda c: seen.append(sorted(c.nthreads().values()))) as client:
        assert not client.started and listening() == before
        assert client.submit(sum, [1, 2], pure=False).result() == 3
        assert client.started and seen == [[1]] and client.start_s > 0  # the summary's 'starting the cluster'
        opened = listening() - before
        assert len(opened) >= 4 and {ip for ip, _ in opened} <= LOOPBACK, opened
        assert client.submit(sum, [3], pure=False).result() == 3 and len(seen) == 1
    assert listening() == before  # closed with the block


@pytest.mark.cluster
@pytest.mark.solver
def test_a_rerun_on_a_current_store_starts_no_cluster(store_copy):
    """A scheduled regeneration that finds every point current solves nothing and starts nothing (about 5 s of
    a 2-core machine: the workers' start, imports and close); the store still gets the run's record."""
    from pipeline.sweep.run import run_sweep

    spec, store = store_copy
    before = listening()
    with connect(workers=2, dashboard_address="127.0.0.1:0", on_demand=True) as client:
        summary = run_sweep(spec, store, client, progress=False)
        assert not client.started and listening() == before
    assert (summary.computed, summary.reused, summary.workers, summary.dashboard) == (0, 3, 2, "")
    assert summary.counts["verified"] == 3


@pytest.mark.cluster
@pytest.mark.solver
def test_the_reference_searches_run_before_any_ray_point(tmp_path):
    """Task priorities (pipeline/sweep/graph.py REFERENCE_PRIORITY): on one worker, every diagram's reference
    search and every trim runs before the first segment of rays, though the first diagram's segments are ready
    as soon as its search ends (in submission order they ran first, and the second search after them)."""
    import yaml
    from distributed import get_task_stream
    from helpers import cheap_solver

    from pipeline.sweep.run import run_sweep

    spec = tmp_path / "two.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "two", "axes": {"case": ["oei"], "weight_lb": [13000, 14000], "omega_min": [0.78],
                                "kappa_deg": [-40, 40], "nodes": [11]},
        "reference": {"V_c_kn": 0, "h_c_ft": "auto"}, "solver": cheap_solver(), "trim": {"speeds_kn": [0]}}))
    with connect(workers=1, dashboard_address=None) as client, get_task_stream(client) as stream:
        assert run_sweep(spec, tmp_path / "two.zarr", client, progress=False).counts["verified"] == 4
    started = sorted((min(s["start"] for s in t["startstops"] if s["action"] == "compute"), t["key"].split("-")[1])
                     for t in stream.data if any(s["action"] == "compute" for s in t["startstops"]))
    kinds = [kind for _, kind in started]
    assert sorted(kinds[:4]) == ["reference", "reference", "trim", "trim"], kinds
    assert kinds.count("points") >= 2 and kinds.count("back") == 2
