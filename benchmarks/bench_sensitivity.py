"""Sensitivities from the multipliers, measured: their cost beside the solves they come from, Table 4 from one
solve beside the 14 re-solves it replaces, and their agreement with central re-solves at a few points.

    .venv/bin/python benchmarks/bench_sensitivity.py [--kappas -60,-30,0,20,40,60,80] [--repeat 3]

Everything in one process, side by side: (1) a chain along kappa (OEI, 14,000 lb, h_c 40 ft, 11 nodes), each
point warm from its neighbour as a sweep solves it, its solve time and its sensitivities' time per point;
(2) Table 4 (configs/sweeps/table4_parameters.yaml's perturbations) as the one-at-a-time re-solves (each warm
from the nominal solution, as the sweep does) and as the first-order prediction from the nominal solve;
(3) check_by_resolves (relative step 1e-3) for the Table 4 parameters at three more points.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from model.ocp.problem import Conditions, Structure
from model.ocp.sensitivity import check_by_resolves, point_sensitivities, prepare_sensitivities
from model.ocp.solve import PointOptions, Start, prepare_solvers, solve_point
from model.params import load_vehicle
from model.paths import ROOT
from pipeline.sweep.spec import load_spec

TABLE4 = ("u_cr_ft_s", "K_ind", "c_d", "eta_p", "eta_ss", "eta_i", "eta_hs")


def chain_overhead(vehicle, kappas, repeat: int) -> None:
    structure = Structure(nodes=11)
    options = PointOptions(multistart=False)
    prepare_solvers([structure], options)
    prepare_sensitivities(structure)
    solve, sens = [], []
    for _ in range(repeat):
        warm = None
        for kappa in kappas:
            cond = Conditions(case="oei", kappa_deg=kappa, h_c_ft=40.0)
            r = solve_point(vehicle, cond, structure, options, starts=(Start("prev", warm),) if warm else ())
            if r.status != "verified":
                continue
            if r.warm.structure != structure:
                prepare_sensitivities(r.warm.structure)
            s = point_sensitivities(vehicle, cond, r.warm)
            solve.append(r.solve_s)
            sens.append(s.seconds)
            warm = r.warm
    med_solve, med_sens = statistics.median(solve), statistics.median(sens)
    print(f"(1) chain of {len(kappas)} rays x {repeat}, {len(solve)} verified points")
    print(f"    per point: solve median {1e3 * med_solve:.1f} ms (mean {1e3 * np.mean(solve):.1f}), "
          f"sensitivities median {1e3 * med_sens:.2f} ms (mean {1e3 * np.mean(sens):.2f})")
    print(f"    overhead: median {100 * med_sens / med_solve:.1f} %, of the summed solve time "
          f"{100 * sum(sens) / sum(solve):.1f} %  (target <= 10 %)")


def table4(vehicle) -> None:
    spec = load_spec(ROOT / "configs/sweeps/table4_parameters.yaml")
    cond = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0)
    structure = Structure(nodes=11)
    t0 = time.perf_counter()
    nominal = solve_point(vehicle, cond, structure)
    t_nominal = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = point_sensitivities(vehicle, cond, nominal.warm)
    t_sens = time.perf_counter() - t0
    rows, t_resolves = [], 0.0
    for name, values in spec.perturbations.items():
        for value in values:
            moved = vehicle.with_overrides({name: value})
            t0 = time.perf_counter()
            r = solve_point(moved, cond, structure, PointOptions(), starts=(Start("nominal", nominal.warm),))
            t_resolves += time.perf_counter() - t0
            other = point_sensitivities(moved, cond, r.warm) if r.status == "verified" else None
            j = s.parameters.index(name)
            step = value - vehicle[name]
            rows.append((f"{name}={value:g}", r.h0_ft - nominal.h0_ft, s.dh0_dp[j] * step, r.V0_kn - nominal.V0_kn,
                         s.dV0_dp[j] * step, other is not None and other.active.digest() != s.active.digest()))
    n = len(rows)
    print(f"(2) Table 4 at the sensitivity point (h0 {nominal.h0_ft:.1f} ft, V0 {nominal.V0_kn:.2f} kn)")
    print(f"    {n} re-solves (warm from the nominal): {t_resolves:.2f} s; from the nominal solve "
          f"({t_nominal:.2f} s, cold multistart, needed by both) its sensitivities: {1e3 * t_sens:.1f} ms "
          f"-> {t_resolves / t_sens:.0f}x less time for the {n} rows")
    print(f"    {'perturbation':<16} {'dh0 re-solve':>12} {'first order':>12} {'dV0 re-solve':>12} {'first order':>12}"
          f" {'active set':>10}")
    for label, dh, ph, dv, pv, changed in rows:
        verdict = "changed" if changed else "same"
        print(f"    {label:<16} {dh:>+12.2f} {ph:>+12.2f} {dv:>+12.3f} {pv:>+12.3f} {verdict:>10}")
    err = [abs(ph - dh) for _, dh, ph, *_ in rows]
    print(f"    |first order - re-solve| in h0: median {statistics.median(err):.2f} ft, max {max(err):.2f} ft; "
          f"active set changed in {sum(r[-1] for r in rows)} of {n}")


def checks(vehicle) -> None:
    print("(3) check_by_resolves, relative step 1e-3, Table 4 parameters + weight + P_OEI")
    for weight, kappa in ((14000, 40.0), (14000, -40.0), (14000, 70.0), (13000, 20.0)):
        v = vehicle.with_weight(weight)
        cond = Conditions(case="oei", kappa_deg=kappa, h_c_ft=40.0)
        r = solve_point(v, cond, Structure(nodes=11))
        if r.status != "verified":
            print(f"    {weight} lb kappa {kappa:g}: {r.status}")
            continue
        rows = check_by_resolves(v, cond, r.warm, TABLE4 + ("weight_lb", "P_OEI_hp"))
        agree = [x for x in rows if x.verdict == "agrees"]
        worst = max((x.relative_difference for x in agree), default=float("nan"))
        others = ", ".join(f"{x.parameter}: {x.verdict}" for x in rows if x.verdict != "agrees") or "none"
        print(f"    {weight} lb, kappa {kappa:+5.0f}: h0 {r.h0_ft:6.1f} ft; {len(agree)}/{len(rows)} agree "
              f"(worst {100 * worst:.3f} %); others: {others}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kappas", default="-60,-40,-20,0,20,40,60,80")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    vehicle = load_vehicle().with_weight(14000)
    chain_overhead(vehicle, [float(k) for k in args.kappas.split(",")], args.repeat)
    table4(vehicle)
    checks(load_vehicle())


if __name__ == "__main__":
    main()
