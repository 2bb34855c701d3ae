"""A report's versioned JSON records beside report.md (landings.json, figures.json): read as data only, written
atomically."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path


def read_records(path: Path, version: int, field: str, valid: Callable[[object], bool]) -> dict[str, dict]:
    """The records under `field` of a file written by write_records with this `version`, each kept only where
    `valid` says so; {} for a missing, unreadable, garbled or other-version file (its records are made again)."""
    try:
        data = json.loads(Path(path).read_text())
        if isinstance(data, dict) and data.get("version") == version:
            return {str(k): r for k, r in dict(data.get(field, {})).items() if valid(r)}
    except (OSError, ValueError, TypeError):
        pass
    return {}


def write_records(path: Path, version: int, field: str, records: Mapping[str, dict]) -> None:
    """The records as {"version", field: {key: record}} (keys sorted), atomically: a crash leaves the old file or
    the new one, never half of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"version": version, field: dict(sorted(records.items()))}, indent=1) + "\n")
    tmp.replace(path)
