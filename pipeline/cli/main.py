"""The `hv` command: one subcommand per job (trim, fits, the main job); errors become one line and exit 2."""

from __future__ import annotations

import argparse
import dataclasses
import errno
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from pipeline.cli.args import (
    Parser,
    SchedulerUnreachable,
    UsageError,
    check_args,
    nacelle_at_failure,
    numbers,
)
from pipeline.cli.text import point_text, sensitivity_text, trim_table_text

EXIT_CONFIG = 2
EXIT_SCHEDULER = 3
EXIT_WRITE = 4
EXIT_INTERRUPTED = 130
EXIT_CODES = """exit codes: 0 done; 1 a point crashed; 2 bad input (one line naming the option, key or file; nothing
created or changed); 3 no scheduler answered at --scheduler; 4 a write failed (disk full, file size limit:
what was stored before stays valid, run again to resume); 5 hv sweep --fail-on found a named status or flag;
130 interrupted (the store stays valid and resumable)"""
# Write failures reported in one line: the disk or a quota is full, or a file size limit was reached.
WRITE_ERRNOS = frozenset((errno.ENOSPC, errno.EDQUOT, errno.EFBIG))


def _vehicle(args):
    from model.params import load_vehicle, parse_overrides

    vehicle = load_vehicle(args.config)
    vehicle = vehicle.with_overrides(parse_overrides(args.set or []))
    ambient = _ambient(args)
    if ambient is not None:
        from model.atmosphere import at_ambient

        vehicle = at_ambient(vehicle, ambient)
    if getattr(args, "weight", None) is not None:
        vehicle = vehicle.with_weight(args.weight)
    return vehicle


def _ambient(args):
    """The ambient condition of --pressure-altitude-ft / --oat-c / --isa-dev-c (None: sea level, standard)."""
    from model.atmosphere import Ambient, AmbientError

    h, oat, dev = (getattr(args, n, None) for n in ("pressure_altitude_ft", "oat_c", "isa_dev_c"))
    if h is None and oat is None and dev is None:
        return None
    if oat is not None and dev is not None:
        raise UsageError("--oat-c and --isa-dev-c: give one")
    try:
        return Ambient(h or 0.0, oat) if oat is not None else Ambient.standard(h or 0.0, dev or 0.0)
    except AmbientError as exc:
        flag = "--oat-c" if str(exc).startswith("oat_c") else "--pressure-altitude-ft"
        raise UsageError(f"{flag}: {exc}") from None


def _ambient_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pressure-altitude-ft", type=float,
                   help="pressure altitude, ft (default 0: sea level); density and one-engine power follow from "
                        "the ISA and the engine model (configs/xv15.yaml 'engine')")
    p.add_argument("--oat-c", type=float, help="outside air temperature, deg C (default: the ISA day's)")
    p.add_argument("--isa-dev-c", type=float, help="deviation from the ISA temperature, deg C (instead of --oat-c)")


def cmd_trim(args) -> int:
    from model.atmosphere import Ambient, power_available_aeo_hp
    from model.trim import trim_sweep

    speeds = numbers(args.speeds, "--speeds", "speed_kn")
    vehicle = _vehicle(args)
    points = trim_sweep(vehicle, speeds, args.nacelle)
    if args.json:
        print(json.dumps([p.to_dict() for p in points], indent=2))
    else:
        paper = vehicle.ambient is None or Ambient(vehicle.ambient["pressure_altitude_ft"],
                                                   vehicle.ambient["oat_c"]).is_sea_level_standard
        print(trim_table_text(points, power_available_aeo_hp(vehicle), paper))
    return 0


def cmd_calibrate(args) -> int:
    """Re-derive the calibrated c.g. station from Table 1 and print the residual differences."""
    from model.calibration import calibrate_cg, deviations
    from pipeline.studies.targets import paper_targets

    table1 = paper_targets()["table1"]
    vehicle = _vehicle(args).with_weight(table1["weight_lb"])
    cal = calibrate_cg(vehicle, table1["rows"], table1["i_n_deg"])
    result = {"cg_SL_in": cal.cg_SL_in, "cost": cal.cost, "deviations": deviations(cal.points, table1["rows"])}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"best c.g. station SL {cal.cg_SL_in:.2f} in (configs/xv15.yaml has {vehicle['cg_SL_in']:.2f})")
    print(f"{'u kn':>6} {'d theta deg':>12} {'d stick':>8} {'d w kn':>7} {'2T rel':>7}")
    for d in result["deviations"]:
        print(f"{d['speed_kn']:6.1f} {d['theta_deg']:12.3f} {d['stick']:8.3f} {d['w_kn']:7.3f} {d['thrust_rel']:7.3f}")
    return 0


