"""The branch search's cost against a plain chain, side by side in one process (one thread), and what it buys.

Plain chain (the pipeline before the boundary work): each ray warm-started from its neighbour, the cold ladder
(tf 4, 8, 16 s) only where that fails. Branch search (now): every neighbour's answer and the local minima it
carries, the cold multistart (tf 2, 4, 8, 16 s) where none verifies, then the sweep back to a fixed point.
Same rays, same reference points, solvers built before the clock starts.

Run: .venv/bin/python benchmarks/bench_branch.py [--weights 13000,14000,15000] [--repeat 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import yaml

from model.ocp.solve import PointOptions
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec
from pipeline.sweep.tasks import solve_segment, sweep_back

# h_c of each weight as the reference search finds it (OEI, Omega_min 0.78, 11 nodes), fixed here so that
# both variants solve the very same rays.
H_C = {13000.0: 56.2, 14000.0: 88.6, 15000.0: 114.7}


def chain_jobs(weight: float, tmp: Path):
    spec = {"name": "bench_branch", "axes": {"case": ["oei"], "weight_lb": [weight], "omega_min": [0.78],
                                            "kappa_deg": {"start": -85, "stop": 85, "count": 18}},
            "reference": {"h_c_ft": H_C[weight]}, "solver": {"max_nodes": 41}}
    path = tmp / f"bench_branch_{weight:.0f}.yaml"
    path.write_text(yaml.safe_dump(spec))
    grid = build_grid(load_spec(path), path)
    (chain,) = grid.chains
    return grid, chain


def run_chain(grid, chain, options: PointOptions, back: bool) -> tuple[dict, float]:
    jobs = {i: dataclasses.replace(j, options=options) for i, j in grid.jobs.items()}
    t0 = time.perf_counter()
    start = solve_segment((jobs[chain.start],))
    up = solve_segment(tuple(jobs[i] for i in chain.up), start[-1])
    down = solve_segment(tuple(jobs[i] for i in chain.down), start[-1])
    outs = {o.index: o for o in start + up + down}
    if back:
        order = chain.in_kappa_order()
        for o in sweep_back(tuple(jobs[i] for i in order), list(outs.values()), None, chain.start):
            outs[o.index] = o
    return outs, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", default="13000,14000,15000")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per variant (after one warm-up)")
    args = ap.parse_args()
    tmp = Path("/tmp")
    base = PointOptions(tf_guesses_s=(4.0, 8.0, 16.0))
    plain = dataclasses.replace(base, branch_search=False)
    branch = dataclasses.replace(base, branch_search=True, tf_guesses_s=(2.0, 4.0, 8.0, 16.0))
    print("Branch search vs plain chain: OEI, Omega_min 0.78, 11 nodes, 18 rays (kappa -85..85), one thread")
    print(f"{'weight':>7} {'plain s':>8} {'branch s':>9} {'ratio':>6} {'lower':>6} {'max drop %':>10} "
          f"{'plain failed':>12} {'branch failed':>13}")
    total = {"plain": 0.0, "branch": 0.0}
    for w in (float(x) for x in args.weights.split(",")):
        grid, chain = chain_jobs(w, tmp)
        run_chain(grid, chain, plain, False)  # warm-up: every solver built
        run_chain(grid, chain, branch, True)
        tp, tb = [], []
        for _ in range(args.repeat):  # alternated, so that machine load hits both alike
            a, t = run_chain(grid, chain, plain, False)
            tp.append(t)
            b, t = run_chain(grid, chain, branch, True)
            tb.append(t)
        rho_a = np.array([a[i].result.rho if a[i].result.status == "verified" else np.nan for i in sorted(a)])
        rho_b = np.array([b[i].result.rho if b[i].result.status == "verified" else np.nan for i in sorted(b)])
        drop = (rho_a - rho_b) / rho_a
        lower = int(np.nansum(drop > 1e-4))
        ta, tbm = float(np.median(tp)), float(np.median(tb))
        total["plain"] += ta
        total["branch"] += tbm
        print(f"{w:7.0f} {ta:8.2f} {tbm:9.2f} {tbm / ta:6.2f} {lower:6d} {100 * np.nanmax(drop, initial=0):10.1f} "
              f"{int(np.isnan(rho_a).sum()):12d} {int(np.isnan(rho_b).sum()):13d}")
    print(f"{'all':>7} {total['plain']:8.2f} {total['branch']:9.2f} {total['branch'] / total['plain']:6.2f}")


if __name__ == "__main__":
    main()
