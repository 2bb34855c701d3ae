"""Subcommands that run on a Dask cluster: the main job, sweeps, the WAT limit, the reproduction, the calibration
study."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from pipeline.cli.args import numbers
from pipeline.cli.common import dashboard_from, vehicle_from
from pipeline.cli.text import trim_table_text
from pipeline.errors import EXIT_CRASHED, EXIT_FAIL_ON, EXIT_INTERRUPTED, EXIT_OK, UsageError


def cmd_run(args) -> int:
    """The main job: trim table, aerodynamic-fit figure, and the quick sweep into a Zarr store, under --out."""
    from model.aero_figure import plot_fits
    from model.paths import CONFIG_DIR
    from model.trim import trim_sweep
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import plan_sweep, run_sweep

    dashboard = dashboard_from(args.dashboard_address)
    out = Path(args.out)
    spec = Path(args.spec) if args.spec else CONFIG_DIR / "sweeps" / "quick.yaml"
    store = out / f"{spec.stem}.zarr"
    vehicle = vehicle_from(args)
    grid = plan_sweep(spec, store)  # a bad spec or an incompatible store stops the job before anything is written
    out.mkdir(parents=True, exist_ok=True)
    points = trim_sweep(vehicle.with_weight(args.weight or 13000.0), [0.0, 10.0, 20.0, 40.0])
    (out / "trim.json").write_text(json.dumps([p.to_dict() for p in points], indent=2))
    text = trim_table_text(points)
    (out / "trim.txt").write_text(text + "\n")
    print(text)
    figure = plot_fits(out / "aero_fits.png")
    # On demand: a rerun on a current store starts no cluster.
    with connect(None, args.workers, dashboard, on_demand=True,
                 on_start=lambda c: print(f"\nsweep {spec.name} on {c.dashboard_link}", file=sys.stderr)) as client:
        summary = run_sweep(spec, store, client, grid=grid)
    (out / "sweep_summary.json").write_text(json.dumps(summary.to_dict(), indent=2))
    print()
    print(summary.text())
    products = run_products(store, out)
    print(f"\nwrote {out / 'trim.json'}, {out / 'trim.txt'}, {figure}, {store}, {out / 'sweep_summary.json'}"
          + "".join(f", {p}" for p in products))
    return EXIT_CRASHED if summary.counts.get("crashed") else EXIT_OK


def run_products(store: Path, out: Path) -> list[Path]:
    """The main job's last step: the sweep's H-V figure and characteristic points (pipeline/report/build.py)."""
    from pipeline.report.build import run_products

    files = run_products(store, out)
    print("\n" + (out / "characteristic_points.md").read_text().rstrip())
    return files


def cmd_sweep(args) -> int:
    """A sweep spec through the Dask graph into a resumable Zarr store."""
    from model.params import parse_overrides
    from pipeline.sweep.cluster import connect
    from pipeline.sweep.run import plan_sweep, preview, run_sweep
    from pipeline.sweep.summary import fail_on_hits, parse_fail_on, plural

    try:
        fail_on = parse_fail_on(args.fail_on) if args.fail_on is not None else ()
    except ValueError as exc:
        raise UsageError(f"--fail-on {args.fail_on}: {exc}") from None

    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers: at least 1")
    slurm = slurm_from(args)
    dashboard = dashboard_from(args.dashboard_address)
    overrides = parse_overrides(args.set or [])
    grid = plan_sweep(args.spec, args.store, overrides)  # spec and store checked before any cluster starts
    if args.dry_run:
        plan = preview(grid, args.store, args.force, args.retry_failed)
        print(json.dumps(plan, indent=2) if args.json else
              f"{plan['store']}: {plural(plan['points'], 'point')}"
              f" ({' x '.join(f'{d} {n}' for d, n in plan['dims'].items())}),"
              f" {plural(plan['chains'], 'chain')}; would solve {plan['to_solve']}, reuse {plan['to_reuse']}")
        if slurm is not None and not args.json:
            from pipeline.sweep.slurm import job_script

            print(f"slurm job script (each of {slurm_jobs_text(slurm)}):\n{job_script(slurm)}")
        return 0
    started = time.perf_counter()
    try:
        # The embedded cluster on demand: a rerun on a current store (a scheduled regeneration) starts none.
        with connect(args.scheduler, args.workers, dashboard, args.connect_timeout, slurm=slurm, on_demand=True,
                     on_start=None if args.one_line else _print_dashboard) as client:  # a log: one line per run
            summary = run_sweep(args.spec, args.store, client, force=args.force, progress=not args.no_progress,
                                grid=grid, retry_failed=args.retry_failed)
            summary.startup_s = time.perf_counter() - started - summary.wall_s
    except KeyboardInterrupt:
        print(f"hv: interrupted; the points already written stay in {args.store}: run again to resume",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print(summary.line() if args.one_line else json.dumps(summary.to_dict(), indent=2) if args.json else
          summary.text())
    hits = fail_on_hits(summary, fail_on)
    if hits:
        print(f"hv: --fail-on: {', '.join(f'{n} {c}' for n, c in hits.items())} point(s) in {args.store}"
              f" (exit {EXIT_FAIL_ON})", file=sys.stderr)
        return EXIT_FAIL_ON
    return EXIT_CRASHED if summary.counts.get("crashed") else EXIT_OK


def _print_dashboard(client) -> None:
    print(f"dashboard: {client.dashboard_link}", file=sys.stderr)


SLURM_ONLY = ("jobs", "adapt", "slurm_option", "slurm_listen", "slurm_wait")


def slurm_from(args):
    """hv sweep's --slurm options as SlurmOptions (None without --slurm), each checked: UsageError names the
    option. The embedded cluster's and an existing scheduler's options do not mix with them."""
    given = [d for d in SLURM_ONLY if getattr(args, d, None) is not None]
    if not getattr(args, "slurm", False):
        if given:
            raise UsageError(f"--{given[0].replace('_', '-')}: only with --slurm")
        return None
    from pipeline.sweep.cluster import _HOSTNAME
    from pipeline.sweep.slurm import (
        DEFAULT_JOBS,
        DEFAULT_WAIT_S,
        MAX_JOBS,
        SlurmOptions,
        parse_adapt,
        parse_slurm_option,
    )

    if args.scheduler:
        raise UsageError("--slurm and --scheduler: give one (--slurm starts its own scheduler)")
    if args.workers is not None:
        raise UsageError("--workers: the embedded cluster's; with --slurm, --jobs N or --adapt MIN:MAX")
    if args.jobs is not None and args.adapt is not None:
        raise UsageError("--jobs and --adapt: give one")
    if args.jobs is not None and not 1 <= args.jobs <= MAX_JOBS:
        raise UsageError(f"--jobs {args.jobs}: must lie in [1, {MAX_JOBS}]")
    try:
        adapt = parse_adapt(args.adapt) if args.adapt is not None else None
    except ValueError as exc:
        raise UsageError(f"--adapt {exc}") from None
    options = []
    for text in args.slurm_option or []:
        try:
            options.append(parse_slurm_option(text))
        except ValueError as exc:
            raise UsageError(f"--slurm-option {exc}") from None
    if args.slurm_listen is not None and not _HOSTNAME.fullmatch(args.slurm_listen):
        raise UsageError(f"--slurm-listen {args.slurm_listen!r}: not a host name or IPv4 address")
    wait = DEFAULT_WAIT_S if args.slurm_wait is None else args.slurm_wait
    if not 0 < wait <= 86400:  # NaN fails too
        raise UsageError(f"--slurm-wait {args.slurm_wait:g}: must lie in (0, 86400] s")
    return SlurmOptions(jobs=args.jobs or DEFAULT_JOBS, adapt=adapt, options=tuple(options),
                        listen=args.slurm_listen, wait_s=wait)


def slurm_jobs_text(slurm) -> str:
    return f"{slurm.adapt[0]} to {slurm.adapt[1]} jobs" if slurm.adapt else f"{slurm.jobs} jobs"


def cmd_reproduce(args) -> int:
    """Every paper spec (configs/reproduce.yaml) swept into --out/stores, reusing what they hold, then the report."""
    from model.params import load_vehicle
    from pipeline.studies.reproduce import DEFAULT_PLAN, load_plan, plan_all, reproduce
    from pipeline.sweep.cluster import connect

    out = Path(args.out)  # checked by pipeline/cli/args.py like every output directory
    dashboard = dashboard_from(args.dashboard_address)
    plan_path = Path(args.plan) if args.plan else DEFAULT_PLAN
    plan = load_plan(plan_path)
    grids = plan_all(plan, plan_path, out)  # every spec and store checked before the cluster starts
    vehicle = load_vehicle()
    try:
        # The embedded cluster on demand: a warm rerun that solves nothing starts none.
        with connect(args.scheduler, args.workers, dashboard, args.connect_timeout, on_demand=True,
                     on_start=_print_dashboard) as client:
            result = reproduce(plan, out, client, vehicle, plan_path, progress=not args.no_progress, grids=grids)
    except KeyboardInterrupt:
        print(f"hv: interrupted; the points already written stay in {out / 'stores'}: run again to resume",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print(json.dumps(result.to_dict(), indent=2, default=float) if args.json else result.text())
    return EXIT_CRASHED if result.crashed else EXIT_OK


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
    vehicle = vehicle_from(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    with connect(args.scheduler, args.workers, dashboard_from(args.dashboard_address), args.connect_timeout) as client:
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
        print(f"{r['pressure_altitude_ft']:7.0f} {r['isa_dev_c']:+8.0f} {r['oat_c']:6.1f} "
              f"{r['density_altitude_ft']:7.0f} "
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
    with connect(args.scheduler, args.workers, dashboard_from(args.dashboard_address), args.connect_timeout) as client:
        rows = run_study(study, base, client)
    text = json.dumps(rows, indent=2, default=float) if args.json else markdown(rows)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 0
