"""The margin field: a spec's grid of fixed starts (speed_kn x height_ft per diagram), one chain per speed column
solved up in height (each start warm from the one below, model.ocp.reference.margin_check), into a field store.

A second, independent H-V method: no rays and no reference search; the boundary is the contour m = 0
(pipeline/analysis/field.py). Points already stored with the same content hash and an outcome that says
something about the point are reused, and still seed the start above them. After the columns, the pass across
solves every unsafe start next to a safe one again from the safe neighbours' landings (a column's chain of warm
starts can follow a worse local minimum up the column; a verified lower margin from elsewhere is the better one).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from model.ocp.margin import MarginOptions, margin_structure, solve_margin
from model.ocp.problem import Structure
from model.ocp.reference import Check, margin_check
from model.ocp.result import WarmStart
from model.ocp.transcription import nlp_dimensions
from model.params import Vehicle
from model.version import code_fingerprint
from pipeline.errors import SpecError
from pipeline.store.field import FieldInputs, FieldPoint
from pipeline.store.schema import FIELD_DIMS
from pipeline.sweep.grid import BASE_DIMS, Variant, _base_vehicles, _hash, _point_vehicles
from pipeline.sweep.spec import SweepSpec

FIELD_HASH_VERSION = 2  # bump when the meaning of a stored margin changes without a code change in model/
FIELD_MAX_ITER = 300  # IPOPT iterations per margin attempt (an iteration cap, never a clock)
FIELD_MAX_NODES = 41  # a margin that does not verify is refined up to this many nodes (model/ocp/margin.py)
# Outcomes that say nothing about the point itself: always solved again.
FIELD_RETRY = ("not_run", "crashed", "time_limit")
# Rounds of the pass across: a start that turns safe offers its landing to its own unsafe neighbours next round.
ACROSS_ROUNDS = 4
# A margin lower by less than this is the same minimum found again (measured on Fig. 7's fields: 122 of the 188
# lowered margins moved by less than 1e-6, the rest by 1e-3 to 4): the stored answer stays.
ACROSS_TOLERANCE = 1e-6


@dataclass(frozen=True)
class FieldJob:
    """One start: everything a worker needs (small and picklable)."""

    index: tuple[int, ...]
    vehicle: Vehicle
    case: str
    speed_kn: float
    height_ft: float
    structure: Structure
    delay_s: float
    conditions: dict  # the other Conditions fields (rate_scale, i_n0_deg, tf_max_s)
    point_hash: int


@dataclass
class FieldGrid:
    """A field spec expanded: coordinates, one job per start, the columns (jobs ascending in height)."""

    spec: SweepSpec
    spec_path: Path
    vehicle: Vehicle
    coords: dict[str, list]
    jobs: dict[tuple[int, ...], FieldJob]
    columns: list[list[tuple[int, ...]]]
    n_w: int

    dims = BASE_DIMS + FIELD_DIMS

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(self.coords[d]) for d in self.dims)

    def inputs(self, attrs: dict) -> FieldInputs:
        return FieldInputs(self.dims, self.coords, self.n_w, attrs)


def build_field_grid(spec: SweepSpec, spec_path: Path | str, extra_overrides: dict[str, float] | None = None
                     ) -> FieldGrid:
    """Expand and check a field spec before anything runs."""
    spec_path = Path(spec_path)
    origin = str(spec_path)
    a = spec.axes
    n = len(a.case) * len(a.weight_lb) * len(a.omega_min) * len(a.delay_s) * len(a.nodes) * len(a.speeds()) * len(
        a.heights())
    if n > spec.max_points:
        raise SpecError(f"{origin}: max_points: the grid has {n} points, more than max_points = {spec.max_points}")
    base, bases, ambient = _base_vehicles(spec, spec_path, extra_overrides, None)
    ia = next(iter(ambient))
    vehicles = _point_vehicles(spec, origin, bases, [ia], None, [Variant("nominal", {})])
    p = spec.problem
    shared = {"rate_scale": p.rate_scale, "i_n0_deg": None if p.nacelle_at_failure_deg == "free"
              else float(p.nacelle_at_failure_deg), "tf_max_s": p.tf_max_s}
    coords = {"case": list(a.case), "weight_lb": list(a.weight_lb), "omega_min": list(a.omega_min),
              "delay_s": list(a.delay_s), "nodes": list(a.nodes), "speed_kn": a.speeds(), "height_ft": a.heights()}
    jobs: dict[tuple[int, ...], FieldJob] = {}
    columns: list[list[tuple[int, ...]]] = []
    n_w = 0
    for ic, iw, io, idl, inn in itertools.product(*(range(len(coords[d])) for d in BASE_DIMS)):
        delay, nodes = a.delay_s[idl], a.nodes[inn]
        try:
            structure = Structure(nodes=nodes, delay_nodes=p.delay_nodes if delay > 0 else 0,
                                  constant_nacelle=p.constant_nacelle)
        except ValueError as exc:
            raise SpecError(f"{origin}: axes.nodes: {exc}") from None
        largest = dataclasses.replace(margin_structure(structure), nodes=max(nodes, _refined(nodes)))
        n_w = max(n_w, nlp_dimensions(largest)[1] + 1)  # + e, the margin
        vehicle = vehicles[iw, io, ia, 0]
        for isp, speed in enumerate(coords["speed_kn"]):
            column = []
            for ih, height in enumerate(coords["height_ft"]):
                idx = (ic, iw, io, idl, inn, isp, ih)
                content = {"parameters": dict(vehicle.values), "case": a.case[ic], "speed_kn": speed,
                           "height_ft": height, "delay_s": delay, "structure": dataclasses.asdict(structure),
                           "conditions": shared, "max_iter": FIELD_MAX_ITER, "field": FIELD_HASH_VERSION}
                jobs[idx] = FieldJob(idx, vehicle, a.case[ic], float(speed), float(height), structure, float(delay),
                                     shared, _hash(content))
                column.append(idx)
            columns.append(column)
    return FieldGrid(spec, spec_path, base, coords, jobs, columns, n_w)


def _refined(nodes: int) -> int:
    """The most nodes a margin's refinement reaches from `nodes` (doubling while at most FIELD_MAX_NODES)."""
    while 2 * nodes - 1 <= FIELD_MAX_NODES:
        nodes = 2 * nodes - 1
    return nodes


