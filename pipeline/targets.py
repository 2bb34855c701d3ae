"""The published results (configs/paper_targets.yaml) that reports print beside ours."""

from __future__ import annotations

from functools import lru_cache

import yaml

from model.paths import PAPER_TARGETS


@lru_cache(maxsize=1)
def paper_targets() -> dict:
    return yaml.safe_load(PAPER_TARGETS.read_text())


def row_at(table: str, key: str, value: float) -> dict | None:
    """The row of a target table whose `key` equals value (None when the paper has no such row)."""
    for row in paper_targets()[table]["rows"]:
        if abs(row[key] - value) < 1e-9:
            return row
    return None
