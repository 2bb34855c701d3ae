"""The sweep: continuation chains along kappa as dask.distributed futures, results written as they complete.

Each chain (every coordinate but kappa) starts at the kappa nearest `continuation.start_kappa_deg` and runs
outward both ways, each point warm-started from its neighbour (a task solves a few consecutive points); a chain of a perturbed or sampled parameter
set starts from the nominal chain's first point. Points already in the store with the same content hash
and a verified status are reused (and still seed their neighbours); everything else is solved.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
import uuid
from collections import Counter, deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from distributed import Client, Future, as_completed

from model.ocp.reference import ReferencePoint
from model.ocp.result import PointResult
from model.version import code_fingerprint
from pipeline.analysis import bands as uncertainty
from pipeline.analysis.boundary import AnalysisError
from pipeline.analysis.quality import QUALITY_FLAGS, quality_flags
from pipeline.store.compat import check_compatible, prepare
from pipeline.store.labels import StartLabel
from pipeline.store.layout import store_attrs
from pipeline.store.lock import StoreLock
from pipeline.store.schema import ANSWERED, BOUNDARY, CODE, FAILED, FLAGS, REFERENCE_CODE, REFERENCE_FLAGS
from pipeline.store.state import read_state
from pipeline.store.writer import StoreWriter
from pipeline.sweep.cluster import worker_threads
from pipeline.sweep.grid import Chain, Grid, build_grid
from pipeline.sweep.spec import SpecError, load_spec
from pipeline.sweep.tasks import (
    PointOutput,
    StoredPoint,
    reference_task,
    solve_segment,
    solve_task,
    sweep_back,
    trim_task,
)
from pipeline.sweep.warm import read_warm

log = logging.getLogger(__name__)


@dataclass
class SweepSummary:
    """What a run did. counts: statuses over the whole store after the run; computed: of this run's solves."""

    store: str
    points: int
    reused: int
    computed: int
    counts: dict[str, int]
    computed_counts: dict[str, int]
    trims: int
    wall_s: float
    solve_s: float
    build_s: float
    workers: int
    parallel_efficiency: float  # summed solve time / (wall time x worker threads)
    dashboard: str = ""
    created_store: bool = False
    failures: list[dict] = field(default_factory=list)
    quality: dict[str, int] = field(default_factory=dict)  # points carrying each quality flag (pipeline/analysis/quality.py)
    improved: int = 0  # points the sweep back improved
    rescued: int = 0  # failed points solved from a neighbour in weight
    references: int = 0  # reference searches run
    stale: int = 0  # stored results whose hash no longer matched (solved again)
    finished: str = ""  # UTC, ISO 8601
    startup_s: float = 0.0  # starting the cluster before the run (set by `hv sweep`; not in wall_s)
    stopped_early: dict = field(default_factory=dict)  # monte_carlo.stop_when_stable: where and why it stopped

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        """The run in one line, for logs (`hv sweep --one-line`, the store's `runs` record)."""
        startup = f" (+{self.startup_s:.1f} s starting the cluster)" if self.startup_s > 0 else ""
        return (f"{self.finished} {self.store}: {self.stale} stale, {self.reused} reused, {self.computed} solved, "
                f"{len(self.failures)} failed in {self.wall_s:.1f} s{startup}")

    def text(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.counts.items() if v)
        flags = ", ".join(f"{k} {v}" for k, v in self.quality.items() if v) or "none"
        stop = (f"\n  stopped early: the band was stable after {self.stopped_early['samples']} samples"
                f" ({self.stopped_early['not_submitted']} samples not submitted)" if self.stopped_early else "")
        return (f"{self.store}: {self.points} points; computed {self.computed}, reused {self.reused}; "
                f"trims {self.trims}; reference searches {self.references}; improved by the sweep back "
                f"{self.improved}, rescued in weight {self.rescued}\n  status: {counts}\n  quality flags: {flags}\n"
                f"  wall {self.wall_s:.1f} s, summed solve {self.solve_s:.1f} s (+ solver builds {self.build_s:.1f} s)"
                f" on {self.workers} worker threads: parallel efficiency {100 * self.parallel_efficiency:.0f} %"
                f"{stop}")


