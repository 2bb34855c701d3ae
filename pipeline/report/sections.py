"""The report's sections, one function each: every one takes the stores (pipeline/report/inputs.py) and what it
needs, writes its tables (CSV) and figures into `out`, and returns its Markdown lines (a Section: its lines and
the lines it adds to the report's Figures section). pipeline/report/build.py puts them in order.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import RAY, boundary_of, characteristic_rows
from pipeline.analysis.derived import content_digest
from pipeline.analysis.perturbation import elasticity_ranking, perturbation_table
from pipeline.analysis.quality import flagged
from pipeline.errors import AnalysisError
from pipeline.report import figures, paper_tables
from pipeline.report.drawn import DrawnFigures
from pipeline.report.inputs import ReportOptions, StoreInfo, StudySpec
from pipeline.report.landings import LANDING_VARS, LandingCache, LandingJob, landing_jobs, solved_landings
from pipeline.report.paper_tables import markdown
from pipeline.report.vehicles import ReportVehicle, Vehicles
from pipeline.values import plain

# The paper's landing weights: Figs. 5/6 (OEI) and 8/9 (AEI).
LANDING_WEIGHT_LB = {"oei": 14000.0, "aei": 13000.0}
BASE = ("case", "weight_lb", "omega_min", "delay_s", "nodes", "pressure_altitude_ft", "oat_c", "isa_dev_c")


@dataclass
class Section:
    """A section's Markdown lines, and the lines it adds to the report's Figures section."""

    md: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)


def slug(at: Mapping) -> str:
    return "_".join(f"{k.split('_')[0]}{plain(v)}".replace(".", "p") for k, v in at.items())


def _fmt(v, spec: str = ".1f") -> str:
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def combos(bds: xr.Dataset, dims: Sequence[str]) -> list[dict]:
    """Every combination of the given dimensions' values (dims absent from bds are skipped)."""
    dims = [d for d in dims if d in bds.dims]
    out = [{}]
    for d in dims:
        out = [{**o, d: plain(v)} for o in out for v in bds[d].values]
    return out


def varying_axes(bds: xr.Dataset) -> list[str]:
    """The non-weight axes with more than one value: they name a diagram's figures."""
    return [d for d in BASE if d != "weight_lb" and d in bds.dims and bds.sizes[d] > 1]


def _vehicle_text(v: ReportVehicle) -> str:
    return f"the {v.key} vehicle ({v.label})" if v.key.startswith("--") else f"vehicle {v.key} ({v.label})"


# The header and the stores.

def header(infos: Sequence[StoreInfo], options: ReportOptions, vehicles: Vehicles) -> list[str]:
    """The title, what the report wrote into its stores (nothing, unless --write-back) and what it solved."""
    if not options.write_back:
        written = ("The stores were only read: derived groups missing or not current were computed for this report "
                   "and not stored (`hv report --write-back` stores them).")
    else:
        done = [f"{i.name}: {', '.join(i.written)}" for i in infos if i.written]
        written = ("Written back (--write-back): " + "; ".join(done) + "." if done else
                   "--write-back: every derived group was current; nothing was written.")
    solves = ["Table 1's trims"] if vehicles.vehicles else []
    if options.solve_tables and vehicles.vehicles:
        solves.append("the rows of Tables 2–3 no store holds, if any (--solve-tables)")
    if options.safe_weight_records is None and options.safe_weight and vehicles.vehicles:
        solves.append("the safe-VTOL searches (--safe-weight)")
    given = (" The safe-VTOL weights are records given to it (hv reproduce searched them)."
             if options.safe_weight_records is not None else "")
    return ["# H–V diagrams of the XV-15 tiltrotor: report", "", written,
            "Solved for this report: " + ("; ".join(solves) or "nothing") + "." + given, ""]


def flag_counts(ds: xr.Dataset) -> dict[str, int]:
    q = ds["quality"].values
    names = ds["quality"].attrs["flag_meanings"].split()
    masks = [int(m) for m in np.atleast_1d(ds["quality"].attrs["flag_masks"])]
    return {n: int(np.count_nonzero(q & m)) for n, m in zip(names, masks) if np.count_nonzero(q & m)}


def status_counts(ds: xr.Dataset) -> dict[str, int]:
    codes = dict(zip((int(v) for v in np.atleast_1d(ds["status"].attrs["flag_values"])),
                     ds["status"].attrs["flag_meanings"].split()))
    values, counts = np.unique(ds["status"].values, return_counts=True)
    return {codes.get(int(v), str(v)): int(n) for v, n in zip(values, counts)}


