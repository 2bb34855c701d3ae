"""The certification specs on the embedded cluster: wall time and points per minute of each, and the WAT
limit's searches, side by side in one run.

    .venv/bin/python benchmarks/bench_certification.py [--workers 2] [--specs oei,aei] [--wat] [--out DIR]

Each spec (configs/sweeps/certification_CASE.yaml) is swept cold into DIR/certification_CASE.zarr through
`hv sweep --json`; with --wat, `hv wat` (OEI, 0-7,000 ft, ISA and ISA+20) runs after them. Without --out a
temporary directory is used and removed.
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


def hv(*args: str) -> tuple[float, dict]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pipeline.cli.main", *args, "--json"], check=False,
                          capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 5):
        sys.exit(f"hv {args[0]} failed ({done.returncode}): {done.stderr.strip().splitlines()[-1:]}")
    return wall, json.loads(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--specs", default="oei,aei")
    ap.add_argument("--wat", action="store_true", help="also run hv wat (OEI)")
    ap.add_argument("--out", help="keep the stores here (default: a temporary directory)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="hv_cert_"))
    rows = []
    try:
        for case in args.specs.split(","):
            spec = ROOT / "configs" / "sweeps" / f"certification_{case}.yaml"
            wall, s = hv("sweep", str(spec), "--store", str(out / f"certification_{case}.zarr"), "--workers",
                         str(args.workers), "--no-progress")
            rows.append((f"certification_{case}", wall, s["points"], s["computed"], s["counts"].get("verified", 0),
                         s["references"]))
        if args.wat:
            wall, w = hv("wat", "--out", str(out / "wat"), "--workers", str(args.workers))
            print(f"hv wat (OEI, {len(w['rows'])} ambient conditions): {wall:.0f} s; "
                  + ", ".join(f"{r['pressure_altitude_ft']:.0f} ft ISA{r['isa_dev_c']:+.0f}: "
                              f"{r['safe_weight_lb'] or r['status']}" for r in w["rows"]))
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)
    print(f"{'spec':<20} {'wall s':>8} {'points':>7} {'solved':>7} {'verified':>9} {'ref. searches':>14}"
          f" {'points/min':>11}")
    for name, wall, points, computed, verified, refs in rows:
        print(f"{name:<20} {wall:8.0f} {points:7d} {computed:7d} {verified:9d} {refs:14d} {60 * computed / wall:11.1f}")


if __name__ == "__main__":
    main()
