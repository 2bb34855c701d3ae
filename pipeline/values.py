"""Values read from stores as plain Python: scalars, JSON-ready values, and the codes of a flag variable."""

from __future__ import annotations

import numpy as np
import xarray as xr

from pipeline.errors import AnalysisError


def plain(value):
    """numpy scalars, 0-d arrays and 0-d DataArrays as int, float, bool or str; anything else as it is
    (non-finite floats stay: a table shows them as NaN)."""
    if getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        value = value.item()
    return str(value) if isinstance(value, np.str_) else value


def json_value(value):
    """plain(value) for JSON: non-finite floats as None (null), numbers as float or int, the rest as text."""
    value = plain(np.asarray(value) if np.ndim(value) == 0 else value)
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    return str(value)


def flag_codes(var: xr.DataArray, kind: str = "flag_values") -> dict[str, int]:
    """A CF flag variable's names and codes (`flag_meanings` with `flag_values`, or `flag_masks` for bits)."""
    try:
        names = str(var.attrs["flag_meanings"]).split()
        values = [int(v) for v in np.atleast_1d(var.attrs[kind])]
    except KeyError as exc:
        raise AnalysisError(f"'{var.name}' has no {exc.args[0]} attribute: not a sweep store's variable") from None
    return dict(zip(names, values))
