"""The optimal landings from a diagram's characteristic points, solved at those points (not the nearest rays'),
and the report's cache of them (landings.json beside report.md).

The high hover, the knee and the low hover are each the boundary point of one ray from the diagram's reference
point: kappa = +90 deg, the knee's own angle (the boundary group's knee_kappa_deg) and -90 deg. Each is solved
as `hv point` solves one point, with the vehicle and the problem options the store recorded, so the landing
starts where the figure says the point is. Where that cannot be done faithfully (no recorded vehicle, other
air than the standard day, a delay rule, a variant) or a solve does not verify, the caller draws the nearest
rays' stored landings instead and says so.

A solve is a pure function of its vehicle, conditions, mesh, options and the model code, so its landing is kept
in the cache under the sha256 of exactly those (`LandingJob.key`): a report over the same stores reads it back
(the same numbers, bit for bit: JSON floats round-trip) instead of solving again, and a changed store, vehicle
or code is a different key. `hv reproduce` solves the missing ones on its cluster beside the sweeps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import xarray as xr

from pipeline.report.records import read_records, write_records
from pipeline.report.vehicles import recorded

ROLE_KAPPA = {"high hover": 90.0, "low hover": -90.0}  # the knee's angle is the diagram's own
AMBIENT = ("pressure_altitude_ft", "oat_c", "isa_dev_c")
LANDING_VARS = ("t_s", "h_ft", "x_ft", "u_ft_s", "w_ft_s", "theta_deg", "Omega_bar", "C_T", "i_n_deg", "stick",
                "power_required_hp", "power_available_hp")
CACHE_FILE = "landings.json"
CACHE_VERSION = 1


@dataclass(frozen=True)
class LandingJob:
    """One characteristic point's solve: its role (high hover, knee, low hover) and what decides its answer."""

    role: str
    vehicle: object  # model.vehicle.Vehicle (imported lazily: the report imports no solver until it solves)
    cond: object  # model.ocp.problem.Conditions
    structure: object  # model.ocp.problem.Structure

    @cached_property  # asked for by the cache, the cluster's task keys and the figure record alike
    def key(self) -> str:
        """sha256 (hex) of everything that decides the landing: vehicle, conditions, mesh, options, model code."""
        from model.ocp.solve import PointOptions
        from model.version import code_fingerprint

        payload = {"v": CACHE_VERSION, "vehicle": dict(sorted(self.vehicle.values.items())),
                   "engine": dict(sorted(self.vehicle.engine.items())), "role": self.role,
                   "conditions": dataclasses.asdict(self.cond), "structure": dataclasses.asdict(self.structure),
                   "options": repr(PointOptions()), "code": code_fingerprint()}
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()


def landing_jobs(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping) -> list[LandingJob] | None:
    """The three solves of the diagram `sel`'s characteristic points, or None where they cannot be solved
    faithfully (no recorded vehicle, ambient or delay-rule axes, variants, no reference point or knee)."""
    from model.ocp.problem import Conditions, Structure

    vehicle, _, _ = recorded(ds.attrs, None)
    unsupported = any(a in ds.coords for a in AMBIENT) or "pilot_delay_s" in ds.coords or any(
        d in ds.dims for d in ("sample", "perturbation"))
    if vehicle is None or unsupported:
        return None
    problem = json.loads(ds.attrs.get("spec", "{}")).get("problem", {})
    one = ds[["h_c_ft", "V_c_kn"]].sel(dict(sel)).squeeze()
    h_c, V_c = float(one["h_c_ft"]), float(one["V_c_kn"])
    knee = float(bds["knee_kappa_deg"].sel(dict(sel)).squeeze())
    if not (np.isfinite(h_c) and np.isfinite(V_c) and np.isfinite(knee)):
        return None
    vehicle = vehicle.with_weight(float(sel["weight_lb"])).with_overrides(
        {"Omega_bar_min": float(sel["omega_min"])}, origin="the store's omega_min")
    nacelle = problem.get("nacelle_at_failure_deg", 90.0)
    delay = float(sel.get("delay_s", 0.0))
    structure = Structure(nodes=int(sel["nodes"]), delay_nodes=int(problem.get("delay_nodes", 4)) if delay > 0 else 0,
                          constant_nacelle=bool(problem.get("constant_nacelle", False)))
    jobs = []
    for role, kappa in (("high hover", ROLE_KAPPA["high hover"]), ("knee", knee),
                        ("low hover", ROLE_KAPPA["low hover"])):
        cond = Conditions(case=str(sel["case"]), kappa_deg=kappa, h_c_ft=h_c, V_c_kn=V_c, delay_s=delay,
                          rate_scale=float(problem.get("rate_scale", 1.0)),
                          i_n0_deg=None if nacelle == "free" else float(nacelle),
                          tf_max_s=float(problem.get("tf_max_s", 30.0)))
        jobs.append(LandingJob(role, vehicle, cond, structure))
    return jobs


