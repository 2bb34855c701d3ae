"""The calibration study: candidate nominal parameter sets scored against Tables 1-3 and the paper's findings.

A study file (configs/calibration/*.yaml) names the candidates (every combination of some vehicle overrides)
and the findings to check; each (candidate, check) is a task on the cluster. The findings (paper Sections V
and VII): the OEI diagram contracts to a point at some weight (the safe-VTOL weight, below the 12,000 lb of
Fig. 4); AEI diagrams exist at every weight, are substantial at 11,000 lb and expand with weight, their low
hover near the ground; with Omega_min = 0.78 at 13,000 lb AEI has no bell (heights grow drastically toward
kappa = 90 deg).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from pydantic import Field, ValidationError

from model.ocp.problem import Conditions, Structure
from model.ocp.reference import find_reference, safe_weight
from model.ocp.solve import PointOptions, solve_point
from model.params import ConfigError, Vehicle, load_vehicle
from model.trim import trim_sweep
from model.yamlfile import YamlFileError, read_yaml
from pipeline.studies.tables import table2, table3
from pipeline.studies.targets import paper_targets
from pipeline.yaml_schema import Strict

TOLERANCES = {"h0": 0.10, "V0": 0.20}  # Tables 2-3 targets (relative), as in tests/test_tables.py
AEI_GROWTH_TOLERANCE = 0.02  # "expands with weight": no measure may shrink by more than this between weights


class SafeWeightCheck(Strict):
    low_lb: float = 11000.0
    high_lb: float = 14500.0
    tolerance_lb: float = Field(default=50.0, gt=0)
    below_lb: float = 12000.0  # the paper's Fig. 4 has a 12,000 lb OEI diagram: the weight must lie below


class AeiCheck(Strict):
    weights_lb: list[float] = Field(default=[11000.0, 13000.0, 15000.0], min_length=2)
    omega_min: float = 0.6
    kappa_deg: float = 0.0  # the ray whose boundary speed stands for the knee
    low_hover_max_ft: float = 10.0  # "low-hover points near the ground"
    substantial_ft: float = 50.0  # the 11,000 lb unsafe hover interval is at least this tall


class Aei078Check(Strict):
    weight_lb: float = 13000.0
    omega_min: float = 0.78
    growth: float = 2.0  # h_high at 0.78 at least this many times the 0.6 one (or unbounded): no bell


class Findings(Strict):
    oei_safe_weight: SafeWeightCheck = SafeWeightCheck()
    aei: AeiCheck = AeiCheck()
    aei_078: Aei078Check = Aei078Check()


class Study(Strict):
    name: str
    description: str = ""
    vehicle: str | None = None
    nodes: int = Field(default=11, ge=3, le=41)
    candidates: dict[str, list[float]] = Field(min_length=1)
    findings: Findings = Findings()

    def sets(self) -> list[dict[str, float]]:
        names = sorted(self.candidates)
        return [dict(zip(names, values)) for values in itertools.product(*(self.candidates[n] for n in names))]


def load_study(path: Path | str) -> tuple[Study, Vehicle]:
    """Read and validate a study file and every candidate's vehicle; errors name the file and the key."""
    path = Path(path)
    try:
        raw = read_yaml(path, "study file")
    except YamlFileError as exc:
        raise ConfigError(str(exc)) from None
    try:
        study = Study.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(x) for x in err["loc"]) or "study"
        raise ConfigError(f"{path}: {where}: {err['msg']}") from None
    base = load_vehicle((path.parent / study.vehicle).resolve()) if study.vehicle else load_vehicle()
    for values in study.sets():
        base.with_overrides(values, origin=f"{path}: candidates")
    return study, base


