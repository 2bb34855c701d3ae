"""The command table (docs/commands.md, linked from the README) against the options `hv` knows, both ways, and the
README's two commands against CI, so that neither goes stale."""

from __future__ import annotations

import argparse
import re

import pytest

from model.paths import ROOT
from pipeline.cli.main import build_parser

OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"}


COMMANDS_PAGE = ROOT / "docs" / "commands.md"


def commands_section() -> list[str]:
    text = COMMANDS_PAGE.read_text()
    section = text[text.index("## Commands"):]
    return section[:section.index("\n## ", 3)].splitlines()


def rows() -> dict[str, str]:
    """Command name -> its table row."""
    out = {}
    for line in commands_section():
        m = re.match(r"\| `hv ([a-z-]+)", line)
        if m:
            out[m.group(1)] = line
    return out


def mentions(line: str, command: str) -> bool:
    """The line names the command in backticks: `hv point`, `point` in a list of commands."""
    return f"`hv {command}`" in line or f"`{command}`" in line


@pytest.mark.parametrize("command", sorted(subcommands()))
def test_every_option_of_every_command_is_in_the_readme(command):
    row = rows().get(command)
    assert row is not None, f"hv {command} has no row in the README's command table"
    prose = [ln for ln in commands_section() if not ln.startswith("|") and mentions(ln, command)]
    # A list of commands may run over lines: a sentence's options count for every command it names.
    paragraphs = "\n".join(commands_section()).split("\n\n")
    prose += [p for p in paragraphs if not p.startswith("|") and mentions(p, command)]
    documented = set(OPTION.findall(row)) | {o for ln in prose for o in OPTION.findall(ln)}
    missing = sorted(options(subcommands()[command]) - documented)
    assert not missing, f"hv {command}: {missing} not in the README"


@pytest.mark.parametrize("command", sorted(rows()))
def test_the_readme_names_no_option_hv_does_not_know(command):
    if command == "--version":
        return
    assert command in subcommands(), f"README row for hv {command}, which does not exist"
    unknown = sorted(set(OPTION.findall(rows()[command])) - options(subcommands()[command]))
    assert not unknown, f"hv {command}: the README shows {unknown}"


def test_version_is_documented_and_known():
    assert "--version" in options(build_parser())
    assert any("`hv --version`" in ln for ln in commands_section())


def test_every_option_with_a_default_shows_it_in_help():
    from pipeline.cli.args import HelpFormatter

    for name, parser in subcommands().items():
        formatter = HelpFormatter(prog=f"hv {name}")
        for action in parser._actions:
            unset = action.default is None or action.default is False or action.default is argparse.SUPPRESS
            if not action.option_strings or unset:
                continue
            assert action.help, f"hv {name} {action.option_strings[0]}: no help (so no default shown)"
            assert "default" in formatter._expand_help(action), f"hv {name} {action.option_strings[0]}"


# `[--opt VALUE]` in a row's usage, or `[--a 1 --b 2]`, or `[--a 1 | --b 2]`: VALUE is a default shown, unless
# it is a placeholder (upper case: N, ADDR, HOST:PORT, NAME=VALUE).
BRACKET = re.compile(r"\[([^\]]+)\]")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_:=]*$")


def shown_defaults() -> list[tuple[str, str, str]]:
    """(command, option, value) for every default the README's command table shows."""
    out = []
    for command, row in rows().items():
        usage = row.split("` |")[0]
        for group in BRACKET.findall(usage):
            parts = [part.split() for part in re.split(r"\s*\\?\|\s*", group)]  # --oat-c 15 | --isa-dev-c 0
            if any(not tokens[0].startswith("--") for tokens in parts):  # `--which 2|3|all`: choices, no default
                continue
            for tokens in parts:
                for option, value in zip(tokens, tokens[1:] + [""]):
                    if option.startswith("--") and value and not value.startswith("--") \
                            and not PLACEHOLDER.match(value):
                        out.append((command, option, value))
    return out


def effective_default(command: str, option: str):
    """What `hv COMMAND` uses when OPTION is not given: argparse's default, or where that is None (resolved
    later), the value the command resolves it to, as its help says ("the config's weight_lb", "default 0")."""
    from model.atmosphere import Ambient
    from model.params import load_vehicle
    from pipeline.studies.targets import paper_targets

    (action,) = [a for a in subcommands()[command]._actions if option in a.option_strings]
    if action.default is not None:
        return action.default
    vehicle, air = load_vehicle(), Ambient()
    resolved = {"--pressure-altitude-ft": ("default 0", air.pressure_altitude_ft),
                "--oat-c": ("the ISA day", air.oat_c),
                "--isa-dev-c": ("", air.isa_dev_c),
                "--omega-min": ("the config", vehicle["Omega_bar_min"])}
    if option == "--weight":
        resolved["--weight"] = (("default 13,000", paper_targets()["table1"]["weight_lb"]) if command == "run"
                                else ("the config's weight_lb", vehicle["weight_lb"]))
    if option not in resolved:
        return None  # no default: the README shows an example value
    said, value = resolved[option]
    assert said in " ".join((action.help or "").split()), (command, option, action.help)
    return value


def same(shown: str, default) -> bool:
    if isinstance(default, bool) or default is None:
        return False
    if isinstance(default, (int, float)):
        return float(shown.replace(",", "")) == float(default)
    try:  # a comma-separated list of numbers, as --speeds takes it
        return [float(x) for x in shown.split(",")] == [float(x) for x in str(default).split(",")]
    except ValueError:
        return shown == str(default)


# Where the README's command table shows a default that is not hv's (the README is not this test's to edit).
# (command, option) -> why the README's shown default is not hv's (an expected failure until the README is mended)
README_DISAGREES: dict[tuple[str, str], str] = {}


def _default_cases():
    for command, option, value in shown_defaults():
        marks = ()
        if (command, option) in README_DISAGREES:
            marks = pytest.mark.xfail(strict=True, reason=README_DISAGREES[command, option])
        yield pytest.param(command, option, value, id=f"{command} {option} {value}", marks=marks)


def test_the_readme_shows_defaults_at_all():
    shown = shown_defaults()
    assert len(shown) >= 30 and ("trim", "--nacelle", "90") in shown and ("wat", "--tolerance", "25") in shown


@pytest.mark.parametrize("command, option, value", list(_default_cases()))
def test_a_default_the_readme_shows_is_the_default_hv_uses(command, option, value):
    default = effective_default(command, option)
    assert same(value, default), f"README: hv {command} [{option} {value}]; hv's default: {default!r}"


def _commands() -> list[str]:
    """The command lines of the README's "The two commands" section."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## The two commands"):]
    section = section[:section.index("\n## ", 3)]
    return [ln for ln in section.splitlines() if ln.startswith("python3.11 -m venv")]


def test_ci_runs_the_readmes_test_command_verbatim_and_both_install_from_the_lock():
    main_job, tests = _commands()
    assert "hv run" in main_job and "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in [ln.strip() for ln in ci]
    for line in (main_job, tests):
        assert "-r requirements.lock" in line
    assert (ROOT / "requirements.lock").is_file()
