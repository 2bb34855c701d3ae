"""A store read as CF says: flag_values and flag_masks in their own variable's type, ready for CF tools and netCDF."""

from __future__ import annotations

import numpy as np
import xarray as xr

FLAG_ATTRS = ("flag_values", "flag_masks")


def typed_flags(ds: xr.Dataset) -> xr.Dataset:
    """The dataset with every flag_values / flag_masks attribute as an array of its variable's dtype.

    Zarr keeps attributes as JSON, which has no integer types: the int8 codes the layout writes read back as a
    list of Python ints, and a netCDF export would store them as int32 or int64 beside an int8 variable, which
    CF (section 3.5) does not allow. The values are unchanged; a copy is returned, the store is not touched."""
    out = ds.copy()
    for name, var in out.variables.items():
        for attr in FLAG_ATTRS:
            if attr in var.attrs and var.dtype.kind in "iu":
                values = np.asarray(var.attrs[attr])
                if values.size and not np.array_equal(values.astype(var.dtype), values):
                    raise ValueError(f"{name}: {attr} {values.tolist()} do not fit its dtype {var.dtype}")
                out[name].attrs[attr] = values.astype(var.dtype)
    return out
