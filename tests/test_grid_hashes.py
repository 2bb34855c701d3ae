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

FINGERPRINT = "f9828824bb6d"
RECORDED = {
    "certification_aei.yaml": "270a7979f0253ffb", "certification_oei.yaml": "71dade49e4c6001d",
    "fig4_oei.yaml": "1b70cb1e9514ff6e", "fig7_aei.yaml": "af40e425649b14a8", "monte_carlo.yaml": "ed78ab658177ffa4",
    "monte_carlo_1000.yaml": "575450d266e54ee3", "quick.yaml": "52ef65c9b52a9a54",
    "sec8_constant_nacelle.yaml": "361f07ef40d7a1c4", "sec8_delay.yaml": "7db9583d3241d1e9",
    "sec8_omega_min.yaml": "acaf160b0fb0aa48", "sec8_rate_limits.yaml": "88f34b2411cd5e4a",
    "table2_nodes.yaml": "7dd6126d4db4ac22", "table3_delay.yaml": "1ef6ad70adee7700",
    "table4_parameters.yaml": "c1c89c642fcd1f9d", "margin_field_oei.yaml": "8c90411ff4af8d55",
    "certification_oei_paper.yaml": "6f6ecdddc7a9437d", "certification_aei_paper.yaml": "766e8c8599864d3c",
    "fig4_oei_flight.yaml": "e48b2b9bf58fad1c", "fig7_aei_flight.yaml": "62fa818a1e104892",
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
