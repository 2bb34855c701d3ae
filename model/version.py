"""The model's code fingerprint: a hash of the sources and fitted data that determine every solve."""

from __future__ import annotations

import hashlib
from functools import lru_cache

from model.paths import AERO_FITS_JSON, CONFIG_DIR, ROOT


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 over model/**/*.py and the aerodynamic fits (hex). Any edit to either makes stored results stale."""
    digest = hashlib.sha256()
    # Each file under the name it has in a checkout, wherever configs/ lives (model/configs in a wheel), so a
    # checkout and an installed wheel of the same code agree (workers and client may be installed either way).
    named = [(str(p.relative_to(ROOT)), p) for p in sorted((ROOT / "model").rglob("*.py"))]
    named.append((f"configs/{AERO_FITS_JSON.relative_to(CONFIG_DIR)}", AERO_FITS_JSON))
    for name, path in named:
        digest.update(name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