# What `hv sweep --fail-on` names: a status, 'failed' (every status without an answer: pipeline/store/schema.py's
# FAILED), or a quality flag (pipeline/analysis/quality.py).
FAIL_ON_CATEGORIES = {"failed": FAILED}


def parse_fail_on(text: str) -> tuple[str, ...]:
    """The names of a --fail-on list; ValueError naming the first unknown one."""
    names = tuple(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    known = tuple(dict.fromkeys((*FLAGS, *FAIL_ON_CATEGORIES, *QUALITY_FLAGS)))
    for name in names:
        if name not in known:
            raise ValueError(f"'{name}' is no status, category or quality flag (one of: {', '.join(known)})")
    if not names:
        raise ValueError("empty list")
    return names


def fail_on_hits(summary: SweepSummary, names: tuple[str, ...]) -> dict[str, int]:
    """How many points of the store (after the run) carry each named status, category or flag; only those > 0."""
    out = {}
    for name in names:
        if name in FAIL_ON_CATEGORIES:
            count = sum(summary.counts.get(s, 0) for s in FAIL_ON_CATEGORIES[name])
        elif name in FLAGS:
            count = summary.counts.get(name, 0)
        else:
            count = summary.quality.get(name, 0)
        if count:
            out[name] = count
    return out


class Progress:
    """Points done, failures and rate on one line (redrawn on a terminal, a line per ~5 % otherwise)."""

    def __init__(self, total: int, stream=None, enabled: bool = True):
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self._every = max(1, total // 20)

    def update(self, status: str) -> None:
        self.done += 1
        self.failed += status != "verified"
        if not self.enabled or (not self.tty and self.done % self._every and self.done != self.total):
            return
        elapsed = time.perf_counter() - self.t0
        rate = 60.0 * self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / (rate / 60.0) if rate > 0 else float("nan")
        width = 30
        bar = "#" * int(width * self.done / self.total)
        line = (f"[{bar:<{width}}] {self.done}/{self.total} points, {self.failed} not verified, "
                f"{rate:.1f} points/min, eta {eta:.0f} s")
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def sweep_hash(grid: Grid) -> str:
    payload = json.dumps({"spec": grid.spec.model_dump(mode="json"), "vehicle": dict(grid.vehicle.values),
                          "code": code_fingerprint()}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def plan_sweep(spec_path: Path | str, store_path: Path | str, overrides: dict[str, float] | None = None) -> Grid:
    """Validate the spec and, if the store exists, that it holds the same grid and is undamaged (every chunk
    decoded: a garbled one is refused before any cluster starts); touches nothing."""
    spec_path, store_path = Path(spec_path), Path(store_path)
    grid = build_grid(load_spec(spec_path), spec_path, overrides)
    if store_path.exists():
        check_compatible(store_path, grid, chunks=True)
    return grid


# Outcomes that say nothing about the point itself: always solved again.
RETRY = frozenset(CODE[s] for s in ("not_run", "crashed", "time_limit"))


def reusable_points(grid: Grid, state, force: bool = False, retry_failed: bool = False) -> set:
    """Indices of stored points that are current (same content hash) and need no new solve."""
    if force or state is None:
        return set()
    return {idx for idx, job in grid.jobs.items()
            if state.point_hash[idx] == np.uint64(job.point_hash) and state.status[idx] not in RETRY
            and not (retry_failed and state.status[idx] != CODE["verified"])}


def stale_points(grid: Grid, state) -> set:
    """Indices of stored results (any outcome) whose content hash differs from the grid's: code, parameters or
    options changed since they were solved."""
    if state is None:
        return set()
    return {idx for idx, job in grid.jobs.items()
            if state.status[idx] != CODE["not_run"] and state.point_hash[idx] != np.uint64(job.point_hash)}


def preview(grid: Grid, store_path: Path | str, force: bool = False, retry_failed: bool = False) -> dict:
    """What a run would do, without running: grid shape, points to solve and to reuse. The results a crashed
    run left in the store's journal count as stored: the run replays them before it decides."""
    store_path = Path(store_path)
    state = read_state(store_path, journal=True) if store_path.exists() else None
    reused = len(reusable_points(grid, state, force, retry_failed))
    return {"store": str(store_path), "exists": state is not None, "dims": dict(zip(grid.dims, grid.shape)),
            "points": len(grid.jobs), "chains": len(grid.chains), "to_solve": len(grid.jobs) - reused,
            "to_reuse": reused, "stale": len(stale_points(grid, state)), "trims": len(grid.trims)}


def run_sweep(spec_path: Path | str, store_path: Path | str, client: Client, force: bool = False,
              overrides: dict[str, float] | None = None, progress: bool = True, stream=None,
              grid: Grid | None = None, retry_failed: bool = False) -> SweepSummary:
    """Validate the spec, create or reopen the store, solve what is missing, failed or stale."""
    start = time.perf_counter()
    store_path = Path(store_path)
    grid = grid or plan_sweep(spec_path, store_path, overrides)  # every spec error surfaces here
    with StoreLock(store_path):
        return _run(grid, store_path, client, force, retry_failed, progress, stream, start)


def _run(grid: Grid, store_path: Path, client: Client, force: bool, retry_failed: bool, progress: bool, stream,
         start: float) -> SweepSummary:
    fingerprint = code_fingerprint()
    # Points are hashed with the client's model code; workers running other code would store mislabelled results.
    stray = {w for w, fp in client.run(code_fingerprint).items() if fp != fingerprint}
    if stray:
        raise SpecError(f"--scheduler: {len(stray)} worker(s) run different model code than this client "
                        f"(e.g. {min(stray)}); install the same tiltrotor-hv version on every worker")
    attrs = store_attrs(grid, fingerprint, sweep_hash(grid))
    created = not store_path.exists()
    writer = state = None
    if not created:
        prepare(store_path, grid, attrs)  # checks the grid once more
        writer = StoreWriter(store_path)  # replays what an interrupted run journalled but never moved into the arrays
        state = read_state(store_path)
    run = _Run(grid, store_path, client, state, reusable_points(grid, state, force, retry_failed), force,
               Progress(0, stream, False))
    run.bar = Progress(len(grid.jobs) - len(run.reusable), stream, progress)
    run.submit_all()
    if created:  # a new store is made while the first solves run (nothing arrives before it exists)
        prepare(store_path, grid, attrs)
        writer = StoreWriter(store_path)
    run.writer = writer
    run.top_up()
    try:
        run.collect()
        if grid.spec.continuation.weight_rescue:
            run.rescue_in_weight()
    except BaseException:  # interrupted or failed: what arrived is kept
        writer.close()
        raise

    wall = time.perf_counter() - start
    threads = worker_threads(client)
    quality = writer.write_quality(quality_flags(writer.results()))
    final = read_state(store_path).status
    counts = {name: int(np.sum(final == code)) for code, name in enumerate(FLAGS)}
    computed = Counter(run.latest[i].result.status for i in run.computed_points)
    summary = SweepSummary(
        store=str(store_path), points=len(grid.jobs), reused=len(run.reusable), computed=len(run.computed_points),
        counts=counts, computed_counts=dict(computed), trims=run.trims_done, wall_s=wall, solve_s=run.solve_s,
        build_s=run.build_s, workers=threads,
        parallel_efficiency=run.solve_s / (wall * threads) if wall > 0 and run.solve_s > 0 else 0.0,
        dashboard=str(getattr(client, "dashboard_link", "") or ""), created_store=created,
        failures=run.failure_list(), quality=quality, improved=run.improved, rescued=run.rescued,
        references=run.references_done, stale=len(stale_points(grid, state)),
        finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), stopped_early=run.stopped)
    record = {"id": run.run_id, "finished": summary.finished, "force": force,
              **{k: getattr(summary, k) for k in ("points", "stale", "reused", "computed", "wall_s", "solve_s",
                                                   "workers", "improved", "rescued", "references")},
              "failed": len(summary.failures), "summary": summary.line(),
              "counts": counts, "quality": quality, "failures": summary.failures[:200],
              "stopped_early": run.stopped}
    writer.write_fixed_references(grid)  # with the spec attribute it goes with (h_c may have changed)
    writer.finish(record, attrs)
    if grid.variant_dim == "sample":  # the bands, their convergence and comparison, as the store's `band` group
        try:
            uncertainty.write_band(store_path)
        except AnalysisError as exc:  # the results are stored; only the analysis is missing, and says why
            log.warning("%s: no 'band' group written: %s", store_path, exc)
    return summary


class _Run:
    """One run's graph and its bookkeeping: references, chains in segments, sweeps back, rescues in weight."""

    def __init__(self, grid: Grid, store_path: Path, client: Client, state, reusable: set, force: bool, bar):
        self.grid, self.store_path, self.client, self.state = grid, store_path, client, state
        self.reusable, self.force, self.bar = reusable, force, bar
        self.run_id = uuid.uuid4().hex[:8]
        self.writer = None
        self.per_task = grid.spec.continuation.points_per_task
        self.constant_nacelle = grid.spec.problem.constant_nacelle
        self.segments: dict = {}  # future -> (point indices, upstream point or None, upstream future, label, chain)
        self.handles: dict = {}  # point index -> its segment's future, or ('stored', index) for a reused point
        self.dead: set = set()  # futures whose worker died (their own fault, or an upstream's)
        self.references: dict = {}  # chain head -> future, stored ReferencePoint, or None (fixed h_c)
        self.ref_futures: dict = {}  # future -> ReferenceJob
        self.backs: dict = {}  # future -> chain
        self.trims: dict = {}
        self.latest: dict = {}  # point index -> its newest PointOutput of this run
        self.computed_points: set = set()
        self.waiting: dict = {}  # chain head -> points still to arrive before its sweep back
        self.chain_of = {i: c for c in grid.chains for i in c.in_kappa_order()}
        self.queue = None
        self.solve_s = self.build_s = 0.0
        self.trims_done = self.improved = self.rescued = self.references_done = 0
        self.messages: dict = {}
        # Bounded memory: chains beyond the nominal ones wait here and are submitted in a window of points in
        # flight; without a sweep back nothing later needs a written point's trajectory or solution (a rescue in
        # weight reads its neighbour back from the store), so only a slim record of it is kept.
        self.window = grid.spec.continuation.max_points_in_flight
        self.keep_outputs = grid.spec.continuation.sweep_back
        self.pending: deque = deque()
        self.in_flight = 0
        self.roots = {c.root for c in grid.chains if c.root is not None}  # seed chains later submitted
        self._root_warm: dict = {}
        self.sample_axis = len(grid.dims) - 2 if grid.variant_dim == "sample" else None
        mc = grid.spec.monte_carlo
        self.stop = mc.stop_when_stable if mc is not None else None
        self.chains_left = Counter(c.head[self.sample_axis] for c in grid.chains) if self.sample_axis else Counter()
        self.done_prefix = 0  # samples 1..done_prefix have every point arrived (or reused)
        self.checked: list = []  # (samples, band) at each batch boundary of stop_when_stable
        self.stopped: dict = {}

    # Submission ---------------------------------------------------------------------------------------------
    def reference_of(self, chain: Chain):
        """The chain's reference: None (fixed h_c), a future of the search, or the stored search result."""
        job = chain.reference
        if job is None:
            return None
        if job.index in self.references:
            return self.references[job.index]
        st = self.state
        if (not self.force and st is not None and st.reference_hash[job.index] == np.uint64(job.reference_hash)
                and st.reference_status[job.index] not in (REFERENCE_CODE["not_run"], REFERENCE_CODE["crashed"])):
            ref = ReferencePoint(REFERENCE_FLAGS[st.reference_status[job.index]], float(st.h_c_ft[job.index]),
                                 float(st.V_c_kn[job.index]), float(st.h_low_ft[job.index]),
                                 float(st.h_high_ft[job.index]), bool(st.h_high_open[job.index]))
        else:
            ref = self.client.submit(reference_task, job, pure=False,
                                     key=f"hv-reference-{self.run_id}-{'-'.join(map(str, job.index))}")
            self.ref_futures[ref] = job
        self.references[job.index] = ref
        return ref

    def upstream_of(self, prev):
        if prev is None:
            return None
        h = self.handles[prev]
        if isinstance(h, tuple):  # a reused neighbour seeds from its stored solution
            if prev in self.roots:  # read once for all the chains it seeds
                if prev not in self._root_warm:
                    self._root_warm[prev] = read_warm(self.store_path, h[1], self.constant_nacelle)
                return self._root_warm[prev]
            return read_warm(self.store_path, h[1], self.constant_nacelle)
        return h

    def submit(self, indices: list, prev, chain: Chain, label: str, tag: str = ""):
        upstream = self.upstream_of(prev)
        if isinstance(upstream, Future) and upstream in self.dead:  # its upstream died: start cold
            upstream = None
        fut = self.client.submit(solve_segment, tuple(self.grid.jobs[i] for i in indices), upstream,
                                 self.reference_of(chain), label, pure=False,
                                 key=f"hv-points-{self.run_id}{tag}-{'-'.join(map(str, indices[0]))}-{len(indices)}")
        self.segments[fut] = (indices, prev, upstream if isinstance(upstream, Future) else None, label, chain)
        self.in_flight += len(indices)
        for i in indices:
            self.handles[i] = fut
        if self.queue is not None:
            self.queue.add(fut)
        return fut

    def walk(self, points: list, prev, chain: Chain, label: str) -> None:
        """Submit a branch (the points after `prev`) as segments, stepping over reused points."""
        run: list = []
        for idx in points:
            if idx in self.reusable:
                if run:
                    self.submit(run, prev, chain, label)
                    prev, label = run[-1], "prev"
                    run = []
                self.handles[idx] = ("stored", idx)
                prev, label = idx, "prev"
                continue
            run.append(idx)
            if len(run) == self.per_task:
                self.submit(run, prev, chain, label)
                prev, label, run = run[-1], "prev", []
        if run:
            self.submit(run, prev, chain, label)

    def submit_all(self) -> None:
        """The nominal chains (they seed the others) and the trims now; the other chains in sample order as
        the window allows (`top_up`)."""
        grid = self.grid
        for chain in grid.chains:
            if chain.root is None:
                self.submit_chain(chain)
            else:
                self.pending.append(chain)
        if self.sample_axis is not None:
            self.pending = deque(sorted(self.pending, key=lambda c: (c.head[self.sample_axis], c.head)))
        st = self.state
        self.trims = {self.client.submit(trim_task, t, key=f"hv-trim-{self.run_id}-{'-'.join(map(str, t.index))}",
                                         pure=False): t
                      for t in grid.trims if self.force or st is None or st.trim_hash[t.index] != np.uint64(t.trim_hash)}

    def submit_chain(self, chain: Chain) -> None:
        todo = [i for i in chain.in_kappa_order() if i not in self.reusable]
        self.waiting[chain.head] = set(todo)
        self.walk([chain.start], chain.root, chain, "nominal")
        for branch in (chain.up, chain.down):
            self.walk(branch, chain.start, chain, "prev")
        if not todo:
            self.chain_done(chain)

    def top_up(self) -> None:
        """Submit waiting chains while fewer than `max_points_in_flight` points are in flight."""
        while self.pending and self.in_flight < self.window and not self.stopped:
            self.submit_chain(self.pending.popleft())

    def chain_done(self, chain: Chain) -> None:
        """Every point of the chain has arrived (or was reused): its sweep back, then the bookkeeping of a
        sample (the early stop is judged at each batch of samples complete in order)."""
        self.waiting.pop(chain.head, None)
        self.maybe_sweep_back(chain)
        if not self.keep_outputs:
            for i in chain.in_kappa_order():
                if i not in self.roots:
                    self.handles.pop(i, None)
        if self.sample_axis is None:
            return
        self.chains_left[chain.head[self.sample_axis]] -= 1
        n = len(self.grid.variants) - 1
        while self.done_prefix < n and self.chains_left[self.done_prefix + 1] == 0:
            self.done_prefix += 1
            if self.stop is not None and self.done_prefix % self.stop.batch == 0 and not self.stopped:
                self.judge_stability(self.done_prefix)

    def judge_stability(self, samples: int) -> None:
        """monte_carlo.stop_when_stable: the band of the first `samples` draws against the batch before."""
        self.writer.flush()
        band = uncertainty.band_of_first(uncertainty.open_for_band(self.store_path), samples)
        self.checked.append((samples, band))
        if len(self.checked) < 2:
            return
        move_ft, move_kn = uncertainty.band_moves(self.checked[-2][1], band)
        if move_ft <= self.stop.tolerance_ft and move_kn <= self.stop.tolerance_kn:
            not_submitted = len({c.head[self.sample_axis] for c in self.pending})
            self.stopped = {"samples": samples, "compared_with": self.checked[-2][0], "move_ft": move_ft,
                            "move_kn": move_kn, "tolerance_ft": self.stop.tolerance_ft,
                            "tolerance_kn": self.stop.tolerance_kn, "not_submitted": not_submitted}
            self.pending.clear()

    def maybe_sweep_back(self, chain: Chain) -> None:
        """Once every point of a chain has arrived: sweep it back (unless it has nothing new and was swept)."""
        spec = self.grid.spec
        order = chain.in_kappa_order()
        fresh = [i for i in order if i in self.latest]
        if not spec.continuation.sweep_back:
            return
        if not fresh and self.state is not None and all(self.state.swept_back[i] for i in order):
            return
        parts = [self.latest.get(i) or self.stored_point(i) for i in order]
        fut = self.client.submit(sweep_back, tuple(self.grid.jobs[i] for i in order), parts,
                                 self.reference_value(chain), chain.start, 6, spec.solver.mesh_check, pure=False,
                                 key=f"hv-back-{self.run_id}-{'-'.join(map(str, chain.head))}-{len(self.backs)}")
        self.backs[fut] = chain
        if self.queue is not None:
            self.queue.add(fut)

    def reference_value(self, chain: Chain):
        ref = self.reference_of(chain)
        return ref.result() if isinstance(ref, Future) else ref

    def stored_point(self, idx) -> StoredPoint:
        st = self.state
        status = FLAGS[st.status[idx]]
        warm = read_warm(self.store_path, idx, self.constant_nacelle) if status == "verified" else None
        return StoredPoint(idx, status, float(st.rho[idx]), warm)

    # Collection ---------------------------------------------------------------------------------------------
    def collect(self) -> None:
        self.queue = as_completed(list(self.ref_futures) + list(self.segments) + list(self.trims) + list(self.backs))
        for fut in self.queue:
            if fut in self.trims:
                if fut.status == "finished":
                    self.writer.write_trim(fut.result())
                    self.trims_done += 1
            elif fut in self.ref_futures:
                self.ref_futures.pop(fut)
                if fut.status == "finished":
                    out = fut.result()
                    self.writer.write_reference(out)
                    self.references_done += 1
                    if out.message:
                        self.messages[out.index] = out.message
            elif fut in self.backs:
                chain = self.backs.pop(fut)
                if fut.status == "finished":
                    outs = fut.result()
                    self.improved += sum(o.result.improved and StartLabel.parse(o.result.start).pass_ is not None
                                         for o in outs)
                    for out in outs:
                        self.write(out, count=False)
                    self.writer.mark_swept_back([i for i in chain.in_kappa_order() if i not in self.latest
                                                 or not self.latest[i].swept_back])
            else:
                self.collect_segment(fut)

    def collect_segment(self, fut) -> None:
        indices, prev, upstream, label, chain = self.segments.pop(fut)
        if fut.status == "finished":
            outputs = fut.result()
        elif upstream is not None and upstream in self.dead:
            # Collateral of a dead upstream segment (tasks never raise; a worker died): submitted again,
            # from the upstream's own resubmission if it had one, else cold.
            self.dead.add(fut)
            self.in_flight -= len(indices)
            self.submit(indices, prev, chain, label, tag=f"-retry{len(self.dead)}")
            return
        else:  # its own worker process died, repeatedly (the scheduler retries elsewhere first)
            self.dead.add(fut)
            message = f"{type(fut.exception()).__name__}: {fut.exception()}".splitlines()[0]
            outputs = [PointOutput(i, self.grid.jobs[i].point_hash, PointResult(status="crashed"), None, "", message)
                       for i in indices]
        self.in_flight -= len(indices)
        for out in outputs:
            self.write(out)
            self.bar.update(out.result.status)
        if fut not in self.dead and not self.roots.intersection(indices):  # a root seeds chains not yet submitted
            fut.release()
        waiting = self.waiting[chain.head]
        waiting.difference_update(indices)
        if not waiting:
            self.chain_done(chain)
        self.top_up()

    def write(self, out: PointOutput, count: bool = True) -> None:
        self.writer.write_point(out)
        self.latest[out.index] = out if self.keep_outputs else _slim(out)
        if count:
            self.computed_points.add(out.index)
            self.solve_s += out.result.solve_s
            self.build_s += out.result.build_s
        if out.message:
            self.messages[out.index] = out.message

    def rescue_in_weight(self) -> None:
        """Points of this run that found no answer, started from their nearest verified neighbour in weight (same
        kappa and other coordinates), round after round while any is rescued; rescued chains are swept back."""
        w_axis = self.grid.dims.index("weight_lb")
        n_w = len(self.grid.coords["weight_lb"])
        self.writer.flush()  # slim records' solutions are read back from the store
        for _ in range(max(n_w - 1, 0)):
            failed = [i for i in sorted(self.computed_points)
                      if self.latest[i].result.status not in ANSWERED]
            futures = {}
            for idx in failed:
                source = self.weight_neighbour(idx, w_axis, n_w)
                if source is None:
                    continue
                chain = self.chain_of[idx]
                fut = self.client.submit(solve_task, self.grid.jobs[idx], source, "weight",
                                         self.reference_value(chain), pure=False,
                                         key=f"hv-rescue-{self.run_id}-{'-'.join(map(str, idx))}-{len(futures)}")
                futures[fut] = idx
            rescued_chains = {}
            for fut in as_completed(list(futures)):
                if fut.status != "finished":
                    continue
                out = fut.result()
                if out.result.status in BOUNDARY:
                    self.rescued += 1
                    self.write(out, count=False)
                    chain = self.chain_of[out.index]
                    rescued_chains[chain.head] = chain
            if not rescued_chains:
                return
            for chain in rescued_chains.values():
                self.maybe_sweep_back(chain)
            backs = list(self.backs)
            self.queue = as_completed(backs)
            for fut in self.queue:
                chain = self.backs.pop(fut)
                if fut.status == "finished":
                    for out in fut.result():
                        self.write(out, count=False)

    def weight_neighbour(self, idx, w_axis: int, n_w: int):
        """The verified solution nearest in weight at the same kappa and other coordinates (this run's or stored)."""
        for step in range(1, n_w):
            for j in (idx[w_axis] - step, idx[w_axis] + step):
                if not 0 <= j < n_w:
                    continue
                other = idx[:w_axis] + (j,) + idx[w_axis + 1:]
                out = self.latest.get(other)
                if out is not None and out.result.status == "verified":
                    if out.carry is None and not self.keep_outputs:  # a slim record: its solution is stored
                        warm = read_warm(self.store_path, other, self.constant_nacelle)
                        return StoredPoint(other, "verified", out.result.rho, warm) if warm is not None else None
                    return out
                if out is None and self.state is not None and self.state.status[other] == CODE["verified"]:
                    return self.stored_point(other)
        return None

    def failure_list(self) -> list[dict]:
        out = []
        for idx in sorted(self.computed_points):
            r = self.latest[idx]
            if r.result.status not in ANSWERED:  # no_region is an answer, not a failure
                out.append({"status": r.result.status, "message": r.message, "worker": r.worker,
                            **{d: _coord(self.grid, d, i) for d, i in zip(self.grid.dims, idx)}})
        return out


@dataclass(slots=True)
class _Outcome:
    status: str
    rho: float
    improved: bool
    start: str = ""


@dataclass(slots=True)
class _Written:
    """What the run keeps of a written point it will not warm-start from (no trajectory, no solutions): the
    fields of a PointOutput its bookkeeping reads, in a few hundred bytes."""

    index: tuple
    result: _Outcome
    worker: str
    message: str
    swept_back: bool
    carry: None = None


def _slim(out: PointOutput) -> _Written:
    r = out.result
    return _Written(out.index, _Outcome(r.status, float(r.rho), bool(r.improved)), out.worker, out.message,
                    bool(out.swept_back))


def _coord(grid: Grid, dim: str, i: int):
    value = grid.coords[dim][i]
    return value.item() if isinstance(value, np.generic) else value
