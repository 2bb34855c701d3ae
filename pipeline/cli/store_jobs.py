"""Subcommands that read stores: verify, boundary, inside, report."""

from __future__ import annotations

import json

from pipeline.cli.common import vehicle_from
from pipeline.errors import UsageError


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

    if args.compare:
        return _compare(args)
    out = {}
    for path in args.stores:
        bds = open_boundary(path) if args.read else analyze_store(path, write=not args.no_write)
        out[path] = characteristic_rows(bds)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print("\n\n".join(f"{path}\n{characteristic_markdown(rows)}" for path, rows in out.items()))
    return 0


def _compare(args) -> int:
    """`hv boundary RAY_STORE --compare FIELD_STORE`: the two methods' distance per diagram."""
    from pipeline.analysis.compare import compare, compare_text
    from pipeline.analysis.derived import analyze_store, open_boundary, open_store
    from pipeline.analysis.field import is_field

    if len(args.stores) != 1:
        raise UsageError("--compare: give one ray store (STORE) and the field store after --compare")
    ray, field = args.stores[0], args.compare
    if not is_field(open_store(field, field=True)):
        raise UsageError(f"--compare {field}: not a margin-field store")
    open_store(ray)  # a ray store, or a one-line error

    def bds(path: str):
        return open_boundary(path) if args.read else analyze_store(path, write=not args.no_write)

    rows = compare(bds(ray), bds(field))
    out = {"rays": ray, "field": field, "gap_units": "ft, a knot counted as gap_scale_ft_per_kn ft", "diagrams": rows}
    print(json.dumps(out, indent=2) if args.json else f"{ray} (rays) against {field} (margin field)\n\n"
          + compare_text(rows))
    return 0


def cmd_inside(args) -> int:
    """Is an engine failure at (--speed, --height) inside the store's H-V diagram for --weight (and --case ...)?"""
    from pipeline.analysis.membership import inside

    ambient = {"pressure_altitude_ft": args.pressure_altitude_ft, "oat_c": args.oat_c, "isa_dev_c": args.isa_dev_c}
    m = inside(args.store, args.weight, args.speed, args.height, args.case, args.omega_min, args.delay, args.nodes,
               args.variant, ambient=ambient)
    out = m.to_dict()
    solved = None
    if args.solve:
        from pipeline.analysis.derived import open_store
        from pipeline.studies.solved_margin import solved_margin

        if m.margin is not None:
            raise UsageError(f"--solve: {args.store} is a margin field: its margin is interpolated from solved"
                             f" starts (drop --solve)")
        solved = solved_margin(open_store(args.store).attrs, m.diagram, args.speed, args.height)
        # The boundary and the margin answer the same question two ways: say so where they disagree.
        agrees = None if solved.safe is None else (solved.safe is False) == m.inside
        out |= {"margin": solved.margin, "margin_source": "solved", "margin_status": solved.status,
                "margin_safe": solved.safe, "margin_tf_s": solved.tf_s, "margin_agrees": agrees}
    elif m.margin is not None:
        out["margin_source"] = "field (interpolated)"
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        where = ", ".join(f"{k} {v}" for k, v in m.diagram.items())
        if solved is not None:
            tail = (f"; solved margin: no verdict ({solved.status})" if solved.safe is None else
                    f"; solved margin {solved.margin:+.3f} ({'unsafe' if solved.margin > 0 else 'safe'}"
                    f"{'' if out['margin_agrees'] else ', DISAGREES with the boundary'})")
        else:
            tail = "" if m.margin is None else f"; margin {m.margin:.3f}"
        print(f"V0 = {m.speed_kn:g} kn, h0 = {m.height_ft:g} ft is {'INSIDE' if m.inside else 'outside'} the unsafe"
              f" region ({where}; boundary from the {m.source})" + tail)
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
    for path in args.field or []:
        from pipeline.errors import AnalysisError
        from pipeline.report.methods import open_field

        try:
            open_field(path)
        except AnalysisError as exc:
            raise UsageError(f"--field {exc}") from None
    options = ReportOptions(solve_tables=args.solve_tables, safe_weight=args.safe_weight,
                            write_back=args.write_back, wat_paths=tuple(args.wat or ()),
                            field_paths=tuple(args.field or ()))
    report = build_report(args.stores, args.out, vehicle_from(args), options)
    print(f"wrote {report} and its figures and tables in {report.parent}")
    return 0
