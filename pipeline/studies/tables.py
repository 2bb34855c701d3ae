"""Tables 2 and 3 of the paper recomputed (node count, pilot delay), with the published values beside them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions, solve_point
from model.params import Vehicle
from pipeline.studies.targets import paper_targets

# The sensitivity case of the paper's Section VIII: OEI, 14,000 lb, kappa 40 deg, V_c = 0, h_c = 40 ft.
CASE = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, V_c_kn=0.0)
WEIGHT_LB = 14000.0
DELAY_NODES = 4
# Several cold starts and the neighbouring rows' solutions as seeds: the problem has local minima (short
# flights that land fast, long ones that fly on), and a table compares optima, not whichever one is nearest.
OPTIONS = PointOptions(exhaustive=True, tf_guesses_s=(4.0, 8.0, 16.0, 28.0))


@dataclass
class Row:
    key: float
    h0_ft: float
    V0_kn: float
    status: str
    max_interval_error: float
    mesh: str  # nodes of the mesh that passed; 'c': clustered toward the failure
    tf_s: float
    iterations: int
    solve_s: float
    paper_h0_ft: float
    paper_V0_kn: float

    @property
    def h0_rel(self) -> float:
        return self.h0_ft / self.paper_h0_ft - 1.0

    @property
    def V0_rel(self) -> float:
        return self.V0_kn / self.paper_V0_kn - 1.0


def point_preset(name: str) -> dict[str, object]:
    """`hv point --preset NAME`: the value of each hv point option (by its argparse dest) that gives the case.
    table2: the first row of Table 2 (the sensitivity case, its fewest nodes, no delay)."""
    if name != "table2":
        raise ValueError(f"--preset {name}: no such preset (table2)")
    return {"case": CASE.case, "weight": WEIGHT_LB, "kappa": CASE.kappa_deg, "hc": CASE.h_c_ft, "vc": CASE.V_c_kn,
            "nodes": int(paper_targets()["table2"]["rows"][0]["nodes"]), "delay": 0.0}


def _row(key, result, paper) -> Row:
    mesh = result.mesh
    label = f"{mesh['nodes']}{'c' if mesh['grading'] != 1 else ''}" if mesh else "-"
    return Row(key, result.h0_ft, result.V0_kn, result.status, result.max_interval_error,
               label, result.tf_s, result.iterations, result.solve_s,
               paper["h0_ft"], paper["V0_kn"])


def better(a, b):
    """The better of two results of the same problem: verified first, then the smaller distance rho."""
    rank = {"verified": 0, "unverified": 1}
    key_a, key_b = (rank.get(a.status, 2), a.rho), (rank.get(b.status, 2), b.rho)
    return b if key_b < key_a else a


def _two_pass(problems, options: PointOptions) -> list:
    """Solve each row (seeded with the rows before it), then re-solve every row from every other row's
    solution and keep the better: a row whose own starts found only a local minimum inherits another
    row's branch. Rows are small variations of one problem, so their optima should lie on one branch."""
    results = []
    for vehicle, cond, structure in problems:
        seeds = tuple(r.warm for r in results if r.warm is not None)
        results.append(solve_point(vehicle, cond, structure, options, seeds=seeds))
    quick = dataclasses.replace(options, exhaustive=False, tf_guesses_s=(), coarse_first=False)
    for i, (vehicle, cond, structure) in enumerate(problems):
        for j, other in enumerate(results):
            if j == i or other.warm is None:
                continue
            same = other.warm.structure == structure
            retry = solve_point(vehicle, cond, structure, quick, warm=other.warm if same else None,
                                seeds=() if same else (other.warm,))
            results[i] = better(results[i], retry)
    return results


def table2(vehicle: Vehicle, options: PointOptions = OPTIONS) -> list[Row]:
    """Effect of the number of nodes. Each row is an N-node optimum: on equally spaced nodes (the paper's
    eq. 50) or on the same N nodes clustered toward the failure, whichever reaches the smaller verified rho
    (refinement may cluster, never add nodes); the mesh column says which."""
    vehicle = vehicle.with_weight(WEIGHT_LB)
    opts = dataclasses.replace(options, max_nodes=0)
    papers = paper_targets()["table2"]["rows"]
    gradings = (1.0, options.cluster_grading)
    problems = [(vehicle, CASE, Structure(nodes=p["nodes"], grading=g)) for p in papers for g in gradings]
    results = _two_pass(problems, opts)
    pairs = [results[i:i + len(gradings)] for i in range(0, len(results), len(gradings))]
    return [_row(p["nodes"], better(*pair), p) for p, pair in zip(papers, pairs)]


def table3(vehicle: Vehicle, options: PointOptions = OPTIONS, nodes: int = 16) -> list[Row]:
    """Effect of pilot delay (controls held at trim for the delay, then free)."""
    vehicle = vehicle.with_weight(WEIGHT_LB)
    papers = paper_targets()["table3"]["rows"]
    problems = [(vehicle, dataclasses.replace(CASE, delay_s=p["delay_s"]),
                 Structure(nodes=nodes, delay_nodes=DELAY_NODES if p["delay_s"] > 0 else 0)) for p in papers]
    results = _two_pass(problems, options)
    return [_row(p["delay_s"], r, p) for p, r in zip(papers, results)]


def rows_text(title: str, key_name: str, rows: list[Row]) -> str:
    lines = [title, (f"{key_name:>8} {'h0 ft':>7} {'V0 kn':>7} {'status':<11} {'err':>5} {'mesh':>4} {'tf s':>6}"
             f" | {'paper h0':>8} {'V0':>6} | {'dh0':>6} {'dV0':>6}")]
    for r in rows:
        lines.append(f"{r.key:8g} {r.h0_ft:7.1f} {r.V0_kn:7.2f} {r.status:<11} {r.max_interval_error:5.2f}"
                     f" {r.mesh:>4} {r.tf_s:6.1f} | {r.paper_h0_ft:8.1f} {r.paper_V0_kn:6.1f} |"
                     f" {100 * r.h0_rel:+5.1f}% {100 * r.V0_rel:+5.1f}%")
    return "\n".join(lines)
