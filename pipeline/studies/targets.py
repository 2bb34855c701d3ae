"""The published results (configs/paper_targets.yaml) that reports print beside ours."""

from __future__ import annotations

from functools import lru_cache

from model.paths import PAPER_TARGETS
from model.yamlfile import read_yaml


@lru_cache(maxsize=1)
def paper_targets() -> dict:
    return read_yaml(PAPER_TARGETS)


def row_at(table: str, key: str, value: float) -> dict | None:
    """The row of a target table whose `key` equals value (None when the paper has no such row)."""
    for row in paper_targets()[table]["rows"]:
        if abs(row[key] - value) < 1e-9:
            return row
    return None
