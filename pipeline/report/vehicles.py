"""Which vehicle the report's vehicle-dependent parts (Table 1, the solves of Tables 2-3, the safe-VTOL searches)
use: the one each store recorded, never today's --config where a store says otherwise.

A sweep records its base vehicle (the file and the spec's and --set overrides; the axes such as weight and
Omega_min are applied per point) as root attributes (pipeline/store/layout.py store_attrs): `vehicle` (every
parameter's value, JSON), `vehicle_file` and `vehicle_sources` (where each value came from: the file's
source, or "override (ORIGIN)"). The engine model's constants are not among the values: they are taken from
the recorded file (or, where it cannot be read, the --config vehicle) with the spec's overrides applied.
Stores that record the same values share one vehicle; stores that disagree are listed with the parameters
they differ in, and each table names the vehicle it used.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import xarray as xr

from model.params import ENGINE_SCHEMA, FLAT_SCHEMA, ConfigError, Vehicle, load_vehicle


@dataclass
class ReportVehicle:
    """A vehicle of the report: `key` names it in the report (V1, V2, ... or --config), `stores` recorded it."""

    key: str
    vehicle: Vehicle
    label: str  # file + overrides
    stores: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def text(self) -> str:
        by = f"recorded by {', '.join(self.stores)}" if self.stores else "no store records a vehicle"
        return f"**{self.key}**: {self.label} — {by}" + "".join(f"; {n}" for n in self.notes)


@dataclass
class Vehicles:
    """The report's vehicles in store order, which one each store recorded (None: none), and why not."""

    vehicles: list[ReportVehicle]
    of_store: dict[str, ReportVehicle | None]
    unrecorded: dict[str, str]  # store -> why its vehicle is not used

    @property
    def main(self) -> ReportVehicle | None:
        """The vehicle of the tables that take one (the first store's that records one, else --config)."""
        return self.vehicles[0] if self.vehicles else None


def _json(attrs: Mapping, name: str):
    try:
        return json.loads(attrs.get(name, "") or "null")
    except (TypeError, ValueError):
        return None


def _overrides_text(values: Mapping[str, float], engine: Mapping[str, float], sources: Mapping[str, str]) -> str:
    """'NAME=VALUE (ORIGIN), ...' for every parameter whose source is an override."""
    out = []
    for name, src in sorted(sources.items()):
        if not str(src).startswith("override ("):
            continue
        origin = str(src).removeprefix("override (").removesuffix(")")
        value = values.get(name, engine.get(name))
        out.append(f"{name}={value:g} ({origin})" if value is not None else f"{name} ({origin}, value not recorded)")
    return ", ".join(out)


def label(path: str, values: Mapping[str, float], engine: Mapping[str, float], sources: Mapping[str, str]) -> str:
    """The vehicle as the report names it: its file and its overrides."""
    extra = _overrides_text(values, engine, sources)
    return f"{path or '(no file recorded)'}" + (f" + {extra}" if extra else ", no overrides")


def _stamp(path: str) -> tuple[int, int]:
    st = os.stat(path)
    return st.st_mtime_ns, st.st_size


@lru_cache(maxsize=16)
def _file_engine(path: str, mtime_ns: int, size: int) -> dict:
    """A vehicle file's engine constants, read once per version of the file (a report asks per store and per
    landing: the YAML parse is the cost)."""
    return dict(load_vehicle(path).engine)


def _engine(attrs: Mapping, path: str, sources: Mapping[str, str], fallback: Vehicle | None) -> tuple[dict, list[str]]:
    """The engine model's constants of a recorded vehicle (not among its values): the recorded file's (else the
    --config vehicle's) with the spec's overrides applied; and notes on what could not be recovered."""
    notes = []
    try:
        engine = dict(_file_engine(path, *_stamp(path))) if path and Path(path).is_file() else None
    except (ConfigError, OSError):
        engine = None
    if engine is None:
        engine = dict(fallback.engine) if fallback is not None else {}
        notes.append("engine constants from --config (the recorded file cannot be read)")
    spec = _json(attrs, "spec")
    overrides = (spec.get("overrides") if isinstance(spec, dict) else None) or {}
    engine |= {k: float(v) for k, v in overrides.items() if k in ENGINE_SCHEMA}
    lost = sorted(n for n, s in sources.items() if n in ENGINE_SCHEMA and str(s).startswith("override (")
                  and n not in overrides)
    if lost:
        notes.append(f"{', '.join(lost)}: overridden when swept, value not recorded (the file's used)")
    return engine, notes


