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

FINGERPRINT = "1180ccf8e443"
RECORDED = {
    "certification_aei.yaml": "3e3a7296e4bab129", "certification_oei.yaml": "02594bc410e468ff",
    "fig4_oei.yaml": "300a846f831d1241", "fig7_aei.yaml": "a61ed9f7432ced38", "monte_carlo.yaml": "bcae321f74649eb5",
    "monte_carlo_1000.yaml": "ddd1332d883aaa65", "quick.yaml": "c9bd86d2e4a3d27a",
    "sec8_constant_nacelle.yaml": "3ada34f812832bb0", "sec8_delay.yaml": "1b1c1c08da7aa3a8",
    "sec8_omega_min.yaml": "23b05968a16afbe6", "sec8_rate_limits.yaml": "03bbc960a45d35a0",
    "table2_nodes.yaml": "f216e23de370f978", "table3_delay.yaml": "dd3e7b145011d8fe",
    "table4_parameters.yaml": "6d685858e2b8a69d", "margin_field_oei.yaml": "cb16dd167c5da33f",
    "certification_oei_paper.yaml": "a49c908f61f92d5e", "certification_aei_paper.yaml": "6fc80caefc5f2e46",
    "fig4_oei_flight.yaml": "a8db652a755e1766", "fig7_aei_flight.yaml": "220ef31e141fa06f",
    "margin_field_fig4.yaml": "193d6383b71d7f16", "margin_field_fig7.yaml": "3604b3d35faeba17",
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
