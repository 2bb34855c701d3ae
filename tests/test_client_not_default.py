"""A sweep runs on the client it is given, whether or not that client is the process's default: as_completed
is handed the client's loop (it used to look for a default client and fail with "No clients found")."""

from __future__ import annotations

import pytest
import yaml
from distributed import default_client

from pipeline.sweep.run import run_sweep

pytestmark = [pytest.mark.cluster, pytest.mark.solver]


def test_a_sweep_on_a_client_that_is_not_the_default(tmp_path, shared_cluster):
    from conftest import SMALL_SPEC

    with pytest.raises(ValueError):
        default_client()  # the shared client is not the default, and no other client is here
    spec = tmp_path / "small.yaml"
    spec.write_text(yaml.safe_dump(SMALL_SPEC))
    summary = run_sweep(spec, tmp_path / "small.zarr", shared_cluster, progress=False)
    assert summary.counts["verified"] == 3
