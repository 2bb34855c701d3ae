"""The embedded cluster listens on loopback only, and the dashboard opens wider only when asked to."""

from urllib.parse import urlparse

import psutil
import pytest
from helpers import run_main

from model.paths import CONFIG_DIR
from pipeline.sweep.cluster import DEFAULT_DASHBOARD, connect, dashboard_address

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
