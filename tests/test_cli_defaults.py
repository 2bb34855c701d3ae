"""Defaults and help that say what hv does (issue 20): the Table 2 case as a preset of hv point, the weight at the
top of its JSON, each command's --help listing only the exit codes it can give, --case as the store says it."""

from __future__ import annotations

import json

import pytest
from helpers import run_main

from pipeline.cli.main import build_parser
from pipeline.errors import EXIT_MEANINGS
from pipeline.store.schema import LONG


def _sub(name: str):
    import argparse

    (sub,) = (a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_the_table2_preset_is_the_studys_own_case_and_options_given_beside_it_win():
    from pipeline.studies.tables import CASE, WEIGHT_LB

    args = build_parser().parse_args(["point", "--preset", "table2"])
    assert (args.case, args.weight, args.kappa, args.hc, args.vc, args.nodes, args.delay) == (
        CASE.case, WEIGHT_LB, CASE.kappa_deg, CASE.h_c_ft, CASE.V_c_kn, 11, 0.0)
    plain = build_parser().parse_args(["point"])
    assert plain.weight is None and plain.preset is None  # the config's weight, as the help says
    assert build_parser().parse_args(["point", "--weight", "13000", "--preset", "table2"]).weight == 13000
    assert build_parser().parse_args(["point", "--preset", "table2", "--kappa", "30"]).kappa == 30
    assert build_parser().parse_args(["point", "--preset", "table2", "--case", "aei"]).case == "aei"


def test_a_preset_hv_does_not_know_is_refused_in_one_line(capsys):
    code, out, err = run_main(["point", "--preset", "table9"], capsys)
    assert code == 2 and "--preset" in err and "table9" in err and out == ""


@pytest.mark.solver
def test_hv_point_json_starts_with_the_weight_and_the_case(capsys):
    code, out, err = run_main(["point", "--preset", "table2", "--no-refine", "--json"], capsys)
    assert code == 0, err
    result = json.loads(out)
    assert list(result)[:3] == ["weight_lb", "case", "preset"]
    assert result["weight_lb"] == 14000 and result["case"] == "oei" and result["preset"] == "table2"
    assert result["conditions"]["weight_lb"] == 14000 and result["status"] == "verified"


def _epilog_codes(name: str) -> set[int]:
    text = " ".join((_sub(name).epilog or "").split())
    return {code for code, meaning in EXIT_MEANINGS.items() if f"{code} {' '.join(meaning.split())}" in text}


def test_each_commands_help_lists_the_exit_codes_it_can_give():
    run = _sub("run")
    options = {o for a in run._actions for o in a.option_strings}
    assert "--scheduler" not in options and "--fail-on" not in options
    assert _epilog_codes("run") == {0, 1, 2, 4, 130}  # no scheduler to miss, no --fail-on
    assert _epilog_codes("sweep") == set(EXIT_MEANINGS)  # --scheduler (3) and --fail-on (5) are sweep's
    assert 5 not in _epilog_codes("calibration-study")
    code, out, _ = _help("run")
    assert code == 0 and "3 no scheduler" not in out and "--fail-on" not in out


def _help(name):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as exc:
        build_parser().parse_args([name, "--help"])
    return exc.value.code, buf.getvalue(), ""


def test_case_help_says_what_the_store_says():
    meanings = [part.split(": ", 1)[1] for part in LONG["case"].split("(", 1)[1].rstrip(")").split(", ")]
    assert meanings == ["one engine inoperative", "all engines inoperative"]
    for name in ("point", "margin", "safe-weight", "wat"):
        (action,) = [a for a in _sub(name)._actions if "--case" in a.option_strings]
        for meaning in meanings:
            assert meaning in action.help, (name, action.help)
