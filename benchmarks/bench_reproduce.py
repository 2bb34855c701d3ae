"""`hv reproduce` on the embedded cluster, cold (empty output directory) then warm (the same directory again),
side by side in one run: wall time of each, per spec, and the ratio.

    .venv/bin/python benchmarks/bench_reproduce.py [--workers 2] [--out DIR] [--plan FILE]

Without --out a temporary directory is used and removed. The cold run is the whole paper on this machine; the
warm run reuses every stored point and cached safe-VTOL search and only rewrites the report.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(out: Path, workers: int, plan: str | None) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "pipeline.cli.main", "reproduce", "--out", str(out), "--workers", str(workers),
           "--no-progress", "--json"] + (["--plan", plan] if plan else [])
    start = time.perf_counter()
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"hv reproduce failed ({done.returncode}): {done.stderr.strip().splitlines()[-1:]}")
    return wall, json.loads(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", help="keep the output here (default: a temporary directory)")
    ap.add_argument("--plan", help="reproduce plan (default configs/reproduce.yaml)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="hv-reproduce-")) / "paper"
    try:
        cold, c = run(out, args.workers, args.plan)
        warm, w = run(out, args.workers, args.plan)
    finally:
        if not args.out:
            shutil.rmtree(out.parent, ignore_errors=True)
    print(f"{'spec':24s} {'points':>6s} {'cold solved':>11s} {'cold s':>8s} {'warm solved':>11s} {'warm s':>7s}")
    for name, s in c["sweeps"].items():
        ws = w["sweeps"][name]
        print(f"{name:24s} {s['points']:6d} {s['computed']:11d} {s['wall_s']:8.1f} {ws['computed']:11d}"
              f" {ws['wall_s']:7.1f}")
    print(f"safe-VTOL searches: cold {len(c['safe_weight']) - c['safe_weight_reused']} run, warm "
          f"{w['safe_weight_reused']} reused")
    print(f"hv reproduce on {args.workers} workers: cold {cold:.0f} s, warm {warm:.0f} s (process wall, cluster start "
          f"included); warm/cold = {warm / cold:.3f}")


if __name__ == "__main__":
    main()
