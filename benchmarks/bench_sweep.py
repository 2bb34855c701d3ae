"""Sweep throughput on the embedded LocalCluster: the same >= 40-point sweep with 1 worker, then 2 workers.

Prints speed-up (target >= 1.8 on 2 cores), overhead = (wall x workers - summed solve time) / summed solve
time (target <= 10 %), points per minute, and the CPU time of the client process (which also runs the
LocalCluster's scheduler and writes the store) per point. Solver builds are
done on every worker before the clock starts (model.ocp.solve.prepare_solvers through client.run) and
printed separately: they are paid once per worker process and structure, not per point.

Run: .venv/bin/python benchmarks/bench_sweep.py [--spec benchmarks/sweep_bench.yaml] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from model.ocp.solve import prepare_solvers
from pipeline.sweep.cluster import connect
from pipeline.sweep.grid import build_grid
from pipeline.sweep.run import run_sweep
from pipeline.sweep.spec import load_spec

HERE = Path(__file__).parent


def one(spec_path: Path, workers: int, tmp: Path) -> dict:
    grid = build_grid(load_spec(spec_path), spec_path)
    structures = sorted({job.structure for job in grid.jobs.values()}, key=repr)
    options = next(iter(grid.jobs.values())).options
    store = tmp / f"bench_{workers}.zarr"
    with connect(workers=workers, dashboard_address="127.0.0.1:0") as client:
        t0 = time.perf_counter()
        builds = client.run(prepare_solvers, structures, options)
        build_wall = time.perf_counter() - t0
        cpu0 = time.process_time()
        summary = run_sweep(spec_path, store, client, progress=False, grid=grid)
        client_cpu = time.process_time() - cpu0
    shutil.rmtree(store, ignore_errors=True)
    return {"workers": workers, "points": summary.computed, "wall_s": summary.wall_s, "solve_s": summary.solve_s,
            "late_build_s": summary.build_s, "prebuild_wall_s": build_wall,
            "prebuild_s": sum(builds.values()) / len(builds), "counts": summary.computed_counts,
            "overhead": (summary.wall_s * workers - summary.solve_s) / summary.solve_s,
            "points_per_min": 60 * summary.computed / summary.wall_s,
            "client_ms_per_point": 1000 * client_cpu / max(summary.computed, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(HERE / "sweep_bench.yaml"))
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()
    spec = Path(args.spec)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.workers.split(",")):
            rows.append(one(spec, n, Path(tmp)))
            r = rows[-1]
            print(f"workers {n}: {r['points']} points, wall {r['wall_s']:.1f} s, summed solve {r['solve_s']:.1f} s, "
                  f"overhead {100 * r['overhead']:.1f} %, {r['points_per_min']:.1f} points/min, "
                  f"client+scheduler CPU {r['client_ms_per_point']:.1f} ms/point, "
                  f"solver builds {r['prebuild_s']:.1f} s/worker "
                  f"before the clock (+{r['late_build_s']:.1f} s during the run), statuses {r['counts']}", flush=True)
    if len(rows) >= 2:
        base, top = rows[0], rows[-1]
        print(f"speed-up {top['workers']} vs {base['workers']} workers: {base['wall_s'] / top['wall_s']:.2f} "
              f"(target >= 1.8 for 2 vs 1); overhead at {top['workers']}: {100 * top['overhead']:.1f} %"
              " (target <= 10 %)")


if __name__ == "__main__":
    main()
