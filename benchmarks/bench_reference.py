"""Where a spec's reference searches spend their IPOPT iterations: each margin solve and ray of each search, in one
process (one thread), by kind.

Kinds: `cold` (no start offered: every cold start, the scan's first height and the confirmations), `warm` (a
neighbouring margin's solution offered, and it was enough), `fell back` (offered, it did not verify, then the cold
starts ran), `ray` (the rays of an open top). `capped` counts the offered warm starts that ran to their iteration
cap (MarginOptions.warm_max_iter) and were discarded. The solvers are built on the first solve of each mesh, inside
the first search's time.

Phases (`--phases`): which part of the search asked for each solve: `scan` (the margins up the scan heights,
_Scan.ascend), `confirm` (an unsafe bounding height from every cold start), `root` (a Brent step on an end),
`continued` (the rays of an open top), `other`; and, for the scan, each (speed, height) by kind. Iterations do not
depend on the machine's load; seconds do.

Run: .venv/bin/python benchmarks/bench_reference.py configs/sweeps/fig4_oei.yaml [--diagrams 0,2] [--phases]
     [--json]
"""

from __future__ import annotations

import os

# Single-threaded BLAS, as a sweep's workers run (pipeline/sweep/cluster.py THREAD_ENV): with the library's own
# threads the factorizations sum in another order, and a diagram whose chain of warm starts can follow either of
# two local minima (certification_oei) then finds another h_c than its store holds.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import inspect
import json
import statistics
import time
from collections import Counter
from pathlib import Path
from typing import Self

from model.ocp import reference
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

KINDS = ("cold", "warm", "fell back", "ray")
# The reference module's functions that ask for solves, innermost first: the phase a solve belongs to.
PHASES = (("confirm", "confirm"), ("m", "root"), ("ascend", "scan"), ("_continued_end", "continued"),
          ("end", "root"))


def phase() -> str:
    """The phase of the search that called the solve being logged (from the call stack)."""
    names = {f.function for f in inspect.stack(0)[2:14]}  # no source context: cheap
    return next((label for name, label in PHASES if name in names), "other")


