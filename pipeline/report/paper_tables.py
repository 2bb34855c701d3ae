"""Tables 1-3 with the paper's values beside ours and the differences, as rows (dicts), Markdown and CSV.

Table 1 is a trim (fast, recomputed). Tables 2 and 3 are read from the stores given, wherever one holds the
sensitivity case (OEI, 14,000 lb, kappa 40 deg, V_c 0, h_c 40 ft) at a row's node count or delay (the specs
configs/sweeps/table2_nodes.yaml and table3_delay.yaml are made for it), or solved now (pipeline/studies/tables.py)
when asked; a row found nowhere says so.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import RAY, point_reasons
from pipeline.studies.targets import paper_targets

SENSITIVITY = {"case": "oei", "weight_lb": 14000.0, RAY: 40.0, "h_c_ft": 40.0, "V_c_kn": 0.0}
TABLE2_NODES_DELAY = 0.0
TABLE3_NODES = 16
TITLES = {
    "table1": "Table 1: steady level flight (W = 13,000 lb, nacelle 90 deg)",
    "table2": "Table 2: effect of the number of nodes (OEI, 14,000 lb, kappa 40 deg, V_c 0, h_c 40 ft)",
    "table3": "Table 3: effect of pilot delay (as Table 2, 16 nodes)",
    "table4": "Table 4: effects of model parameter uncertainty (one at a time)",
}


def table1(vehicle) -> list[dict]:
    """Trim at Table 1's speeds beside its values: w, theta, 2T, stick, and ours - paper (2T relative)."""
    from model.trim import trim_sweep

    t1 = paper_targets()["table1"]
    points = trim_sweep(vehicle.with_weight(t1["weight_lb"]), [r["speed_kn"] for r in t1["rows"]], t1["i_n_deg"])
    rows = []
    for p, ref in zip(points, t1["rows"]):
        rows.append({
            "speed_kn": ref["speed_kn"], "status": p.status,
            "w_kn": p.w_kn, "w_kn_paper": ref["w_kn"], "w_kn_diff": p.w_kn - ref["w_kn"],
            "theta_deg": p.theta_deg, "theta_deg_paper": ref["theta_deg"],
            "theta_deg_diff": p.theta_deg - ref["theta_deg"],
            "thrust_total_lb": p.thrust_total_lb, "thrust_total_lb_paper": ref["thrust_total_lb"],
            "thrust_rel_diff": p.thrust_total_lb / ref["thrust_total_lb"] - 1.0,
            "stick": p.stick, "stick_paper": ref["stick"], "stick_diff": p.stick - ref["stick"],
        })
    return rows


def _match(values, want) -> int | None:
    for i, v in enumerate(values):
        if isinstance(want, str) or isinstance(v, str | np.str_):
            if str(v) == str(want):
                return i
        elif np.isclose(float(v), float(want), rtol=0, atol=1e-6):
            return i
    return None


def sensitivity_point(stores: Sequence[tuple[str, xr.Dataset]], nodes: int, delay_s: float) -> dict | None:
    """The sensitivity case's point at (nodes, delay) from the first store that holds it (verified first)."""
    found = []
    for name, ds in stores:
        if "sample" in ds.dims:
            continue
        want = {**{k: v for k, v in SENSITIVITY.items() if k in ("case", "weight_lb", RAY)}, "nodes": nodes,
                "delay_s": delay_s}
        isel = {}
        for dim, value in want.items():
            if dim not in ds.dims:
                break
            i = _match(ds[dim].values, value)
            if i is None:
                break
            isel[dim] = i
        else:
            if "perturbation" in ds.dims:
                i = _match(ds["perturbation"].values, "nominal")
                if i is None:
                    continue
                isel["perturbation"] = i
            for dim in ds["status"].dims:
                if dim not in isel:
                    if ds.sizes[dim] != 1:
                        break
                    isel[dim] = 0
            else:
                head = {k: v for k, v in isel.items() if k != RAY}
                if not (np.isclose(float(ds["h_c_ft"].isel(head)), SENSITIVITY["h_c_ft"])
                        and np.isclose(float(ds["V_c_kn"].isel(head)) if "V_c_kn" in ds else 0.0, 0.0)):
                    continue
                one = ds[["h0_ft", "V0_kn", "status", "quality"]].isel({k: [v] for k, v in isel.items()}).load()
                reason, _ = point_reasons(one)
                codes = dict(zip((int(v) for v in one["status"].attrs["flag_values"]),
                                 one["status"].attrs["flag_meanings"].split()))
                found.append({"h0_ft": float(one["h0_ft"].values.ravel()[0]),
                              "V0_kn": float(one["V0_kn"].values.ravel()[0]),
                              "status": codes.get(int(one["status"].values.ravel()[0]), "?"),
                              "used": bool(reason.ravel()[0] == 0), "source": name})
    usable = [f for f in found if f["used"]]
    return (usable or found or [None])[0]


def _paper_rows(table: str) -> list[dict]:
    return paper_targets()[table]["rows"]


