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

FINGERPRINT = "35a53734fbf2"
RECORDED = {
    "certification_aei.yaml": "4c440ff5901bc6f6", "certification_oei.yaml": "b63e3dfd45714be5",
    "fig4_oei.yaml": "f48d32b724c3b39f", "fig7_aei.yaml": "cadda0bfc8960f9e", "monte_carlo.yaml": "9990434845f8b45e",
    "monte_carlo_1000.yaml": "4dbf907bc592933d", "quick.yaml": "3b3e2b1c527ab005",
    "sec8_constant_nacelle.yaml": "9fc9ddbcf05c909c", "sec8_delay.yaml": "806439e7e5163f52",
    "sec8_omega_min.yaml": "e6bf117d2bb67192", "sec8_rate_limits.yaml": "bdb60c5a9c143e3f",
    "table2_nodes.yaml": "da489cd5ed17e126", "table3_delay.yaml": "93e678229dc446ec",
    "table4_parameters.yaml": "196f4ae5f6d32f0a", "margin_field_oei.yaml": "7f995e4dea799125",
    "certification_oei_paper.yaml": "f2cec2ea4e669160", "certification_aei_paper.yaml": "1c8405a6558595c7",
    "fig4_oei_flight.yaml": "70e4a99874f12119", "fig7_aei_flight.yaml": "d93a1407bbfb3da4",
}


def grid_digest(spec: Path) -> str:
    """sha256 (16 hex) over what a grid is: its variants, ambient states, every job's index and hash, its chains
    and reference jobs, its trims, coordinates, h_c and finest meshes."""
    if load_spec(spec).axes.is_field:
        return field_digest(spec)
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


def field_digest(spec: Path) -> str:
    """The same for a margin field (pipeline/sweep/field.py): every start's index and hash, the columns."""
    from pipeline.sweep.field import build_field_grid

    g = build_field_grid(load_spec(spec), spec)
    h = hashlib.sha256()
    for idx in sorted(g.jobs):
        h.update(repr((idx, g.jobs[idx].point_hash)).encode())
    h.update(repr((g.columns, g.coords, g.dims, g.shape, g.n_w)).encode())
    return h.hexdigest()[:16]


def test_every_paper_spec_expands_to_its_recorded_grid():
    if code_fingerprint()[:12] != FINGERPRINT:
        pytest.fail(f"the model's code fingerprint moved ({code_fingerprint()[:12]}): every point hash moves with "
                    f"it; record the new FINGERPRINT and RECORDED digests in tests/test_grid_hashes.py")
    specs = sorted((CONFIG_DIR / "sweeps").glob("*.yaml"))
    got = {s.name: grid_digest(s) for s in specs}
    assert got == RECORDED, ("a grid changed: if stored results may change, that is a decision (record the new "
                             "digests here and say why in the commit); otherwise the change is a bug")
