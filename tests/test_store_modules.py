"""The store package's layering (nothing of model/ or the analysis), its vocabularies against the solver's, labels."""

import subprocess
import sys

import pytest

from model.ocp.result import STATUSES
from model.ocp.sensitivity import SENSITIVITY_STATUS
from pipeline.store import schema
from pipeline.store.labels import StartLabel, start_kind

STORE_MODULES = ("schema", "labels", "errors", "journal", "layout", "compat", "state", "writer", "lock",
                 "integrity", "synthetic")


@pytest.mark.parametrize("module", STORE_MODULES)
def test_a_store_module_imports_nothing_of_the_model_or_the_analysis(module):
    code = (f"import sys, pipeline.store.{module}; "
            "print([m for m in sys.modules if m.startswith(('model', 'pipeline.analysis', 'pipeline.sweep'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_stored_vocabularies_are_the_solvers_in_the_stored_order():
    # The codes stores hold: not_run first (the fill), then the solver's order. A new solver status must be added
    # to the schema; Grid.store_inputs refuses to build a layout until it is.
    assert schema.FLAGS == ("not_run",) + tuple(s for s in STATUSES if s != "not_run")
    assert schema.SENSITIVITY_FLAGS == SENSITIVITY_STATUS
    from pipeline.analysis import quality

    assert quality.QUALITY_FLAGS is schema.QUALITY_FLAGS and quality.QUALITY_MASKS is schema.QUALITY_MASKS


def test_status_groups():
    assert set(schema.ANSWERED) | set(schema.FAILED) == set(schema.FLAGS)
    assert not set(schema.ANSWERED) & set(schema.FAILED)
    assert "no_region" in schema.ANSWERED and "not_run" in schema.FAILED  # no_region is an answer (nothing to bound)
    assert set(schema.BOUNDARY) <= set(schema.ANSWERED) and set(schema.BOUNDARY) <= set(schema.HOLDS_BOUNDARY)
    assert set(schema.HOLDS_BOUNDARY) - set(schema.BOUNDARY) == {"unverified"}


def _legacy_start_kind(label):
    """What the store parsed labels with before StartLabel (the codes must not change)."""
    head = (label or "none").split("+")[0].split("@")[0]
    kind, _, rest = head.partition(":")
    return rest.split(":")[0] if kind in ("warm", "seed") and rest else kind


@pytest.mark.parametrize("label", [
    "warm", "seed", "warm:prev", "warm:next", "warm:nominal", "warm:weight", "seed:prev", "seed:nominal",
    "warm:prev+refine", "warm:prev+refine@pass2", "warm:next@pass12", "cold:tf=4,rho=4", "cold:tf=2.5,rho=0.333+refine",
    "rescue:tf=6,rho=1e+03", "rescue:tf=6,rho=1e+03+refine@pass1", "coarse_to_fine", "coarse_to_fine+refine",
    "from_ground_check", "ground_check", "fixed:tf=4,rho=0.5", "none"])
def test_a_start_label_round_trips_and_names_the_same_start_as_before(label):
    parsed = StartLabel.parse(label)
    assert parsed.label == label
    assert start_kind(label) == _legacy_start_kind(label)
    assert StartLabel.parse(parsed.in_pass(3).label) == StartLabel(parsed.kind, parsed.source, parsed.refine, 3)


def test_start_label_fields_and_what_is_no_label():
    assert StartLabel.parse("warm:prev+refine@pass2") == StartLabel("warm", "prev", True, 2)
    assert StartLabel.parse("cold:tf=4,rho=4") == StartLabel("cold", "tf=4,rho=4")
    assert StartLabel.parse("").label == "none" and start_kind("") == start_kind(None) == "none"
    for bad in ("warm:prev@passX", "warm@x", "@pass2"):
        with pytest.raises(ValueError):
            StartLabel.parse(bad)
        assert start_kind(bad) == "none"