def recorded(attrs: Mapping, fallback: Vehicle | None = None) -> tuple[Vehicle | None, str, list[str]]:
    """The vehicle a store's root attributes record: (vehicle, label, notes), or (None, why not, [])."""
    values = _json(attrs, "vehicle")
    if not isinstance(values, dict) or not values:
        return None, "records no vehicle", []
    missing = [n for n in FLAT_SCHEMA if n not in values]
    if missing:
        have = len(FLAT_SCHEMA) - len(missing)
        return None, f"records an incomplete vehicle ({have} of {len(FLAT_SCHEMA)} parameters)", []
    sources = _json(attrs, "vehicle_sources")
    sources = sources if isinstance(sources, dict) else {}
    path = str(attrs.get("vehicle_file", ""))
    engine, notes = _engine(attrs, path, sources, fallback)
    try:
        vehicle = Vehicle({n: float(values[n]) for n in FLAT_SCHEMA}, sources, path, engine).with_overrides({}, "store")
    except (ConfigError, TypeError, ValueError) as exc:
        return None, f"records a vehicle that does not validate ({exc})", []
    return vehicle, label(path, vehicle.values, engine, sources), notes


def _identity(v: Vehicle) -> tuple:
    return tuple(sorted(v.values.items())), tuple(sorted(v.engine.items()))


def differences(vehicles: Sequence[ReportVehicle]) -> list[str]:
    """'NAME: V1 a, V2 b' for every parameter (or engine constant) the vehicles do not agree on."""
    out = []
    for name in [*FLAT_SCHEMA, *ENGINE_SCHEMA]:
        got = [(r.key, r.vehicle.values.get(name, r.vehicle.engine.get(name))) for r in vehicles]
        if len({v for _, v in got}) > 1:
            out.append(f"{name}: " + ", ".join(f"{k} {'–' if v is None else format(v, 'g')}" for k, v in got))
    return out


def report_vehicles(stores: Sequence[tuple[str, xr.Dataset]], fallback: Vehicle | None) -> Vehicles:
    """Group the stores by the vehicle they record; where none records one, the --config vehicle (if given)."""
    groups: dict[tuple, ReportVehicle] = {}
    of_store: dict[str, ReportVehicle | None] = {}
    unrecorded: dict[str, str] = {}
    for name, ds in stores:
        vehicle, text, notes = recorded(ds.attrs, fallback)
        if vehicle is None:
            of_store[name], unrecorded[name] = None, text
            continue
        key = _identity(vehicle)
        if key not in groups:  # the same values from another file count as the same vehicle
            groups[key] = ReportVehicle(f"V{len(groups) + 1}", vehicle, text, notes=notes)
        groups[key].stores.append(name)
        of_store[name] = groups[key]
    vehicles = list(groups.values())
    if not vehicles and fallback is not None:
        vehicles = [ReportVehicle("--config", fallback, label(fallback.path, fallback.values, fallback.engine,
                                                              fallback.sources))]
    return Vehicles(vehicles, of_store, unrecorded)


def vehicle_markdown(v: Vehicles) -> list[str]:
    """The report's 'Vehicle' section: which vehicle each store recorded, where the stores disagree."""
    md = ["## Vehicle", "",
          ("Table 1, the solves of Tables 2–3 (--solve-tables) and the safe-VTOL searches (--safe-weight) use the "
           "vehicle the stores recorded (their `vehicle`, `vehicle_file` and `vehicle_sources` attributes); "
           "--config and --set apply only where no store records one."), ""]
    md += [f"- {r.text()}" for r in v.vehicles]
    md += [f"- {name}: {why}" for name, why in v.unrecorded.items()]
    if not v.vehicles:
        md.append("- no vehicle: no store records one and none was given")
    if len(v.vehicles) > 1:
        md += ["", (f"The stores record {len(v.vehicles)} different vehicles; each table below names the one it "
                    "used. They differ in: " + "; ".join(differences(v.vehicles)) + ".")]
    return md + [""]
