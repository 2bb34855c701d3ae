"""Where one diagram's work goes, in one process (one thread): its reference search, the point solves of its
chain, the consistency margins either side of each point, the sweep back, each with its iterations and time.

Iterations do not depend on the machine's load; times do. Solver builds happen on first use and are counted
with whatever needed them (the first point, the first margin).

Run: .venv/bin/python benchmarks/bench_chain.py [--spec configs/sweeps/fig4_oei.yaml] [--weight 14000]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from model.ocp import consistency
from pipeline.sweep import tasks
from pipeline.sweep.run import plan_sweep

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "configs" / "sweeps" / "fig4_oei.yaml"))
    ap.add_argument("--weight", type=float, default=14000.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        grid = plan_sweep(args.spec, Path(tmp) / "none.zarr")
    weights = grid.coords["weight_lb"]
    chain = next(c for c in grid.chains if weights[c.head[1]] == args.weight and c.root is None)

    checks: list[tuple[float, int]] = []
    original = consistency.margin_check

    def timed(*a, **k):
        t = time.perf_counter()
        c = original(*a, **k)
        checks.append((time.perf_counter() - t, c.iterations))
        return c

    consistency.margin_check = timed
    t0 = time.perf_counter()
    ref = tasks.reference_task(chain.reference) if chain.reference is not None else None
    t_ref = time.perf_counter() - t0
    if ref is not None:
        r = ref.reference
        its = sum(c.iterations for c in r.checks)
        print(f"reference search: {t_ref:.2f} s, {len(r.checks)} margins, {its} iterations; {r.status},"
              f" unsafe hover {r.h_low_ft:.2f}-{r.h_high_ft:.2f} ft, h_c {r.h_c_ft:.2f} ft")
    jobs = tuple(grid.jobs[i] for i in chain.in_kappa_order())
    t0 = time.perf_counter()
    outs = tasks.solve_segment(jobs, None, ref, "nominal")
    t_seg = time.perf_counter() - t0
    point_its = sum(o.result.iterations for o in outs)
    n_checks = len(checks)
    print(f"chain: {len(outs)} points in {t_seg:.2f} s; point solves {point_its} iterations,"
          f" {sum(o.result.solve_s for o in outs):.2f} s (builds {sum(o.result.build_s for o in outs):.2f} s)")
    if checks:
        ms = [1000 * t for t, _ in checks]
        print(f"consistency margins: {n_checks}, {sum(i for _, i in checks)} iterations (median"
              f" {statistics.median(i for _, i in checks):g}), median {statistics.median(ms):.0f} ms,"
              f" total {sum(ms) / 1000:.2f} s")
    t0 = time.perf_counter()
    back = tasks.sweep_back(jobs, outs, ref, start=chain.start, mesh_check=grid.spec.solver.mesh_check)
    print(f"sweep back{' + mesh check' if grid.spec.solver.mesh_check else ''}: {time.perf_counter() - t0:.2f} s,"
          f" {sum(1 for o in back if o.result.improved)} improved; consistency margins in it:"
          f" {len(checks) - n_checks}")
    print("statuses:", ", ".join(f"{o.result.status}" for o in outs))


if __name__ == "__main__":
    main()