def _row(key_name: str, key, point: dict | None, paper: dict) -> dict:
    row = {key_name: key, "h0_ft": None, "V0_kn": None, "status": "not in the stores", "source": "",
           "h0_ft_paper": paper["h0_ft"], "V0_kn_paper": paper["V0_kn"], "h0_rel_diff": None, "V0_rel_diff": None}
    if point is not None:
        row.update({k: point[k] for k in ("h0_ft", "V0_kn", "status", "source")})
        if point.get("used", True) and np.isfinite(point["h0_ft"]):
            row["h0_rel_diff"] = point["h0_ft"] / paper["h0_ft"] - 1.0
            row["V0_rel_diff"] = point["V0_kn"] / paper["V0_kn"] - 1.0
        else:
            row["h0_ft"] = row["V0_kn"] = None
    return row


def table2(stores: Sequence[tuple[str, xr.Dataset]], vehicle=None) -> list[dict]:
    """Table 2 rows from the stores; with a vehicle, rows found in no store are solved (pipeline.studies.tables)."""
    rows = [_row("nodes", p["nodes"], sensitivity_point(stores, p["nodes"], TABLE2_NODES_DELAY), p)
            for p in _paper_rows("table2")]
    if vehicle is not None and any(r["h0_ft"] is None for r in rows):
        from pipeline.studies.tables import table2 as solve

        rows = _fill(rows, solve(vehicle), "nodes")
    return rows


def table3(stores: Sequence[tuple[str, xr.Dataset]], vehicle=None) -> list[dict]:
    """Table 3 rows from the stores (16 nodes); with a vehicle, rows found in no store are solved."""
    rows = [_row("delay_s", p["delay_s"], sensitivity_point(stores, TABLE3_NODES, p["delay_s"]), p)
            for p in _paper_rows("table3")]
    if vehicle is not None and any(r["h0_ft"] is None for r in rows):
        from pipeline.studies.tables import table3 as solve

        rows = _fill(rows, solve(vehicle), "delay_s")
    return rows


def solved_rows(solved, key: str) -> list[dict]:
    """Rows of pipeline.studies.tables (a solve of Table 2 or 3) in this module's row format."""
    return [_row(key, r.key, {"h0_ft": r.h0_ft, "V0_kn": r.V0_kn, "status": r.status, "used": r.status == "verified",
                              "source": "solved (hv tables)"}, {"h0_ft": r.paper_h0_ft, "V0_kn": r.paper_V0_kn})
            for r in solved]


def _fill(rows: list[dict], solved, key: str) -> list[dict]:
    by_key = {float(r.key): r for r in solved}
    out = []
    for row in rows:
        s = by_key.get(float(row[key]))
        if row["h0_ft"] is None and s is not None:
            point = {"h0_ft": s.h0_ft, "V0_kn": s.V0_kn, "status": s.status, "used": s.status == "verified",
                     "source": "solved (hv tables)"}
            row = _row(key, row[key], point, {"h0_ft": s.paper_h0_ft, "V0_kn": s.paper_V0_kn})
        out.append(row)
    return out


def write_csv(rows: Sequence[dict], path: Path) -> Path:
    """Rows as CSV (empty cells for missing values; floats to 6 significant digits, so the file is stable)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0]) if rows else []
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k)) for k in keys})
    return path


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, float | np.floating):
        if not np.isfinite(v):
            return ""
        return "0" if abs(v) < 1e-9 else f"{float(v):.6g}"  # rounding noise (a hover's w) would differ by machine
    if isinstance(v, dict):
        return "; ".join(f"{k}={x}" for k, x in v.items())
    return v


def markdown(rows: Sequence[dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """A Markdown table: columns (key, heading, format) where format is a format spec, '%' for a relative
    difference shown as a signed percentage, or '' for text."""
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    lines = [head, rule]
    for r in rows:
        cells = []
        for key, _, fmt in columns:
            v = r.get(key)
            if v is None or (isinstance(v, float) and not np.isfinite(v)):
                cells.append("–")
            elif fmt == "%":
                cells.append(f"{100 * v:+.1f} %")
            elif fmt:
                cells.append(format(v, fmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


TABLE1_COLUMNS = [("speed_kn", "u kn", "g"), ("w_kn", "w kn", ".2f"), ("w_kn_paper", "paper", ".2f"),
                  ("w_kn_diff", "Δ", "+.2f"), ("theta_deg", "θ deg", ".2f"), ("theta_deg_paper", "paper", ".2f"),
                  ("theta_deg_diff", "Δ", "+.2f"), ("thrust_total_lb", "2T lb", ",.0f"),
                  ("thrust_total_lb_paper", "paper", ",.0f"), ("thrust_rel_diff", "Δ", "%"),
                  ("stick", "stick", ".3f"), ("stick_paper", "paper", ".2f"), ("stick_diff", "Δ", "+.3f"),
                  ("status", "status", "")]


def point_columns(key: str, heading: str) -> list[tuple[str, str, str]]:
    return [(key, heading, "g"), ("h0_ft", "h₀ ft", ".1f"), ("h0_ft_paper", "paper", ".1f"), ("h0_rel_diff", "Δ", "%"),
            ("V0_kn", "V₀ kn", ".2f"), ("V0_kn_paper", "paper", ".1f"), ("V0_rel_diff", "Δ", "%"),
            ("status", "status", ""), ("source", "from", "")]