# One task per (candidate, check): each returns a dict of numbers (JSON-ready).
def check_tables(vehicle: Vehicle) -> dict:
    rows2, rows3 = table2(vehicle), table3(vehicle)
    t1 = paper_targets()["table1"]
    trims = trim_sweep(vehicle.with_weight(t1["weight_lb"]), [r["speed_kn"] for r in t1["rows"]])
    theta = max(abs(p.theta_deg - r["theta_deg"]) for p, r in zip(trims, t1["rows"]))
    out = {"table1_theta_err_deg": theta}
    for name, rows in (("table2", rows2), ("table3", rows3)):
        out[f"{name}_h0_ft"] = [r.h0_ft for r in rows]
        out[f"{name}_V0_kn"] = [r.V0_kn for r in rows]
        out[f"{name}_h0_err"] = max(abs(r.h0_rel) for r in rows)
        out[f"{name}_V0_err"] = max(abs(r.V0_rel) for r in rows)
        out[f"{name}_verified"] = all(r.status == "verified" for r in rows)
    return out


def check_safe_weight(vehicle: Vehicle, nodes: int, c: SafeWeightCheck) -> dict:
    r = safe_weight(vehicle, "oei", Structure(nodes=nodes), c.low_lb, c.high_lb, c.tolerance_lb)
    return {"oei_safe_weight_lb": r.weight_lb, "oei_safe_weight_status": r.status}


def check_aei_weight(vehicle: Vehicle, nodes: int, weight_lb: float, omega_min: float, kappa_deg: float) -> dict:
    v = vehicle.with_overrides({"weight_lb": weight_lb, "Omega_bar_min": omega_min})
    s = Structure(nodes=nodes)
    ref = find_reference(v, "aei", s)
    out = {"weight_lb": weight_lb, "omega_min": omega_min, "status": ref.status, "h_low_ft": ref.h_low_ft,
           "h_high_ft": ref.h_high_ft, "open_top": ref.open_top, "knee_ray_V0_kn": math.nan,
           "knee_ray_status": "not_run"}
    if ref.status == "hover" and math.isfinite(ref.h_c_ft):
        r = solve_point(v, Conditions(case="aei", kappa_deg=kappa_deg, h_c_ft=ref.h_c_ft), s,
                        PointOptions(branch_search=True, tf_guesses_s=(2.0, 4.0, 8.0, 16.0)))
        out["knee_ray_V0_kn"], out["knee_ray_status"] = r.V0_kn, r.status
    return out


def score(study: Study, values: dict, results: dict) -> dict:
    """One candidate's row: its numbers and which targets it meets."""
    f = study.findings
    t = results["tables"]
    aei = sorted(results["aei"], key=lambda r: r["weight_lb"])
    hi = [r["h_high_ft"] for r in aei]
    knee = [r["knee_ray_V0_kn"] for r in aei]
    exists = all(r["status"] == "hover" and not r["open_top"] for r in aei)
    grows = exists and all(b >= a * (1 - AEI_GROWTH_TOLERANCE) for seq in (hi, knee) for a, b in
                           itertools.pairwise(seq) if math.isfinite(a) and math.isfinite(b))
    low = all(r["h_low_ft"] <= f.aei.low_hover_max_ft for r in aei if r["status"] == "hover")
    first = aei[0]
    substantial = first["status"] == "hover" and first["h_high_ft"] - first["h_low_ft"] >= f.aei.substantial_ft
    a078 = results["aei_078"]
    at13 = next((r for r in aei if r["weight_lb"] == f.aei_078.weight_lb), None)
    no_bell = a078["open_top"] or a078["status"] != "hover" or (
        at13 is not None and a078["h_high_ft"] >= f.aei_078.growth * at13["h_high_ft"])
    sw = results["safe_weight"]
    targets = {
        "table2": t["table2_verified"] and t["table2_h0_err"] <= TOLERANCES["h0"]
        and t["table2_V0_err"] <= TOLERANCES["V0"],
        "table3": t["table3_verified"] and t["table3_h0_err"] <= TOLERANCES["h0"]
        and t["table3_V0_err"] <= TOLERANCES["V0"],
        "oei_point": sw["oei_safe_weight_status"] == "bracketed",
        "oei_point_below_12000": sw["oei_safe_weight_status"] == "bracketed"
        and sw["oei_safe_weight_lb"] < f.oei_safe_weight.below_lb,
        "aei_every_weight": exists,
        "aei_expands": grows,
        "aei_substantial_11000": substantial,
        "aei_low_hover_near_ground": low,
        "aei_078_no_bell": no_bell,
    }
    return {"candidate": values, "met": sum(targets.values()), "of": len(targets), "targets": targets,
            "tables": t, "safe_weight": sw, "aei": aei, "aei_078": a078}


