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

FINGERPRINT = "c6572311bf6a"
RECORDED = {
    "certification_aei.yaml": "b5f0f8493e080f68", "certification_oei.yaml": "18b95f5a55e8f57a",
    "fig4_oei.yaml": "a74102d0c314002c", "fig7_aei.yaml": "fef72aa7c5273199", "monte_carlo.yaml": "b03a68c59ac63fed",
    "monte_carlo_1000.yaml": "d395ce079e671490", "quick.yaml": "6d02ec9281a698f4",
    "sec8_constant_nacelle.yaml": "9086601effae06e9", "sec8_delay.yaml": "a887a75b170f5aed",
    "sec8_omega_min.yaml": "ffa307af004e52c9", "sec8_rate_limits.yaml": "252dabace9ddaffb",
    "table2_nodes.yaml": "ad2630300e14006a", "table3_delay.yaml": "6874a6a196b4821c",
    "table4_parameters.yaml": "6bcaf7451b3ba0dd", "margin_field_oei.yaml": "185be3c66a61509b",
    "certification_oei_paper.yaml": "f5c93b4e66c9f518", "certification_aei_paper.yaml": "b2a811673113b138",
    "fig4_oei_flight.yaml": "4225309e6ca47304", "fig7_aei_flight.yaml": "e2d040173cc47725",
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