def cmd_point(args) -> int:
    """One boundary point of the H-V diagram (eqs. 41-47)."""
    from model.ocp.problem import Conditions, Structure
    from model.ocp.solve import PointOptions, solve_point

    vehicle = _vehicle(args)
    if args.omega_min is not None:
        vehicle = vehicle.with_overrides({"Omega_bar_min": args.omega_min}, origin="--omega-min")
    try:
        i_n0 = nacelle_at_failure(args.nacelle_at_failure)
        cond = Conditions(case=args.case, kappa_deg=args.kappa, h_c_ft=args.hc, V_c_kn=args.vc,
                          delay_s=args.delay, rate_scale=args.rate_scale, i_n0_deg=i_n0,
                          tf_max_s=args.tf_max)
        structure = Structure(nodes=args.nodes, delay_nodes=args.delay_nodes if args.delay > 0 else 0,
                              constant_nacelle=args.constant_nacelle)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    options = PointOptions(refine=not args.no_refine, exhaustive=args.exhaustive)
    result = solve_point(vehicle, cond, structure, options)
    sens = None
    if args.sensitivities and result.status == "verified":
        from model.ocp.sensitivity import point_sensitivities

        sens = point_sensitivities(vehicle, cond, result.warm)
    if args.json:
        out = result.to_dict() if args.trajectory else result.summary()
        if vehicle.ambient is not None:
            out["ambient"] = dict(vehicle.ambient) | {"rho_slug_ft3": vehicle["rho_slug_ft3"],
                                                      "P_OEI_hp": vehicle["P_OEI_hp"]}
        if args.sensitivities:  # null where the point has no verified optimum to differentiate
            out |= sens.to_dict() if sens is not None else {"dh0_dp": None, "dV0_dp": None,
                                                             "sensitivity_status": "none"}
        print(json.dumps(out, indent=2))
    else:
        print(point_text(result))
        if sens is not None:
            print(sensitivity_text(sens))
    return 0


def cmd_tables(args) -> int:
    """Tables 2 and 3 recomputed beside the paper's values."""
    from pipeline.studies.tables import rows_text, table2, table3

    vehicle = _vehicle(args)
    out = {}
    if args.which in ("2", "all"):
        out["table2"] = table2(vehicle)
    if args.which in ("3", "all"):
        out["table3"] = table3(vehicle)
    if args.csv:
        from pipeline.report.paper_tables import solved_rows, write_csv

        for k, rows in out.items():
            print(write_csv(solved_rows(rows, "nodes" if k == "table2" else "delay_s"), Path(args.csv) / f"{k}.csv"),
                  file=sys.stderr)
    if args.json:
        print(json.dumps({k: [dataclasses.asdict(r) for r in v] for k, v in out.items()}, indent=2))
        return 0
    titles = {"table2": ("Table 2: effect of the number of nodes (OEI, 14,000 lb, kappa 40 deg, h_c 40 ft)", "N"),
              "table3": ("Table 3: effect of pilot delay (16 nodes)", "delay s")}
    print("\n\n".join(rows_text(*titles[k], rows) for k, rows in out.items()))
    return 0


def cmd_fit_aero(args) -> int:
    from model import aero_fit

    aero_fit.main()
    return 0


def cmd_fits_figure(args) -> int:
    from model.aero_figure import plot_fits

    print(f"wrote {plot_fits(Path(args.out))}")
    return 0


