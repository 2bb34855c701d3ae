"""The safe-VTOL weight by bisection on weight (hover checks at 11 nodes), through `hv safe-weight --json`.

Kept fast: two weights either side of the OEI vanishing weight (about 11,950 lb with the nominal set of the
calibration study) with a 250 lb tolerance, so the search judges exactly those two; AEI with Omega_min 0.6 is
unsafe at the lowest weight searched (the paper: no VTOL in AEI), which one hover check shows.
"""

import json

import pytest

from pipeline.cli.main import main

pytestmark = pytest.mark.solver  # real IPOPT solves


def run(capsys, *args) -> dict:
    assert main(["safe-weight", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_oei_safe_weight_is_bracketed_by_hover_checks(capsys):
    r = run(capsys, "--case", "oei", "--low", "11800", "--high", "12050", "--tolerance", "250")
    assert r["status"] == "bracketed" and r["omega_min"] == 0.78
    lo, hi = r["bracket_lb"]
    assert 11800.0 <= lo < hi <= 12050.0 and hi - lo <= 250.0 and lo <= r["weight_lb"] <= hi
    assert {11800.0, 12050.0} <= set(r["weights_tried"])
    low, high = r["evidence"]["low"], r["evidence"]["high"]
    # Every hover margin at the safe end is <= 0 (verified), the peak at the unsafe end > 0; the peak's margin
    # is the last check of each list.
    assert low["weight_lb"] == lo and all(c["safe"] for c in low["checks"]) and len(low["checks"]) >= 8
    assert high["weight_lb"] == hi and not high["checks"][-1]["safe"] and high["checks"][-1]["margin"] > 0
    assert low["verdict"].startswith("safe") and high["verdict"].startswith("unsafe")


def test_aei_has_no_safe_weight_in_the_range(capsys):
    r = run(capsys, "--case", "aei", "--omega-min", "0.6", "--low", "11000", "--high", "15000")
    assert r["status"] == "unsafe_throughout" and r["weight_lb"] is None
    assert r["bracket_lb"] == [None, 11000.0] and r["weights_tried"] == [11000.0]
    assert not r["evidence"]["high"]["checks"][-1]["safe"]
