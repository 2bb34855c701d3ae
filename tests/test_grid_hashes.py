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

FINGERPRINT = "68327ce55f44"
RECORDED = {
    "certification_aei.yaml": "a1d86a486ba9f3f4", "certification_oei.yaml": "2307382997be5d6d",
    "fig4_oei.yaml": "9a33e1dd7521dea3", "fig7_aei.yaml": "96dd4445b9697023", "monte_carlo.yaml": "9ab85dcdbfe6247e",
    "monte_carlo_1000.yaml": "5a3c4f825c5d2473", "quick.yaml": "ef778a24a8f48715",
    "sec8_constant_nacelle.yaml": "7f7b2be55b8d732e", "sec8_delay.yaml": "c43da3b22d8b5a4b",
    "sec8_omega_min.yaml": "3b0108f084721140", "sec8_rate_limits.yaml": "3f500f75cbbba34f",
    "table2_nodes.yaml": "9d2361f70181c638", "table3_delay.yaml": "498056581b5a4325",
    "table4_parameters.yaml": "5e6875083b1fdb05", "margin_field_oei.yaml": "93f6b301d30e606b",
    "certification_oei_paper.yaml": "947f4961434227ca", "certification_aei_paper.yaml": "0656b7e4d621165d",
    "fig4_oei_flight.yaml": "44463939575ca7fe", "fig7_aei_flight.yaml": "d14865a876f41e6b",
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
