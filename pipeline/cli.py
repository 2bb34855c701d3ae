"""The `hv` command: one subcommand per job (trim, fits, the main job); errors become one line and exit 2."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from pipeline.reports import trim_table_text

EXIT_CONFIG = 2


class UsageError(ValueError):
    """A bad command-line value (the message names the option)."""


def _floats(text: str, option: str) -> list[float]:
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError(f"{option} {text}: expected comma-separated numbers") from None
    if not values:
        raise UsageError(f"{option}: empty list")
    return values


def _vehicle(args):
    from model.params import load_vehicle, parse_overrides

    vehicle = load_vehicle(args.config)
    vehicle = vehicle.with_overrides(parse_overrides(args.set or []))
    if getattr(args, "weight", None) is not None:
        vehicle = vehicle.with_weight(args.weight)
    return vehicle


def cmd_trim(args) -> int:
    from model.trim import trim_sweep

    speeds = _floats(args.speeds, "--speeds")
    points = trim_sweep(_vehicle(args), speeds, args.nacelle)
    if args.json:
        print(json.dumps([p.to_dict() for p in points], indent=2))
    else:
        print(trim_table_text(points))
    return 0


def cmd_calibrate(args) -> int:
    """Re-derive the calibrated c.g. station from Table 1 and print the residual differences."""
    from model.calibration import calibrate_cg, deviations
    from pipeline.targets import paper_targets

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


def cmd_fit_aero(args) -> int:
    from model import aero_fit

    aero_fit.main()
    return 0


def cmd_fits_figure(args) -> int:
    from model.aero_figure import plot_fits

    print(plot_fits(Path(args.out)))
    return 0


def cmd_run(args) -> int:
    """The main job: trim table (JSON and text) and the aerodynamic-fit figure under --out."""
    from model.aero_figure import plot_fits
    from model.trim import trim_sweep

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vehicle = _vehicle(args)
    points = trim_sweep(vehicle, [0, 10, 20, 40, 60, 80, 100], 90.0)
    (out / "trim.json").write_text(json.dumps([p.to_dict() for p in points], indent=2))
    text = trim_table_text(points)
    (out / "trim.txt").write_text(text + "\n")
    print(text)
    print(f"wrote {out / 'trim.json'}, {out / 'trim.txt'}, {plot_fits(out / 'aero_fits.png')}")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    from model.paths import VEHICLE_CONFIG

    p.add_argument("--config", default=str(VEHICLE_CONFIG), help="vehicle parameter file (YAML)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hv", description="XV-15 tiltrotor height-velocity diagrams")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("trim", help="steady level-flight trim (eqs. 27-30) beside the paper's Table 1")
    _common(p)
    p.add_argument("--weight", type=float, help="gross weight, lb (default: the config's weight_lb)")
    p.add_argument("--speeds", default="0,10,20,40", help="body-axis speeds u, kn, comma-separated")
    p.add_argument("--nacelle", type=float, default=90.0, help="nacelle angle i_n, deg (90 = helicopter)")
    p.add_argument("--json", action="store_true", help="print a JSON list, one object per speed")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("calibrate", help="fit the c.g. station to Table 1 and print the residuals")
    _common(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("fit-aero", help="refit the GTRS tables and rewrite configs/aero_fits.json")
    p.set_defaults(func=cmd_fit_aero)

    p = sub.add_parser("fits-figure", help="draw every aerodynamic fit over its table points (PNG)")
    p.add_argument("--out", default="out/aero_fits.png")
    p.set_defaults(func=cmd_fits_figure)

    p = sub.add_parser("run", help="the main job: trim table and fit figure into --out")
    _common(p)
    p.add_argument("--weight", type=float)
    p.add_argument("--out", default="out")
    p.set_defaults(func=cmd_run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from model.params import ConfigError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, UsageError) as exc:
        print(f"hv: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
