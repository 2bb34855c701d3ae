"""The sweep: continuation chains along kappa as dask.distributed futures, results written as they complete.

Each chain (every coordinate but kappa) starts at the kappa nearest `continuation.start_kappa_deg` and runs
outward both ways, each point warm-started from its neighbour (a task solves a few consecutive points); a chain of a perturbed or sampled parameter
set starts from the nominal chain's first point. Points already in the store with the same content hash
and a verified status are reused (and still seed their neighbours); everything else is solved.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
import uuid
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from distributed import Client, Future, as_completed

from model.ocp.result import PointResult
from model.version import code_fingerprint
from pipeline.engine import worker_threads
from pipeline.grid import Grid, build_grid
from pipeline.spec import SpecError, load_spec
from pipeline.store import (
    CODE,
    FLAGS,
    StoreLock,
    StoreWriter,
    check_compatible,
    prepare,
    read_state,
    read_warm,
    store_attrs,
)
from pipeline.tasks import PointOutput, solve_segment, trim_task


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

    def to_dict(self) -> dict:
        return asdict(self)

    def text(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.counts.items() if v)
        return (f"{self.store}: {self.points} points; computed {self.computed}, reused {self.reused}; "
                f"trims {self.trims}\n  status: {counts}\n"
                f"  wall {self.wall_s:.1f} s, summed solve {self.solve_s:.1f} s (+ solver builds {self.build_s:.1f} s)"
                f" on {self.workers} worker threads: parallel efficiency {100 * self.parallel_efficiency:.0f} %")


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
    """Validate the spec and, if the store exists, that it holds the same grid; touches nothing."""
    spec_path, store_path = Path(spec_path), Path(store_path)
    grid = build_grid(load_spec(spec_path), spec_path, overrides)
    if store_path.exists():
        check_compatible(store_path, grid)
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


def preview(grid: Grid, store_path: Path | str, force: bool = False, retry_failed: bool = False) -> dict:
    """What a run would do, without running: grid shape, points to solve and to reuse."""
    store_path = Path(store_path)
    state = read_state(store_path) if store_path.exists() else None
    reused = len(reusable_points(grid, state, force, retry_failed))
    return {"store": str(store_path), "exists": state is not None, "dims": dict(zip(grid.dims, grid.shape)),
            "points": len(grid.jobs), "chains": len(grid.chains), "to_solve": len(grid.jobs) - reused,
            "to_reuse": reused, "trims": len(grid.trims)}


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
    run_id = uuid.uuid4().hex[:8]

    reusable = reusable_points(grid, state, force, retry_failed)
    todo = len(grid.jobs) - len(reusable)
    bar = Progress(todo, stream, progress)

    # A task solves a segment: consecutive points of one branch, each warm from the one before. Points of a
    # branch are sequential anyway, so segments cost no parallelism; they divide the per-task cost of the
    # scheduler and the client (several ms each) among several solves.
    per_task = grid.spec.continuation.points_per_task
    segments: dict = {}  # future -> (point indices, upstream future or None)
    handles: dict = {}  # point index -> its segment's future, or ('stored', index) for a reused point
    dead: set = set()  # futures whose worker died (their own fault, or an upstream's)
    constant_nacelle = grid.spec.problem.constant_nacelle

    def upstream_of(prev):
        if prev is None:
            return None
        h = handles[prev]
        if isinstance(h, tuple):  # a reused neighbour seeds from its stored solution
            return read_warm(store_path, h[1], constant_nacelle)
        return h

    def submit(indices: list, prev, tag: str = ""):
        upstream = upstream_of(prev)
        if isinstance(upstream, Future) and upstream in dead:  # its upstream died: start cold
            upstream = None
        fut = client.submit(solve_segment, tuple(grid.jobs[i] for i in indices), upstream, pure=False,
                            key=f"hv-points-{run_id}{tag}-{'-'.join(map(str, indices[0]))}-{len(indices)}")
        segments[fut] = (indices, prev, upstream if isinstance(upstream, Future) else None)
        for i in indices:
            handles[i] = fut
        return fut

    def walk(points: list, prev) -> None:
        """Submit a branch (the points after `prev`) as segments, stepping over reused points."""
        run: list = []
        for idx in points:
            if idx in reusable:
                if run:
                    submit(run, prev)
                    prev = run[-1]
                    run = []
                handles[idx] = ("stored", idx)
                prev = idx
                continue
            run.append(idx)
            if len(run) == per_task:
                submit(run, prev)
                prev, run = run[-1], []
        if run:
            submit(run, prev)

    for chain in sorted(grid.chains, key=lambda c: c.root is not None):  # nominal chains first: others seed from them
        walk([chain.start], chain.root)
        for branch in (chain.up, chain.down):
            walk(branch, chain.start)
    trims = {client.submit(trim_task, t, key=f"hv-trim-{run_id}-{'-'.join(map(str, t.index))}", pure=False): t
             for t in grid.trims
             if force or state is None or state.trim_hash[t.index] != np.uint64(t.trim_hash)}

    if created:  # a new store is made while the first solves run (nothing arrives before it exists)
        prepare(store_path, grid, attrs)
        writer = StoreWriter(store_path)

    computed: Counter = Counter()
    solve_s = build_s = 0.0
    failures: list[dict] = []
    trims_done = 0
    queue = as_completed(list(segments) + list(trims))
    try:
        for fut in queue:
            if fut in trims:
                if fut.status == "finished":
                    writer.write_trim(fut.result())
                    trims_done += 1
                continue
            indices, prev, upstream = segments.pop(fut)
            if fut.status == "finished":
                outputs = fut.result()
            elif upstream is not None and upstream in dead:
                # Collateral of a dead upstream segment (tasks never raise; a worker died): submitted again,
                # from the upstream's own resubmission if it had one, else cold.
                dead.add(fut)
                queue.add(submit(indices, prev, tag=f"-retry{len(dead)}"))
                continue
            else:  # its own worker process died, repeatedly (the scheduler retries elsewhere first)
                dead.add(fut)
                message = f"{type(fut.exception()).__name__}: {fut.exception()}".splitlines()[0]
                outputs = [PointOutput(i, grid.jobs[i].point_hash, PointResult(status="crashed"), None, "", message)
                           for i in indices]
            for out in outputs:
                writer.write_point(out)
                r = out.result
                computed[r.status] += 1
                solve_s += r.solve_s
                build_s += r.build_s
                if r.status != "verified":
                    failures.append({"status": r.status, "message": out.message, "worker": out.worker,
                                     **{d: _coord(grid, d, i) for d, i in zip(grid.dims, out.index)}})
                bar.update(r.status)
            if fut not in dead:
                fut.release()
    except BaseException:  # interrupted or failed: what arrived is kept
        writer.close()
        raise

    wall = time.perf_counter() - start
    threads = worker_threads(client)
    writer.flush()
    final = read_state(store_path).status
    counts = {name: int(np.sum(final == code)) for code, name in enumerate(FLAGS)}
    summary = SweepSummary(
        store=str(store_path), points=len(grid.jobs), reused=len(reusable), computed=sum(computed.values()),
        counts=counts, computed_counts=dict(computed), trims=trims_done, wall_s=wall, solve_s=solve_s,
        build_s=build_s, workers=threads,
        parallel_efficiency=solve_s / (wall * threads) if wall > 0 and solve_s > 0 else 0.0,
        dashboard=str(getattr(client, "dashboard_link", "") or ""), created_store=created, failures=failures)
    run = {"id": run_id, "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "force": force,
           **{k: getattr(summary, k) for k in ("points", "reused", "computed", "wall_s", "solve_s", "workers")},
           "counts": counts, "failures": failures[:200]}
    writer.finish(run, attrs)
    return summary


def _coord(grid: Grid, dim: str, i: int):
    value = grid.coords[dim][i]
    return value.item() if isinstance(value, np.generic) else value
