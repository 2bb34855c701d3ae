"""A margin-field run: the grid checked against the store, one task per speed column on the client, each
column written as it completes, then the pass across, the run recorded (a crash loses only the tasks in flight)."""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path

from distributed import Client, as_completed

from model.version import code_fingerprint
from pipeline.store.field import FieldPoint, check_field_store, create_field_store, read_field_points
from pipeline.store.layout import versions
from pipeline.store.lock import StoreLock
from pipeline.store.schema import FAILED, FLAGS
from pipeline.sweep.cluster import dashboard_link, is_started, start_seconds, worker_threads
from pipeline.sweep.field import (
    ACROSS_ROUNDS,
    FieldGrid,
    across_candidates,
    build_field_grid,
    field_sweep_hash,
    reusable,
    solve_across,
    solve_column,
)
from pipeline.sweep.progress import Progress
from pipeline.sweep.spec import SweepSpec
from pipeline.sweep.summary import SweepSummary


def plan_field(spec: SweepSpec, spec_path: Path | str, store_path: Path | str,
               overrides: dict[str, float] | None = None) -> FieldGrid:
    """Validate a field spec and, if the store exists, that it is a field store of the same grid."""
    grid = build_field_grid(spec, spec_path, overrides)
    store_path = Path(store_path)
    if store_path.exists():
        check_field_store(store_path, grid.inputs({}))
    return grid


def field_attrs(grid: FieldGrid) -> dict:
    return {"title": f"H-V margin field: {grid.spec.name}", "Conventions": "CF-1.10",
            "description": grid.spec.description, "spec_file": str(grid.spec_path),
            "spec": json.dumps(grid.spec.model_dump(mode="json"), sort_keys=True),
            "vehicle_file": grid.vehicle.path, "vehicle": json.dumps(dict(grid.vehicle.values), sort_keys=True),
            "code_fingerprint": code_fingerprint(), "sweep_hash": field_sweep_hash(grid),
            "versions": json.dumps(versions(), sort_keys=True)}


def preview_field(grid: FieldGrid, store_path: Path | str, force: bool = False, retry_failed: bool = False) -> dict:
    """What a run would do, without running."""
    store_path = Path(store_path)
    stored = read_field_points(store_path) if store_path.exists() else {}
    reused = len(reusable(grid, stored, force, retry_failed))
    return {"store": str(store_path), "exists": store_path.exists(), "dims": dict(zip(grid.dims, grid.shape)),
            "points": len(grid.jobs), "chains": len(grid.columns), "to_solve": len(grid.jobs) - reused,
            "to_reuse": reused, "stale": sum(1 for i, p in stored.items() if i in grid.jobs
                                             and p.point_hash != grid.jobs[i].point_hash), "trims": 0}


def crashed(job) -> FieldPoint:
    """A start whose column task died (its worker lost): no answer, solved again by the next run."""
    return FieldPoint(job.index, job.point_hash, "crashed", None, float("nan"), float("nan"), 0, 0.0)


def across_pass(grid: FieldGrid, store_path: Path, client: Client, writer) -> tuple[int, set, float]:
    """Every verified unsafe start next to a verified safe one, solved again from the safe neighbours' landings
    (pipeline/sweep/field.py, solve_across), in rounds: a start that turned safe offers its landing to its own
    unsafe neighbours in the next. Each round's starts are fixed before it runs and each task's answer depends
    only on what the store held then, so the stored numbers do not depend on which task finishes first. Returns
    (starts tried, the starts whose margin a neighbour's landing lowered, their solve time)."""
    points = read_field_points(store_path)
    tried, improved, solve_s = 0, set(), 0.0
    turned: set | None = None
    for _ in range(ACROSS_ROUNDS):
        todo = across_candidates(grid, points, turned)
        if not todo:
            break
        futures = {client.submit(solve_across, grid.jobs[i], points[i], [(grid.jobs[j], points[j]) for j in offers],
                                 pure=False, key=f"hv-across-{'-'.join(map(str, i))}-{time.time_ns()}"): i
                   for i, offers in todo.items()}
        turned = set()
        for fut in as_completed(list(futures), loop=client.loop):
            try:
                p = fut.result()
            except Exception:  # noqa: BLE001, S112 - a lost worker: the start keeps its column's answer, tried next run
                continue
            writer.write([p])
            solve_s += p.solve_s - points[p.index].solve_s
            tried += 1
            if p.across == 2:
                improved.add(p.index)
                if p.safe:
                    turned.add(p.index)
            points[p.index] = p
    return tried, improved, solve_s


