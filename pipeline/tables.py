"""Tables 2 and 3 of the paper recomputed (node count, pilot delay), with the published values beside them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions, solve_point
from model.params import Vehicle
from pipeline.targets import paper_targets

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
    mesh_nodes: int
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


def _row(key, result, paper) -> Row:
    return Row(key, result.h0_ft, result.V0_kn, result.status, result.max_interval_error,
               result.mesh.get("nodes", 0), result.tf_s, result.iterations, result.solve_s,
               paper["h0_ft"], paper["V0_kn"])


def table2(vehicle: Vehicle, options: PointOptions = OPTIONS) -> list[Row]:
    """Effect of the number of nodes. No refinement: the row is the N-node optimum, its verification error
    says how well N nodes resolve the flight."""
    vehicle = vehicle.with_weight(WEIGHT_LB)
    opts = dataclasses.replace(options, refine=False)
    rows, seeds = [], []
    for paper in paper_targets()["table2"]["rows"]:
        result = solve_point(vehicle, CASE, Structure(nodes=paper["nodes"]), opts, seeds=tuple(seeds))
        rows.append(_row(paper["nodes"], result, paper))
        if result.warm is not None:
            seeds.append(result.warm)
    return rows


def table3(vehicle: Vehicle, options: PointOptions = OPTIONS, nodes: int = 16) -> list[Row]:
    """Effect of pilot delay (controls held at trim for the delay, then free)."""
    vehicle = vehicle.with_weight(WEIGHT_LB)
    rows, warm = [], None
    for paper in paper_targets()["table3"]["rows"]:
        delay = paper["delay_s"]
        structure = Structure(nodes=nodes, delay_nodes=DELAY_NODES if delay > 0 else 0)
        cond = dataclasses.replace(CASE, delay_s=delay)
        result = solve_point(vehicle, cond, structure, options, warm=warm)
        rows.append(_row(delay, result, paper))
        warm = result.warm if result.warm is not None and structure.delay_nodes else None
    return rows


def rows_text(title: str, key_name: str, rows: list[Row]) -> str:
    lines = [title, (f"{key_name:>8} {'h0 ft':>7} {'V0 kn':>7} {'status':<11} {'err':>5} {'mesh':>4} {'tf s':>6}"
             f" | {'paper h0':>8} {'V0':>6} | {'dh0':>6} {'dV0':>6}")]
    for r in rows:
        lines.append(f"{r.key:8g} {r.h0_ft:7.1f} {r.V0_kn:7.2f} {r.status:<11} {r.max_interval_error:5.2f}"
                     f" {r.mesh_nodes:4d} {r.tf_s:6.1f} | {r.paper_h0_ft:8.1f} {r.paper_V0_kn:6.1f} |"
                     f" {100 * r.h0_rel:+5.1f}% {100 * r.V0_rel:+5.1f}%")
    return "\n".join(lines)
