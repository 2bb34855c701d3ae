"""Boundary analysis of a 10,000-point synthetic store: wall time and peak memory, and proof that it does not
load what it does not need.

The store has the sweep store's layout (pipeline/store/synthetic.py): 500 diagrams (25 weights x 4 Omega_min x 5
delays) x 20 rays, each ray with a 44-node trajectory of 15 variables (11 nodes filled, as an 11-node sweep
leaves them) and, with --warm, the 2,689-value warm-start vectors of a real 11-node store (NaN), in the group
'warm' as a sweep store keeps them (store layout 2; layout 1 had them beside the results). The analysis reads
h0, V0, status, quality and the per-diagram reference values only; its peak traced memory is compared with the
size of the trajectories it leaves on disk.

    .venv/bin/python benchmarks/bench_analysis.py [--points 10000] [--warm] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import shapely
import xarray as xr
import zarr

from pipeline.analysis.boundary import analyze, boundary_of
from pipeline.analysis.derived import open_store, write_boundary
from pipeline.analysis.membership import covers
from pipeline.store.schema import WARM_GROUP
from pipeline.store.synthetic import TRAJECTORY, bell, synthetic_store, write_store

WARM_SIZES = {"warm_w": 830, "warm_lam_x": 830, "warm_lam_g": 1029}  # an 11-node store's NLP (nlp_w, nlp_g)


def build(points: int, warm: bool, path: Path) -> tuple[float, int]:
    n_kappa = 20
    diagrams = points // n_kappa
    n_w = max(1, diagrams // 20)
    axes = {"weight_lb": list(np.linspace(12500.0, 15000.0, n_w)), "omega_min": [0.6, 0.7, 0.78, 0.85],
            "delay_s": [0.0, 0.25, 0.5, 0.75, 1.0]}

    def curve(at):
        g = (at["weight_lb"] - 12000.0) / 3000.0 * (1 + 0.3 * at["delay_s"]) * (at["omega_min"] / 0.78)
        return bell(20.0 - 8 * g, 80 + 150 * g, 5 + 25 * g, 0.2, 1.0)

    def h_c(at):
        return 50.0 + 70.0 * (at["weight_lb"] - 12000) / 3000

    ds = synthetic_store(curve, axes, np.linspace(-85, 85, n_kappa), h_c,
                         hover_checks=True, node_size=44, name="bench_analysis")
    t = time.perf_counter()
    write_store(ds, path)
    if warm:  # a group of its own, as in a sweep store
        dims = ds["status"].dims
        group = xr.Dataset({name: (dims + (("nlp_g" if name == "warm_lam_g" else "nlp_w"),),
                                   np.full(ds["status"].shape + (n,), np.nan)) for name, n in WARM_SIZES.items()},
                           coords={d: ds[d] for d in dims})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            group.to_zarr(path, group=WARM_GROUP, mode="w", zarr_format=3, consolidated=False)
            zarr.consolidate_metadata(path)
    return time.perf_counter() - t, int(ds["status"].size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=10_000)
    ap.add_argument("--warm", action="store_true", help="also store warm-start vectors (NaN) as a real store does")
    ap.add_argument("--keep", help="directory to keep the store in (default: a temporary one, removed)")
    args = ap.parse_args()
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_analysis_"))
    root.mkdir(parents=True, exist_ok=True)
    path = root / "synthetic.zarr"
    try:
        t0 = time.perf_counter()
        write_s, n = build(args.points, args.warm, path)
        build_s = time.perf_counter() - t0
        ds = open_store(path)
        skipped = [v for v in ds.data_vars if "node" in ds[v].dims]
        warm_mb = (sum(v.nbytes for v in xr.open_zarr(path, group=WARM_GROUP).data_vars.values()) / 2**20
                   if args.warm else 0.0)
        skipped_mb = sum(ds[v].nbytes for v in skipped) / 2**20 + warm_mb
        all_mb = sum(ds[v].nbytes for v in ds.data_vars) / 2**20 + warm_mb
        disk_mb = sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2**20
        del ds

        analyze(open_store(path))  # once for the imports it triggers (xarray's array-type checks load modules)
        t = time.perf_counter()
        ds = open_store(path)
        bds = analyze(ds)
        analyze_s = time.perf_counter() - t
        # Peak memory in a second pass: tracing every allocation slows the analysis several times over.
        del bds
        tracemalloc.start()
        bds = analyze(open_store(path))
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()

        t = time.perf_counter()
        write_boundary(path, bds)
        write_s_group = time.perf_counter() - t

        at = {d: bds[d].values[0] for d in bds["boundary_status"].dims}
        b = boundary_of(bds, **at)
        rng = np.random.default_rng(0)
        V, h = rng.uniform(0, 40, 100_000), rng.uniform(0, 300, 100_000)
        t = time.perf_counter()
        covers(b, V, h)
        query_s = time.perf_counter() - t
        statuses = dict(zip(*np.unique(bds["boundary_status"].values, return_counts=True)))
        result = {
            "points": n, "diagrams": int(bds["boundary_status"].size), "rays_per_diagram": int(ds.sizes["kappa_deg"]),
            "build_s": round(build_s, 2), "write_store_s": round(write_s, 2), "store_on_disk_MiB": round(disk_mb, 1),
            "store_in_memory_MiB": round(all_mb, 1), "not_read_MiB (trajectories, warm starts)": round(skipped_mb, 1),
            "analysis_s": round(analyze_s, 3),
            "analysis_ms_per_diagram": round(1e3 * analyze_s / bds["boundary_status"].size, 2),
            "analysis_peak_traced_MiB": round(peak / 2**20, 1), "write_boundary_group_s": round(write_s_group, 3),
            "membership_100k_points_s": round(query_s, 4),
            "boundary_statuses": {int(k): int(v) for k, v in statuses.items()},
            "process_max_rss_MiB": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "shapely": shapely.__version__, "trajectory_variables": len(TRAJECTORY),
        }
        print(json.dumps(result, indent=2))
        if peak / 2**20 > 0.5 * skipped_mb:
            print("WARNING: the analysis' peak memory is comparable to the trajectories it should not read")
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
