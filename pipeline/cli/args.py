"""Command-line input checked before anything runs: numbers within physical ranges, paths that can be written,
and argparse's own errors on one line. Every refusal is one line naming the option, and exit code 2."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from pipeline.errors import UsageError
from pipeline.limits import LIMITS

# argparse destination -> its limit, wherever the option appears (None values are "not given").
OPTION_LIMITS = {
    "weight": "weight_lb", "low": "weight_lb", "high": "weight_lb", "nacelle": "nacelle_deg",
    "kappa": "kappa_deg", "hc": "h_c_ft", "vc": "V_c_kn", "delay": "delay_s", "rate_scale": "rate_scale",
    "tf_max": "tf_max_s", "omega_min": "omega_min", "nodes": "nodes", "delay_nodes": "delay_nodes",
    "workers": "workers", "connect_timeout": "timeout_s", "tolerance": "tolerance_lb", "speed": "speed_kn",
    "height": "height_ft", "wheel_height_ft": "wheel_height_ft",
}

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def option_name(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_number(option: str, value: float, limit: str) -> float:
    """value if it lies within LIMITS[limit]; UsageError naming the option otherwise."""
    problem = LIMITS[limit].problem(value)
    if problem:
        raise UsageError(f"{option} {value:g}: {problem}")
    return value


def numbers(text: str, option: str, limit: str) -> list[float]:
    """A comma-separated list of numbers, each within LIMITS[limit]."""
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"{option} {text}: expected comma-separated numbers") from None
    if not values:
        raise UsageError(f"{option}: empty list")
    for v in values:
        check_number(option, v, limit)
    return values


def nacelle_at_failure(text: str, option: str = "--nacelle-at-failure") -> float | None:
    """A nacelle angle in degrees, or None for 'free'."""
    if text.strip().lower() == "free":
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option} {text}: expected an angle in deg or 'free'") from None
    return check_number(option, value, "nacelle_deg")


def _writable(path: Path) -> bool:
    # access(2) also answers for a read-only file system; root passes mode bits, as its writes would.
    return os.access(path, os.W_OK | os.X_OK)


def _existing_ancestor(path: Path) -> Path:
    return next(p for p in (path, *path.parents) if p.exists())


def _path(text: str, option: str) -> Path:
    """A path the file system can take and a log line can show: printable, no component over 255 bytes."""
    if not text.isprintable() or any(len(part.encode()) > 255 for part in Path(text).parts):
        raise UsageError(f"{option} {text!r}: a name with control characters or a component over 255 bytes")
    return Path(text)


def output_dir(text: str, option: str) -> Path:
    """A directory to write into: existing and writable, or creatable (its nearest existing ancestor is a
    writable directory)."""
    path = _path(text, option)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text}: exists and is not a directory")
    base = _existing_ancestor(path.absolute())
    if not base.is_dir():
        raise UsageError(f"{option} {text}: {base} is not a directory")
    if not _writable(base):
        raise UsageError(f"{option} {text}: {base} is not writable")
    return path


def output_file(text: str, option: str, suffixes: tuple[str, ...] = ()) -> Path:
    """A file to write: not a directory, with one of `suffixes` (if given), in a writable directory that
    exists or can be made."""
    path = _path(text, option)
    if path.is_dir():
        example = f", e.g. {path / ('out' + (suffixes[0] if suffixes else '.txt'))}"
        raise UsageError(f"{option} {text}: is a directory; name the file to write{example}")
    if suffixes and path.suffix.lower() not in suffixes:
        raise UsageError(f"{option} {text}: name a {', '.join(suffixes)} file (the suffix sets the format)")
    base = _existing_ancestor(path.absolute().parent)
    if not base.is_dir():
        raise UsageError(f"{option} {text}: {base} is not a directory")
    if not _writable(base) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"{option} {text}: {path if path.exists() else base} is not writable")
    return path


def store_path(text: str, option: str = "--store", write: bool = True) -> Path:
    """A Zarr store to create or resume: a directory if it exists; its parent exists (a mistyped path creates
    no tree of directories) and, to write, is writable (the lock file goes beside the store)."""
    path = _path(text, option)
    if path.is_symlink() and not path.exists():  # creating the store through it would fail after the solves
        raise UsageError(f"{option} {text}: a symbolic link to nothing ({os.readlink(path)})")
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text}: exists and is not a directory (a Zarr store is one)")
    parent = path.absolute().parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise UsageError(f"{option} {text}: the directory {parent} {what}")
    # Imported here: zarr is 0.2 s of each worker's start, and every worker imports this module (multiprocessing's
    # spawn runs the hv script, which imports pipeline.cli.main, as __mp_main__).
    from pipeline.store.integrity import store_containing

    outer = store_containing(path)
    if outer is not None:
        raise UsageError(f"{option} {text}: lies inside the sweep store {outer} (its writes would damage that"
                         " store); use a path outside it")
    if write and not (_writable(parent) and (not path.exists() or _writable(path))):
        raise UsageError(f"{option} {text}: {parent if not path.exists() or not _writable(parent) else path}"
                         f" is not writable (the store and its lock file {path.name}.lock are written there)")
    return path


# (command, destination) -> the check of a path option; the files read (specs, configs) are checked by their
# loaders, which name the file and the key.
def _path_checks(args) -> list:
    dry = getattr(args, "dry_run", False)
    return [
        (("run", "out"), lambda v: output_dir(v, "--out")),
        (("report", "out"), lambda v: output_dir(v, "--out")),
        (("reproduce", "out"), lambda v: output_dir(v, "--out")),
        (("tables", "csv"), lambda v: output_dir(v, "--csv")),
        (("sweep", "store"), lambda v: store_path(v, "--store", write=not dry)),
        (("fits-figure", "out"), lambda v: output_file(v, "--out", FIGURE_SUFFIXES)),
        (("calibration-study", "out"), lambda v: output_file(v, "--out")),
    ]


def check_args(args: argparse.Namespace) -> None:
    """Every number and output path of a parsed command line, before anything is loaded, solved or written."""
    for dest, limit in OPTION_LIMITS.items():
        value = getattr(args, dest, None)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            check_number(option_name(dest), value, limit)
    if getattr(args, "command", None) == "trim":
        numbers(args.speeds, "--speeds", "speed_kn")
    if getattr(args, "command", None) == "point":
        nacelle_at_failure(args.nacelle_at_failure)
    for (command, dest), check in _path_checks(args):
        if getattr(args, "command", None) == command and getattr(args, dest, None) is not None:
            check(getattr(args, dest))


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help with every option's default shown (unless its text already says it), epilogs kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        # identity, not equality: a default of 0 or 0.0 is shown (0 == False)
        unset = default is None or default is False or default is argparse.SUPPRESS
        if action.option_strings and not unset and "default" not in text and action.nargs != 0:
            text += " (default: %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (not the usage block), exit code 2, and defaults shown in --help."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