def solve_landing(job: LandingJob) -> dict:
    """The landing as a record: {"status", "kappa", "V0", "h0", variable: node values (lists)}; only "status" and
    "kappa" where the solve did not verify. Plain data, so that it can be cached as JSON."""
    from model.ocp.solve import PointOptions, solve_point

    r = solve_point(job.vehicle, job.cond, job.structure, PointOptions())
    record = {"status": r.status, "kappa": float(job.cond.kappa_deg)}
    if r.status == "verified" and r.trajectory is not None:
        record |= {"V0": float(r.V0_kn), "h0": float(r.h0_ft),
                   **{v: [float(x) for x in np.asarray(getattr(r.trajectory, v), float)] for v in LANDING_VARS}}
    return record


def _valid(record) -> bool:
    """A cached record the figures can draw: the right fields, numbers, node arrays of one length."""
    if not isinstance(record, dict) or not isinstance(record.get("status"), str):
        return False
    if not isinstance(record.get("kappa"), float):
        return False
    if record["status"] != "verified":
        return True
    if not all(isinstance(record.get(k), float) for k in ("V0", "h0")):
        return False
    arrays = [record.get(v) for v in LANDING_VARS]
    return (all(isinstance(a, list) and a and all(isinstance(x, float) for x in a) for a in arrays)
            and len({len(a) for a in arrays}) == 1)


class LandingCache:
    """The landings solved for a report, by LandingJob.key, in one JSON file (no code is ever read from it: a
    record that is not plain numbers of the expected shape is ignored and solved again). `save` keeps the
    records this report used and the new ones, so the file does not grow with every change of the stores."""

    def __init__(self, path: str | Path | None):
        self.path = Path(path) if path is not None else None
        self._used: dict[str, dict] = {}
        # {} where missing, unreadable or garbled: every landing is solved again and the file rewritten
        self._old = read_records(self.path, CACHE_VERSION, "landings", _valid) if self.path is not None else {}

    def get(self, key: str) -> dict | None:
        record = self._used.get(key) or self._old.get(key)
        if record is not None:
            self._used[key] = record
        return record

    def put(self, key: str, record: dict) -> None:
        self._used[key] = record

    def missing(self, jobs: Iterable[LandingJob]) -> list[LandingJob]:
        """The jobs with no record yet (each key once)."""
        seen, out = set(), []
        for job in jobs:
            k = job.key
            if k not in seen and self.get(k) is None:
                seen.add(k)
                out.append(job)
        return out

    def save(self) -> None:
        if self.path is not None:
            write_records(self.path, CACHE_VERSION, "landings", self._used)


def solved_landings(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping, variables: tuple[str, ...] = LANDING_VARS,
                    cache: LandingCache | None = None) -> dict | None:
    """{role: {"key", "kappa", "V0", "h0", variable: node values}} for the three characteristic points of the
    diagram `sel`, each solved at its point (or read from `cache`; "key": its LandingJob.key); None where they
    cannot be solved faithfully or one does not verify."""
    jobs = landing_jobs(ds, bds, sel)
    if jobs is None:
        return None
    out = {}
    for i, job in enumerate(jobs):
        record = cache.get(job.key) if cache is not None else None
        if record is None:
            record = solve_landing(job)
            if cache is not None:
                cache.put(job.key, record)
        if record["status"] != "verified":
            for rest in jobs[i + 1:] if cache is not None else ():  # kept, not solved: hv reproduce solves all three
                cache.get(rest.key)
            return None
        out[job.role] = {"key": job.key, "kappa": record["kappa"], "V0": record["V0"], "h0": record["h0"],
                         **{v: np.asarray(record[v], float) for v in variables}}
    return out