def run_field(grid: FieldGrid, store_path: Path | str, client: Client, force: bool = False, progress: bool = True,
              stream=None, retry_failed: bool = False) -> SweepSummary:
    """Create or reopen the field store and solve every start it does not hold current."""
    start, started_before = time.perf_counter(), is_started(client)
    store_path = Path(store_path)
    with StoreLock(store_path):
        attrs = field_attrs(grid)
        created = not store_path.exists()
        if created:
            create_field_store(store_path, grid.inputs(attrs))
        else:
            check_field_store(store_path, grid.inputs(attrs))
        from pipeline.store.field import FieldWriter

        stored = read_field_points(store_path)
        keep = reusable(grid, stored, force, retry_failed)
        stale = sum(1 for i, p in stored.items() if i in grid.jobs and p.point_hash != grid.jobs[i].point_hash)
        writer = FieldWriter(store_path)
        bar = Progress(len(grid.jobs) - len(keep), stream, progress)
        futures = {}
        for column in grid.columns:
            if all(i in keep for i in column):
                continue
            jobs = [grid.jobs[i] for i in column]
            seeds = {k: keep[i] for k, i in enumerate(column) if i in keep}
            fut = client.submit(solve_column, jobs, seeds, pure=False, key=f"hv-field-{'-'.join(map(str, column[0]))}"
                                f"-{time.time_ns()}")
            futures[fut] = column
        computed: Counter = Counter()
        solve_s = 0.0
        try:
            for fut in as_completed(list(futures), loop=client.loop) if futures else ():
                try:
                    points = fut.result()
                except Exception:  # noqa: BLE001 - a lost worker: its column is recorded crashed (solved again)
                    points = [crashed(grid.jobs[i]) for i in futures[fut] if i not in keep]
                writer.write(points)
                for p in points:
                    computed[p.status] += 1
                    solve_s += p.solve_s
                    bar.update(p.status)
        finally:
            bar.close()
        tried, improved, across_s = across_pass(grid, store_path, client, writer)
        solve_s += across_s
        final = read_field_points(store_path)
        counts = {name: 0 for name in FLAGS}
        counts["not_run"] = len(grid.jobs) - len(final)
        for p in final.values():
            counts[p.status] += 1
        failures = [{"index": list(i), "status": p.status} for i, p in sorted(final.items()) if p.status in FAILED]
        wall = time.perf_counter() - start - start_seconds(client, started_before)  # the cluster's start: hv sweep's
        threads = worker_threads(client)
        summary = SweepSummary(
            store=str(store_path), points=len(grid.jobs), reused=len(keep), computed=sum(computed.values()),
            counts=counts, computed_counts=dict(computed), trims=0, wall_s=wall, solve_s=solve_s, build_s=0.0,
            improved=len(improved), across_tried=tried,
            workers=threads, parallel_efficiency=solve_s / (wall * threads) if wall > 0 and solve_s > 0 else 0.0,
            dashboard=dashboard_link(client), created_store=created,
            failures=failures[:200], stale=stale, finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        record = {"id": f"{time.time_ns():x}"[-8:], "finished": summary.finished, "force": force,
                  "points": summary.points, "stale": stale, "reused": summary.reused, "computed": summary.computed,
                  "wall_s": wall, "solve_s": solve_s, "workers": threads, "failed": len(failures),
                  "across_tried": tried, "across_improved": len(improved),
                  "summary": summary.line(), "counts": counts}
        writer.finish(record, attrs)
    return summary
