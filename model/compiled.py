"""SX functions as C in a shared library, compiled once per machine (in line, or in the background: Deferred) and
cached on disk by source hash."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np


def cache_dir() -> Path:
    """Compiled libraries live here (HV_CACHE_DIR, else ~/.cache/tiltrotor-hv), keyed by their source's hash."""
    return Path(os.environ.get("HV_CACHE_DIR", Path.home() / ".cache" / "tiltrotor-hv"))


def compile_functions(functions: tuple[ca.Function, ...], flags: tuple[str, ...] = ("-O1",),
                      key: str | None = None) -> tuple[ca.Function, ...]:
    """The functions as C in one shared library, built at most once per machine. -O1: compiles in seconds and
    runs within a few percent of -O2 here.

    Without `key` the library's name is the hash of its source and flags, so any change to the model makes a new
    one and a process reuses an old one; finding it costs generating the C (0.1-0.2 s a process for the node
    derivatives). With `key` (which must determine the functions, as Deferred's does) the name is the key's hash
    and a process that finds the library generates nothing; it is probed first (each function evaluated as C and
    on the SX virtual machine at one input: bitwise the same, else the source-hashed library is used)."""
    if key is not None:
        lib = keyed_library(functions, key, flags)
        if lib.exists():
            try:
                compiled = tuple(ca.external(f.name(), str(lib)) for f in functions)
            except RuntimeError:  # unreadable or foreign library
                compiled = None
            if compiled is not None and all(_same(f, c) for f, c in zip(functions, compiled)):
                return compiled
        else:
            with tempfile.TemporaryDirectory() as tmp:
                c_file = Path(tmp, "hv_lib.c")
                c_file.write_bytes(_source(functions))
                _gcc(c_file, lib, flags)
            return tuple(ca.external(f.name(), str(lib)) for f in functions)
    source = _source(functions)
    lib = cache_dir() / f"hv_lib_{hashlib.sha256(source + ' '.join(flags).encode()).hexdigest()[:16]}.so"
    if not lib.exists():
        with tempfile.TemporaryDirectory() as tmp:
            c_file = Path(tmp, "hv_lib.c")
            c_file.write_bytes(source)
            _gcc(c_file, lib, flags)
    return tuple(ca.external(f.name(), str(lib)) for f in functions)


def keyed_library(functions: tuple[ca.Function, ...], key: str, flags: tuple[str, ...] = ("-O1",)) -> Path:
    """Where compile_functions keeps the library of these functions under `key`."""
    digest = hashlib.sha256(f"{key} {' '.join(f.name() for f in functions)} {' '.join(flags)}".encode())
    return cache_dir() / f"hv_key_{digest.hexdigest()[:16]}.so"


def _same(f: ca.Function, compiled: ca.Function) -> bool:
    """Whether a library's function is the SX function: the same shapes, and the same outputs to the bit at one
    input of its own (uniform in [0.1, 1.1], a fixed seed)."""
    if (f.n_in(), f.n_out()) != (compiled.n_in(), compiled.n_out()) or any(
            f.sparsity_in(k) != compiled.sparsity_in(k) for k in range(f.n_in())):
        return False
    rng = np.random.default_rng(20261225)
    args = [rng.uniform(0.1, 1.1, f.nnz_in(k)) for k in range(f.n_in())]
    try:
        want, got = f.call(args), compiled.call(args)
    except RuntimeError:
        return False
    return all(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True) for a, b in zip(want, got))


