"""What runs on a worker: a diagram's reference search, consecutive points of a chain (each warm-started from
its neighbour), the sweep back along a chain to its fixed point, one trim sweep.

Tasks never raise: anything unexpected becomes a `crashed` record, so a chain and the sweep go on. The solver
is built inside the worker process on first use (model.ocp.driver.driver_for caches it per process).
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import time
import traceback
from dataclasses import dataclass

import numpy as np

from model.ocp.consistency import checked_point, confirmed
from model.ocp.reference import ReferencePoint, find_reference
from model.ocp.result import PointResult, WarmStart
from model.ocp.sensitivity import Sensitivity, point_sensitivities, prepare_sensitivities
from model.ocp.solve import Start, solve_point
from model.params import earth_axis_sink
from model.trim import TrimPoint, trim_sweep
from pipeline.store.labels import StartLabel
from pipeline.sweep.grid import PointJob, ReferenceJob, TrimJob

# Which answers a neighbour may improve, and which may seed one: the chain's verified points.
IMPROVE_TOL = 1e-4  # relative: a lower rho by less than this is the same answer


@dataclass
class PointOutput:
    index: tuple[int, ...]
    point_hash: int
    result: PointResult
    carry: WarmStart | None  # what the next point of the chain starts from: this solution, or the one received
    worker: str
    message: str = ""
    swept_back: bool = False
    sensitivity: Sensitivity | None = None  # a verified point's, when its job asks (model/ocp/sensitivity.py)
    # The sweep back's wall time, shared among the outputs it returns (the run's work); a sweep back that returns
    # nothing (no mesh check, no point improved) goes uncounted.
    back_s: float = 0.0


@dataclass
class StoredPoint:
    """A point reused from the store, as the sweep back sees it: its answer and its solution."""

    index: tuple[int, ...]
    status: str
    rho: float
    warm: WarmStart | None


@dataclass
class ReferenceOutput:
    index: tuple[int, ...]
    reference: ReferencePoint
    reference_hash: int
    message: str = ""
    seconds: float = 0.0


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
    if isinstance(upstream, StoredPoint):
        return upstream.warm
    return upstream  # a WarmStart read back from the store, or None


def _starts_of(upstream, label: str) -> tuple[Start, ...]:
    """The neighbour's answer and the other local minima it carries (a branch search's families)."""
    warm = _warm_of(upstream)
    if warm is None:
        return ()
    if isinstance(upstream, list):
        upstream = upstream[-1] if upstream else None
    families = upstream.result.families if isinstance(upstream, PointOutput) else []
    others = [f for f in families if f is not warm and not np.array_equal(f.w, warm.w)]
    return (Start(label, warm),) + tuple(Start(f"{label}:f{k}", f) for k, f in enumerate(others, start=2))


def with_reference(job: PointJob, reference) -> PointJob:
    """The job with its diagram's reference point filled in (h_c 'auto')."""
    if reference is None:
        return job
    ref = reference.reference if isinstance(reference, ReferenceOutput) else reference
    return dataclasses.replace(job, conditions=dataclasses.replace(job.conditions, h_c_ft=float(ref.h_c_ft),
                                                                    V_c_kn=float(ref.V_c_kn)))


def _no_region(reference) -> bool:
    ref = reference.reference if isinstance(reference, ReferenceOutput) else reference
    return ref is not None and ref.status == "no_region"


def _unresolved(reference) -> bool:
    """No verdict on the diagram: the search is unresolved, or it crashed (never read as 'no region')."""
    ref = reference.reference if isinstance(reference, ReferenceOutput) else reference
    return ref is not None and ref.status in ("unresolved", "crashed")


