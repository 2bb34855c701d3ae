"""The point hashes every paper spec expands to, recorded: a change to how a grid is built or hashed (which would
make every stored point stale, or worse, reuse points for other problems) fails here until it is recorded on
purpose. The digests move with the model's code fingerprint too (model/version.py): re-record them with it."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from model.paths import CONFIG_DIR
from model.version import code_fingerprint
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

FINGERPRINT = "a2245aeea4bc"
RECORDED = {
    "certification_aei.yaml": "d4f7b45090d264a0", "certification_oei.yaml": "830bc7d6142d214a",
    "fig4_oei.yaml": "fd8501bccfb2b0f3", "fig7_aei.yaml": "9a0fc5b66bf952dd", "monte_carlo.yaml": "cdb8d31ea3ec32c0",
    "monte_carlo_1000.yaml": "ebc8457b4dbf282d", "quick.yaml": "03904a1e1416c3ed",
    "sec8_constant_nacelle.yaml": "e7f1d157ef06b7f9", "sec8_delay.yaml": "7ad88858993892b2",
    "sec8_omega_min.yaml": "980c257d7eaf096c", "sec8_rate_limits.yaml": "480d69d06eca0d49",
    "table2_nodes.yaml": "512a0c78bb6f1624", "table3_delay.yaml": "87e3f078fdd01462",
    "table4_parameters.yaml": "ceed7aaa701b3dcb",
}


def grid_digest(spec: Path) -> str:
    """sha256 (16 hex) over what a grid is: its variants, ambient states, every job's index and hash, its chains
    and reference jobs, its trims, coordinates, h_c and finest meshes."""
    g = build_grid(load_spec(spec), spec)
    h = hashlib.sha256()
    h.update(repr([(v.label, sorted(v.overrides.items())) for v in g.variants]).encode())
    h.update(repr(sorted(g.ambient.items(), key=str)).encode())
    for idx in sorted(g.jobs):
        h.update(repr((idx, g.jobs[idx].point_hash)).encode())
    for c in g.chains:
        ref = c.reference
        h.update(repr((c.start, c.up, c.down, c.root, ref.reference_hash if ref else None,
                       ref.index if ref else None)).encode())
    for t in g.trims:
        h.update(repr((t.index, t.trim_hash)).encode())
    h.update(repr((g.coords, g.dims, g.shape, g.h_c_ft.tolist(), g.ambient_dims, sorted(g.largest.items()))).encode())
    return h.hexdigest()[:16]


def test_every_paper_spec_expands_to_its_recorded_grid():
    if code_fingerprint()[:12] != FINGERPRINT:
        pytest.fail(f"the model's code fingerprint moved ({code_fingerprint()[:12]}): every point hash moves with "
                    f"it; record the new FINGERPRINT and RECORDED digests in tests/test_grid_hashes.py")
    specs = sorted((CONFIG_DIR / "sweeps").glob("*.yaml"))
    got = {s.name: grid_digest(s) for s in specs}
    assert got == RECORDED, ("a grid changed: if stored results may change, that is a decision (record the new "
                             "digests here and say why in the commit); otherwise the change is a bug")
