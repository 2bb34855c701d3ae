"""A scheduler that answers but has no workers is refused in one line with exit 3 before any store is created
(it used to take the tasks and wait forever, holding the store's lock; issue 22, item 3)."""

from __future__ import annotations

import pytest
from distributed import LocalCluster

from model.paths import CONFIG_DIR
from pipeline.cli.main import EXIT_SCHEDULER, main

pytestmark = pytest.mark.cluster


def test_a_scheduler_without_workers_is_exit_3_and_creates_nothing(tmp_path, capsys):
    store = tmp_path / "s.zarr"
    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as cluster:
        code = main(["sweep", str(CONFIG_DIR / "sweeps" / "quick.yaml"), "--store", str(store),
                     "--scheduler", cluster.scheduler_address, "--connect-timeout", "1", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_SCHEDULER
    assert any("has no workers" in line and "--connect-timeout" in line for line in err)
    assert not store.exists() and not store.with_name("s.zarr.lock").exists()
