"""The `hv report` job: figures, Tables 1-4, characteristic points and what was left out, for stores, as Markdown.

Every store is judged by its dimensions: a plain sweep gives H-V diagram figures (all weights on one axes),
the landings from its characteristic points and rows of Tables 2-3 where it holds the sensitivity case; a
perturbation store gives Table 4 and its tornado; a Monte Carlo store the band on the boundary (the nominal
curve from a plain store of the same diagram, when one is given). The same stores give the same report:
nothing in it depends on the time or the order of the machine's files.

A report reads its stores and writes nothing into them: the derived groups (`boundary`, `band`) are read
while current and computed in memory otherwise (pipeline/report/inputs.py); `ReportOptions.write_back`
(hv report --write-back) stores what was computed. Table 1 and any solve use the vehicle the stores
recorded (pipeline/report/vehicles.py). The landings solved at the characteristic points are kept in
landings.json beside report.md, by what decides each (pipeline/report/landings.py): a report over the same
stores reads them back instead of solving again, and figures.json records which figure was drawn from what:
one whose inputs and files are unchanged is not drawn again (pipeline/report/drawn.py). Each section is one
function of pipeline/report/sections.py.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import xarray as xr

from pipeline.analysis.boundary import BoundaryOptions, characteristic_rows
from pipeline.analysis.derived import open_store
from pipeline.report import figures, paper_tables, sections
from pipeline.report.drawn import DrawnFigures
from pipeline.report.inputs import (
    ReportOptions,
    StoreInfo,
    StudyCurve,
    StudySpec,
    open_inputs,
)
from pipeline.report.landings import CACHE_FILE, LandingCache
from pipeline.report.methods import methods_section
from pipeline.report.sections import (
    BASE,
    characteristic_markdown,
    combos,
    diagram_products,
    left_out_markdown,
    manual_products,
    slug,
    varying_axes,
)
from pipeline.report.vehicles import report_vehicles, vehicle_markdown

__all__ = ["ReportOptions", "StoreInfo", "StudyCurve", "StudySpec", "build_report", "characteristic_markdown",
           "diagram_products", "left_out_markdown", "manual_products", "run_products",
           "write_points"]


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


def run_products(store: str | Path, out: str | Path, options: BoundaryOptions | None = None) -> list[Path]:
    """What the main job (hv run) leaves beside its sweep: the store's boundary group (it writes the store
    anyway), its H-V figure(s) and its characteristic points (JSON, CSV, Markdown) in `out`."""
    from pipeline.analysis.derived import analyze_store

    out = Path(out)
    bds = analyze_store(store, options or BoundaryOptions())
    info = StoreInfo(Path(store).name.removesuffix(".zarr"), Path(store), open_store(store), "diagram", bds)
    files = []
    varying = varying_axes(bds)
    for fixed in combos(bds, [d for d in BASE if d != "weight_lb"]):
        tag = slug({k: fixed[k] for k in varying})
        files += figures.diagram_figure(info.ds, bds, fixed, out / f"hv_diagram{'_' + tag if tag else ''}")
    return files + write_points(bds, out)


def build_report(paths: Sequence[str | Path], out: str | Path, vehicle=None,
                 options: ReportOptions | None = None) -> Path:
    """Write the figures, the tables (Markdown and CSV) and report.md for the stores into `out`. `vehicle` (the
    --config one) is used only where no store records its vehicle."""
    options = options or ReportOptions()
    out = Path(out)
    infos = open_inputs(paths, options)
    out.mkdir(parents=True, exist_ok=True)
    vehicles = report_vehicles([(i.name, i.ds) for i in infos], vehicle)
    wats = sections.load_wats(options.wat_paths)
    landings, drawn = LandingCache(out / CACHE_FILE), DrawnFigures(out)
    table4 = sections.table4_section(out, infos, drawn)
    shown = sections.store_figures(out, infos, wats, landings, drawn)
    landings.save()
    methods_md, methods_figures = methods_section(out, infos, options.field_paths)
    solver = vehicles.main if options.solve_tables else None
    stores = [(i.name, i.ds) for i in infos]
    md = [*sections.header(infos, options, vehicles), *sections.stores_section(infos, vehicles),
          *vehicle_markdown(vehicles),
          *sections.tables_intro(), *sections.table1_section(out, vehicles),
          *sections.point_table_section(out, "table2", stores, solver),
          *sections.point_table_section(out, "table3", stores, solver), *table4.md,
          *sections.characteristic_section(out, infos), *sections.sensitivity_section(out, infos),
          *sections.wat_section(out, wats), *sections.safe_weight_section(out, infos, vehicles, options),
          *sections.studies_section(options.studies, infos, out, drawn), *methods_md, *sections.left_out_section(infos),
          *sections.figures_section(table4.figures + shown.figures + methods_figures)]
    drawn.save()
    report = out / "report.md"
    report.write_text("\n".join(md).rstrip() + "\n")
    return report
