"""The report's record of the figures it drew (figures.json beside report.md): a figure whose inputs are those it
was drawn from, and whose files are still the bytes written then, is not drawn again.

A figure is a pure function of its inputs: the store's points as they are (its attributes and every per-point
array; landings drawn from stored trajectories, where the characteristic points could not be solved, are drawn
every time), the derived group it draws (its content digest), what the figure picks of them, and the code that
draws (this package's and the model's sources, matplotlib's version and settings). The sha256 of those is the
figure's key. Where the key and every file's sha256 match the record, the files are kept as they are: they are
the bytes the same drawing would write again (figures are saved without timestamps, pipeline/report/figures.py).
Anything else, a missing, edited or foreign file among them, is drawn again. The record is JSON read as data
only.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.derived import content_digest
from pipeline.report.records import read_records, write_records

RECORD_FILE = "figures.json"
RECORD_VERSION = 1


@lru_cache(maxsize=1)
def code_key() -> str:
    """sha256 of what draws: the sources of pipeline/ and model/, matplotlib's version and its settings."""
    import matplotlib

    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha256(f"matplotlib {matplotlib.__version__}\n".encode())
    digest.update(json.dumps({k: str(v) for k, v in sorted(matplotlib.rcParams.items())}).encode())
    for package in ("pipeline", "model"):
        for path in sorted((root / package).rglob("*.py")):
            digest.update(f"{path.relative_to(root)}\n".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def store_key(ds: xr.Dataset, bds: xr.Dataset | None = None) -> str:
    """sha256 of a store as its figures see it: its attributes (not the run log: a rerun that solves nothing
    appends to it), every per-point array with its attributes (not the per-node trajectories) and its boundary
    group's content."""
    digest = hashlib.sha256()
    digest.update(json.dumps({k: str(v) for k, v in ds.attrs.items() if k not in ("runs", "created")},
                             sort_keys=True).encode())
    points = [n for n in ds.variables if "node" not in ds[n].dims]
    digest.update(json.dumps({n: {k: str(v) for k, v in ds[n].attrs.items()} for n in points}, sort_keys=True).encode())
    digest.update(content_digest(ds[[n for n in points if n not in ds.dims]]).encode())
    if bds is not None:  # its values as drawn (a stored group's own digest may cover more than is read)
        digest.update(content_digest(bds).encode())
    return digest.hexdigest()


def _file_sha(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class DrawnFigures:
    """The figures.json record of one report directory: `figure` draws a figure unless its record is current."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out / RECORD_FILE
        self._new: dict[str, dict] = {}
        self._stores: dict[str, str] = {}
        self.kept = self.drawn = 0
        self._old = read_records(self.path, RECORD_VERSION, "figures", _valid)  # {}: every figure drawn again

    def store(self, name: str, ds: xr.Dataset, bds: xr.Dataset | None = None) -> str:
        """store_key of the report's store `name` (computed once per report)."""
        if name not in self._stores:
            self._stores[name] = store_key(ds, bds)
        return self._stores[name]

    def figure(self, name: str, inputs: Mapping, draw: Callable[[], Sequence[Path]]) -> list[Path]:
        """The figure `name`'s files: kept where the record says they were drawn from these `inputs` (plain data)
        and are unchanged, else drawn now by `draw` (which returns the files it wrote)."""
        key = hashlib.sha256(json.dumps({"name": name, "inputs": inputs, "code": code_key()}, sort_keys=True,
                                        default=_plain).encode()).hexdigest()
        old = self._old.get(name)
        if old is not None and old["key"] == key and all(
                _file_sha(self.out / f) == sha for f, sha in old["files"].items()):
            self._new[name] = old
            self.kept += 1
            return [self.out / f for f in old["files"]]
        paths = [Path(p) for p in draw()]
        self.drawn += 1
        files = {}
        for p in paths:
            try:
                rel = p.resolve().relative_to(self.out.resolve()).as_posix()
            except ValueError:
                return paths  # a file outside the report directory: not recorded, drawn every time
            files[rel] = _file_sha(p)
        if all(files.values()):
            self._new[name] = {"key": key, "files": files}
        return paths

    def save(self) -> None:
        """Write the record of this report's figures (only those: a figure no longer drawn leaves it)."""
        write_records(self.path, RECORD_VERSION, "figures", self._new)


def _valid(record) -> bool:
    return (isinstance(record, dict) and isinstance(record.get("key"), str) and isinstance(record.get("files"), dict)
            and bool(record["files"]) and all(isinstance(f, str) and isinstance(s, str) and "/" not in f
                                              and not f.startswith(".") for f, s in record["files"].items()))


def _plain(value):
    """JSON for the numbers of a selection (numpy scalars)."""
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