def stores_section(infos: Sequence[StoreInfo], vehicles: Vehicles) -> list[str]:
    """Per store: spec, kind, points, statuses, quality flags, where its derived groups came from, its vehicle."""
    md = ["## Stores", "", "| store | spec | kind | points | statuses | quality flags | derived groups | vehicle |",
          "|---|---|---|---|---|---|---|---|"]
    for info in infos:
        spec = figures.spec_label(info.ds).removeprefix("spec ")
        st = ", ".join(f"{k} {n}" for k, n in status_counts(info.ds).items())
        fl = ", ".join(f"{k} {n}" for k, n in flag_counts(info.ds).items()) or "none"
        groups = f"boundary: {info.boundary_source}" + (f"; band: {info.band_source}" if info.band_source else "")
        v = vehicles.of_store.get(info.name)
        md.append(f"| {info.name} | {spec} | {info.kind.replace('_', ' ')} | {info.ds['status'].size} | {st} | {fl} "
                  f"| {groups} | {v.key if v else 'none recorded'} |")
    return md + [""]


# Tables 1-4.

def tables_intro() -> list[str]:
    return ["## Tables", "", "The paper's values beside ours; Δ is ours − paper (relative where shown in %).", ""]


def table1_section(out: Path, vehicles: Vehicles) -> list[str]:
    """Table 1 (a trim) for each vehicle the stores recorded (or --config where none records one)."""
    md = [f"### {paper_tables.TITLES['table1']}", ""]
    if not vehicles.vehicles:
        return md + ["Not computed (no vehicle given).", ""]
    for i, v in enumerate(vehicles.vehicles):
        csv = "table1.csv" if i == 0 else f"table1_{v.key}.csv"
        rows = paper_tables.table1(v.vehicle)
        paper_tables.write_csv(rows, out / csv)
        md += [f"Trimmed with {_vehicle_text(v)}.", "", markdown(rows, paper_tables.TABLE1_COLUMNS), "",
               f"CSV: [{csv}]({csv})", ""]
    return md


def point_table_section(out: Path, key: str, stores: Sequence[tuple[str, xr.Dataset]],
                        solver: ReportVehicle | None) -> list[str]:
    """Table 2 (key 'table2', nodes) or 3 ('table3', delay) from the stores; with a solver vehicle, the rows no
    store holds solved now."""
    fn, col, head = {"table2": (paper_tables.table2, "nodes", "N"),
                     "table3": (paper_tables.table3, "delay_s", "delay s")}[key]
    rows = fn(stores, solver.vehicle if solver else None)
    paper_tables.write_csv(rows, out / f"{key}.csv")
    md = [f"### {paper_tables.TITLES[key]}", "", markdown(rows, paper_tables.point_columns(col, head)), "",
          f"CSV: [{key}.csv]({key}.csv)"]
    if solver is not None and any(r["source"].startswith("solved") for r in rows):
        md.append(f"The rows 'solved (hv tables)' were solved now (--solve-tables) with {_vehicle_text(solver)}.")
    if any(r["h0_ft"] is None for r in rows):
        spec = "table2_nodes" if key == "table2" else "table3_delay"
        md.append(f"Rows marked 'not in the stores': run `hv sweep configs/sweeps/{spec}.yaml` and add its store,"
                  " or pass --solve-tables.")
    return md + [""]


TABLE4_COLUMNS = [("label", "parameter set", ""), ("nominal_value", "nominal", "g"), ("value", "value used", "g"),
                  ("h0_ft", "h₀ ft", ".1f"), ("V0_kn", "V₀ kn", ".2f"), ("dh0_ft", "Δh₀ ft", "+.1f"),
                  ("dV0_kn", "ΔV₀ kn", "+.2f"), ("status", "status", "")]
FIRST_ORDER_COLUMNS = [("predicted_dh0_ft", "Δh₀ ft, first order", "+.1f"),
                       ("predicted_dV0_kn", "ΔV₀ kn, first order", "+.2f"), ("active_set_changed", "active set", "")]
FIRST_ORDER_NOTE = ("The first-order columns come from the nominal solve alone: its multipliers give dh₀/dp and "
                    "dV₀/dp (model/ocp/sensitivity.py), times the step in p. Where the perturbed solution holds on "
                    "other constraints (active set 'changed'), the prediction is not expected to reach it.")


