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

FINGERPRINT = "108840e2e505"
RECORDED = {
    "certification_aei.yaml": "b253083edae8f23f", "certification_oei.yaml": "2c6245c2fcb9476a",
    "fig4_oei.yaml": "5f19f0d966cda554", "fig7_aei.yaml": "6390fc0bd6e8f1e0", "monte_carlo.yaml": "7403474bf7b80d5a",
    "monte_carlo_1000.yaml": "36fe458ee991e891", "quick.yaml": "4496979b41ffc6a1",
    "sec8_constant_nacelle.yaml": "23bb26e307f75e56", "sec8_delay.yaml": "038e6b89e099e34b",
    "sec8_omega_min.yaml": "6f8c93fa599c88e9", "sec8_rate_limits.yaml": "275ba4f78610bd43",
    "table2_nodes.yaml": "7cdee99c5d281863", "table3_delay.yaml": "7247d083cc50695e",
    "table4_parameters.yaml": "f71f50dbc3d31a7e", "margin_field_oei.yaml": "5312e90e1d5edec8",
    "certification_oei_paper.yaml": "6a7577d517d8baa7", "certification_aei_paper.yaml": "9333caa60241c050",
    "fig4_oei_flight.yaml": "b2628607c4f286ed", "fig7_aei_flight.yaml": "e3c2716f5e37289b",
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
