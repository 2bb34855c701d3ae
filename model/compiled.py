"""SX functions as C in a shared library, compiled once per machine and cached on disk by source hash."""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import threading
from pathlib import Path

import casadi as ca


def cache_dir() -> Path:
    """Compiled libraries live here (HV_CACHE_DIR, else ~/.cache/tiltrotor-hv), keyed by their source's hash."""
    return Path(os.environ.get("HV_CACHE_DIR", Path.home() / ".cache" / "tiltrotor-hv"))


def compile_functions(functions: tuple[ca.Function, ...],
                      flags: tuple[str, ...] = ("-O1",)) -> tuple[ca.Function, ...]:
    """The functions as C in one shared library, built at most once per machine: the library's name is the
    hash of its source and flags, so any change to the model makes a new one and a process reuses an old one.
    -O1: compiles in seconds and runs within a few percent of -O2 here."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("hv_lib.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        source = Path(tmp, "hv_lib.c").read_bytes()
        key = hashlib.sha256(source + " ".join(flags).encode()).hexdigest()[:16]
        lib = cache_dir() / f"hv_lib_{key}.so"
        if not lib.exists():
            lib.parent.mkdir(parents=True, exist_ok=True)
            c_file = Path(tmp, "hv_lib.c")
            # Workers (processes or threads) compiling at once each write their own file, then rename it:
            # nobody loads half a library.
            partial = lib.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
            subprocess.run(["gcc", "-shared", "-fPIC", *flags, str(c_file), "-o", str(partial)], check=True,
                           capture_output=True)
            os.replace(partial, lib)
    return tuple(ca.external(f.name(), str(lib)) for f in functions)


def compiled_or_interpreted(functions: tuple[ca.Function, ...]) -> tuple[ca.Function, ...]:
    """Compiled where gcc works; else the functions themselves (same values on the SX virtual machine).
    HV_COMPILE=0 turns compilation off."""
    if os.environ.get("HV_COMPILE", "1") != "0":
        try:
            return compile_functions(functions)
        except (OSError, subprocess.CalledProcessError, RuntimeError):
            pass  # no compiler, or it failed: slower, not wrong
    return functions
