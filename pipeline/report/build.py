"""The `hv report` job: figures, Tables 1-4, characteristic points and what was left out, for stores, as Markdown.

Every store is judged by its dimensions: a plain sweep gives H-V diagram figures (all weights on one axes),
the landings from its characteristic points and rows of Tables 2-3 where it holds the sensitivity case; a
perturbation store gives Table 4 and its tornado; a Monte Carlo store the band on the boundary (the nominal
curve from a plain store of the same diagram, when one is given). The same stores give the same report:
nothing in it depends on the time or the order of the machine's files.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.analysis.boundary import RAY, BoundaryOptions, analyze, boundary_of, characteristic_rows
from pipeline.analysis.derived import open_store, write_boundary
from pipeline.analysis.perturbation import elasticity_ranking, monte_carlo_band, perturbation_table
from pipeline.analysis.quality import flagged
from pipeline.errors import AnalysisError
from pipeline.report import figures, paper_tables
from pipeline.report.paper_tables import markdown
from pipeline.values import plain

# The paper's landing weights: Figs. 5/6 (OEI) and 8/9 (AEI).
LANDING_WEIGHT_LB = {"oei": 14000.0, "aei": 13000.0}
BASE = ("case", "weight_lb", "omega_min", "delay_s", "nodes", "pressure_altitude_ft", "oat_c", "isa_dev_c")


@dataclass(frozen=True)
class StudyCurve:
    """One curve of a study figure: the diagram of store `store` (a report store's name) picked by `at`."""

    label: str
    store: str
    at: Mapping[str, float | str] = field(default_factory=dict)


@dataclass(frozen=True)
class StudySpec:
    """A Section VIII study: the same diagram under several settings, drawn on one axes beside the paper's claim."""

    title: str
    curves: Sequence[StudyCurve]
    paper: str = ""


@dataclass
class ReportOptions:
    """solve_tables: solve the rows of Tables 2/3 no store holds (slow: multi-start solves); safe_weight: run the
    safe-VTOL search per case and Omega_min of the diagram stores; write_back: write each store's boundary group."""

    solve_tables: bool = False
    safe_weight: bool = False
    safe_weight_range_lb: tuple[float, float] = (11000.0, 15000.0)
    safe_weight_tolerance_lb: float = 25.0
    write_back: bool = True
    boundary: BoundaryOptions = field(default_factory=BoundaryOptions)
    # Records computed elsewhere (hv reproduce runs the searches on the cluster): used instead of searching.
    safe_weight_records: Sequence[Mapping] | None = None
    studies: Mapping[str, StudySpec] = field(default_factory=dict)
    wat_paths: Sequence[str | Path] = ()  # WAT stores (hv wat): a table, and the chart beside each manual chart


@dataclass
class StoreInfo:
    name: str
    path: Path
    ds: xr.Dataset
    kind: str  # diagram | perturbation | monte_carlo
    bds: xr.Dataset | None = None


def _kind(ds: xr.Dataset) -> str:
    return "perturbation" if "perturbation" in ds.dims else "monte_carlo" if "sample" in ds.dims else "diagram"


def _names(paths: Sequence[Path]) -> list[str]:
    stems = [Path(p).name.removesuffix(".zarr") for p in paths]
    return [s if stems.count(s) == 1 else f"{s}-{i + 1}" for i, s in enumerate(stems)]


def _slug(at: Mapping) -> str:
    return "_".join(f"{k.split('_')[0]}{plain(v)}".replace(".", "p") for k, v in at.items())


def _fmt(v, spec: str = ".1f") -> str:
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _combos(bds: xr.Dataset, dims: Sequence[str]) -> list[dict]:
    """Every combination of the given dimensions' values (dims absent from bds are skipped)."""
    dims = [d for d in dims if d in bds.dims]
    out = [{}]
    for d in dims:
        out = [{**o, d: plain(v)} for o in out for v in bds[d].values]
    return out


def characteristic_markdown(rows: Sequence[dict], store: str | None = None) -> str:
    """The characteristic points of diagrams (boundary.characteristic_rows) as a Markdown table."""
    head = ["store"] if store is not None else []
    head += ["case", "W lb", "Ω̄_min", "nodes", "delay s", "variant", "boundary", "knee V₀ kn", "knee h₀ ft",
             "high hover ft", "low hover ft", "area ft·kn", "rays used", "left out"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in rows:
        variant = r.get("perturbation", r.get("sample", ""))
        src = {"hover_check": "h", "extrapolated": "e", "ray": "r", "none": ""}
        cells = ([store] if store is not None else []) + [
            str(r["case"]).upper(), f"{r['weight_lb']:,.0f}", f"{r['omega_min']:g}", str(r["nodes"]),
            f"{r['delay_s']:g}", str(variant), r["boundary_status"].replace("_", " "),
            _fmt(r["knee_speed_kn"], ".2f"), _fmt(r["knee_height_ft"]),
            _fmt(r["high_hover_ft"]) + (f" ({src[r['high_hover_source']]})" if src[r["high_hover_source"]] else ""),
            _fmt(r["low_hover_ft"]) + (f" ({src[r['low_hover_source']]})" if src[r["low_hover_source"]] else ""),
            _fmt(r["area_ft_kn"], ",.0f"), str(r["rays_used"]),
            ", ".join(f"{k} {n}" for k, n in r["left_out"].items()) or "none"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_points(bds: xr.Dataset, out: Path, stem: str = "characteristic_points") -> list[Path]:
    """The characteristic points as JSON, CSV and a Markdown table."""
    rows = characteristic_rows(bds)
    out.mkdir(parents=True, exist_ok=True)
    j = out / f"{stem}.json"
    j.write_text(json.dumps(rows, indent=2) + "\n")
    c = paper_tables.write_csv([{k: v for k, v in r.items()} for r in rows], out / f"{stem}.csv")
    m = out / f"{stem}.md"
    m.write_text(characteristic_markdown(rows) + "\n")
    return [j, c, m]


def manual_products(info: StoreInfo, out: Path, wats: Mapping[str, xr.Dataset]) -> tuple[list[Path], list[str]]:
    """The flight-manual H-V chart (KIAS, avoid areas shaded) per combination of the non-weight axes, with the
    WAT chart of its case beside it where one was given."""
    bds = info.bds
    files, lines = [], []
    varying = [d for d in BASE if d != "weight_lb" and d in bds.dims and bds.sizes[d] > 1]
    for fixed in _combos(bds, [d for d in BASE if d != "weight_lb"]):
        tag = _slug({k: fixed[k] for k in varying})
        stem = out / f"{info.name}_manual{'_' + tag if tag else ''}"
        paths = figures.manual_chart(info.ds, bds, fixed, stem, wats.get(str(fixed.get("case"))))
        files += paths
        lines.append(f"![flight-manual H–V chart, {info.name} {tag}]({paths[0].name}) ([PDF]({paths[1].name}))")
        lines += over_power_lines(info.ds, fixed)
    return files, lines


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


def diagram_products(info: StoreInfo, out: Path) -> tuple[list[Path], list[str]]:
    """The H-V figure per combination of the non-weight axes, and the landings at the paper's weight (or the
    middle one); returns the files and Markdown lines listing them."""
    ds, bds = info.ds, info.bds
    files, lines = [], []
    varying = [d for d in BASE if d != "weight_lb" and d in bds.dims and bds.sizes[d] > 1]
    for fixed in _combos(bds, [d for d in BASE if d != "weight_lb"] + (["perturbation"] if "perturbation" in bds.dims else [])):
        if fixed.get("perturbation", "nominal") != "nominal":
            continue
        tag = _slug({k: fixed[k] for k in varying})
        stem = out / f"{info.name}_hv{'_' + tag if tag else ''}"
        paths = figures.diagram_figure(ds, bds, fixed, stem, f"H–V diagrams ({info.name})")
        files += paths
        alt = f"{info.name} {tag}".strip()
        lines.append(f"![H–V diagrams, {alt}]({paths[0].name}) ([PDF]({paths[1].name}))")
        weights = [float(w) for w in bds["weight_lb"].values]
        want = LANDING_WEIGHT_LB.get(str(fixed.get("case")), weights[len(weights) // 2])
        order = sorted(weights, key=lambda w: (abs(w - want), w))
        for w in order:
            sel = {**fixed, "weight_lb": w}
            if figures.diagram_status_text(bds, sel) != "closed":
                continue
            stem5 = out / f"{info.name}_landings_path{'_' + tag if tag else ''}"
            stem6 = out / f"{info.name}_landings_states{'_' + tag if tag else ''}"
            try:
                paths = figures.landing_figures(ds, bds, sel, stem5, stem6)
            except AnalysisError:
                continue
            files += paths
            lines.append(f"Landings from the characteristic points at {w:,.0f} lb:")
            lines.append(f"![landings: height vs distance]({paths[0].name}) ([PDF]({paths[1].name}))")
            lines.append(f"![landings: states and controls]({paths[2].name}) ([PDF]({paths[3].name}))")
            break
    return files, lines


def left_out_markdown(infos: Sequence[StoreInfo]) -> str:
    """Per store: the points left out of the boundaries by reason, then each of them."""
    lines = []
    for info in infos:
        bds = info.bds
        counts = bds["left_out"].sum(dim=[d for d in bds["left_out"].dims if d != "reason"]).values
        total = int(info.ds["status"].size)
        kept = total - int(counts.sum())
        summary = ", ".join(f"{r} {int(n)}" for r, n in zip(bds["reason"].values, counts) if n) or "nothing"
        lines.append(f"- **{info.name}**: {kept} of {total} points entered a boundary; left out: {summary}.")
        reason = bds["ray_reason"]
        names = ["used", *[str(r) for r in bds["reason"].values]]
        idx = np.argwhere(reason.values > 0)
        shown = [i for i in idx if names[reason.values[tuple(i)]] != "no_region"]
        for i in shown[:40]:
            at = {d: plain(bds[d].values[k]) for d, k in zip(reason.dims, i)}
            where = ", ".join(f"{d} {v}" for d, v in at.items() if d == RAY or bds.sizes[d] > 1)
            lines.append(f"  - {where or 'the one diagram'}: {names[reason.values[tuple(i)]]}")
        if len(shown) > 40:
            lines.append(f"  - … and {len(shown) - 40} more (ray_reason in the store's boundary group)")
    lines.append("")
    lines.append("Reasons: a status other than verified/ground (not_run, unverified, infeasible, iteration_limit, "
                 "time_limit, solver_error, crashed; no_region: the diagram has no unsafe region at all), then the "
                 "quality flags backward, ground_contact, spike, and reference_safe (the reference point itself is "
                 "safe: the ray says nothing of the boundary). Flagged points that were kept (tf_at_bound, "
                 "family_change, mesh_dependent, over_power: the start needs more power than both engines give, "
                 "not a flight condition) are marked on the figures.")
    return "\n".join(lines)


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


def run_products(store: str | Path, out: str | Path, options: BoundaryOptions | None = None) -> list[Path]:
    """What the main job leaves beside its sweep: the store's boundary group, its H-V figure(s) and its
    characteristic points (JSON, CSV, Markdown) in `out`."""
    from pipeline.analysis.derived import analyze_store

    out = Path(out)
    bds = analyze_store(store, options or BoundaryOptions())
    info = StoreInfo(Path(store).name.removesuffix(".zarr"), Path(store), open_store(store), "diagram", bds)
    files = []
    varying = [d for d in BASE if d != "weight_lb" and d in bds.dims and bds.sizes[d] > 1]
    for fixed in _combos(bds, [d for d in BASE if d != "weight_lb"]):
        tag = _slug({k: fixed[k] for k in varying})
        files += figures.diagram_figure(info.ds, bds, fixed, out / f"hv_diagram{'_' + tag if tag else ''}",
                                        f"H–V diagram ({info.name})")
    return files + write_points(bds, out)


def build_report(paths: Sequence[str | Path], out: str | Path, vehicle=None,
                 options: ReportOptions | None = None) -> Path:
    """Write the figures, the tables (Markdown and CSV) and report.md for the stores into `out`."""
    options = options or ReportOptions()
    out = Path(out)
    infos = []
    for name, p in zip(_names(paths), paths):
        ds = open_store(p)
        infos.append(StoreInfo(name, Path(p), ds, _kind(ds)))
    out.mkdir(parents=True, exist_ok=True)
    for info in infos:
        info.bds = analyze(info.ds, options.boundary)
        if options.write_back:
            write_boundary(info.path, info.bds)

    md = ["# H–V diagrams of the XV-15 tiltrotor: report", ""]
    md += ["## Stores", "", "| store | spec | kind | points | statuses | quality flags |", "|---|---|---|---|---|---|"]
    for info in infos:
        spec = figures.spec_label(info.ds).removeprefix("spec ")
        st = ", ".join(f"{k} {n}" for k, n in status_counts(info.ds).items())
        fl = ", ".join(f"{k} {n}" for k, n in flag_counts(info.ds).items()) or "none"
        md.append(f"| {info.name} | {spec} | {info.kind.replace('_', ' ')} | {info.ds['status'].size} | {st} | {fl} |")
    md.append("")

    # Tables.
    stores = [(i.name, i.ds) for i in infos]
    md += ["## Tables", "", "The paper's values beside ours; Δ is ours − paper (relative where shown in %).", ""]
    if vehicle is not None:
        t1 = paper_tables.table1(vehicle)
        paper_tables.write_csv(t1, out / "table1.csv")
        md += [f"### {paper_tables.TITLES['table1']}", "", markdown(t1, paper_tables.TABLE1_COLUMNS), "",
               "CSV: [table1.csv](table1.csv)", ""]
    else:
        md += [f"### {paper_tables.TITLES['table1']}", "", "Not computed (no vehicle given).", ""]
    solver_vehicle = vehicle if options.solve_tables else None
    for key, fn, col, head in (("table2", paper_tables.table2, "nodes", "N"),
                               ("table3", paper_tables.table3, "delay_s", "delay s")):
        rows = fn(stores, solver_vehicle)
        paper_tables.write_csv(rows, out / f"{key}.csv")
        md += [f"### {paper_tables.TITLES[key]}", "", markdown(rows, paper_tables.point_columns(col, head)), "",
               f"CSV: [{key}.csv]({key}.csv)"]
        if any(r["h0_ft"] is None for r in rows):
            spec = "table2_nodes" if key == "table2" else "table3_delay"
            md.append(f"Rows marked 'not in the stores': run `hv sweep configs/sweeps/{spec}.yaml` and add its store,"
                      " or pass --solve-tables.")
        md.append("")
    files: list[Path] = []
    figure_lines: list[str] = []
    pert = [i for i in infos if i.kind == "perturbation"]
    md += [f"### {paper_tables.TITLES['table4']}", ""]
    if not pert:
        md += ["No perturbation store given (configs/sweeps/table4_parameters.yaml makes one).", ""]
    for info in pert:
        rows = perturbation_table(info.ds)
        flat = [{**r.diagram, **{k: v for k, v in r.to_dict().items() if k != "diagram"}} for r in rows]
        paper_tables.write_csv(flat, out / f"table4_{info.name}.csv")
        cols = [("label", "parameter set", ""), ("nominal_value", "nominal", "g"), ("value", "value used", "g"),
                ("h0_ft", "h₀ ft", ".1f"), ("V0_kn", "V₀ kn", ".2f"), ("dh0_ft", "Δh₀ ft", "+.1f"),
                ("dV0_kn", "ΔV₀ kn", "+.2f"), ("status", "status", "")]
        one_solve = any(r.predicted_dh0_ft is not None for r in rows)
        shown = [r.to_dict() | {"active_set_changed": {None: "", True: "changed", False: "same"}[r.active_set_changed]}
                 for r in rows]
        if one_solve:  # Table 4 from one solve beside the re-solves (sensitivities: true)
            cols[-1:-1] = [("predicted_dh0_ft", "Δh₀ ft, first order", "+.1f"),
                           ("predicted_dV0_kn", "ΔV₀ kn, first order", "+.2f"),
                           ("active_set_changed", "active set", "")]
        md += [f"From {info.name} (κ = {rows[0].kappa_deg:g}°; the paper's values are withheld):", "",
               markdown(shown, cols), ""]
        if one_solve:
            md += [("The first-order columns come from the nominal solve alone: its multipliers give dh₀/dp and "
                   "dV₀/dp (model/ocp/sensitivity.py), times the step in p. Where the perturbed solution holds on "
                   "other constraints (active set 'changed'), the prediction is not expected to reach it."), ""]
        md += [f"CSV: [table4_{info.name}.csv](table4_{info.name}.csv)", ""]
        heads = [d for d in BASE if d in info.ds.dims]
        for at in _combos(info.bds, heads):
            mine = [r for r in rows if all(r.diagram.get(k) == v for k, v in at.items())]
            tag = _slug({k: at[k] for k in heads if info.ds.sizes[k] > 1})
            paths = figures.tornado_figure(mine, info.ds, out / f"{info.name}_tornado{'_' + tag if tag else ''}")
            files += paths
            figure_lines.append(f"![Table 4 tornado ({info.name})]({paths[0].name}) ([PDF]({paths[1].name}))")

    # Characteristic points.
    md += ["## Characteristic points", "",
           ("Knee: the largest speed on the interpolated boundary; hovers at V = 0 (h: from the hover checks of the "
           "reference search, e: extrapolated from the rays, r: a vertical ray). Area of the unsafe region in ft·kn."), ""]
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

    # Sensitivities (stores with `sensitivities: true`).
    sensitive = [i for i in infos if "dh0_dp" in i.ds]
    if sensitive:
        md += ["## Sensitivities from the multipliers", "",
               ("Per diagram the parameters that move its boundary most: the largest elasticity of h₀ in absolute value (percent h₀ "
               "per percent p) over its rays, where it peaks, and the range of dh₀/dp (ft per unit of p) over the "
               "rays; from each point's multipliers (model/ocp/sensitivity.py), of the nominal member where the store "
               "has variants."), ""]
        cols = [("parameter", "parameter", ""), ("unit", "unit", ""), ("max_abs_elasticity", "largest % h₀ per % p (abs.)", ".3f"),
                ("at_kappa_deg", "at κ deg", "g"), ("dh0_dp_min", "dh₀/dp min", ".4g"),
                ("dh0_dp_max", "dh₀/dp max", ".4g"), ("rays", "rays", "d")]
        for info in sensitive:
            rows = elasticity_ranking(info.ds)
            paper_tables.write_csv(rows, out / f"sensitivities_{info.name}.csv")
            heads = [k for k in rows[0] if k not in {c[0] for c in cols}] if rows else []
            md += [f"From {info.name}:", "", markdown(rows, [(h, h, "") for h in heads if info.ds.sizes.get(h, 1) > 1]
                                                     + cols), "",
                   f"CSV: [sensitivities_{info.name}.csv](sensitivities_{info.name}.csv)", ""]

    # WAT limits (hv wat).
    wats = {}
    if options.wat_paths:
        from pipeline.studies.wat import open_wat, table_rows

        md += ["## WAT limit: the safe-VTOL weight against pressure altitude and temperature", ""]
        cols = [("pressure_altitude_ft", "pressure altitude ft", ".0f"), ("isa_dev_c", "ISA dev °C", "+.0f"),
                ("oat_c", "OAT °C", ".1f"), ("density_altitude_ft", "density altitude ft", ".0f"),
                ("P_OEI_hp", "P_OEI hp", ".0f"), ("safe_weight_lb", "WAT limit lb", ",.0f"),
                ("bracket_low_lb", "safe at lb", ",.0f"), ("bracket_high_lb", "unsafe at lb", ",.0f"),
                ("status", "status", "")]
        for path in options.wat_paths:
            wat = open_wat(path)
            case = str(wat.attrs.get("case", ""))
            wats[case] = wat
            rows = table_rows(wat)
            paper_tables.write_csv(rows, out / f"wat_{case}.csv")
            paths = figures.wat_figure(wat, out / f"wat_{case}")
            files += paths
            md += [f"{case.upper()} (from {path}):", "", markdown(rows, cols), "",
                   f"![WAT chart {case}]({paths[0].name}) ([PDF]({paths[1].name})); CSV: [wat_{case}.csv](wat_{case}.csv)",
                   ""]

    # Safe-VTOL weight.
    md += ["## Safe-VTOL weight", ""]
    if options.safe_weight_records is not None:
        from pipeline.studies.safe_weight import SafeWeightRecord

        records = [dict(r) for r in options.safe_weight_records]
        for r in records:
            md += ["```", SafeWeightRecord(**r).text(timing=False), "```", ""]
        (out / "safe_weight.json").write_text(json.dumps([r | {"wall_s": None} for r in records], indent=2) + "\n")
        md += ["JSON: [safe_weight.json](safe_weight.json)", ""]
    elif options.safe_weight and vehicle is not None:
        from pipeline.studies.safe_weight import search

        cases = sorted({(str(c), float(o), int(n)) for i in infos if i.kind == "diagram"
                        for c in i.ds["case"].values for o in i.ds["omega_min"].values for n in i.ds["nodes"].values})
        records = []
        lo, hi = options.safe_weight_range_lb
        for case, omega, nodes in cases:
            rec = search(vehicle, case, omega, nodes, lo, hi, options.safe_weight_tolerance_lb)
            records.append(rec.to_dict() | {"wall_s": None})
            md += ["```", rec.text(timing=False), "```", ""]
        (out / "safe_weight.json").write_text(json.dumps(records, indent=2) + "\n")
        md += ["JSON: [safe_weight.json](safe_weight.json)", ""]
    else:
        md += ["Not asked (`hv report ... --safe-weight`, or `hv safe-weight --case oei`).", ""]

    # Figures.
    for info in infos:
        if info.kind == "diagram":
            f, lines = diagram_products(info, out)
            files += f
            figure_lines += lines
            f, lines = manual_products(info, out, wats)
            files += f
            figure_lines += lines
        elif info.kind == "monte_carlo":
            band = monte_carlo_band(info.ds, (0.05, 0.5, 0.95))
            heads = [d for d in BASE if d in band.dims]
            for at in _combos(band, heads):
                nominal = _nominal_curve(infos, at)
                tag = _slug({k: at[k] for k in heads if band.sizes[k] > 1})
                paths = figures.monte_carlo_figure(band, info.ds, at, out / f"{info.name}_band{'_' + tag if tag else ''}",
                                                   nominal)
                files += paths
                figure_lines.append(f"![Monte Carlo band ({info.name})]({paths[0].name}) ([PDF]({paths[1].name}))")
    if options.studies:
        study_md, study_files = study_products(options.studies, infos, out)
        md += study_md
        files += study_files
    md += ["## What was left out and why", "", left_out_markdown(infos), ""]
    md += ["## Figures", ""] + [line + "\n" for line in figure_lines]
    report = out / "report.md"
    report.write_text("\n".join(md).rstrip() + "\n")
    return report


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


STUDY_COLUMNS = [("label", "setting", ""), ("store", "store", ""), ("boundary_status", "boundary", ""),
                 ("knee_speed_kn", "knee V₀ kn", ".2f"), ("knee_height_ft", "knee h₀ ft", ".1f"),
                 ("high_hover_ft", "high hover ft", ".1f"), ("low_hover_ft", "low hover ft", ".1f"),
                 ("area_ft_kn", "area ft·kn", ",.0f")]


def study_products(studies: Mapping[str, StudySpec], infos: Sequence[StoreInfo], out: Path) -> tuple[list[str], list[Path]]:
    """The Section VIII studies: per study a figure of its diagrams on one axes, a table of their characteristic
    points (CSV too) and the paper's claim beside them. A curve whose store or diagram is missing is listed as
    such, not drawn."""
    by_name = {i.name: i for i in infos}
    md = ["## Section VIII studies", "",
          "Each study draws one diagram under several settings; the paper's statement is quoted under its title.", ""]
    files: list[Path] = []
    for name, study in studies.items():
        md += [f"### {study.title}", ""]
        if study.paper:
            md += [f"> Paper: “{study.paper}”", ""]
        curves, rows, missing, sels = [], [], [], []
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
                         "high_hover_ft": b.high_hover_ft, "low_hover_ft": b.low_hover_ft,
                         "area_ft_kn": b.area_ft_kn})
        if rows:
            paper_tables.write_csv(rows, out / f"study_{name}.csv")
            md += [markdown(rows, STUDY_COLUMNS), "", f"CSV: [study_{name}.csv](study_{name}.csv)", ""]
            stores = dict.fromkeys(r["store"] for r in rows)  # each spec named once, in the curves' order
            cases = "/".join(dict.fromkeys(str(x.get("case", "")).upper() for x in sels))
            omegas = "/".join(dict.fromkeys(f"{float(x['omega_min']):g}" for x in sels if "omega_min" in x))
            text = (f"{cases}, " + (rf"$\bar{{\Omega}}_{{min}}$ = {omegas}; " if omegas else "")
                    + "; ".join(figures.spec_label(by_name[s].ds) for s in stores))
            paths = figures.study_figure(curves, study.title, text, out / f"study_{name}")
            files += paths
            md += [f"![{study.title}]({paths[0].name}) ([PDF]({paths[1].name}))", ""]
        if missing:
            md += ["Not in the stores: " + "; ".join(missing) + ".", ""]
    return md, files