def solve_task(job: PointJob, upstream=None, label: str = "prev", reference=None,
               extra_starts: tuple[Start, ...] = ()) -> PointOutput:
    """Solve one point, starting from the neighbour's solution (and any other offered start)."""
    warm = _warm_of(upstream)
    start = time.perf_counter()
    if _no_region(reference):
        return PointOutput(job.index, job.point_hash, PointResult(status="no_region"), warm, _worker(),
                           "no unsafe start found by the reference search: no region to bound")
    if _unresolved(reference):  # no verdict on the diagram: a failure, never an answer
        why = (f"the reference search crashed ({reference.message})" if isinstance(reference, ReferenceOutput)
               and reference.reference.status == "crashed" else
               "the reference search is unresolved: no verified unsafe start, or no verified margin at the high"
               " end, and some start's margin did not verify")
        return PointOutput(job.index, job.point_hash, PointResult(status="solver_error"), warm, _worker(), why)
    try:
        job = with_reference(job, reference)
        starts = _starts_of(upstream, label) + tuple(extra_starts)
        solve = checked_point if job.options.margin_check else solve_point
        result = solve(job.vehicle, job.conditions, job.structure, job.options, starts=starts)
        carry = result.warm if result.warm is not None else warm
        if result.status != "verified":  # the next point starts from the last good answer and its families
            result.families = [st.warm for st in starts]
        return PointOutput(job.index, job.point_hash, result, carry, _worker(), result.message,
                           sensitivity=_sensitivity(job, result))
    except Exception as exc:  # noqa: BLE001 - a crash is a recorded status, never a lost chain
        crashed = PointResult(status="crashed", solve_s=time.perf_counter() - start)
        return PointOutput(job.index, job.point_hash, crashed,
                           warm, _worker(), _crash_message(exc))


def _sensitivity(job: PointJob, result: PointResult) -> Sensitivity | None:
    """The point's sensitivities from its multipliers, when asked and verified; the one-off build of the
    derivative function counts as the point's build time, like a solver's."""
    if not job.sensitivities or result.status != "verified" or result.warm is None:
        return None
    start = time.perf_counter()
    prepare_sensitivities(result.warm.structure, job.conditions.i_n0_deg is not None, job.vehicle.features(),
                          earth_axis_sink(job.vehicle))
    result.build_s += time.perf_counter() - start
    return point_sensitivities(job.vehicle, job.conditions, result.warm)


def solve_segment(jobs: tuple[PointJob, ...], upstream=None, reference=None, label: str = "prev"
                  ) -> list[PointOutput]:
    """Consecutive points of one branch, each warm from the one before; the first from `upstream` (`label`
    names it: 'prev' for the chain's neighbour, 'nominal' for the nominal chain's start)."""
    outputs: list[PointOutput] = []
    for job in jobs:
        outputs.append(solve_task(job, outputs[-1] if outputs else upstream, label if not outputs else "prev",
                                  reference=reference))
    return outputs


