"""The landing margin against the fixed-start hover check it replaced, side by side in one process (one thread).

Before: a hover check asked IPOPT to prove a fixed start infeasible (the ray problem with rho fixed, cold starts
tf 2, 4, 8, 16 s and a long one, 150 iterations each), and an unproven check counted as unsafe. Now: the margin,
cold from every start on a chain's first height, then warm from the height below as the reference search's scan
starts it (moved to the new height: model/ocp/reference.py, predicted), and beside it warm from the height below as
it is. Then the reference search on Fig. 4's four weights and the safe-VTOL weight, on the margin. Solvers are
built before the clock starts.

Run: .venv/bin/python benchmarks/bench_margin.py [--weight 14000]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from model.ocp.margin import margin_structure, solve_margin
from model.ocp.problem import Conditions, Structure
from model.ocp.reference import Check, find_reference, margin_check, safe_weight
from model.ocp.solve import PointOptions, prepare_solvers, solve_fixed_start
from model.params import load_vehicle

HEIGHTS_FT = (4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0)
N11 = Structure(nodes=11)


def fixed_start_check(vehicle, h_ft: float) -> tuple[bool, int, float]:
    """The hover check as it was (model/ocp/reference.py before the margin): (safe, iterations, seconds)."""
    cond = Conditions(case="oei", kappa_deg=90.0, h_c_ft=h_ft, V_c_kn=0.0)
    o = PointOptions()
    o = dataclasses.replace(o, solver=dataclasses.replace(o.solver, max_iter=150),
                            tf_guesses_s=(*o.tf_guesses_s, min(round(2.0 + h_ft / 25.0, 1), 27.0)))
    t0 = time.perf_counter()
    r = solve_fixed_start(vehicle, cond, N11, 0.0, o)
    return r.status == "verified", r.iterations, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weight", type=float, default=14000.0)
    args = ap.parse_args()
    v = load_vehicle().with_weight(args.weight)
    prepare_solvers([N11])
    solve_margin(v, "oei", 0.0, 50.0, margin_structure(N11))  # builds the margin solvers
    print(f"hover checks, OEI {args.weight:,.0f} lb, 11 nodes")
    print(f"{'h ft':>6} | {'fixed start: verdict':>20} {'it.':>5} {'ms':>7} | {'margin':>7} {'cold it.':>8} "
          f"{'cold ms':>7} | {'warm it.':>8} {'warm ms':>7} | {'as is it.':>9} {'as is ms':>8}")
    old_it, old_s, cold_it, cold_s, warm_it, warm_s, asis_it, asis_s = [], [], [], [], [], [], [], []
    prev: Check | None = None
    for h in HEIGHTS_FT:
        safe, it, s = fixed_start_check(v, h)
        t0 = time.perf_counter()
        cold = margin_check(v, "oei", h, 0.0, N11)
        cs = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = margin_check(v, "oei", h, 0.0, N11, near=(prev,), cold=False, predict=True) if prev is not None else cold
        ws = time.perf_counter() - t0 if prev is not None else np.nan
        t0 = time.perf_counter()
        asis = margin_check(v, "oei", h, 0.0, N11, near=(prev,), cold=False) if prev is not None else cold
        as_s = time.perf_counter() - t0 if prev is not None else np.nan
        if prev is not None and not (round(warm.margin, 6) == round(cold.margin, 6) == round(asis.margin, 6)):
            print(f"  note: warm margins {warm.margin:+.6f} (moved), {asis.margin:+.6f} (as is), "
                  f"cold {cold.margin:+.6f}")
        print(f"{h:6.0f} | {'safe' if safe else 'unsafe (unproven)':>20} {it:5d} {1e3 * s:7.0f} | "
              f"{cold.margin:+7.3f} {cold.iterations:8d} {1e3 * cs:7.0f} | "
              f"{warm.iterations if prev is not None else 0:8d} {1e3 * ws:7.0f} | "
              f"{asis.iterations if prev is not None else 0:9d} {1e3 * as_s:8.0f}")
        old_it.append(it)
        old_s.append(s)
        cold_it.append(cold.iterations)
        cold_s.append(cs)
        if prev is not None:
            warm_it.append(warm.iterations)
            warm_s.append(ws)
            asis_it.append(asis.iterations)
            asis_s.append(as_s)
        prev = cold
    print(f"median: fixed start {np.median(old_it):.0f} it. {1e3 * np.median(old_s):.0f} ms; margin cold "
          f"{np.median(cold_it):.0f} it. {1e3 * np.median(cold_s):.0f} ms; warm {np.median(warm_it):.0f} it. "
          f"{1e3 * np.median(warm_s):.0f} ms (as is: {np.median(asis_it):.0f} it. {1e3 * np.median(asis_s):.0f} ms); "
          f"ratio (fixed start / warm margin, time) {np.median(old_s) / np.median(warm_s):.1f}x")

    print("\nreference search on the margin, OEI, 11 nodes (Fig. 4's weights)")
    total = 0.0
    for w in (12000, 13000, 14000, 15000):
        t0 = time.perf_counter()
        ref = find_reference(load_vehicle().with_weight(w), "oei", N11)
        s = time.perf_counter() - t0
        total += s
        print(f"{w:,} lb: {ref.status} {ref.h_low_ft:.1f}-{ref.h_high_ft:.1f} ft, {len(ref.checks)} margins, "
              f"{sum(c.iterations for c in ref.checks)} iterations, {s:.1f} s")
    print(f"all four: {total:.1f} s")

    t0 = time.perf_counter()
    sw = safe_weight(load_vehicle(), "oei", N11, 11000.0, 15000.0, 25.0)
    print(f"\nsafe-VTOL weight, OEI, 11 nodes: {sw.weight_lb:,.0f} lb, bracket [{sw.bracket_lb[0]:,.0f}, "
          f"{sw.bracket_lb[1]:,.0f}], {len(sw.evidence)} weights, {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