def field_sweep_hash(grid: FieldGrid) -> str:
    payload = json.dumps({"spec": grid.spec.model_dump(mode="json"), "vehicle": dict(grid.vehicle.values),
                          "code": code_fingerprint(), "field": FIELD_HASH_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def as_check(point: FieldPoint, job: FieldJob) -> Check:
    """A stored or solved point as the check the start above is warm from (no warm start unless verified)."""
    warm = None
    if point.warm_w is not None and point.warm_nodes and point.status == "verified":
        s = margin_structure(job.structure)
        warm = WarmStart(dataclasses.replace(s, nodes=point.warm_nodes, grading=point.warm_grading), point.warm_w,
                         None, None)
    return Check(job.height_ft, job.speed_kn, point.safe, point.status, point.tf_s, point.margin, warm,
                 point.iterations)


def column_structure(job: FieldJob, below: Check | None) -> Structure:
    """The mesh a start is tried on first: the spec's nodes, or the finer mesh the start below verified on (a
    column stays there: up a column the 11-node margin that failed the interval check below fails it again,
    and each failure costs a solve on every mesh of the ladder, 11, 21, 41 nodes)."""
    if below is None or below.warm is None or below.warm.structure.nodes <= job.structure.nodes:
        return job.structure
    return dataclasses.replace(job.structure, nodes=int(below.warm.structure.nodes))


def solve_start(job: FieldJob, below: Check | None) -> tuple[FieldPoint, Check]:
    """One start's margin, warm from the start below (cold starts only where that does not verify)."""
    t0 = time.perf_counter()
    try:
        near = (below,) if below is not None and below.warm is not None else ()
        c = margin_check(job.vehicle, job.case, job.height_ft, job.speed_kn, column_structure(job, below),
                         job.delay_s, near, FIELD_MAX_ITER, False, **job.conditions)
    except Exception:  # noqa: BLE001 - a crash is a recorded status, never a lost column
        p = FieldPoint(job.index, job.point_hash, "crashed", None, float("nan"), float("nan"), 0,
                       time.perf_counter() - t0)
        return p, as_check(p, job)
    w = c.warm
    mesh = (0, float("nan")) if w is None else (int(w.structure.nodes), float(w.structure.grading))
    p = FieldPoint(job.index, job.point_hash, c.status, c.safe, float(c.margin), float(c.tf_s), int(c.iterations),
                   time.perf_counter() - t0, None if w is None else np.asarray(w.w, float), *mesh)
    return p, c


def solve_column(jobs: list[FieldJob], stored: dict[int, FieldPoint]) -> list[FieldPoint]:
    """A speed column up in height: stored points (by position) are kept and seed the start above; the rest
    are solved, each warm from the one below. Returns the points solved."""
    out: list[FieldPoint] = []
    below: Check | None = None
    for k, job in enumerate(jobs):
        if k in stored:
            below = as_check(stored[k], job)
            continue
        p, below = solve_start(job, below)
        out.append(p)
    return out


def neighbours(grid: FieldGrid, idx: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The starts next to one in its diagram: the next speed either side at the same height, and the start above
    (the one below is where its column's warm start came from)."""
    *head, isp, ih = idx
    out = [(*head, isp + ds, ih + dh) for ds, dh in ((-1, 0), (1, 0), (0, 1))]
    return [i for i in out if i in grid.jobs]


def across_candidates(grid: FieldGrid, points: dict[tuple[int, ...], FieldPoint],
                      turned_safe: set[tuple[int, ...]] | None = None) -> dict[tuple[int, ...], list]:
    """The starts the pass across solves again, each with its safe neighbours (the safest first): verified unsafe
    starts next to a verified safe start with a stored landing, not tried yet (across 0), or, in a later round
    (`turned_safe` given), next to a start that turned safe in the last round."""
    out = {}
    for idx, p in sorted(points.items()):
        if not (p.status == "verified" and p.safe is False):
            continue
        offers = [i for i in neighbours(grid, idx) if i in points and points[i].status == "verified"
                  and points[i].safe and points[i].warm_w is not None]
        fresh = p.across == 0 if turned_safe is None else any(i in turned_safe for i in offers)
        if offers and fresh:
            out[idx] = sorted(offers, key=lambda i: (points[i].margin, i))
    return out


def solve_across(job: FieldJob, point: FieldPoint, offers: list[tuple[FieldJob, FieldPoint]]) -> FieldPoint:
    """One unsafe start solved again from its safe neighbours' landings (up to the first that verifies safe; no
    cold starts: the column tried those). A verified margin lower by more than ACROSS_TOLERANCE replaces the stored
    one (across 2); otherwise the stored answer stands (across 1). Either way its iterations and time are added to
    the point's."""
    t0 = time.perf_counter()
    nodes = max([job.structure.nodes, point.warm_nodes] + [p.warm_nodes for _, p in offers])
    structure = margin_structure(dataclasses.replace(job.structure, nodes=nodes))
    starts = tuple((f"across{k}", as_check(p, j).warm) for k, (j, p) in enumerate(offers))
    options = MarginOptions(max_iter=FIELD_MAX_ITER, until_safe=True, fallback=False)
    try:
        r = solve_margin(job.vehicle, job.case, job.speed_kn, job.height_ft, structure, options, starts,
                         job.delay_s, **job.conditions)
    except Exception:  # noqa: BLE001 - a crash here leaves the column's answer as it was
        return dataclasses.replace(point, across=1, solve_s=point.solve_s + time.perf_counter() - t0)
    spent = {"iterations": point.iterations + int(r.iterations), "solve_s": point.solve_s + time.perf_counter() - t0}
    if r.status == "verified" and r.warm is not None and r.margin < point.margin - ACROSS_TOLERANCE:
        w = r.warm
        return FieldPoint(job.index, job.point_hash, "verified", r.safe, float(r.margin), float(r.tf_s),
                          warm_w=np.asarray(w.w, float), warm_nodes=int(w.structure.nodes),
                          warm_grading=float(w.structure.grading), across=2, **spent)
    return dataclasses.replace(point, across=1, **spent)


def reusable(grid: FieldGrid, stored: dict[tuple[int, ...], FieldPoint], force: bool = False,
             retry_failed: bool = False) -> dict[tuple[int, ...], FieldPoint]:
    """Stored points that are current (same content hash) and need no new solve."""
    if force:
        return {}
    return {idx: p for idx, p in stored.items() if idx in grid.jobs and p.point_hash == grid.jobs[idx].point_hash
            and p.status not in FIELD_RETRY and not (retry_failed and p.status != "verified")}