def cmd_run(args) -> int:
    """The main job: trim table, aerodynamic-fit figure, and the quick sweep into a Zarr store, under --out."""
    from model.aero_figure import plot_fits
    from model.paths import CONFIG_DIR
    from model.trim import trim_sweep
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import plan_sweep, run_sweep

    dashboard = _dashboard(args.dashboard_address)
    out = Path(args.out)
    spec = Path(args.spec) if args.spec else CONFIG_DIR / "sweeps" / "quick.yaml"
    store = out / f"{spec.stem}.zarr"
    vehicle = _vehicle(args)
    grid = plan_sweep(spec, store)  # a bad spec or an incompatible store stops the job before anything is written
    out.mkdir(parents=True, exist_ok=True)
    points = trim_sweep(vehicle.with_weight(args.weight or 13000.0), [0.0, 10.0, 20.0, 40.0])
    (out / "trim.json").write_text(json.dumps([p.to_dict() for p in points], indent=2))
    text = trim_table_text(points)
    (out / "trim.txt").write_text(text + "\n")
    print(text)
    figure = plot_fits(out / "aero_fits.png")
    with connect(None, args.workers, dashboard) as client:
        print(f"\nsweep {spec.name} on {client.dashboard_link}", file=sys.stderr)
        summary = run_sweep(spec, store, client, grid=grid)
    (out / "sweep_summary.json").write_text(json.dumps(summary.to_dict(), indent=2))
    print()
    print(summary.text())
    products = _run_products(store, out)
    print(f"\nwrote {out / 'trim.json'}, {out / 'trim.txt'}, {figure}, {store}, {out / 'sweep_summary.json'}"
          + "".join(f", {p}" for p in products))
    return 1 if summary.counts.get("crashed") else 0


def _run_products(store: Path, out: Path) -> list[Path]:
    """The main job's last step: the sweep's H-V figure and characteristic points (pipeline/report/build.py)."""
    from pipeline.report.build import run_products

    files = run_products(store, out)
    print("\n" + (out / "characteristic_points.md").read_text().rstrip())
    return files


EXIT_FAIL_ON = 5  # hv sweep --fail-on: a named status, category or flag is in the store after the run


def cmd_sweep(args) -> int:
    """A sweep spec through the Dask graph into a resumable Zarr store."""
    from model.params import parse_overrides
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import fail_on_hits, parse_fail_on, plan_sweep, preview, run_sweep

    try:
        fail_on = parse_fail_on(args.fail_on) if args.fail_on is not None else ()
    except ValueError as exc:
        raise UsageError(f"--fail-on {args.fail_on}: {exc}") from None

    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers: at least 1")
    dashboard = _dashboard(args.dashboard_address)
    overrides = parse_overrides(args.set or [])
    grid = plan_sweep(args.spec, args.store, overrides)  # spec and store checked before any cluster starts
    if args.dry_run:
        plan = preview(grid, args.store, args.force, args.retry_failed)
        print(json.dumps(plan, indent=2) if args.json else
              f"{plan['store']}: {plan['points']} points ({' x '.join(f'{d} {n}' for d, n in plan['dims'].items())}),"
              f" {plan['chains']} chains; would solve {plan['to_solve']}, reuse {plan['to_reuse']}")
        return 0
    started = time.perf_counter()
    try:
        with connect(args.scheduler, args.workers, dashboard, args.connect_timeout) as client:
            if not args.one_line:  # a log gets one line per run
                print(f"dashboard: {client.dashboard_link}", file=sys.stderr)
            summary = run_sweep(args.spec, args.store, client, force=args.force, progress=not args.no_progress,
                                grid=grid, retry_failed=args.retry_failed)
            summary.startup_s = time.perf_counter() - started - summary.wall_s
    except KeyboardInterrupt:
        print(f"hv: interrupted; the points already written stay in {args.store}: run again to resume",
              file=sys.stderr)
        return 130
    print(summary.line() if args.one_line else json.dumps(summary.to_dict(), indent=2) if args.json else
          summary.text())
    hits = fail_on_hits(summary, fail_on)
    if hits:
        print(f"hv: --fail-on: {', '.join(f'{n} {c}' for n, c in hits.items())} point(s) in {args.store}"
              f" (exit {EXIT_FAIL_ON})", file=sys.stderr)
        return EXIT_FAIL_ON
    return 1 if summary.counts.get("crashed") else 0


def cmd_verify(args) -> int:
    """A store checked against its files, its spec and the current code (pipeline/verify.py)."""
    from pipeline.verify import verify

    report = verify(args.store)
    print(json.dumps(report.to_dict(), indent=2) if args.json else report.text())
    return 0 if report.clean else 1


def cmd_boundary(args) -> int:
    """Boundaries and characteristic points of stores, written back as each store's `boundary` group."""
    from pipeline.analysis.boundary import characteristic_rows
    from pipeline.analysis.derived import analyze_store, open_boundary
    from pipeline.report.build import characteristic_markdown

    out = {}
    for path in args.stores:
        bds = open_boundary(path) if args.read else analyze_store(path, write=not args.no_write)
        out[path] = characteristic_rows(bds)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print("\n\n".join(f"{path}\n{characteristic_markdown(rows)}" for path, rows in out.items()))
    return 0


