"""Orchestration: the command line, sweeps over Dask, result stores and reports (no aerodynamics here)."""