def sweep_back(jobs: tuple[PointJob, ...], parts: list, reference=None, start: tuple | None = None,
               max_passes: int = 6, mesh_check: bool = False) -> list[PointOutput]:
    """A chain (jobs in kappa order) swept back and forth until no point improves: every point is solved warm
    from each neighbour whose answer it has not yet started from, and keeps the lower verified rho. `parts`
    holds the chain's current answers (segment outputs and stored points, in any order). Returns the improved
    points and, with `mesh_check`, every point solved in this run with its fine_mesh_change filled in; all of
    them marked swept back."""
    if _no_region(reference) or _unresolved(reference):
        return []
    began = time.perf_counter()
    state: dict[tuple, PointOutput | StoredPoint] = {}
    for part in parts:
        for item in part if isinstance(part, list) else [part]:
            state[item.index] = item
    order = [j.index for j in jobs]
    version = {i: 0 for i in order}  # bumped each time a point's answer changes
    tried: set = set()  # (point, neighbour, neighbour's version) already started from
    if start in order:  # the outward passes started every point from its neighbour toward the chain's start
        k0 = order.index(start)
        tried |= {(order[k], order[k - 1], 0) for k in range(k0 + 1, len(order))}
        tried |= {(order[k], order[k + 1], 0) for k in range(k0)}
    # A trial from a neighbour is checked against the margin only when it wins (below): most trials do not.
    only = {j.index: dataclasses.replace(j, options=dataclasses.replace(j.options, neighbours_only=True,
                                                                        margin_check=False))
            for j in jobs}
    checked = {j.index: j.options.margin_check for j in jobs}
    improved: dict[tuple, PointOutput] = {}
    for n_pass in range(1, max_passes + 1):
        changed = False
        for direction in (order, order[::-1]):
            for a, b in itertools.pairwise(direction):  # b starts from a
                src, dst = state.get(a), state.get(b)
                warm = _warm_of(src)
                if warm is None or not _verified(src) or (b, a, version[a]) in tried or dst is None:
                    continue
                tried.add((b, a, version[a]))
                out = solve_task(only[b], src, label="next" if order.index(a) > order.index(b) else "prev",
                                 reference=reference)
                better = out.result.status == "verified" and (not _verified(dst) or
                                                              out.result.rho < _rho(dst) * (1 - IMPROVE_TOL) - 1e-9)
                if better and checked[b]:
                    j = with_reference(only[b], reference)
                    out.result = confirmed(j.vehicle, j.conditions, j.structure, j.options, out.result)
                if better:
                    out.result.improved = True
                    out.result.start = StartLabel.parse(out.result.start).in_pass(n_pass).label
                    state[b] = improved[b] = out
                    version[b] += 1
                    changed = True
        if not changed:
            break
    if mesh_check:
        for i in order:
            out = state.get(i)
            if isinstance(out, PointOutput) and out.result.status == "verified":
                out.result.fine_mesh_change = _fine_mesh_change(only[i], out, reference)
                improved[i] = out
    share = (time.perf_counter() - began) / max(len(improved), 1)
    for out in improved.values():
        out.swept_back = True
        out.back_s = share
    return list(improved.values())


def _fine_mesh_change(job: PointJob, out: PointOutput, reference) -> float:
    """The answer on 2N-1 nodes, from this one interpolated: max of |dh0|/max(h0, 10 ft), |dV0|/max(V0, 5 kn)."""
    s = job.structure
    finer = dataclasses.replace(s, nodes=2 * s.nodes - 1, grading=1.0)
    job = with_reference(job, reference)
    options = dataclasses.replace(job.options, max_nodes=finer.nodes, neighbours_only=True)
    r = solve_point(job.vehicle, job.conditions, finer, options, starts=(Start("coarse", out.carry),))
    if r.status != "verified":
        return float("nan")
    a = out.result
    return max(abs(r.h0_ft - a.h0_ft) / max(abs(a.h0_ft), 10.0), abs(r.V0_kn - a.V0_kn) / max(abs(a.V0_kn), 5.0))


def reference_task(job: ReferenceJob) -> ReferenceOutput:
    start = time.perf_counter()
    try:
        ref = find_reference(job.vehicle, job.case, job.structure, job.options, job.search, job.delay_s,
                             job.upper, **job.conditions)
        return ReferenceOutput(job.index, ref, job.reference_hash, seconds=time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001
        return ReferenceOutput(job.index, ReferencePoint("crashed"), job.reference_hash, _crash_message(exc),
                               time.perf_counter() - start)


def trim_task(job: TrimJob) -> TrimOutput:
    try:
        return TrimOutput(job.index, trim_sweep(job.vehicle, job.speeds_kn), trim_hash=job.trim_hash)
    except Exception as exc:  # noqa: BLE001
        return TrimOutput(job.index, [], f"{type(exc).__name__}: {exc}".splitlines()[0], job.trim_hash)


def _verified(item) -> bool:
    if isinstance(item, PointOutput):
        return item.result.status == "verified"
    return isinstance(item, StoredPoint) and item.status == "verified"


def _rho(item) -> float:
    return item.result.rho if isinstance(item, PointOutput) else item.rho if item is not None else np.inf


def _crash_message(exc: Exception) -> str:
    where = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc}".splitlines()[0] + f" (at {where.filename}:{where.lineno})"


def _worker() -> str:
    return f"{os.uname().nodename}:{os.getpid()}"