def cmd_inside(args) -> int:
    """Is an engine failure at (--speed, --height) inside the store's H-V diagram for --weight (and --case ...)?"""
    from pipeline.analysis.membership import inside

    ambient = {"pressure_altitude_ft": args.pressure_altitude_ft, "oat_c": args.oat_c, "isa_dev_c": args.isa_dev_c}
    m = inside(args.store, args.weight, args.speed, args.height, args.case, args.omega_min, args.delay, args.nodes,
               args.variant, ambient=ambient)
    if args.json:
        print(json.dumps(m.to_dict(), indent=2))
    else:
        where = ", ".join(f"{k} {v}" for k, v in m.diagram.items())
        print(f"V0 = {m.speed_kn:g} kn, h0 = {m.height_ft:g} ft is {'INSIDE' if m.inside else 'outside'} the unsafe"
              f" region ({where}; boundary from the {m.source})")
    return 0


def cmd_safe_weight(args) -> int:
    """The safe-VTOL weight: bisection on weight with hover checks (the weight where the diagram is a point)."""
    from pipeline.studies.safe_weight import search

    if not args.low < args.high:
        raise UsageError(f"--low {args.low:g} --high {args.high:g}: --low must be below --high")
    if args.tolerance <= 0:
        raise UsageError(f"--tolerance {args.tolerance:g}: must be positive")
    rec = search(_vehicle(args), args.case, args.omega_min, args.nodes, args.low, args.high, args.tolerance,
                 args.delay)
    print(json.dumps(rec.to_dict(), indent=2) if args.json else rec.text())
    return 0


def cmd_report(args) -> int:
    """Figures, Tables 1-4, characteristic points and what was left out, for stores, into --out (Markdown)."""
    from pipeline.report.build import ReportOptions, build_report

    for path in args.wat or []:
        from pipeline.studies.wat import open_wat

        try:
            open_wat(path)
        except ValueError as exc:
            raise UsageError(f"--wat {exc}") from None
    if args.write_back and args.no_write:
        raise UsageError("--write-back and --no-write: give one (--no-write is the default)")
    options = ReportOptions(solve_tables=args.solve_tables, safe_weight=args.safe_weight,
                            write_back=args.write_back, wat_paths=tuple(args.wat or ()))
    report = build_report(args.stores, args.out, _vehicle(args), options)
    print(f"wrote {report} and its figures and tables in {report.parent}")
    return 0


def cmd_reproduce(args) -> int:
    """Every paper spec (configs/reproduce.yaml) swept into --out/stores, reusing what they hold, then the report."""
    from model.params import load_vehicle
    from pipeline.studies.reproduce import DEFAULT_PLAN, load_plan, plan_all, reproduce
    from pipeline.sweep.cluster import connect

    out = Path(args.out)  # checked by pipeline/cli/args.py like every output directory
    dashboard = _dashboard(args.dashboard_address)
    plan_path = Path(args.plan) if args.plan else DEFAULT_PLAN
    plan = load_plan(plan_path)
    plan_all(plan, plan_path, out)  # every spec and store checked before the cluster starts
    vehicle = load_vehicle()
    try:
        with connect(args.scheduler, args.workers, dashboard, args.connect_timeout) as client:
            print(f"dashboard: {client.dashboard_link}", file=sys.stderr)
            result = reproduce(plan, out, client, vehicle, plan_path, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"hv: interrupted; the points already written stay in {out / 'stores'}: run again to resume",
              file=sys.stderr)
        return 130
    print(json.dumps(result.to_dict(), indent=2, default=float) if args.json else result.text())
    return 1 if result.crashed else 0


def _dashboard(text: str | None) -> str:
    from pipeline.sweep.cluster import DEFAULT_DASHBOARD, dashboard_address

    try:
        return dashboard_address(text or DEFAULT_DASHBOARD)
    except ValueError as exc:
        raise UsageError(f"--dashboard-address {exc}") from None


