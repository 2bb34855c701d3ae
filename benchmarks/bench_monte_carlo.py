"""Monte Carlo at scale (configs/sweeps/monte_carlo_1000.yaml): points per minute on 1 and 2 workers, the
client's CPU per point, peak RSS of the client and of each worker, and how the memory changes with the number
of samples; optionally the fast settings' answers against the paper-style ones (branch search, sweep back).

    python benchmarks/bench_monte_carlo.py [--samples 40 160] [--agree 4]

Each configuration runs in a fresh process (so that its peak RSS is its own) on a fresh embedded LocalCluster
and a new store: the spec as it is but with `samples: n` (the same distributions and seed; the draws of n
samples are not the first n of 1,000, numpy draws each parameter's column in turn) and no early stop. The
first sample count runs on 1 and 2 workers, the others on 2. Client CPU is time.process_time() of the client
over the sweep (cluster start excluded) over the points solved; peak RSS is getrusage's ru_maxrss of the
client and of each worker process (client.run), in MiB.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "configs" / "sweeps" / "monte_carlo_1000.yaml"


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _at(values: list[float], fraction: float) -> float:
    return values[min(int(fraction * len(values)), len(values) - 1)] if values else float("nan")


def _spec(tmp: Path, samples: int, paper_style: bool = False) -> Path:
    spec = yaml.safe_load(SPEC.read_text())
    spec["vehicle"] = str(ROOT / "configs" / "xv15.yaml")
    spec["monte_carlo"]["samples"] = samples
    spec["monte_carlo"].pop("stop_when_stable", None)
    if paper_style:
        spec["solver"] = {k: v for k, v in spec["solver"].items() if k != "branch_search"}
        spec["continuation"] = {k: v for k, v in spec["continuation"].items() if k != "sweep_back"}
    path = tmp / f"mc_{samples}{'_paper' if paper_style else ''}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def child(samples: int, workers: int, paper_style: bool) -> dict:
    """One sweep in this process: its figures as a dict (printed as JSON on the last line)."""
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import run_sweep

    tmp = Path(tempfile.mkdtemp(prefix="bench_mc_"))
    spec = _spec(tmp, samples, paper_style)
    store = tmp / "mc.zarr"
    samples_rss: list[float] = []
    done = threading.Event()

    def sample() -> None:  # the client's RSS each second: does it level off while the run goes on?
        while not done.wait(1.0):
            pages = int(Path("/proc/self/statm").read_text().split()[1])
            samples_rss.append(pages * os.sysconf("SC_PAGE_SIZE") / 2**20)

    with connect(workers=workers, dashboard_address="127.0.0.1:0") as client:
        before = _peak_mib()
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        cpu0, t0 = time.process_time(), time.perf_counter()
        summary = run_sweep(spec, store, client, progress=False)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - t0
        done.set()
        workers_mib = sorted(v / 1024.0 for v in client.run(
            lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss).values())
    out = {"samples": samples, "workers": workers, "paper_style": paper_style, "points": summary.computed,
           "wall_s": wall, "points_per_min": 60.0 * summary.computed / wall, "client_cpu_s": cpu,
           "client_cpu_ms_per_point": 1000.0 * cpu / max(summary.computed, 1), "client_peak_mib": _peak_mib(),
           "client_peak_before_run_mib": before, "worker_peak_mib": workers_mib, "counts": summary.counts,
           "client_rss_mid_mib": _at(samples_rss, 0.5), "client_rss_90_mib": _at(samples_rss, 0.9),
           "store": str(store)}
    return out


def run_child(samples: int, workers: int, paper_style: bool = False) -> dict:
    cmd = [sys.executable, __file__, "--child", str(samples), str(workers), str(int(paper_style))]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)},
                          check=False)
    if proc.returncode:
        sys.exit(f"child {cmd[3:]} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def agreement(fast: dict, paper: dict) -> str:
    import numpy as np
    import xarray as xr

    a, b = xr.open_zarr(fast["store"], chunks=None), xr.open_zarr(paper["store"], chunks=None)
    ok = ((a.status == 1) & (b.status == 1)).values
    dh = float(np.max(np.abs(a.h0_ft.values - b.h0_ft.values)[ok]))
    dV = float(np.max(np.abs(a.V0_kn.values - b.V0_kn.values)[ok]))
    rel = float(np.max(np.abs((a.rho.values - b.rho.values) / b.rho.values)[ok]))
    return (f"fast vs paper-style settings on {fast['samples']} samples + nominal ({int(ok.sum())} points verified"
            f" in both): max |dh0| {dh:.2f} ft, max |dV0| {dV:.2f} kn, max |drho|/rho {100 * rel:.2f} %;"
            f" paper-style {paper['wall_s']:.0f} s vs fast {fast['wall_s']:.0f} s on {fast['workers']} workers")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[40, 160])
    ap.add_argument("--agree", type=int, default=0, help="also compare fast and paper-style settings on N samples")
    ap.add_argument("--child", nargs=3, type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], args.child[1], bool(args.child[2]))))
        return
    runs = [run_child(args.samples[0], 1)] + [run_child(n, 2) for n in args.samples]
    print(f"{SPEC.name}: {os.cpu_count()} cores; each row a fresh process, cluster and store")
    print(f"{'samples':>7} {'workers':>7} {'points':>6} {'wall s':>7} {'pts/min':>8} {'client CPU ms/pt':>16} "
          f"{'client peak MiB':>15} {'(before run)':>12} {'rss mid/90%':>11} {'worker peaks MiB':>18}  statuses")
    for r in runs:
        counts = ", ".join(f"{k} {v}" for k, v in r["counts"].items() if v)
        print(f"{r['samples']:>7} {r['workers']:>7} {r['points']:>6} {r['wall_s']:>7.1f} {r['points_per_min']:>8.1f} "
              f"{r['client_cpu_ms_per_point']:>16.1f} {r['client_peak_mib']:>15.0f} "
              f"{r['client_peak_before_run_mib']:>12.0f} {r['client_rss_mid_mib']:>5.0f}/{r['client_rss_90_mib']:<5.0f}"
              f" {' '.join(f'{w:.0f}' for w in r['worker_peak_mib']):>18}  {counts}")
    one, two = runs[0], runs[1]
    print(f"speed-up 2 vs 1 worker ({one['samples']} samples): {two['points_per_min'] / one['points_per_min']:.2f}x")
    if len(runs) > 2:
        big = runs[-1]
        print(f"client peak {two['client_peak_mib']:.0f} -> {big['client_peak_mib']:.0f} MiB, worker peaks "
              f"{max(two['worker_peak_mib']):.0f} -> {max(big['worker_peak_mib']):.0f} MiB for "
              f"{two['samples']} -> {big['samples']} samples")
        total = 10_010
        print(f"whole spec ({total} points) at {big['points_per_min']:.0f} points/min on 2 workers: about "
              f"{total / big['points_per_min']:.0f} min")
    if args.agree:
        print(agreement(run_child(args.agree, 2), run_child(args.agree, 2, paper_style=True)))


if __name__ == "__main__":
    main()
