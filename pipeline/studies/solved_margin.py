"""The landing margin of one start solved for a ray store's diagram: the vehicle, case, mesh and delay the store
recorded for it (its spec and vehicle attributes, as `hv verify` rebuilds them)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from model.ocp.reference import margin_check
from pipeline.errors import AnalysisError
from pipeline.sweep.grid import Grid, recorded_grid


@dataclass
class SolvedMargin:
    """m at the start: > 0 unsafe, <= 0 safe; None (and safe None) where the margin did not verify."""

    margin: float | None
    safe: bool | None
    status: str
    tf_s: float | None
    iterations: int


def _job_of(grid: Grid, diagram: Mapping[str, object]):
    """The first point job of the chain whose coordinates are the diagram's."""
    dims = grid.dims[:-1]  # every coordinate but kappa
    for chain in grid.chains:
        if all(_same(grid.coords[d][i], diagram[d]) for d, i in zip(dims, chain.head, strict=True) if d in diagram):
            return grid.jobs[chain.start]
    raise AnalysisError(f"the store's recorded spec has no diagram at {dict(diagram)}")


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return str(a) == str(b)
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)


def solved_margin(attrs: Mapping, diagram: Mapping[str, object], speed_kn: float, height_ft: float) -> SolvedMargin:
    """m(speed_kn, height_ft) for the store's diagram at these coordinates, from every cold start (as `hv margin`)."""
    try:
        grid = recorded_grid(attrs)
    except Exception as exc:  # noqa: BLE001 - a spec that does not expand: no vehicle to solve for
        raise AnalysisError(f"the store's recorded spec and vehicle do not expand to a sweep grid"
                            f" ({' '.join(str(exc).split())[:160]})") from None
    job = _job_of(grid, diagram)
    c = job.conditions
    conditions = {k: getattr(c, k) for k in ("rate_scale", "i_n0_deg", "tf_min_s", "tf_max_s")}
    check = margin_check(job.vehicle, c.case, float(height_ft), float(speed_kn), job.structure, c.delay_s,
                         **conditions)
    verified = check.safe is not None
    return SolvedMargin(float(check.margin) if verified else None, check.safe, check.status,
                        float(check.tf_s) if verified else None, int(check.iterations))
