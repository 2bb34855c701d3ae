"""The README's command table against the options `hv` knows, both ways, so that neither goes stale."""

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


def commands_section() -> list[str]:
    text = (ROOT / "README.md").read_text()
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
