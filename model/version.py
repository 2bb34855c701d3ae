"""The model's code fingerprint: a hash of the sources and fitted data that determine every solve."""

from __future__ import annotations

import hashlib
from functools import lru_cache

from model.paths import AERO_FITS_JSON, ROOT


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 over model/**/*.py and the aerodynamic fits (hex). Any edit to either makes stored results stale."""
    digest = hashlib.sha256()
    files = sorted((ROOT / "model").rglob("*.py")) + [AERO_FITS_JSON]
    for path in files:
        digest.update(str(path.relative_to(ROOT)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
