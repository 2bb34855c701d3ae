"""Analysis of stores (plain xarray, no Dask): boundaries, quality flags, membership, bands."""
