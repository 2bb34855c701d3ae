"""The wall times the test suite used to assert, measured and printed instead (a test that asserts a wall
time fails on a busy machine, and passes on a fast one whatever the code does):

- journal append: the median time of StoreWriter.write_point for one result with a warm start sized for the
  sweep's finest mesh (tests/test_store.py checks that the record round-trips; it asserted a median < 1 ms);
- stale-lock race: 300 trials of 2-4 forked processes racing for a lock left by a dead process
  (tests/test_store.py checks that exactly one wins each; it asserted the whole race < 10 s);
- wall-time budget: a point whose budget (0.02 s) ends its ladder after the first attempt (tests/test_ocp.py
  checks the status and the single attempt; it asserted solve_s < 1 s).

Run: .venv/bin/python benchmarks/bench_timings.py [--appends 200] [--trials 300]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import multiprocessing
import socket
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from model.ocp.problem import Structure
from model.ocp.result import PointResult, WarmStart
from model.ocp.transcription import nlp_dimensions
from pipeline.store.compat import prepare
from pipeline.store.layout import store_attrs
from pipeline.store.lock import StoreLock
from pipeline.store.writer import StoreWriter
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import SpecError, load_spec
from pipeline.sweep.tasks import PointOutput

AXES = {"case": ["oei", "aei"], "weight_lb": [13000, 14000], "omega_min": [0.78], "kappa_deg": [0, 45, 90]}


def fresh_store(tmp: Path) -> Path:
    path = tmp / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "layout", "axes": AXES}))
    grid = build_grid(load_spec(path), path)
    store = tmp / "t.zarr"
    prepare(store, grid, store_attrs(grid, "f" * 64, "h" * 64))
    return store


def journal_append_s(tmp: Path, appends: int) -> list[float]:
    store = fresh_store(tmp)
    writer = StoreWriter(store, flush_interval_s=1e9)
    n_w, n_g = writer._arrays["warm_w"].shape[-1], writer._arrays["warm_lam_g"].shape[-1]
    assert n_w >= nlp_dimensions(Structure(nodes=41, grading=1.6))[1]
    rng = np.random.default_rng(0)
    warm = WarmStart(Structure(nodes=41, grading=1.6), rng.normal(size=n_w), rng.normal(size=n_w),
                     rng.normal(size=n_g))
    result = PointResult(status="unverified", h0_ft=71.5, V0_kn=np.nan, iterations=17, warm=warm,
                         ipopt_status="Solve_Succeeded", mesh={"nodes": 41, "delay_nodes": 0, "grading": 1.6})
    times = []
    for k in range(appends):
        out = PointOutput((k % 2, k % 2, 0, 0, 0, k % 3), k + 1, result, None, "w")
        t0 = time.perf_counter()
        writer.write_point(out)
        times.append(time.perf_counter() - t0)
    writer.close()
    return times


def _contend(rank: int, trials: list[tuple[str, int]], barrier, results) -> None:
    for store, contenders in trials:
        barrier.wait()
        lock = None
        if rank < contenders:
            try:
                lock = StoreLock(Path(store)).__enter__()
                results.put((store, rank, "won"))
            except SpecError as exc:
                results.put((store, rank, str(exc)))
        barrier.wait()
        if lock is not None:
            lock.__exit__(None, None, None)


def lock_race_s(tmp: Path, n_trials: int) -> float:
    ctx = multiprocessing.get_context("fork")
    trials = [(str(tmp / f"s{t}.zarr"), 2 + t % 3) for t in range(n_trials)]
    for store, _ in trials:
        Path(f"{store}.lock").write_text(f"{socket.gethostname()} 999999999")
    barrier, results = ctx.Barrier(4, timeout=60), ctx.Queue()
    procs = [ctx.Process(target=_contend, args=(rank, trials, barrier, results)) for rank in range(4)]
    start = time.perf_counter()
    for proc in procs:
        proc.start()
    outcomes = [results.get(timeout=120) for _ in range(sum(n for _, n in trials))]
    for proc in procs:
        proc.join(timeout=60)
    elapsed = time.perf_counter() - start
    won = sum(o == "won" for _, _, o in outcomes)
    assert won == n_trials, f"{won} winners in {n_trials} trials"
    return elapsed


def budget_solve_s() -> tuple[float, str, int]:
    from model.ocp.driver import SolverOptions
    from model.ocp.problem import Conditions
    from model.ocp.solve import PointOptions, solve_point
    from model.params import load_vehicle

    options = PointOptions(solver=SolverOptions(max_iter=150, max_wall_time_s=0.02), refine=False)
    cond = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, V_c_kn=0.0)
    vehicle = load_vehicle().with_weight(30000)
    solve_point(vehicle, cond, Structure(nodes=11), options)  # the solver's build, once per process
    r = solve_point(vehicle, cond, Structure(nodes=11), options)
    return r.solve_s, r.status, len(r.attempts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--appends", type=int, default=200)
    ap.add_argument("--trials", type=int, default=300)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        times = journal_append_s(Path(tmp), args.appends)
    print(f"journal append: median {1e3 * statistics.median(times):.3f} ms, max {1e3 * max(times):.3f} ms"
          f" over {len(times)} appends (the test asserted a median < 1 ms)")
    with tempfile.TemporaryDirectory() as tmp:
        race = lock_race_s(Path(tmp), args.trials)
    print(f"stale-lock race: {race:.2f} s for {args.trials} trials of 2-4 processes (the test asserted < 10 s)")
    solve_s, status, attempts = budget_solve_s()
    print(f"wall-time budget 0.02 s: solve_s {solve_s:.3f} s, status {status}, {attempts} attempt(s)"
          f" (the test asserted solve_s < 1 s)")


if __name__ == "__main__":
    main()
