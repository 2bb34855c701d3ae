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

FINGERPRINT = "2c6a5e104933"
RECORDED = {
    "certification_aei.yaml": "18742bdd8c335f5b", "certification_oei.yaml": "53e9309eaec51e19",
    "fig4_oei.yaml": "5880471e1f8feef1", "fig7_aei.yaml": "69a0fe231b22d8da", "monte_carlo.yaml": "70b21e09db13d299",
    "monte_carlo_1000.yaml": "4f5c52d471001fac", "quick.yaml": "03fda0e73ef6d3f5",
    "sec8_constant_nacelle.yaml": "d43b28d3831668c2", "sec8_delay.yaml": "bb4a4b39e4bde029",
    "sec8_omega_min.yaml": "82834b2de560d3c1", "sec8_rate_limits.yaml": "adabea5e70c5a2f2",
    "table2_nodes.yaml": "5152eedae03c1ba1", "table3_delay.yaml": "e12513bbbce1f291",
    "table4_parameters.yaml": "c9299dfc8fc97868", "margin_field_oei.yaml": "ccc1872b55647eeb",
    "certification_oei_paper.yaml": "7ceb9bf166896759", "certification_aei_paper.yaml": "3d1fa2f117325232",
    "fig4_oei_flight.yaml": "f0ffca63acc5ab71", "fig7_aei_flight.yaml": "18c07dd358a9cda6",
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