class Log:
    """The solves of one search, recorded around the reference module's own calls."""

    def __init__(self) -> None:
        self.solves: list[dict] = []
        self._margin, self._ray = reference.solve_margin, reference.solve_point

    def __enter__(self) -> Self:
        def margin(*args, **kwargs):
            r = self._margin(*args, **kwargs)
            starts = args[6] if len(args) > 6 else kwargs.get("starts", ())
            cold = any(a["strategy"].startswith("cold") for a in r.attempts)
            kind = "cold" if not starts else "fell back" if cold else "warm"
            capped = sum(a["strategy"].startswith("warm:") and a["status"] == "iteration_limit" for a in r.attempts)
            self.solves.append({"kind": kind, "iterations": r.iterations, "seconds": r.solve_s, "capped": capped,
                                "phase": phase(), "V_kn": args[2], "h_ft": args[3]})
            return r

        def ray(*args, **kwargs):
            start = time.perf_counter()
            r = self._ray(*args, **kwargs)
            self.solves.append({"kind": "ray", "iterations": r.iterations, "seconds": time.perf_counter() - start,
                                "capped": 0, "phase": phase()})
            return r

        reference.solve_margin, reference.solve_point = margin, ray
        return self

    def __exit__(self, *exc) -> None:
        reference.solve_margin, reference.solve_point = self._margin, self._ray


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", help="a sweep spec with `h_c_ft: auto`")
    ap.add_argument("--diagrams", help="which of the spec's reference searches, by position (default: all)")
    ap.add_argument("--phases", action="store_true", help="also by phase of the search, and the scan by height")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    spec_path = Path(args.spec)
    grid = build_grid(load_spec(spec_path), spec_path)
    jobs = sorted({c.reference.index: c.reference for c in grid.chains if c.reference is not None}.items())
    if not jobs:
        raise SystemExit(f"{spec_path}: no reference search (reference.h_c_ft is not 'auto')")
    chosen = range(len(jobs)) if not args.diagrams else [int(k) for k in args.diagrams.split(",")]
    rows, total = [], {k: Counter() for k in KINDS}
    logs: dict[int, list[dict]] = {}
    phases: dict[str, Counter] = {}
    scan: dict[tuple[float, float], dict[str, Counter]] = {}
    for k in chosen:
        index, job = jobs[k]
        with Log() as log:
            logs[k] = log.solves
            start = time.perf_counter()
            ref = reference.find_reference(job.vehicle, job.case, job.structure, job.options, job.search,
                                           job.delay_s, job.upper, **job.conditions)
            seconds = time.perf_counter() - start
        for s in log.solves:
            total[s["kind"]].update({"solves": 1, "iterations": s["iterations"], "capped": s["capped"]})
            total[s["kind"]]["seconds"] += s["seconds"]
            phases.setdefault(s["phase"], Counter()).update({"solves": 1, "iterations": s["iterations"]})
            phases[s["phase"]]["seconds"] += s["seconds"]
            if s["phase"] == "scan":
                at = scan.setdefault((s["V_kn"], s["h_ft"]), {}).setdefault(s["kind"], Counter())
                at.update({"solves": 1, "iterations": s["iterations"]})
                at["seconds"] += s["seconds"]
        rows.append({"diagram": list(index), "status": ref.status, "h_low_ft": ref.h_low_ft,
                     "h_high_ft": ref.h_high_ft, "solves": len(log.solves),
                     "iterations": sum(s["iterations"] for s in log.solves), "seconds": round(seconds, 2)})
    iterations = sum(t["iterations"] for t in total.values()) or 1
    # The hover checks as the search runs them (issue 18's target: median <= 30 iterations, <= 40 ms warm at
    # N = 11): every margin solve offered a neighbour's solution, whether it was enough or fell back.
    offered = [(s["iterations"], s["seconds"]) for k in chosen for s in logs[k] if s["kind"] in ("warm", "fell back")]
    warm = {"solves": len(offered),
            "median_iterations": float(statistics.median(i for i, _ in offered)) if offered else float("nan"),
            "median_ms": round(1e3 * statistics.median(t for _, t in offered), 1) if offered else float("nan")}
    kinds = {k: {"solves": t["solves"], "iterations": t["iterations"], "share": round(t["iterations"] / iterations, 3),
                 "capped_warm_starts": t["capped"], "seconds": round(t["seconds"], 2)} for k, t in total.items()}
    by_phase = {p: {"solves": c["solves"], "iterations": c["iterations"], "seconds": round(c["seconds"], 2)}
                for p, c in sorted(phases.items(), key=lambda pc: -pc[1]["iterations"])}
    by_height = [{"V_kn": V, "h_ft": h, **{k: dict(c) for k, c in kinds_at.items()}}
                 for (V, h), kinds_at in sorted(scan.items())]
    if args.json:
        out = {"spec": str(spec_path), "diagrams": rows, "kinds": kinds, "warm_margins": warm}
        if args.phases:
            out.update(phases=by_phase, scan=by_height)
        print(json.dumps(out, indent=2, default=float))
        return
    for r in rows:
        print(f"{tuple(r['diagram'])!s:24s} {r['status']:10s} h_low {r['h_low_ft']:8.2f}"
              f" h_high {r['h_high_ft']:8.2f}  {r['solves']:3d} solves {r['iterations']:5d} it {r['seconds']:6.2f} s")
    for k, t in kinds.items():
        print(f"{k:10s} {t['solves']:4d} solves {t['iterations']:6d} it ({100 * t['share']:4.1f} %) "
              f"{t['seconds']:7.2f} s, {t['capped_warm_starts']} warm starts capped")
    print(f"warm margins (a neighbour's solution offered): {warm['solves']} solves, median"
          f" {warm['median_iterations']:g} it, {warm['median_ms']:g} ms")
    if not args.phases:
        return
    for p, c in by_phase.items():
        print(f"phase {p:10s} {c['solves']:4d} solves {c['iterations']:6d} it {c['seconds']:7.2f} s")
    for row in by_height:
        kinds_at = "  ".join(f"{k} {c['solves']}x {c['iterations']} it {c['seconds']:.1f} s"
                             for k, c in row.items() if k not in ("V_kn", "h_ft"))
        print(f"scan V {row['V_kn']:4g} kn h {row['h_ft']:6g} ft: {kinds_at}")


if __name__ == "__main__":
    main()
