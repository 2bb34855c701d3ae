"""A margin-field run: the grid checked against the store, one task per speed column on the client, each
column written as it completes, the run recorded (a crash loses only the columns in flight)."""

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
from pipeline.sweep.field import FieldGrid, build_field_grid, field_sweep_hash, reusable, solve_column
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
            workers=threads, parallel_efficiency=solve_s / (wall * threads) if wall > 0 and solve_s > 0 else 0.0,
            dashboard=dashboard_link(client), created_store=created,
            failures=failures[:200], stale=stale, finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        record = {"id": f"{time.time_ns():x}"[-8:], "finished": summary.finished, "force": force,
                  "points": summary.points, "stale": stale, "reused": summary.reused, "computed": summary.computed,
                  "wall_s": wall, "solve_s": solve_s, "workers": threads, "failed": len(failures),
                  "summary": summary.line(), "counts": counts}
        writer.finish(record, attrs)
    return summary
