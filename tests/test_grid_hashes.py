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

FINGERPRINT = "a3a356fb4da0"
RECORDED = {
    "certification_aei.yaml": "6293137537ebed5f", "certification_oei.yaml": "e2485cd6ed714421",
    "fig4_oei.yaml": "b975e5c132990b34", "fig7_aei.yaml": "b1b302ed2eda5ea6", "monte_carlo.yaml": "655dd0b2a2227664",
    "monte_carlo_1000.yaml": "26e2618dca8ad313", "quick.yaml": "6e333e761c27c58e",
    "sec8_constant_nacelle.yaml": "d0752ec4fff4d80e", "sec8_delay.yaml": "2bb9d860903ffd1d",
    "sec8_omega_min.yaml": "1ee9ab152a1e231e", "sec8_rate_limits.yaml": "1151a17e9b4ce7b4",
    "table2_nodes.yaml": "ac4bb4bb514eabbc", "table3_delay.yaml": "d14bbc288c052ec5",
    "table4_parameters.yaml": "e88b2191363387f6", "margin_field_oei.yaml": "7e9a19153123f379",
    "certification_oei_paper.yaml": "662b23e5515dbbda", "certification_aei_paper.yaml": "088e5dc53554a5c6",
    "fig4_oei_flight.yaml": "1690cae663f0eb42", "fig7_aei_flight.yaml": "5d63b989961e1df7",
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
