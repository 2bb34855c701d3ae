"""Cold wall time of whole paper specs (`hv sweep SPEC --store fresh --workers 2`), this tree against a baseline
commit in the same run: each spec swept by both trees in turn, alternating, so that both see the same load.

The baseline is checked out into a temporary git worktree and imported ahead of this tree's installed package
(PYTHONPATH), with the same virtual environment; every sweep starts its own LocalCluster, as a user's does. Prints
per spec and tree the wall time of each repeat, the median, and the ratio baseline / this tree, and the points'
statuses, so that a faster tree that answers worse shows.

Run: .venv/bin/python benchmarks/bench_figures.py [--specs fig4_oei,fig7_aei] [--baseline REV] [--repeat 1]
     [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def sweep(tree: Path | None, spec: Path, store: Path, workers: int) -> tuple[float, dict]:
    """One cold sweep in a fresh process: (wall seconds, status counts)."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    env["HV_CACHE_DIR"] = env.get("HV_CACHE_DIR", str(Path.home() / ".cache" / "tiltrotor-hv"))
    shutil.rmtree(store, ignore_errors=True)
    # The installed command's entry point (`entry`: main without the interpreter's last collections); a baseline
    # older than it has only `main`.
    code = ("import sys, pipeline.cli.main as m; sys.exit(getattr(m, 'entry', m.main)(sys.argv[1:]))")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, "sweep", str(spec), "--store", str(store), "--workers",
                    str(workers), "--no-progress"], env=env, check=True, capture_output=True, cwd=tree or ROOT)
    wall = time.perf_counter() - t0
    counts = subprocess.run([sys.executable, "-c", (
        "import sys, json, numpy as np, xarray as xr; ds = xr.open_zarr(sys.argv[1]);"
        "f = ds.status.attrs; names = dict(zip(f['flag_values'], f['flag_meanings'].split()));"
        "v, n = np.unique(ds.status.values, return_counts=True);"
        "print(json.dumps({names[int(a)]: int(b) for a, b in zip(v, n)}))"), str(store)],
        env=env, check=True, capture_output=True, text=True).stdout
    return wall, json.loads(counts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specs", default="fig4_oei,fig7_aei", help="spec names under configs/sweeps/")
    ap.add_argument("--baseline", help="a git revision to compare against (default: none, this tree only)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", help="a folder to keep the last run's stores in (SPEC.TREE.zarr), to compare answers")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees: dict[str, Path | None] = {"this tree": None}
        if args.baseline:
            base = tmp / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.baseline],
                           check=True, capture_output=True)
            trees = {f"baseline {args.baseline}": base, "this tree": None}
        try:
            for name in args.specs.split(","):
                times: dict[str, list[float]] = {k: [] for k in trees}
                for r in range(args.repeat):
                    for label, tree in trees.items():
                        spec = (tree or ROOT) / "configs" / "sweeps" / f"{name}.yaml"
                        wall, counts = sweep(tree, spec, tmp / f"{name}.zarr", args.workers)
                        times[label].append(wall)
                        if args.keep:
                            kept = Path(args.keep) / f"{name}.{'baseline' if tree else 'tree'}.zarr"
                            shutil.rmtree(kept, ignore_errors=True)
                            shutil.copytree(tmp / f"{name}.zarr", kept)
                        print(f"{name} [{label}] run {r + 1}: {wall:.1f} s, {counts}", flush=True)
                medians = {k: statistics.median(v) for k, v in times.items()}
                line = ", ".join(f"{k} {v:.1f} s" for k, v in medians.items())
                if len(medians) == 2:
                    (_, bt), (_, t) = medians.items()
                    line += f"; ratio {bt / t:.2f}x"
                print(f"{name}: median {line}", flush=True)
        finally:
            if args.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "baseline")],
                               check=False, capture_output=True)


if __name__ == "__main__":
    main()
