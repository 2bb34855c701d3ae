"""What several subcommands share: the vehicle, the ambient condition and the dashboard address from the options."""

from __future__ import annotations

from pipeline.errors import UsageError


def vehicle_from(args):
    from model.params import load_vehicle, parse_overrides

    vehicle = load_vehicle(args.config)
    vehicle = vehicle.with_overrides(parse_overrides(args.set or []))
    ambient = ambient_from(args)
    if ambient is not None:
        from model.atmosphere import at_ambient

        vehicle = at_ambient(vehicle, ambient)
    if getattr(args, "weight", None) is not None:
        vehicle = vehicle.with_weight(args.weight)
    return vehicle


def ambient_from(args):
    """The ambient condition of --pressure-altitude-ft / --oat-c / --isa-dev-c (None: sea level, standard)."""
    from model.atmosphere import Ambient, AmbientError

    h, oat, dev = (getattr(args, n, None) for n in ("pressure_altitude_ft", "oat_c", "isa_dev_c"))
    if oat is not None and dev is not None:
        raise UsageError("--oat-c and --isa-dev-c: give one")
    try:
        return Ambient.from_options(h, oat, dev)
    except AmbientError as exc:
        flag = "--oat-c" if str(exc).startswith("oat_c") else "--pressure-altitude-ft"
        raise UsageError(f"{flag}: {exc}") from None


def dashboard_from(text: str | None) -> str:
    from pipeline.sweep.cluster import DEFAULT_DASHBOARD, dashboard_address

    try:
        return dashboard_address(text or DEFAULT_DASHBOARD)
    except ValueError as exc:
        raise UsageError(f"--dashboard-address {exc}") from None
