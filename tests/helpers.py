"""What many test files share: the cheap real-solver settings of a test sweep spec, `hv` as a subprocess (the
installed entry point or `python -m`), `hv` in this process (the real `main`), and writing a spec file."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

# The installed console script of this environment (pyproject's [project.scripts]), beside the interpreter.
HV = Path(sys.executable).parent / "hv"

# The cheapest real IPOPT solves a sweep spec can ask for: the 11-node mesh only (no refinement beyond it, no
# coarse pass first), one cold start. Tests add what their case needs (cheap_solver(max_iter=150, ...)).
CHEAP_SOLVER = {"max_nodes": 11, "coarse_first": False, "multistart": False, "tf_guesses_s": [4.0]}


def cheap_solver(**overrides) -> dict:
    """The `solver` section of a test spec: CHEAP_SOLVER with `overrides` (a fresh dict each call)."""
    return {**CHEAP_SOLVER, "tf_guesses_s": list(CHEAP_SOLVER["tf_guesses_s"]), **overrides}


def write_spec(path: Path, spec: dict) -> Path:
    path.write_text(yaml.safe_dump(spec))
    return path


def hv(*args, timeout: float = 300, installed: bool = False, cwd: Path | None = None,
       env: dict | None = None, check: bool = False) -> subprocess.CompletedProcess:
    """`hv ARGS` in a process of its own: the installed script (installed=True) or `python -m
    pipeline.cli.main`; text output captured. env: variables added to this process's environment."""
    command = [str(HV)] if installed else [sys.executable, "-m", "pipeline.cli.main"]
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          check=check, cwd=cwd, env=None if env is None else os.environ | env)


def hv_command(installed: bool = False) -> list[str]:
    """The argv prefix hv() runs (for Popen: a sweep to interrupt, to kill)."""
    return [str(HV)] if installed else [sys.executable, "-m", "pipeline.cli.main"]


def run_main(argv, capsys) -> tuple[int, str, str]:
    """The real `hv` entry point in this process (pipeline.cli.main.main): exit code, stdout, stderr. argparse's
    own errors and --help exit through SystemExit; its code is the exit code."""
    from pipeline.cli.main import main

    capsys.readouterr()  # what came before is not this command's
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
