"""A sweep run: the spec planned against the store, the graph (pipeline/sweep/graph.py) submitted and collected
on a client, the results written as they complete, and the run's summary.

Each chain (every coordinate but kappa) starts at the kappa nearest `continuation.start_kappa_deg` and runs
outward both ways, each point warm-started from its neighbour (a task solves a few consecutive points); a chain
of a perturbed or sampled parameter set starts from the nominal chain's first point. Points already in the store
with the same content hash and an outcome that says something about the point are reused (and still seed their
neighbours), where their chain was complete (swept back, rescued: `swept_back` on every point); a chain a killed
run left incomplete is solved again whole, so that a resumed store holds what an uninterrupted run stores
(issue 22, item 2); everything else is solved.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections import Counter
from pathlib import Path

import numpy as np
from distributed import Client

from model.version import code_fingerprint
from pipeline.analysis import bands as uncertainty
from pipeline.analysis.quality import quality_flags
from pipeline.errors import AnalysisError, SpecError
from pipeline.store.compat import check_compatible, prepare
from pipeline.store.layout import store_attrs
from pipeline.store.lock import StoreLock
from pipeline.store.schema import CODE, FLAGS
from pipeline.store.state import read_state
from pipeline.store.writer import StoreWriter
from pipeline.sweep.cluster import (
    dashboard_link,
    is_started,
    start_seconds,
    trim_threshold,
    when_started,
    worker_threads,
)
from pipeline.sweep.graph import ChainGraph, complete_chains
from pipeline.sweep.grid import Grid, build_grid
from pipeline.sweep.progress import Progress
from pipeline.sweep.spec import load_spec
from pipeline.sweep.summary import SweepSummary

log = logging.getLogger(__name__)












def sweep_hash(grid: Grid) -> str:
    payload = json.dumps({"spec": grid.spec.model_dump(mode="json"), "vehicle": dict(grid.vehicle.values),
                          "code": code_fingerprint()}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def plan_sweep(spec_path: Path | str, store_path: Path | str, overrides: dict[str, float] | None = None):
    """Validate the spec and, if the store exists, that it holds the same grid and is undamaged (every chunk
    decoded: a garbled one is refused before any cluster starts); touches nothing."""
    spec_path, store_path = Path(spec_path), Path(store_path)
    spec = load_spec(spec_path)
    if spec.axes.is_field:  # a grid of fixed starts: pipeline/sweep/field.py
        from pipeline.sweep.field_run import plan_field

        return plan_field(spec, spec_path, store_path, overrides)
    grid = build_grid(spec, spec_path, overrides)
    if store_path.exists():
        from pipeline.store.field import is_field_store

        if is_field_store(store_path):
            raise SpecError(f"{store_path}: a margin-field store, and {spec_path} sweeps rays; give another --store")
        check_compatible(store_path, grid, chunks=True)
        grid.chunks_checked = str(store_path)
    return grid


# Outcomes that say nothing about the point itself: always solved again.
RETRY = frozenset(CODE[s] for s in ("not_run", "crashed", "time_limit"))


def reusable_points(grid: Grid, state, force: bool = False, retry_failed: bool = False) -> set:
    """Indices of stored points that are current (same content hash), of a chain a run completed
    (pipeline/sweep/graph.py, complete_chains), and need no new solve."""
    if force or state is None:
        return set()
    complete = complete_chains(grid, state)
    return {idx for idx, job in grid.jobs.items()
            if idx[:-1] in complete and state.point_hash[idx] == np.uint64(job.point_hash)
            and state.status[idx] not in RETRY and not (retry_failed and state.status[idx] != CODE["verified"])}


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
    if not isinstance(grid, Grid):  # a margin field
        from pipeline.sweep.field_run import preview_field

        return preview_field(grid, store_path, force, retry_failed)
    store_path = Path(store_path)
    state = read_state(store_path, journal=True) if store_path.exists() else None
    reused = len(reusable_points(grid, state, force, retry_failed))
    return {"store": str(store_path), "exists": state is not None, "dims": dict(zip(grid.dims, grid.shape)),
            "points": len(grid.jobs), "chains": len(grid.chains), "to_solve": len(grid.jobs) - reused,
            "to_reuse": reused, "stale": len(stale_points(grid, state)), "trims": len(grid.trims)}


def wall_phases(start: float, collecting: float, busy_before: float, references_done: tuple[float, float] | None,
                collected: float, busy_collected: float, end: float) -> dict[str, float]:
    """The run's wall time split on the client's clock, so that the parts add up to it: setting up (the store
    opened or created, the graph submitted), the reference search (until the last reference point arrived), the
    solves (until the last result arrived and the rescues ended) and writing (the client's time in the store's
    writer while results arrived, and everything after the last one: quality flags, the run's record). Writing
    while results arrive is taken out of the phase it happened in."""
    ref_at, busy_ref = references_done if references_done is not None else (collecting, busy_before)
    return {"setup_s": collecting - start, "reference_search_s": (ref_at - collecting) - (busy_ref - busy_before),
            "solves_s": (collected - ref_at) - (busy_collected - busy_ref),
            "writing_s": (busy_collected - busy_before) + (end - collected)}


def _same_code(client: Client) -> None:
    """Points are hashed with the client's model code; workers running other code would store mislabelled
    results."""
    fingerprint = code_fingerprint()
    stray = {w for w, fp in client.run(code_fingerprint).items() if fp != fingerprint}
    if stray:
        raise SpecError(f"--scheduler: {len(stray)} worker(s) run different model code than this client "
                        f"(e.g. {min(stray)}); install the same tiltrotor-hv version on every worker")


def _allocator_hint(client: Client) -> None:
    """One line where workers run with MALLOC_TRIM_THRESHOLD_ set (the default of Dask's nanny, on workers of
    one's own, or exported in the shell): every solve is then about 30 % slower (pipeline/sweep/cluster.py
    NATIVE_MALLOC, docs/clusters.md). The results are the same either way."""
    trimmed = [w for w, value in client.run(trim_threshold).items() if value is not None]
    if trimmed:
        log.warning("hv: note: %d worker(s) run with MALLOC_TRIM_THRESHOLD_ set (e.g. %s), which makes every solve"
                    " about 30 %% slower; unset it on the workers (docs/clusters.md)", len(trimmed), min(trimmed))


def run_sweep(spec_path: Path | str, store_path: Path | str, client: Client, force: bool = False,
              overrides: dict[str, float] | None = None, progress: bool = True, stream=None,
              grid: Grid | None = None, retry_failed: bool = False) -> SweepSummary:
    """Validate the spec, create or reopen the store, solve what is missing, failed or stale."""
    start = time.perf_counter()
    store_path = Path(store_path)
    grid = grid or plan_sweep(spec_path, store_path, overrides)  # every spec error surfaces here
    if not isinstance(grid, Grid):  # a margin field
        from pipeline.sweep.field_run import run_field

        return run_field(grid, store_path, client, force, progress, stream, retry_failed)
    with StoreLock(store_path):
        return _run(grid, store_path, client, force, retry_failed, progress, stream, start)


def _run(grid: Grid, store_path: Path, client: Client, force: bool, retry_failed: bool, progress: bool, stream,
         start: float) -> SweepSummary:
    fingerprint = code_fingerprint()
    started_before = is_started(client)
    when_started(client, _same_code)  # an on-demand cluster that never starts (nothing to solve) runs no code
    when_started(client, _allocator_hint)
    attrs = store_attrs(grid, fingerprint, sweep_hash(grid))
    created = not store_path.exists()
    writer = state = None
    if not created:
        # The grid and metadata once more, now under the lock; every chunk was decoded by plan_sweep before the
        # cluster started (decoding them again doubled a rerun's reading of the store).
        prepare(store_path, grid, attrs, chunks=grid.chunks_checked != str(store_path))
        writer = StoreWriter(store_path)  # replays what an interrupted run journalled but never moved into the arrays
        state = read_state(store_path)
    run = ChainGraph(grid, store_path, client, state, reusable_points(grid, state, force, retry_failed), force,
                     Progress(0, stream, False))
    run.bar = Progress(len(grid.jobs) - len(run.reusable), stream, progress)
    run.submit_all()
    if created:  # a new store is made while the first solves run (nothing arrives before it exists)
        prepare(store_path, grid, attrs)
        writer = StoreWriter(store_path)
    run.writer = writer
    run.top_up()
    collecting, busy_before = time.perf_counter(), writer.busy_s
    try:
        run.collect()
        if grid.spec.continuation.weight_rescue:
            run.rescue_in_weight()
    except BaseException:  # interrupted or failed: what arrived is kept
        writer.close()
        raise
    finally:
        run.bar.close()

    collected, busy_collected = time.perf_counter(), writer.busy_s
    # An on-demand cluster started by this run's first task is not the run's work: `hv sweep` reports it as the
    # cluster's start, as it did when the cluster started before the run.
    cluster_s = start_seconds(client, started_before)
    wall = collected - start - cluster_s
    threads = worker_threads(client)
    tally = run.tally
    quality = writer.write_quality(quality_flags(writer.results()))
    final = read_state(store_path).status
    counts = {name: int(np.sum(final == code)) for code, name in enumerate(FLAGS)}
    computed = Counter(run.latest[i].result.status for i in run.computed_points)
    work = tally.solve_s + tally.build_s + tally.reference_s + tally.check_s
    summary = SweepSummary(
        store=str(store_path), points=len(grid.jobs), reused=len(run.reusable), computed=len(run.computed_points),
        counts=counts, computed_counts=dict(computed), trims=tally.trims, wall_s=wall, solve_s=tally.solve_s,
        build_s=tally.build_s, workers=threads,
        parallel_efficiency=work / (wall * threads) if wall > 0 and work > 0 else 0.0, reference_s=tally.reference_s,
        check_s=tally.check_s,
        dashboard=dashboard_link(client), created_store=created,
        failures=run.failure_list(), quality=quality, improved=tally.improved, rescued=tally.rescued,
        references=tally.references, stale=len(stale_points(grid, state)),
        finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), stopped_early=run.early.stopped,
        recorded_wall_s=wall)
    record = {"id": run.run_id, "finished": summary.finished, "force": force,
              **{k: getattr(summary, k) for k in ("points", "stale", "reused", "computed", "wall_s", "solve_s",
                                                   "workers", "improved", "rescued", "references")},
              "failed": len(summary.failures), "summary": summary.line(),
              "counts": counts, "quality": quality, "failures": summary.failures[:200],
              "stopped_early": run.early.stopped}
    writer.write_fixed_references(grid)  # with the spec attribute it goes with (h_c may have changed)
    writer.finish(record, attrs)
    summary.phases = wall_phases(start, collecting, busy_before, tally.references_done, collected, busy_collected,
                                 time.perf_counter())
    summary.phases["setup_s"] -= cluster_s
    summary.wall_s = sum(summary.phases.values())
    summary.parallel_efficiency = work / (summary.wall_s * threads) if summary.wall_s > 0 and work > 0 else 0.0
    if grid.variant_dim == "sample":  # the bands, their convergence and comparison, as the store's `band` group
        try:
            uncertainty.write_band(store_path)
        except AnalysisError as exc:  # the results are stored; only the analysis is missing, and says why
            log.warning("%s: no 'band' group written: %s", store_path, exc)
    return summary