def table4_store(out: Path, info: StoreInfo, drawn: DrawnFigures | None = None) -> Section:
    """Table 4 of one perturbation store (Markdown, CSV) and its tornado per diagram."""
    rows = perturbation_table(info.ds)
    flat = [{**r.diagram, **{k: v for k, v in r.to_dict().items() if k != "diagram"}} for r in rows]
    paper_tables.write_csv(flat, out / f"table4_{info.name}.csv")
    one_solve = any(r.predicted_dh0_ft is not None for r in rows)  # Table 4 from one solve (sensitivities: true)
    cols = TABLE4_COLUMNS[:-1] + (FIRST_ORDER_COLUMNS if one_solve else []) + TABLE4_COLUMNS[-1:]
    shown = [r.to_dict() | {"active_set_changed": {None: "", True: "changed", False: "same"}[r.active_set_changed]}
             for r in rows]
    md = [f"From {info.name} (κ = {rows[0].kappa_deg:g}°; the paper's values are withheld):", "",
          markdown(shown, cols), ""]
    md += [FIRST_ORDER_NOTE, ""] if one_solve else []
    md += [f"CSV: [table4_{info.name}.csv](table4_{info.name}.csv)", ""]
    section = Section(md)
    heads = [d for d in BASE if d in info.ds.dims]
    for at in combos(info.bds, heads):
        mine = [r for r in rows if all(r.diagram.get(k) == v for k, v in at.items())]
        tag = slug({k: at[k] for k in heads if info.ds.sizes[k] > 1})
        stem = out / f"{info.name}_tornado{'_' + tag if tag else ''}"
        paths = _figure(drawn, stem.name, info, {"at": at},
                        lambda mine=mine, stem=stem: figures.tornado_figure(mine, info.ds, stem))
        section.figures.append(f"![Table 4 tornado ({info.name})]({paths[0].name}) ([PDF]({paths[1].name}))")
    return section


def table4_section(out: Path, infos: Sequence[StoreInfo], drawn: DrawnFigures | None = None) -> Section:
    section = Section([f"### {paper_tables.TITLES['table4']}", ""])
    pert = [i for i in infos if i.kind == "perturbation"]
    if not pert:
        section.md += ["No perturbation store given (configs/sweeps/table4_parameters.yaml makes one).", ""]
    for info in pert:
        one = table4_store(out, info, drawn)
        section.md += one.md
        section.figures += one.figures
    return section


# Characteristic points and sensitivities.

SOURCE_MARK = {"hover_check": "h", "extrapolated": "e", "ray": "r", "contour": "m", "none": ""}  # m: margin field


def _with_source(r: dict, end: str) -> str:
    mark = SOURCE_MARK.get(r[f"{end}_hover_source"], "")
    return _fmt(r[f"{end}_hover_ft"]) + (f" ({mark})" if mark else "")


