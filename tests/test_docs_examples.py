"""Every code block of the README and docs/ checked as a reader would use it (issue 20): Python blocks run against
the main job's real store, every `hv` command line of a shell block parses with hv's own parser, every pytest
marker expression names declared markers, and the YAML spec example is a valid sweep spec."""

from __future__ import annotations

import re
import shlex
import shutil
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from model.paths import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[A-Za-z0-9_+-]*)[ \t]*$")


@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    lang: str
    code: str

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, dedented (a block inside a list item is indented)."""
    out, lines, i = [], page.read_text().splitlines(), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start, indent = i, m.group("indent")
        i += 1
        body = []
        while i < len(lines) and lines[i].rstrip() != f"{indent}```":
            body.append(lines[i])
            i += 1
        assert i < len(lines), f"{page}:{start + 1}: a code block that is never closed"
        out.append(Block(page, start + 1, m.group("lang"), textwrap.dedent("\n".join(body)) + "\n"))
        i += 1
    return out


ALL = [b for p in PAGES for b in blocks(p)]
PYTHON = [b for b in ALL if b.lang == "python"]
SHELL = [b for b in ALL if b.lang in ("bash", "sh", "shell", "cron")]


def shell_commands(code: str) -> list[list[str]]:
    """The simple commands of a shell block: continuation lines joined, comments and `#SBATCH` lines dropped, each
    line split at `&&`, `;` and `|` and at redirections; a cron line loses its five time fields."""
    text = re.sub(r"\\\n", " ", code)
    out = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        tokens = shlex.split(line, comments=True)
        if len(tokens) > 5 and all(re.fullmatch(r"[\d*/,-]+", t) for t in tokens[:5]):
            tokens = tokens[5:]  # a crontab line: minute hour day month weekday
        command: list[str] = []
        for tok in tokens:
            if tok in ("&&", ";", "|", "||") or tok.startswith((">", "2>")):
                if command:
                    out.append(command)
                command = [] if tok in ("&&", ";", "|", "||") else [">"]
                continue
            if command[:1] != [">"]:
                command.append(tok)
        if command and command[:1] != [">"]:
            out.append(command)
    return out


def hv_invocations() -> list[tuple[str, list[str]]]:
    """(block name, hv's arguments) for every hv command line of every shell block."""
    out = []
    for b in SHELL:
        for cmd in shell_commands(b.code):
            if cmd and Path(cmd[0]).name == "hv":
                out.append((b.name, cmd[1:]))
    return out


def test_the_pages_have_the_blocks_this_test_runs():
    assert len(PYTHON) >= 3, [b.name for b in PYTHON]  # the README's, docs/store.md's and docs/python.md's
    assert len(hv_invocations()) >= 10
    unknown = sorted({b.lang for b in ALL} - {"python", "bash", "sh", "shell", "cron", "yaml", "text", ""})
    assert not unknown, f"code blocks in a language this test does not check: {unknown}"


@pytest.mark.parametrize("where, argv", hv_invocations(), ids=[f"{w} hv {' '.join(a)[:40]}" for w, a in
                                                              hv_invocations()])
def test_every_hv_command_line_in_the_docs_parses(where, argv, capsys):
    from pipeline.cli.main import build_parser

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        if argv and argv[-1] in ("--help", "--version") and exc.code == 0:
            return
        pytest.fail(f"{where}: `hv {' '.join(argv)}` does not parse: {capsys.readouterr().err.strip()}")
    assert args.command == argv[0]


def test_every_pytest_marker_expression_in_the_docs_names_declared_markers():
    declared = {m.split(":")[0].strip() for m in
                tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["markers"]}
    seen = 0
    for b in SHELL:
        for cmd in shell_commands(b.code):
            rest = cmd[cmd.index("pytest") + 1:] if "pytest" in cmd else []  # `python -m pytest -m EXPR`
            if "-m" in rest:
                expression = rest[rest.index("-m") + 1]
                names = set(re.findall(r"[A-Za-z_]+", expression)) - {"and", "or", "not"}
                assert names <= declared, f"{b.name}: pytest -m {expression!r}: {sorted(names - declared)} undeclared"
                seen += 1
    assert seen >= 2


def test_the_spec_example_is_a_valid_sweep_spec(tmp_path):
    from model.paths import CONFIG_DIR
    from pipeline.sweep.spec import load_spec

    (yaml_block,) = [b for b in ALL if b.lang == "yaml" and b.page.name == "sweeps.md"]
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    shutil.copy(CONFIG_DIR / "xv15.yaml", tmp_path / "xv15.yaml")  # the example's `vehicle: ../xv15.yaml`
    (sweeps / "example.yaml").write_text(yaml_block.code)
    spec = load_spec(sweeps / "example.yaml")
    assert spec.name == "fig4_oei" and list(spec.axes.weight_lb) == [12000, 13000, 14000, 15000]


@pytest.fixture
def reader_dir(main_job_out, tmp_path, monkeypatch):
    """A directory as a reader has it after the main job: out/ (a copy: a block may write into the store)."""
    shutil.copytree(main_job_out, tmp_path / "out")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("block", PYTHON, ids=[b.name for b in PYTHON])
def test_every_python_block_runs_on_the_main_jobs_store(block, reader_dir):
    namespace: dict = {"__name__": "__docs__"}
    exec(compile(block.code, block.name, "exec"), namespace)  # noqa: S102 - the repository's own documentation


def test_the_readme_example_selects_the_verified_points_plots_them_and_opens_the_boundary(reader_dir):
    (block,) = [b for b in PYTHON if b.page.name == "README.md"]
    namespace: dict = {"__name__": "__docs__"}
    exec(compile(block.code, block.name, "exec"), namespace)  # noqa: S102
    ok, ax, bds = namespace["ok"], namespace["ax"], namespace["bds"]
    assert int(ok.h0_ft.notnull().sum()) == 9
    (line,) = ax.get_lines()
    assert list(line.get_xdata()) == list(ok.V0_kn.values) and list(line.get_ydata()) == list(ok.h0_ft.values)
    assert float(bds.knee_speed_kn.squeeze()) > 0 and float(bds.high_hover_ft.squeeze()) > 0


def test_the_notebook_example_answers_inside_as_hv_inside_does(reader_dir):
    from pipeline.analysis.membership import inside

    (block,) = [b for b in PYTHON if b.page.name == "python.md"]
    namespace: dict = {"__name__": "__docs__"}
    exec(compile(block.code, block.name, "exec"), namespace)  # noqa: S102
    got = [bool(x) for x in namespace["unsafe"]]
    want = [inside("out/quick.zarr", 14000, v, h).inside for v, h in zip(namespace["speeds"], namespace["heights"])]
    assert got == want == [True, True, False, False]
    assert (reader_dir / "hv_notebook.png").stat().st_size > 20_000


def test_the_readmes_next_steps_run_where_they_are_cheap(reader_dir, capsys):
    """The README's "What next" block, run as written in the directory the main job left, but for the report and
    the reproduction (minutes; their command lines parse above)."""
    import json

    from pipeline.cli.main import main

    (block,) = [b for b in SHELL if b.page.name == "README.md" and "hv inside" in b.code]
    ran = 0
    for cmd in shell_commands(block.code):
        if cmd[0] == "cp":
            shutil.copy(ROOT / cmd[1], reader_dir / cmd[2])
        elif Path(cmd[0]).name == "hv" and cmd[1] in ("inside", "sweep"):
            capsys.readouterr()
            assert main(cmd[1:]) == 0, cmd
            if cmd[1] == "inside":
                assert json.loads(capsys.readouterr().out)["inside"] is True
            ran += 1
    assert ran == 2 and not (reader_dir / "my.zarr").exists()  # a dry run creates nothing