def run_study(study: Study, base: Vehicle, client) -> list[dict]:
    """Every candidate's checks as futures on the cluster; rows sorted best first (ties keep file order)."""
    f = study.findings
    futures = {}
    for k, values in enumerate(study.sets()):
        v = base.with_overrides(values, origin="candidates")
        futures[k, "tables"] = client.submit(check_tables, v, pure=False)
        futures[k, "safe_weight"] = client.submit(check_safe_weight, v, study.nodes, f.oei_safe_weight, pure=False)
        for w in f.aei.weights_lb:
            futures[k, "aei", w] = client.submit(check_aei_weight, v, study.nodes, w, f.aei.omega_min,
                                                 f.aei.kappa_deg, pure=False)
        futures[k, "aei_078"] = client.submit(check_aei_weight, v, study.nodes, f.aei_078.weight_lb,
                                              f.aei_078.omega_min, f.aei.kappa_deg, pure=False)
    done = dict(zip(futures, client.gather(list(futures.values()))))
    rows = []
    for k, values in enumerate(study.sets()):
        results = {"tables": done[k, "tables"], "safe_weight": done[k, "safe_weight"],
                   "aei": [done[k, "aei", w] for w in f.aei.weights_lb], "aei_078": done[k, "aei_078"]}
        rows.append(score(study, values, results))
    return sorted(rows, key=lambda r: -r["met"])


def markdown(rows: list[dict]) -> str:
    """The study's table: one row per candidate, best first."""
    names = list(rows[0]["targets"])
    cand = list(rows[0]["candidate"])
    head = ["| " + " | ".join(cand + ["met", "T2 dh0/dV0 %", "T3 dh0/dV0 %", "OEI point lb",
                                      "AEI h_high ft", "AEI knee-ray kn", "AEI h_low ft", "0.78 h_high ft"]
                              + names) + " |"]
    head.append("|" + "---|" * (len(cand) + 8 + len(names)))
    for r in rows:
        t, aei = r["tables"], r["aei"]

        def fmt(xs, spec="{:.0f}"):
            return "/".join("-" if not math.isfinite(x) else spec.format(x) for x in xs)

        a078 = r["aei_078"]
        cells = [f"{r['candidate'][c]:g}" for c in cand] + [
            f"{r['met']}/{r['of']}",
            f"{100 * t['table2_h0_err']:.1f}/{100 * t['table2_V0_err']:.1f}",
            f"{100 * t['table3_h0_err']:.1f}/{100 * t['table3_V0_err']:.1f}",
            f"{r['safe_weight']['oei_safe_weight_lb']:.0f}" if r["safe_weight"]["oei_safe_weight_status"]
            == "bracketed" else r["safe_weight"]["oei_safe_weight_status"],
            "/".join(">top" if a["open_top"] else fmt([a["h_high_ft"]]) for a in aei),
            fmt([a["knee_ray_V0_kn"] for a in aei], "{:.1f}"),
            fmt([a["h_low_ft"] for a in aei], "{:.1f}"),
            ">top" if a078["open_top"] else fmt([a078["h_high_ft"]]),
        ] + ["yes" if r["targets"][n] else "no" for n in names]
        head.append("| " + " | ".join(cells) + " |")
    return "\n".join(head)