def characteristic_markdown(rows: Sequence[dict], store: str | None = None) -> str:
    """The characteristic points of diagrams (boundary.characteristic_rows) as a Markdown table."""
    head = ["store"] if store is not None else []
    head += ["case", "W lb", "Ω̄_min", "nodes", "delay s", "variant", "boundary", "knee V₀ kn", "knee h₀ ft",
             "high hover ft", "low hover ft", "area ft·kn", "rays used", "left out"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        variant = r.get("perturbation", r.get("sample", ""))
        cells = ([store] if store is not None else []) + [
            str(r["case"]).upper(), f"{r['weight_lb']:,.0f}", f"{r['omega_min']:g}", str(r["nodes"]),
            f"{r['delay_s']:g}", str(variant), r["boundary_status"].replace("_", " "),
            _fmt(r["knee_speed_kn"], ".2f"), _fmt(r["knee_height_ft"]), _with_source(r, "high"),
            _with_source(r, "low"), _fmt(r["area_ft_kn"], ",.0f"), str(r["rays_used"]),
            ", ".join(f"{k} {n}" for k, n in r["left_out"].items()) or "none"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def characteristic_section(out: Path, infos: Sequence[StoreInfo]) -> list[str]:
    """The characteristic points of every store but the Monte Carlo ones (Markdown, CSV, JSON)."""
    md = ["## Characteristic points", "",
          ("Knee: the largest speed on the interpolated boundary; hovers at V = 0 (h: from the hover checks of the "
           "reference search, e: extrapolated from the rays, r: a vertical ray). Area of the unsafe region in"
           " ft·kn."), ""]
    all_rows = []
    for info in infos:
        if info.kind == "monte_carlo":
            continue
        rows = characteristic_rows(info.bds)
        all_rows += [{"store": info.name, **r} for r in rows]
        md += [f"**{info.name}**", "", characteristic_markdown(rows), ""]
    if all_rows:
        paper_tables.write_csv(all_rows, out / "characteristic_points.csv")
        (out / "characteristic_points.json").write_text(json.dumps(all_rows, indent=2) + "\n")
        md += [("CSV: [characteristic_points.csv](characteristic_points.csv), JSON: "
                "[characteristic_points.json](characteristic_points.json)"), ""]
    return md


SENSITIVITY_COLUMNS = [("parameter", "parameter", ""), ("unit", "unit", ""),
                       ("max_abs_elasticity", "largest % h₀ per % p (abs.)", ".3f"), ("at_kappa_deg", "at κ deg", "g"),
                       ("dh0_dp_min", "dh₀/dp min", ".4g"), ("dh0_dp_max", "dh₀/dp max", ".4g"), ("rays", "rays", "d")]


def sensitivity_section(out: Path, infos: Sequence[StoreInfo]) -> list[str]:
    """The elasticity ranking of every store with sensitivities (`sensitivities: true`); nothing without."""
    sensitive = [i for i in infos if "dh0_dp" in i.ds]
    if not sensitive:
        return []
    md = ["## Sensitivities from the multipliers", "",
          ("Per diagram the parameters that move its boundary most: the largest elasticity of h₀ in absolute value"
           " (percent h₀ "
           "per percent p) over its rays, where it peaks, and the range of dh₀/dp (ft per unit of p) over the "
           "rays; from each point's multipliers (model/ocp/sensitivity.py), of the nominal member where the store "
           "has variants."), ""]
    cols = SENSITIVITY_COLUMNS
    for info in sensitive:
        rows = elasticity_ranking(info.ds)
        paper_tables.write_csv(rows, out / f"sensitivities_{info.name}.csv")
        heads = [k for k in rows[0] if k not in {c[0] for c in cols}] if rows else []
        md += [f"From {info.name}:", "", markdown(rows, [(h, h, "") for h in heads if info.ds.sizes.get(h, 1) > 1]
                                                 + cols), "",
               f"CSV: [sensitivities_{info.name}.csv](sensitivities_{info.name}.csv)", ""]
    return md


# WAT limits and the safe-VTOL weight.

WAT_COLUMNS = [("pressure_altitude_ft", "pressure altitude ft", ".0f"), ("isa_dev_c", "ISA dev °C", "+.0f"),
               ("oat_c", "OAT °C", ".1f"), ("density_altitude_ft", "density altitude ft", ".0f"),
               ("P_OEI_hp", "P_OEI hp", ".0f"), ("safe_weight_lb", "WAT limit lb", ",.0f"),
               ("bracket_low_lb", "safe at lb", ",.0f"), ("bracket_high_lb", "unsafe at lb", ",.0f"),
               ("status", "status", "")]


def load_wats(paths: Sequence[str | Path]) -> list[tuple[str, str | Path, xr.Dataset]]:
    """The WAT stores (hv wat): (case, path, dataset) each."""
    if not paths:
        return []
    from pipeline.studies.wat import open_wat

    return [(str(wat.attrs.get("case", "")), path, wat) for path, wat in ((p, open_wat(p)) for p in paths)]


def wat_section(out: Path, wats: Sequence[tuple[str, str | Path, xr.Dataset]]) -> list[str]:
    """Per WAT store its table (Markdown, CSV) and chart; nothing without WAT stores."""
    if not wats:
        return []
    from pipeline.studies.wat import table_rows

    md = ["## WAT limit: the safe-VTOL weight against pressure altitude and temperature", ""]
    for case, path, wat in wats:
        rows = table_rows(wat)
        paper_tables.write_csv(rows, out / f"wat_{case}.csv")
        paths = figures.wat_figure(wat, out / f"wat_{case}")
        md += [f"{case.upper()} (from {path}):", "", markdown(rows, WAT_COLUMNS), "",
               f"![WAT chart {case}]({paths[0].name}) ([PDF]({paths[1].name})); CSV: [wat_{case}.csv](wat_{case}.csv)",
               ""]
    return md


def safe_weight_cases(infos: Sequence[StoreInfo], vehicles: Vehicles) -> list[tuple[ReportVehicle, list[tuple]]]:
    """Per vehicle (each diagram store's own; the main one where a store records none) the (case, Omega_min,
    nodes) of its diagram stores, sorted."""
    out = []
    for v in vehicles.vehicles:
        mine = [i for i in infos if i.kind == "diagram" and (vehicles.of_store.get(i.name) or vehicles.main) is v]
        cases = sorted({(str(c), float(o), int(n)) for i in mine for c in i.ds["case"].values
                        for o in i.ds["omega_min"].values for n in i.ds["nodes"].values})
        if cases:
            out.append((v, cases))
    return out


def safe_weight_search(infos: Sequence[StoreInfo], vehicles: Vehicles, options: ReportOptions
                       ) -> tuple[list[dict], list[str]]:
    """The safe-VTOL search per case and Omega_min of the diagram stores, now (--safe-weight): records, Markdown."""
    from pipeline.studies.safe_weight import search

    records, md = [], []
    lo, hi = options.safe_weight_range_lb
    groups = safe_weight_cases(infos, vehicles)
    for v, cases in groups:
        md += [f"Searched now (--safe-weight) with {_vehicle_text(v)}:", ""]
        for case, omega, nodes in cases:
            rec = search(v.vehicle, case, omega, nodes, lo, hi, options.safe_weight_tolerance_lb)
            records.append(rec.to_dict() | {"wall_s": None} | ({"vehicle": v.key} if len(groups) > 1 else {}))
            md += ["```", rec.text(timing=False), "```", ""]
    return records, md


def safe_weight_section(out: Path, infos: Sequence[StoreInfo], vehicles: Vehicles, options: ReportOptions) -> list[str]:
    """The safe-VTOL weight: the records given (hv reproduce), or searched now with --safe-weight, or not asked."""
    md = ["## Safe-VTOL weight", ""]
    if options.safe_weight_records is not None:
        from pipeline.studies.safe_weight import SafeWeightRecord

        records = [dict(r) for r in options.safe_weight_records]
        for r in records:
            md += ["```", SafeWeightRecord(**r).text(timing=False), "```", ""]
        records = [r | {"wall_s": None} for r in records]
    elif options.safe_weight and vehicles.vehicles:
        records, lines = safe_weight_search(infos, vehicles, options)
        md += lines
    else:
        return md + ["Not asked (`hv report ... --safe-weight`, or `hv safe-weight --case oei`).", ""]
    (out / "safe_weight.json").write_text(json.dumps(records, indent=2) + "\n")
    return md + ["JSON: [safe_weight.json](safe_weight.json)", ""]


# The figures of the stores.

def over_power_lines(ds: xr.Dataset, fixed: Mapping) -> list[str]:
    """Per weight, how many of a diagram's boundary points start where both engines cannot hold level flight
    (quality flag over_power): there the chart describes no flight condition."""
    sel = flagged(ds, "over_power", dict(fixed)) if "quality" in ds else None
    if sel is None:
        return []
    counts = sel.sum(dim=[d for d in sel.dims if d != "weight_lb"]).compute()
    rays = sel.sizes.get(RAY, 0)
    return [f"- {float(w):,.0f} lb: {int(n)} of {rays} boundary points start beyond the all-engines power "
            f"available (over_power): " + ("no part of this diagram is a flight condition." if int(n) == rays else
                                          "those starts are no flight condition; they are kept and marked.")
            for w, n in zip(counts["weight_lb"].values, counts.values) if int(n)]


def manual_products(info: StoreInfo, out: Path, wats: Mapping[str, xr.Dataset],
                    drawn: DrawnFigures | None = None) -> tuple[list[Path], list[str]]:
    """The flight-manual H-V chart (KIAS, avoid areas shaded) per combination of the non-weight axes, with the
    WAT chart of its case beside it where one was given."""
    bds = info.bds
    files, lines = [], []
    varying = varying_axes(bds)
    for fixed in combos(bds, [d for d in BASE if d != "weight_lb"]):
        tag = slug({k: fixed[k] for k in varying})
        stem = out / f"{info.name}_manual{'_' + tag if tag else ''}"
        wat = wats.get(str(fixed.get("case")))
        paths = _figure(drawn, stem.name, info, {"fixed": fixed, "wat": None if wat is None else content_digest(wat)},
                        lambda fixed=fixed, stem=stem, wat=wat: figures.manual_chart(info.ds, bds, fixed, stem, wat))
        files += paths
        lines.append(f"![flight-manual H–V chart, {info.name} {tag}]({paths[0].name}) ([PDF]({paths[1].name}))")
        lines += over_power_lines(info.ds, fixed)
    return files, lines


def _figure(drawn: DrawnFigures | None, name: str, info: StoreInfo, inputs: Mapping, draw) -> list[Path]:
    """A figure of one store: kept where `drawn` records it current for the store as it is, else drawn."""
    if drawn is None:
        return draw()
    return drawn.figure(name, {"store": drawn.store(info.name, info.ds, info.bds), **inputs}, draw)


def _landing_weights(bds: xr.Dataset, fixed: Mapping) -> list[float]:
    """The closed diagrams' weights, nearest the paper's landing weight (or the middle one) first."""
    weights = [float(w) for w in bds["weight_lb"].values]
    want = LANDING_WEIGHT_LB.get(str(fixed.get("case")), weights[len(weights) // 2])
    return [w for w in sorted(weights, key=lambda w: (abs(w - want), w))
            if figures.diagram_status_text(bds, {**fixed, "weight_lb": w}) == "closed"]


def _diagram_combos(bds: xr.Dataset) -> list[dict]:
    """The non-weight coordinates of every drawn H-V figure (the nominal one of a perturbation store)."""
    dims = [d for d in BASE if d != "weight_lb"] + (["perturbation"] if "perturbation" in bds.dims else [])
    return [f for f in combos(bds, dims) if f.get("perturbation", "nominal") == "nominal"]


def landing_plan(infos: Sequence[StoreInfo]) -> list[LandingJob]:
    """The solves the report's landing figures will ask for (the first weight landing_products tries per
    figure), so that hv reproduce can solve them on its cluster before the report draws."""
    jobs = []
    for info in infos:
        if info.kind != "diagram":
            continue
        for fixed in _diagram_combos(info.bds):
            weights = _landing_weights(info.bds, fixed)
            if weights:
                jobs += landing_jobs(info.ds, info.bds, {**fixed, "weight_lb": weights[0]}) or []
    return jobs


def landing_products(info: StoreInfo, out: Path, fixed: Mapping, tag: str, cache: LandingCache | None = None,
                     drawn: DrawnFigures | None = None) -> tuple[list[Path], list[str]]:
    """The landings from the characteristic points of the closed diagram nearest the paper's weight (or the
    middle one): Figs. 5/6 or 8/9. Solved landings are read from `cache` where it has them."""
    bds = info.bds
    for w in _landing_weights(bds, fixed):
        sel = {**fixed, "weight_lb": w}
        stem5 = out / f"{info.name}_landings_path{'_' + tag if tag else ''}"
        stem6 = out / f"{info.name}_landings_states{'_' + tag if tag else ''}"
        solved = solved_landings(info.ds, bds, sel, LANDING_VARS, cache)

        def draw(sel=sel, solved=solved, stem5=stem5, stem6=stem6):
            return figures.landing_figures(info.ds, bds, sel, stem5, stem6, solved)

        try:
            inputs = None  # what the figure is keyed by (None: drawn every time)
            if drawn is not None and solved:
                inputs = {"sel": sel, "landings": [d["key"] for d in solved.values()]}
            elif drawn is not None:
                inputs = _stored_landings_inputs(info.ds, bds, sel)
            paths = draw() if inputs is None else _figure(drawn, stem5.name, info, inputs, draw)
        except AnalysisError:
            continue
        how = ("solved at those points" if solved else
               "the stored landings of the rays nearest them (they could not be solved at the points)")
        return paths, [f"Landings from the characteristic points at {w:,.0f} lb, {how}:",
                       f"![landings: height vs distance]({paths[0].name}) ([PDF]({paths[1].name}))",
                       f"![landings: states and controls]({paths[2].name}) ([PDF]({paths[3].name}))"]
    return [], []


def _stored_landings_inputs(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping) -> dict | None:
    """What a landing figure drawn from the stored rays shows: the rays and their trajectories (the store's key
    leaves the per-node arrays out), so that a report on an unchanged store keeps the figure (about 2 s of a warm
    `hv reproduce`). None where no ray qualifies (the figure then says why, drawn as before)."""
    rays = figures.landing_rays(ds, bds, sel)
    if not rays:
        return None
    picked = ds[[*LANDING_VARS, "V0_kn", "h0_ft"]].sel(dict(sel)).isel({RAY: list(rays.values())})
    return {"sel": sel, "rays": rays, "stored": content_digest(picked)}


def diagram_products(info: StoreInfo, out: Path, cache: LandingCache | None = None,
                     drawn: DrawnFigures | None = None) -> tuple[list[Path], list[str]]:
    """The H-V figure per combination of the non-weight axes, and the landings at the paper's weight (or the
    middle one); returns the files and Markdown lines listing them."""
    ds, bds = info.ds, info.bds
    files, lines = [], []
    varying = varying_axes(bds)
    for fixed in _diagram_combos(bds):
        tag = slug({k: fixed[k] for k in varying})
        stem = out / f"{info.name}_hv{'_' + tag if tag else ''}"
        paths = _figure(drawn, stem.name, info, {"fixed": fixed},
                        lambda fixed=fixed, stem=stem: figures.diagram_figure(ds, bds, fixed, stem))
        files += paths
        alt = f"{info.name} {tag}".strip()
        lines.append(f"![H–V diagrams, {alt}]({paths[0].name}) ([PDF]({paths[1].name}))")
        more, more_lines = landing_products(info, out, fixed, tag, cache, drawn)
        files += more
        lines += more_lines
    return files, lines


def band_products(info: StoreInfo, infos: Sequence[StoreInfo], out: Path,
                  drawn: DrawnFigures | None = None) -> list[str]:
    """The Monte Carlo band of a Monte Carlo store per diagram, with the nominal curve of a plain store of the same
    diagram where the report has one."""
    band, lines = info.band, []
    heads = [d for d in BASE if d in band.dims]
    for at in combos(band, heads):
        tag = slug({k: at[k] for k in heads if band.sizes[k] > 1})
        stem, nominal = out / f"{info.name}_band{'_' + tag if tag else ''}", _nominal_curve(infos, at)
        inputs = {"at": at, "band": content_digest(band),
                  "nominal": None if nominal is None else [nominal[0].tolist(), nominal[1].tolist(), nominal[2]]}
        paths = _figure(drawn, stem.name, info, inputs, lambda at=at, stem=stem, nominal=nominal:
                        figures.monte_carlo_figure(band, info.ds, at, stem, nominal))
        lines.append(f"![Monte Carlo band ({info.name})]({paths[0].name}) ([PDF]({paths[1].name}))")
    return lines


def store_figures(out: Path, infos: Sequence[StoreInfo], wats: Sequence[tuple[str, str | Path, xr.Dataset]],
                  cache: LandingCache | None = None, drawn: DrawnFigures | None = None) -> Section:
    """Every store's figures in store order: diagrams (H-V, landings, flight-manual chart) and bands; solved
    landings are read from `cache` where it has them (and the new ones added to it), and a figure `drawn`
    records as current is kept (pipeline/report/drawn.py)."""
    by_case = {case: wat for case, _, wat in wats}  # the last WAT store of a case is drawn beside its charts
    section = Section()
    for info in infos:
        if info.kind == "diagram":
            section.figures += (diagram_products(info, out, cache, drawn)[1]
                                + manual_products(info, out, by_case, drawn)[1])
        elif info.kind == "monte_carlo":
            section.figures += band_products(info, infos, out, drawn)
    return section


def _match(bds: xr.Dataset, at: Mapping) -> dict | None:
    """The selection of one diagram of `bds` by `at` (floats matched to within rounding; a dimension `at` does not
    name must have one value); None when `at` names a value the store does not hold or leaves a choice open."""
    sel = {}
    for d in bds["boundary_status"].dims:
        values = [plain(v) for v in bds[d].values]
        want = at.get(d)
        match = [v for v in values if (want is None and len(values) == 1) or
                 (want is not None and (v == want or (isinstance(v, float) and not isinstance(want, str)
                                                      and np.isclose(v, float(want)))))]
        if len(match) != 1:
            return None
        sel[d] = match[0]
    return sel


def _nominal_curve(infos: Sequence[StoreInfo], at: Mapping) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The boundary of the same diagram from a plain store, if one of the report's stores has it."""
    for info in infos:
        if info.kind != "diagram":
            continue
        sel = _match(info.bds, at)
        if sel is None:
            continue
        one = info.bds.sel(sel)
        V, h = one["curve_V_kn"].values, one["curve_h_ft"].values
        keep = np.isfinite(V)
        if keep.any():
            return V[keep], h[keep], f"nominal boundary ({info.name})"
    return None


# The Section VIII studies.

STUDY_COLUMNS = [("label", "setting", ""), ("store", "store", ""), ("boundary_status", "boundary", ""),
                 ("knee_speed_kn", "knee V₀ kn", ".2f"), ("knee_height_ft", "knee h₀ ft", ".1f"),
                 ("high_hover_ft", "high hover ft", ".1f"), ("low_hover_ft", "low hover ft", ".1f"),
                 ("area_ft_kn", "area ft·kn", ",.0f")]


def study_curves(study: StudySpec, by_name: Mapping[str, StoreInfo]) -> tuple[list, list[dict], list[dict], list[str]]:
    """The study's curves found in the stores: (label, Boundary) pairs, their table rows, their selections, and
    the curves not found."""
    curves, rows, sels, missing = [], [], [], []
    for c in study.curves:
        info = by_name.get(c.store)
        sel = _match(info.bds, c.at) if info is not None and info.kind == "diagram" else None
        if sel is None:
            missing.append(f"{c.label} ({c.store}" + (f", {dict(c.at)}" if c.at else "") + ")")
            continue
        b = boundary_of(info.bds, **sel)
        sels.append(sel)
        curves.append((c.label, b))
        rows.append({"label": c.label, "store": c.store, "boundary_status": b.status.replace("_", " "),
                     "knee_speed_kn": b.knee_speed_kn, "knee_height_ft": b.knee_height_ft,
                     "high_hover_ft": b.high_hover_ft, "low_hover_ft": b.low_hover_ft, "area_ft_kn": b.area_ft_kn})
    return curves, rows, sels, missing


def study_lines(name: str, study: StudySpec, by_name: Mapping[str, StoreInfo], out: Path,
                drawn: DrawnFigures | None = None) -> list[str]:
    """One study: its table (CSV too) and figure, the paper's claim, and the curves not in the stores."""
    md = [f"### {study.title}", ""] + ([f"> Paper: “{study.paper}”", ""] if study.paper else [])
    curves, rows, sels, missing = study_curves(study, by_name)
    if rows:
        paper_tables.write_csv(rows, out / f"study_{name}.csv")
        md += [markdown(rows, STUDY_COLUMNS), "", f"CSV: [study_{name}.csv](study_{name}.csv)", ""]
        stores = dict.fromkeys(r["store"] for r in rows)  # each spec named once, in the curves' order
        cases = "/".join(dict.fromkeys(str(x.get("case", "")).upper() for x in sels))
        omegas = "/".join(dict.fromkeys(f"{float(x['omega_min']):g}" for x in sels if "omega_min" in x))
        text = (f"{cases}, " + (rf"$\bar{{\Omega}}_{{min}}$ = {omegas}; " if omegas else "")
                + "; ".join(figures.spec_label(by_name[s].ds) for s in stores))
        stem = out / f"study_{name}"

        def draw():
            return figures.study_figure(curves, study.title, text, stem)

        if drawn is None:
            paths = draw()
        else:
            inputs = {"stores": [drawn.store(n, by_name[n].ds, by_name[n].bds) for n in stores], "sels": sels,
                      "labels": [label for label, _ in curves], "title": study.title, "text": text}
            paths = drawn.figure(stem.name, inputs, draw)
        md += [f"![{study.title}]({paths[0].name}) ([PDF]({paths[1].name}))", ""]
    if missing:
        md += ["Not in the stores: " + "; ".join(missing) + ".", ""]
    return md


def studies_section(studies: Mapping[str, StudySpec], infos: Sequence[StoreInfo], out: Path,
                    drawn: DrawnFigures | None = None) -> list[str]:
    """The Section VIII studies: per study a figure of its diagrams on one axes, a table of their characteristic
    points (CSV too) and the paper's claim beside them; nothing without studies."""
    if not studies:
        return []
    by_name = {i.name: i for i in infos}
    md = ["## Section VIII studies", "",
          "Each study draws one diagram under several settings; the paper's statement is quoted under its title.", ""]
    for name, study in studies.items():
        md += study_lines(name, study, by_name, out, drawn)
    return md


# What was left out, and the figures.

LEFT_OUT_NOTE = ("Reasons: a status other than verified/ground (not_run, unverified, infeasible, iteration_limit, "
                 "time_limit, solver_error, crashed; no_region: the diagram has no unsafe region at all), then the "
                 "quality flags backward, ground_contact, spike, and reference_safe (the reference point itself is "
                 "safe: the ray says nothing of the boundary). Flagged points that were kept (tf_at_bound, "
                 "family_change, mesh_dependent, over_power: the start needs more power than both engines give, "
                 "not a flight condition) are marked on the figures.")


def left_out_lines(info: StoreInfo, shown_max: int = 40) -> list[str]:
    """One store's points left out of the boundaries: the count by reason, then each of them (the first 40)."""
    bds = info.bds
    counts = bds["left_out"].sum(dim=[d for d in bds["left_out"].dims if d != "reason"]).values
    total = int(info.ds["status"].size)
    kept = total - int(counts.sum())
    summary = ", ".join(f"{r} {int(n)}" for r, n in zip(bds["reason"].values, counts) if n) or "nothing"
    lines = [f"- **{info.name}**: {kept} of {total} points entered a boundary; left out: {summary}."]
    reason = bds["ray_reason"]
    names = ["used", *[str(r) for r in bds["reason"].values]]
    idx = np.argwhere(reason.values > 0)
    shown = [i for i in idx if names[reason.values[tuple(i)]] != "no_region"]
    for i in shown[:shown_max]:
        at = {d: plain(bds[d].values[k]) for d, k in zip(reason.dims, i)}
        where = ", ".join(f"{d} {v}" for d, v in at.items() if d == RAY or bds.sizes[d] > 1)
        lines.append(f"  - {where or 'the one diagram'}: {names[reason.values[tuple(i)]]}")
    if len(shown) > shown_max:
        lines.append(f"  - … and {len(shown) - shown_max} more (ray_reason in the store's boundary group)")
    return lines


def left_out_markdown(infos: Sequence[StoreInfo]) -> str:
    """Per store: the points left out of the boundaries by reason, then each of them."""
    return "\n".join([line for info in infos for line in left_out_lines(info)] + ["", LEFT_OUT_NOTE])


def left_out_section(infos: Sequence[StoreInfo]) -> list[str]:
    return ["## What was left out and why", "", left_out_markdown(infos), ""]


def figures_section(lines: Sequence[str]) -> list[str]:
    return ["## Figures", ""] + [line + "\n" for line in lines]