def _gcc(c_file: Path, lib: Path, flags: tuple[str, ...]) -> None:
    """Compile in line. Workers (processes or threads) compiling at once each write their own file, then rename
    it: nobody loads half a library."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    partial = lib.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
    subprocess.run(["gcc", "-shared", "-fPIC", *flags, str(c_file), "-o", str(partial)], check=True,
                   capture_output=True)
    os.replace(partial, lib)


def compiled_or_interpreted(functions: tuple[ca.Function, ...], key: str | None = None) -> tuple[ca.Function, ...]:
    """Compiled where gcc works (named by `key` where given: compile_functions); else the functions themselves
    (same values on the SX virtual machine). HV_COMPILE=0 turns compilation off."""
    if os.environ.get("HV_COMPILE", "1") != "0":
        try:
            return compile_functions(functions, key=key)
        except (OSError, subprocess.CalledProcessError, RuntimeError):
            pass  # no compiler, or it failed: slower, not wrong
    return functions


class Deferred:
    """SX functions compiled in the background: until their library is built, a caller evaluates them on the SX
    virtual machine; then `ready()` gives the compiled ones. Both compute the same operations in the same order,
    so the values are the same to the last bit (the caller probes a library before it uses it: one that differs is
    rejected), and so a solve iterates the same whichever it runs on: nothing a solve returns depends on when the
    compiler finished. The compiler runs at the lowest CPU priority, detached (it finishes after the process that
    started it if need be), once per machine and library, one library at a time on a machine (a lock file holds
    the builder's PID). Made for functions whose C takes too long to compile in line (the per-structure derivative
    assembly: gcc -O1 takes 8-110 s and up to 1.3 GB, by mesh).

    The library is named by `key`, which must determine the functions (for the assembly: the library fingerprint,
    the model's graphs and the mesh, model.ocp.derivatives.model_key), so that a process finds it without building
    them: `build` makes the SX functions, called only when they are needed (to evaluate them, or to write the C
    source), at most once."""

    def __init__(self, key: str, build: Callable[[], tuple[ca.Function, ...]], names: tuple[str, ...],
                 flags: tuple[str, ...] = ("-O1",)):
        self.names = names
        self.flags = flags
        self._build = build
        self._sx: tuple[ca.Function, ...] | None = None
        self._compiled: tuple[ca.Function, ...] | None = None
        # HV_COMPILE=0, or no compiler: the SX functions, as before.
        self._given_up = os.environ.get("HV_COMPILE", "1") == "0" or shutil.which("gcc") is None
        self._started = False
        self._next_try = 0.0  # monotonic seconds
        digest = hashlib.sha256(f"{key} {' '.join(flags)}".encode()).hexdigest()[:16]
        self.lib = cache_dir() / f"hv_asm_{digest}.so"

    def sx(self) -> tuple[ca.Function, ...]:
        """The SX functions (built on first use)."""
        if self._sx is None:
            self._sx = self._build()
        return self._sx

    def ready(self) -> tuple[ca.Function, ...] | None:
        """The compiled functions once their library exists; else None (and the library's build is started, if
        no other build is running)."""
        if self._compiled is not None or self._given_up:
            return self._compiled
        if not self.lib.exists():
            now = time.monotonic()
            if not self._started and now >= self._next_try:  # another build running: look again in a while
                self._started = self._start()
                self._next_try = now + 30.0
            return None
        try:
            self._compiled = tuple(ca.external(name, str(self.lib)) for name in self.names)
        except RuntimeError:  # unreadable or foreign library: the SX functions stay
            self.reject()
        return self._compiled

    def reject(self) -> None:
        """The library disagrees with the SX functions (found by the caller's probe): never use it."""
        self._compiled = None
        self._given_up = True

    def _start(self) -> bool:
        """Start the library's build unless another build is running on this machine (one at a time: the largest
        takes 1.3 GB and two minutes of a core). True when it was started."""
        lib = self.lib
        lock = cache_dir() / "hv_asm.building"  # holds the building shell's PID; it removes the file when done
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
            if _held(lock):
                return False
            lock.unlink(missing_ok=True)  # a dead builder's
            os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except OSError:  # another process took it first, or no writable cache
            return False
        c_file = lib.with_suffix(f".{os.getpid()}.c")
        partial = lib.with_suffix(f".{os.getpid()}.tmp")
        nice = ["nice", "-n", "19"] if shutil.which("nice") else []
        # A session of its own (the compiler outlives a Ctrl-C of the sweep) is, on Linux, a scheduling group of its
        # own, where nice alone does not lower its share against the workers: its group is niced too.
        script = '(echo 19 > /proc/$$/autogroup) 2>/dev/null; echo $$ > "$4"; c="$1"; p="$2"; l="$3"; k="$4"; ' \
                 'shift 4; gcc -shared -fPIC "$@" "$c" -o "$p" && mv -f "$p" "$l"; rm -f "$c" "$p" "$k"'
        try:
            c_file.write_bytes(_source(self.sx()))
            subprocess.Popen([*nice, "sh", "-c", script, "sh", str(c_file), str(partial), str(lib), str(lock),
                              *self.flags], start_new_session=True, stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except OSError:  # no shell or compiler: the SX functions stay
            self._given_up = True
            for f in (c_file, lock):
                f.unlink(missing_ok=True)
            return False
        return True

    def wait(self, timeout_s: float = 600.0) -> tuple[ca.Function, ...] | None:
        """ready(), polled until the background build is done or `timeout_s` passes (tests and tools)."""
        end = time.monotonic() + timeout_s
        while (out := self.ready()) is None and not self._given_up and time.monotonic() < end:
            time.sleep(0.2)
        return out

    def build_now(self) -> tuple[ca.Function, ...] | None:
        """The library built now, in this process and at its priority, unless it exists; then ready()."""
        if self._given_up or self.lib.exists():
            return self.ready()
        with tempfile.TemporaryDirectory() as tmp:
            c_file = Path(tmp, "hv_lib.c")
            c_file.write_bytes(_source(self.sx()))
            _gcc(c_file, self.lib, self.flags)
        return self.ready()


def _held(lock: Path) -> bool:
    """Whether a build holds the lock: its PID (written by the builder) is alive and running, or it was taken a
    moment ago and its PID is not written yet; a lock older than two hours is stale either way. A builder that is
    stopped (SIGSTOP: a suspended sweep's children are) or a zombie (killed, not yet reaped) builds nothing, so it
    holds nothing, and another process starts the next build. If the stopped one resumes, two builds run at once
    for a while (its end also removes the newer lock). That only costs CPU: each build writes its own files and
    renames the library into place, so nothing half-built is ever loaded."""
    try:
        age = time.time() - lock.stat().st_mtime
        text = lock.read_text().strip()
    except OSError:
        return False
    if age > 7200:
        return False
    if not text:
        return age < 60
    try:
        pid = int(text)
        os.kill(pid, 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return _process_state(pid) not in ("T", "t", "Z", "X")


def _process_state(pid: int) -> str:
    """The process's state letter from /proc (R, S, D, T, Z, ...); '' where /proc does not say (not Linux)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat[stat.rfind(")") + 2:][:1]  # the command name, in parentheses, may itself hold spaces


def _source(functions: tuple[ca.Function, ...]) -> bytes:
    """The functions' C, as CasADi generates it."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("hv_lib.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return Path(tmp, "hv_lib.c").read_bytes()
