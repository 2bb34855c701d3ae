"""Boundary-point speed: median wall time and iterations per verified point at N = 11, 21, 41, cold (multistart,
and the first verified start only) and warm, and the same NLP solved the paper's way (finite-difference
gradients, SciPy SLSQP standing in for NPSOL).

Run: taskset -c 1 .venv/bin/python benchmarks/bench_point.py [--nodes 11,21,41] [--baseline-nodes 11]
One thread (BLAS/OpenMP pinned to 1), so the figures are per core. Solver builds are excluded (once per
process and structure in a sweep) and printed separately; on a machine with an empty compile cache the
first build also includes the one-off compilation (about 10 s, model/compiled.py).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import statistics
import time

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from model.dynamics import model_functions
from model.ocp.driver import driver_for
from model.ocp.guess import constant_guess
from model.ocp.problem import Conditions, Structure, bounds, point_parameters
from model.ocp.solve import PointOptions, solve_point
from model.params import load_vehicle

COND = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0)
OPTIONS = PointOptions(refine=False, coarse_first=False)
SINGLE = PointOptions(refine=False, coarse_first=False, multistart=False)  # stop at the first verified start


def ipopt_figures(vehicle, nodes: int, kappas=(36.0, 38.0, 40.0, 42.0, 44.0)) -> dict:
    structure = Structure(nodes=nodes)
    t0 = time.perf_counter()
    first = solve_point(vehicle, dataclasses.replace(COND, kappa_deg=kappas[0]), structure, OPTIONS)
    build = first.build_s
    cold = [first] + [solve_point(vehicle, dataclasses.replace(COND, kappa_deg=k), structure, OPTIONS)
                      for k in kappas[1:]]
    single = [solve_point(vehicle, dataclasses.replace(COND, kappa_deg=k), structure, SINGLE) for k in kappas]
    warm, prev = [], cold[0]
    for k in kappas[1:]:  # a continuation chain along kappa, as in a sweep
        r = solve_point(vehicle, dataclasses.replace(COND, kappa_deg=k), structure, OPTIONS, warm=prev.warm)
        warm.append(r)
        prev = r if r.warm is not None else prev
    elapsed = time.perf_counter() - t0

    def med(rs, attr):
        ok = [getattr(r, attr) for r in rs if r.status == "verified"]
        return statistics.median(ok) if ok else float("nan")

    return {"nodes": nodes, "build_s": build + warm[0].build_s, "elapsed_s": elapsed,
            "cold_s": med(cold, "solve_s"), "cold_iter": med(cold, "iterations"),
            "cold_verified": sum(r.status == "verified" for r in cold), "n_cold": len(cold),
            "single_s": med(single, "solve_s"), "single_iter": med(single, "iterations"),
            "single_verified": sum(r.status == "verified" for r in single), "single_h0_ft": single[2].h0_ft,
            "warm_s": med(warm, "solve_s"), "warm_iter": med(warm, "iterations"),
            "warm_verified": sum(r.status == "verified" for r in warm), "n_warm": len(warm),
            "h0_ft": cold[2].h0_ft}


def compressed(tr):
    """The transcription with the midpoint states eliminated (the compressed Hermite-Simpson form, fewer
    variables, which is what a finite-difference method wants): keep-mask of w and g(w_kept, q)."""
    M = tr.M
    n_before = tr.n_w - 2 - 7 * (M - 1)  # layout: X, C, V, Vm, Xm, tau_f, rho
    keep = np.ones(tr.n_w, bool)
    keep[n_before:n_before + 7 * (M - 1)] = False
    xm = tr.w[n_before:n_before + 7 * (M - 1)]
    hs = tr.group_slices["hermite_midpoints"]
    g = tr.nlp["g"]
    # hermite = Xm - H(nodes): H is -hermite at Xm = 0; substituting it for Xm eliminates the midpoints.
    H = -ca.substitute(g[hs.start:hs.stop], xm, ca.DM.zeros(xm.numel()))
    rows = np.r_[0:hs.start, hs.stop:g.numel()]
    g_c = ca.substitute(g[rows.tolist()], xm, H)
    return keep, rows, ca.Function("g_c", [tr.w[np.flatnonzero(keep).tolist()], tr.nlp["p"]], [g_c])


def slsqp_baseline(vehicle, nodes: int, max_iter: int = 300) -> dict:
    """The same problem, objective and constraints in the compressed form; derivatives by forward differences,
    as NPSOL was run in the paper. Function values still come from CasADi, so only the optimizer and
    derivatives differ."""
    fns = model_functions()
    drv = driver_for(Structure(nodes=nodes))
    tr = drv.transcription
    q = point_parameters(fns, vehicle, COND)
    keep, rows, g_fn = compressed(tr)
    lbx, ubx = (x[keep] for x in tr.variable_bounds(bounds(vehicle, COND)))
    lbg, ubg = tr.lbg[rows], tr.ubg[rows]
    w0 = np.clip(constant_guess(tr, fns, vehicle, COND)[keep], lbx, ubx)
    g = ca.Function("g", [g_fn.sx_in(0)], [g_fn(g_fn.sx_in(0), q)])
    eq = lbg == ubg
    lo = np.isfinite(lbg) & ~eq
    hi = np.isfinite(ubg) & ~eq

    def g_num(w):
        return np.asarray(g(w)).ravel()

    cons = [{"type": "eq", "fun": lambda w: g_num(w)[eq] - lbg[eq]},
            {"type": "ineq", "fun": lambda w: np.concatenate([g_num(w)[lo] - lbg[lo], ubg[hi] - g_num(w)[hi]])}]
    box = [(a if np.isfinite(a) else None, b if np.isfinite(b) else None) for a, b in zip(lbx, ubx)]
    start = time.perf_counter()
    res = minimize(lambda w: w[-1], w0, method="SLSQP", bounds=box, constraints=cons,
                   options={"maxiter": max_iter, "ftol": 1e-8})
    elapsed = time.perf_counter() - start
    viol = float(max(np.max(np.abs(g_num(res.x)[eq] - lbg[eq])), 0.0))
    h0 = res.x[5] * vehicle["R_ft"]  # X is first in w, node-major: h at node 0
    return {"nodes": nodes, "s": elapsed, "iterations": int(res.nit), "success": bool(res.success),
            "message": str(res.message), "h0_ft": float(h0), "violation": viol}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--nodes", default="11,21,41")
    parser.add_argument("--baseline-nodes", default="11")
    args = parser.parse_args()
    vehicle = load_vehicle().with_weight(14000)
    print("Boundary point, OEI 14,000 lb, kappa 36-44 deg, h_c 40 ft; median over verified points, one thread")
    results = {}
    for n in (int(x) for x in args.nodes.split(",")):
        r = results[n] = ipopt_figures(vehicle, n)
        print(f"N={n:3d}  cold {r['cold_s']:7.3f} s {r['cold_iter']:5.0f} it ({r['cold_verified']}/{r['n_cold']} "
              f"verified)   warm {r['warm_s']:7.3f} s {r['warm_iter']:5.0f} it ({r['warm_verified']}/{r['n_warm']})"
              f"   build {r['build_s']:5.1f} s   h0 {r['h0_ft']:.1f} ft")
        print(f"       cold, first verified start only {r['single_s']:7.3f} s {r['single_iter']:5.0f} it "
              f"({r['single_verified']}/{r['n_cold']} verified)   h0 {r['single_h0_ft']:.1f} ft")
    for n in (int(x) for x in args.baseline_nodes.split(",") if x):
        b = slsqp_baseline(vehicle, n)
        ours = results.get(n) or ipopt_figures(vehicle, n)
        print(f"N={n:3d}  FD + SLSQP {b['s']:8.2f} s {b['iterations']:4d} it  success={b['success']}"
              f" h0 {b['h0_ft']:.1f} ft  eq. violation {b['violation']:.1e}  ({b['message']})")
        print(f"N={n:3d}  speed-up of exact-derivative IPOPT (cold) over FD SLSQP: {b['s'] / ours['cold_s']:.1f}x")


if __name__ == "__main__":
    main()