def _dashboard_option(p: argparse.ArgumentParser) -> None:
    # The default lives in pipeline.sweep.cluster (DEFAULT_DASHBOARD), which is not imported here: it loads dask.
    p.add_argument("--dashboard-address", metavar="HOST:PORT",
                   help="dashboard of the embedded cluster (default 127.0.0.1:8787: this machine only;"
                        " 0.0.0.0:PORT opens it to the network; port 0: any free port)")


def cmd_wat(args) -> int:
    """The WAT limit: the safe-VTOL weight per pressure altitude and temperature (pipeline/studies/wat.py)."""
    from pipeline.studies.wat import WatPlan, table_rows, wat_limits, write
    from pipeline.sweep.cluster import connect

    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers: at least 1")
    if not args.low < args.high:
        raise UsageError(f"--low {args.low:g}: must be below --high {args.high:g}")
    if not 0.0 <= args.delay <= 10.0:
        raise UsageError(f"--delay {args.delay:g}: must lie in [0, 10] s")
    try:
        plan = WatPlan(args.case, tuple(numbers(args.pressure_altitudes, "--pressure-altitudes",
                                                "pressure_altitude_ft")),
                       tuple(numbers(args.isa_dev, "--isa-dev", "isa_dev_c")), args.omega_min, args.nodes,
                       args.low, args.high, args.tolerance, delay_s=args.delay)
        plan.ambients()  # every combination physical before any cluster starts
    except ValueError as exc:
        raise UsageError(f"--pressure-altitudes/--isa-dev: {exc}") from None
    vehicle = _vehicle(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    with connect(args.scheduler, args.workers, _dashboard(args.dashboard_address), args.connect_timeout) as client:
        ds = wat_limits(vehicle, plan, client)
    files = write(ds, out)
    rows = table_rows(ds)
    if args.json:
        print(json.dumps({"rows": rows, "files": [str(f) for f in files], "wall_s": ds.attrs["wall_s"]}, indent=2))
        return 0
    print(f"{args.case.upper()} WAT limit (safe-VTOL weight), {ds.attrs['wall_s']:.0f} s")
    print(f"{'PA ft':>7} {'ISA dev':>8} {'OAT C':>6} {'DA ft':>7} {'P_OEI hp':>9} {'weight lb':>10}  status")
    for r in rows:
        w = f"{r['safe_weight_lb']:,.0f}" if r["safe_weight_lb"] is not None else "-"
        print(f"{r['pressure_altitude_ft']:7.0f} {r['isa_dev_c']:+8.0f} {r['oat_c']:6.1f} {r['density_altitude_ft']:7.0f} "
              f"{r['P_OEI_hp']:9.0f} {w:>10}  {r['status']}")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_calibration_study(args) -> int:
    """Candidate nominal sets scored against Tables 1-3 and the paper's findings (pipeline/studies/calibration.py)."""
    from pipeline.studies.calibration import load_study, markdown, run_study
    from pipeline.sweep.cluster import connect

    study, base = load_study(args.study)
    if args.out and Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: is a directory, expected a file")
    with connect(args.scheduler, args.workers, timeout_s=args.connect_timeout) as client:
        rows = run_study(study, base, client)
    text = json.dumps(rows, indent=2, default=float) if args.json else markdown(rows)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 0


def _connect_timeout_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for --scheduler to answer before giving up (exit code 3)")


def _common(p: argparse.ArgumentParser) -> None:
    from model.paths import VEHICLE_CONFIG

    p.add_argument("--config", default=str(VEHICLE_CONFIG), help="vehicle parameter file (YAML)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")


class _Version(argparse.Action):
    """--version: computed only when asked (the fingerprint hashes the model), then exit."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version

        from model.paths import CONFIG_DIR
        from model.version import code_fingerprint

        try:
            package = version("tiltrotor-hv")
        except PackageNotFoundError:  # a checkout on sys.path, never installed
            package = "(not installed)"
        print(f"hv {package}, model code {code_fingerprint()[:12]}, configs {CONFIG_DIR}")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="hv", description="XV-15 tiltrotor height-velocity diagrams", epilog=EXIT_CODES)
    parser.add_argument("--version", action=_Version, help="the package version and the model code's fingerprint")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("trim", help="steady level-flight trim (eqs. 27-30) beside the paper's Table 1")
    _common(p)
    p.add_argument("--weight", type=float, help="gross weight, lb (default: the config's weight_lb)")
    p.add_argument("--speeds", default="0,10,20,40", help="body-axis speeds u, kn, comma-separated")
    p.add_argument("--nacelle", type=float, default=90.0, help="nacelle angle i_n, deg (90 = helicopter)")
    _ambient_options(p)
    p.add_argument("--json", action="store_true", help="print a JSON list, one object per speed")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("calibrate", help="fit the c.g. station to Table 1 and print the residuals")
    _common(p)
    p.add_argument("--json", action="store_true", help="print the c.g. station and residuals as JSON")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("point", help="one boundary point of the H-V diagram (eqs. 41-47)")
    _common(p)
    p.add_argument("--case", default="oei", choices=["oei", "aei"], help="one engine inoperative or all engines")
    p.add_argument("--weight", type=float, help="gross weight, lb (default: the config's weight_lb)")
    p.add_argument("--kappa", type=float, default=40.0, help="ray angle kappa, deg (0 = speed axis)")
    p.add_argument("--hc", type=float, default=40.0, help="reference height h_c, ft")
    p.add_argument("--vc", type=float, default=0.0, help="reference speed V_c, kn")
    p.add_argument("--nodes", type=int, default=11, help="collocation nodes of the free phase (3 to 161)")
    p.add_argument("--delay", type=float, default=0.0, help="pilot delay, s (controls held at trim)")
    p.add_argument("--delay-nodes", type=int, default=4, help="nodes of the delay phase")
    p.add_argument("--omega-min", type=float,
                   help="minimum rotor speed Omega_bar_min (default: the config's Omega_bar_min)")
    p.add_argument("--rate-scale", type=float, default=1.0, help="factor on every control-rate limit")
    p.add_argument("--nacelle-at-failure", default="90", help="nacelle angle at failure, deg, or 'free'")
    p.add_argument("--constant-nacelle", action="store_true", help="hold one optimized nacelle angle")
    p.add_argument("--tf-max", type=float, default=30.0, help="upper bound of the flight time, s")
    p.add_argument("--no-refine", action="store_true", help="do not add nodes when verification fails")
    p.add_argument("--exhaustive", action="store_true", help="run every start and keep the best verified")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--trajectory", action="store_true", help="with --json: include the node trajectory")
    _ambient_options(p)
    p.add_argument("--sensitivities", action="store_true",
                   help="also the derivatives of h0 and V0 with respect to every parameter of the vehicle file, "
                        "from the solution's multipliers (JSON: dh0_dp, dV0_dp, elasticities)")
    p.set_defaults(func=cmd_point)

    p = sub.add_parser("tables", help="the paper's Tables 2 and 3 recomputed beside the published values")
    _common(p)
    p.add_argument("--which", default="all", choices=["2", "3", "all"], help="which table")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--csv", metavar="DIR", help="also write table2.csv / table3.csv (paper beside ours) into DIR")
    p.set_defaults(func=cmd_tables)

    p = sub.add_parser("sweep", help="run a sweep spec (configs/sweeps/*.yaml) into a resumable Zarr store",
                       epilog=EXIT_CODES)
    p.add_argument("spec", help="sweep specification (YAML)")
    p.add_argument("--store", required=True, help="Zarr store of the results (created, or resumed)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler (default: an embedded LocalCluster)")
    _connect_timeout_option(p)
    p.add_argument("--workers", type=int, help="worker processes of the embedded cluster (default: one per core)")
    p.add_argument("--force", action="store_true", help="recompute every point, even those stored and current")
    p.add_argument("--retry-failed", action="store_true",
                   help="also re-solve stored points that converged unverified or failed (not only crashed ones)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")
    _dashboard_option(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--dry-run", action="store_true", help="validate and say what would be solved and reused")
    p.add_argument("--json", action="store_true", help="print the closing summary as JSON")
    p.add_argument("--one-line", action="store_true",
                   help="print the run as one line: time, store, stale, reused, solved, failed, wall time (for logs)")
    p.add_argument("--fail-on", metavar="LIST",
                   help="comma-separated statuses (e.g. unverified,infeasible), 'failed' (any point without an"
                        " answer) or quality flags (e.g. spike): exit code 5 when any point of the store has one"
                        " after the run (exit 1: crashed points; 2: bad input)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("calibration-study", help="score candidate nominal parameter sets against Tables 1-3 "
                                                 "and the paper's findings (configs/calibration/*.yaml)",
                       epilog=EXIT_CODES)
    p.add_argument("study", help="study file (YAML)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler (default: an embedded LocalCluster)")
    _connect_timeout_option(p)
    p.add_argument("--workers", type=int, help="worker processes of the embedded cluster (default: one per core)")
    p.add_argument("--out", help="also write the table (or the JSON) to this file")
    p.add_argument("--json", action="store_true", help="every number of every candidate, as JSON")
    p.set_defaults(func=cmd_calibration_study)

    p = sub.add_parser("fit-aero", help="refit the GTRS tables and rewrite configs/aero_fits.json")
    p.set_defaults(func=cmd_fit_aero)

    p = sub.add_parser("fits-figure", help="draw every aerodynamic fit over its table points (PNG)")
    p.add_argument("--out", default="out/aero_fits.png", help="figure file (.png, .pdf or .svg)")
    p.set_defaults(func=cmd_fits_figure)

    p = sub.add_parser("run", help="the main job: trim table, fit figure and the quick sweep into --out",
                       epilog=EXIT_CODES)
    _common(p)
    p.add_argument("--weight", type=float, help="weight of the trim table, lb (default 13,000, as Table 1)")
    p.add_argument("--out", default="out", help="directory of the results (created)")
    p.add_argument("--spec", help="sweep to run (default configs/sweeps/quick.yaml)")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    _dashboard_option(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("verify", help="check a sweep store: files, metadata, every chunk, hashes, values, flags",
                       description="Check a sweep store against its own files, its spec and the current code; one"
                                   " line per finding. Exit code 0: clean; 1: findings (faults, stale, missing or"
                                   " pending points); 2: not a sweep store.")
    p.add_argument("store", metavar="STORE", help="sweep store (read only)")
    p.add_argument("--json", action="store_true", help="print the report as JSON (its 'clean' is the verdict)")
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("boundary", help="boundaries and characteristic points of stores (written back as a group)")
    p.add_argument("stores", nargs="+", metavar="STORE", help="sweep store(s)")
    p.add_argument("--no-write", action="store_true", help="do not write the store's 'boundary' group")
    p.add_argument("--read", action="store_true", help="print the store's 'boundary' group as written (no analysis)")
    p.add_argument("--json", action="store_true", help="print the characteristic points as JSON")
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("inside", help="is a failure at (speed, height) inside a store's H-V diagram?")
    p.add_argument("store", metavar="STORE", help="sweep store")
    p.add_argument("--weight", type=float, required=True, help="gross weight, lb (one of the store's)")
    p.add_argument("--speed", type=float, required=True, help="speed at the failure, kn")
    p.add_argument("--height", type=float, required=True, help="height at the failure, ft")
    p.add_argument("--case", help="oei or aei (needed when the store has both)")
    p.add_argument("--omega-min", type=float, help="Omega_bar_min (needed when the store has several)")
    p.add_argument("--delay", type=float, help="pilot delay, s (needed when the store has several)")
    p.add_argument("--nodes", type=int, help="nodes (needed when the store has several)")
    p.add_argument("--variant", help="perturbation label (default nominal) or Monte Carlo sample index")
    p.add_argument("--pressure-altitude-ft", type=float, help="pressure altitude, ft (a store with several)")
    p.add_argument("--oat-c", type=float, help="outside air temperature, deg C (a store with an oat_c axis)")
    p.add_argument("--isa-dev-c", type=float, help="deviation from ISA, deg C (a store with an isa_dev_c axis)")
    p.add_argument("--json", action="store_true", help="print a JSON object (its 'inside' is the answer)")
    p.set_defaults(func=cmd_inside)

    p = sub.add_parser("safe-weight", help="the safe-VTOL weight: where the H-V diagram shrinks to a point")
    _common(p)
    p.add_argument("--case", default="oei", choices=["oei", "aei"], help="one engine inoperative or all engines")
    p.add_argument("--omega-min", type=float,
                   help="minimum rotor speed Omega_bar_min (default: the config's, 0.78; the paper's AEI uses 0.6)")
    p.add_argument("--nodes", type=int, default=11, help="collocation nodes of each hover check")
    p.add_argument("--delay", type=float, default=0.0, help="pilot delay, s")
    p.add_argument("--low", type=float, default=11000.0, help="low end of the weight search, lb")
    p.add_argument("--high", type=float, default=15000.0, help="high end of the weight search, lb")
    p.add_argument("--tolerance", type=float, default=25.0, help="width of the final bracket, lb")
    p.add_argument("--json", action="store_true", help="print a JSON object with weight_lb and bracket_lb")
    p.set_defaults(func=cmd_safe_weight)

    p = sub.add_parser("report", help="figures, tables and characteristic points of stores as a Markdown report")
    _common(p)
    p.add_argument("stores", nargs="+", metavar="STORE", help="sweep store(s): diagrams, Table 4, Monte Carlo")
    p.add_argument("--out", required=True, help="directory of the report")
    p.add_argument("--safe-weight", action="store_true", help="also search the safe-VTOL weight of each case")
    p.add_argument("--solve-tables", action="store_true",
                   help="solve the rows of Tables 2-3 that no store holds (slow)")
    p.add_argument("--write-back", action="store_true",
                   help="store the derived groups the report computed (boundary, band) in the stores; "
                        "without it the stores are only read")
    p.add_argument("--no-write", action="store_true",
                   help="the default (the stores are only read); accepted for one release, then removed")
    p.add_argument("--wat", action="append", metavar="WAT_STORE",
                   help="a WAT store of hv wat (repeatable): its table, and its chart beside the flight-manual charts")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("wat", help="the WAT limit: the safe-VTOL weight against pressure altitude and temperature"
                                    " (table, chart, Zarr store)")
    _common(p)
    p.add_argument("--out", required=True, help="directory for wat_CASE.zarr, .csv, .png and .pdf")
    p.add_argument("--case", default="oei", choices=["oei", "aei"], help="one engine inoperative or all engines")
    p.add_argument("--pressure-altitudes", default="0,2000,4000,7000", help="pressure altitudes, ft, comma-separated")
    p.add_argument("--isa-dev", default="0,20", help="deviations from the ISA temperature, deg C, comma-separated")
    p.add_argument("--omega-min", type=float, help="Omega_bar_min (default: the config's)")
    p.add_argument("--nodes", type=int, default=11, help="collocation nodes of each hover check")
    p.add_argument("--low", type=float, default=9000.0, help="low end of each weight search, lb")
    p.add_argument("--high", type=float, default=13000.0, help="high end of each weight search, lb")
    p.add_argument("--tolerance", type=float, default=25.0, help="bracket width of each search, lb")
    p.add_argument("--delay", type=float, default=0.0,
                   help="pilot delay of every hover check, s (a delay rule's upper delay gives the conservative limit)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler (default: an embedded cluster)")
    _connect_timeout_option(p)
    p.add_argument("--workers", type=int, help="workers of the embedded cluster (default: one per core)")
    _dashboard_option(p)
    p.add_argument("--json", action="store_true", help="print the table and the files as JSON")
    p.set_defaults(func=cmd_wat)

    p = sub.add_parser("reproduce", help="the paper reproduced: every paper spec swept (reusing the stores), "
                                         "the safe-VTOL searches, then the whole report")
    p.add_argument("--out", required=True, help="directory: stores/ (one Zarr store per spec) and the report")
    p.add_argument("--plan", help="what to reproduce (default configs/reproduce.yaml)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler (default: an embedded cluster)")
    _connect_timeout_option(p)
    p.add_argument("--workers", type=int, help="workers of the embedded cluster (default: one per core)")
    _dashboard_option(p)
    p.add_argument("--no-progress", action="store_true", help="no progress line per sweep")
    p.add_argument("--json", action="store_true", help="print what was done as JSON")
    p.set_defaults(func=cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from model.params import ConfigError

    args = build_parser().parse_args(argv)
    try:
        check_args(args)  # every number and output path, before anything is loaded, solved or written
        return args.func(args)
    except (ConfigError, UsageError) as exc:
        print(f"hv: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except SchedulerUnreachable as exc:
        print(f"hv: error: {exc}", file=sys.stderr)
        return EXIT_SCHEDULER
    except KeyboardInterrupt:
        print("hv: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        if exc.errno not in WRITE_ERRNOS:
            raise
        target = exc.filename or getattr(args, "store", None) or getattr(args, "out", None) or "a file"
        print(f"hv: error: writing {target}: {exc.strerror}; what was stored before stays valid:"
              f" make room and run again (a sweep resumes where it stopped)", file=sys.stderr)
        return EXIT_WRITE


if __name__ == "__main__":
    sys.exit(main())
