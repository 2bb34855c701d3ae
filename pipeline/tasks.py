"""What runs on a worker: one boundary point (warm-started from its upstream neighbour) or one trim sweep.

Tasks never raise: anything unexpected becomes a `crashed` record, so a chain and the sweep go on. The solver
is built inside the worker process on first use (model.ocp.driver.driver_for caches it per process).
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass

from model.ocp.result import PointResult, WarmStart
from model.ocp.solve import solve_point
from model.trim import TrimPoint, trim_sweep
from pipeline.grid import PointJob, TrimJob


@dataclass
class PointOutput:
    index: tuple[int, ...]
    point_hash: int
    result: PointResult
    carry: WarmStart | None  # what the next point of the chain starts from: this solution, or the one received
    worker: str
    message: str = ""


@dataclass
class TrimOutput:
    index: tuple[int, ...]
    points: list[TrimPoint]
    message: str = ""
    trim_hash: int = 0


def _warm_of(upstream) -> WarmStart | None:
    if isinstance(upstream, list):  # an upstream segment: its last point is the neighbour
        upstream = upstream[-1] if upstream else None
    if isinstance(upstream, PointOutput):
        return upstream.carry
    return upstream  # a WarmStart read back from the store, or None


def solve_task(job: PointJob, upstream=None) -> PointOutput:
    """Solve one point, warm from the neighbour's solution (primal-dual on the same mesh, else as a seed)."""
    warm = _warm_of(upstream)
    start = time.perf_counter()
    try:
        same = warm is not None and warm.structure == job.structure
        result = solve_point(job.vehicle, job.conditions, job.structure, job.options,
                             warm=warm if same else None, seeds=(warm,) if warm is not None and not same else ())
        carry = result.warm if result.warm is not None else warm
        return PointOutput(job.index, job.point_hash, result, carry, _worker())
    except Exception as exc:  # noqa: BLE001 - a crash is a recorded status, never a lost chain
        where = traceback.extract_tb(exc.__traceback__)[-1]
        message = f"{type(exc).__name__}: {exc}".splitlines()[0] + f" (at {where.filename}:{where.lineno})"
        crashed = PointResult(status="crashed", solve_s=time.perf_counter() - start)
        return PointOutput(job.index, job.point_hash, crashed, warm, _worker(), message)


def solve_segment(jobs: tuple[PointJob, ...], upstream=None) -> list[PointOutput]:
    """Consecutive points of one branch, each warm from the one before; the first from `upstream`."""
    outputs: list[PointOutput] = []
    for job in jobs:
        outputs.append(solve_task(job, outputs[-1] if outputs else upstream))
    return outputs


def trim_task(job: TrimJob) -> TrimOutput:
    try:
        return TrimOutput(job.index, trim_sweep(job.vehicle, job.speeds_kn), trim_hash=job.trim_hash)
    except Exception as exc:  # noqa: BLE001
        return TrimOutput(job.index, [], f"{type(exc).__name__}: {exc}".splitlines()[0], job.trim_hash)


def _worker() -> str:
    return f"{os.uname().nodename}:{os.getpid()}"
