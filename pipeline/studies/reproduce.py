"""The `hv reproduce` job: every paper spec swept on one cluster (reusing what its store holds), the safe-VTOL
searches run beside them, then one report over all the stores (configs/reproduce.yaml says what)."""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from distributed import Client, wait
from pydantic import ConfigDict, Field, model_validator

from model.paths import CONFIG_DIR
from model.version import code_fingerprint
from pipeline.errors import SpecError
from pipeline.report.build import ReportOptions, StudyCurve, StudySpec, build_report
from pipeline.report.inputs import open_inputs
from pipeline.report.landings import CACHE_FILE as LANDING_CACHE
from pipeline.report.landings import LandingCache, solve_landing
from pipeline.report.sections import landing_plan
from pipeline.sweep.run import plan_sweep, run_sweep
from pipeline.yaml_schema import Strict, load_validated

DEFAULT_PLAN = CONFIG_DIR / "reproduce.yaml"
SAFE_WEIGHT_CACHE = "safe_weight.json"


class _Lenient(Strict):
    # A YAML list where the plan takes a tuple (safe_weight.range_lb) is coerced: strict mode refuses it.
    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)


class Curve(_Lenient):
    label: str = Field(min_length=1)
    store: str = Field(min_length=1)
    at: dict[str, float | str] = Field(default_factory=dict)


class Study(_Lenient):
    title: str = Field(min_length=1)
    paper: str = ""
    curves: list[Curve] = Field(min_length=1)


class SafeWeightCase(_Lenient):
    case: str = Field(pattern="^(oei|aei)$")
    omega_min: float = Field(gt=0.0, lt=1.0)
    nodes: int = Field(default=11, ge=3, le=41)


class SafeWeightPlan(_Lenient):
    range_lb: tuple[float, float] = (11000.0, 15000.0)
    tolerance_lb: float = Field(default=25.0, gt=0.0)
    cases: list[SafeWeightCase] = Field(default_factory=list)

    @model_validator(mode="after")
    def _range(self):
        lo, hi = self.range_lb
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi <= 1.0e5):
            raise ValueError("range_lb: expected [low, high] with 0 < low < high <= 100000")
        return self


class Plan(_Lenient):
    """What to reproduce: spec names of the specs folder, the Section VIII studies drawn from their stores, the
    safe-VTOL searches."""

    specs: list[str] = Field(min_length=1)
    spec_dir: str = "sweeps"  # where the spec files NAME.yaml are, relative to the plan file
    studies: dict[str, Study] = Field(default_factory=dict)
    safe_weight: SafeWeightPlan = SafeWeightPlan()

    @model_validator(mode="after")
    def _stores_named(self):
        if len(set(self.specs)) != len(self.specs):
            raise ValueError("specs: a spec is named twice")
        for name, study in self.studies.items():
            for curve in study.curves:
                if curve.store not in self.specs:
                    raise ValueError(f"studies.{name}: store '{curve.store}' is not one of specs")
        return self


def load_plan(path: Path | str = DEFAULT_PLAN) -> Plan:
    """The reproduce plan, validated; a bad file raises SpecError naming the file and the key."""
    return load_validated(path, Plan, "reproduce plan", "a mapping with 'specs'")


def spec_paths(plan: Plan, plan_path: Path) -> dict[str, Path]:
    """name -> spec file in the plan's spec_dir; a missing one raises SpecError naming it."""
    spec_dir = (Path(plan_path).parent / plan.spec_dir).resolve()
    paths = {name: spec_dir / f"{name}.yaml" for name in plan.specs}
    for name, path in paths.items():
        if not path.is_file():
            raise SpecError(f"specs: {name}: no spec file {path}")
    return paths


@dataclass
class Reproduction:
    """What a reproduce run did: per spec its sweep summary, the safe-VTOL records (and which were reused)."""

    out: str
    report: str
    sweeps: dict[str, dict] = field(default_factory=dict)
    safe_weight: list[dict] = field(default_factory=list)
    safe_weight_reused: int = 0
    landings_solved: int = 0  # characteristic-point landings solved for the report (the others were cached)
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def crashed(self) -> int:
        return sum(s["counts"].get("crashed", 0) for s in self.sweeps.values())

    def text(self) -> str:
        lines = [f"{'spec':24s} {'points':>6s} {'solved':>6s} {'reused':>6s} {'wall s':>7s}  statuses"]
        for name, s in self.sweeps.items():
            counts = ", ".join(f"{k} {v}" for k, v in s["counts"].items() if v)
            lines.append(f"{name:24s} {s['points']:6d} {s['computed']:6d} {s['reused']:6d} {s['wall_s']:7.1f}"
                         f"  {counts}")
        solved = len(self.safe_weight) - self.safe_weight_reused
        lines.append(f"safe-VTOL searches: {len(self.safe_weight)} ({solved} run, {self.safe_weight_reused} reused)")
        lines.append(f"characteristic-point landings solved for the report: {self.landings_solved}")
        lines.append(f"report: {self.report}; total wall {self.wall_s:.1f} s")
        return "\n".join(lines)


def plan_all(plan: Plan, plan_path: Path | str, out: Path | str):
    """Every spec validated against its store under out/stores (name -> Grid); touches nothing, so a bad spec
    or an incompatible store stops the job before any cluster starts or anything is written."""
    stores = Path(out) / "stores"
    return {name: plan_sweep(path, stores / f"{name}.zarr") for name, path in spec_paths(plan, Path(plan_path)).items()}


def _safe_weight_key(vehicle, case: SafeWeightCase, plan: SafeWeightPlan) -> str:
    # What decides a search's answer: the vehicle's values, the model code, the case and the search settings.
    payload = {"vehicle": dict(sorted(vehicle.values.items())), "code": code_fingerprint(),
               "case": case.model_dump(), "range_lb": list(plan.range_lb), "tolerance_lb": plan.tolerance_lb}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()


def _read_cache(path: Path) -> dict[str, dict]:
    """key -> record of earlier searches (JSON only; an unreadable file is ignored and rewritten)."""
    try:
        data = json.loads(path.read_text())
        return {str(e["key"]): dict(e["record"]) for e in data if isinstance(e, dict)}
    except (OSError, ValueError, TypeError, KeyError):
        return {}


def _write_cache(path: Path, entries: dict[str, dict]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps([{"key": k, "record": r} for k, r in entries.items()], indent=2) + "\n")
    tmp.replace(path)  # atomic: a crash leaves the old cache or the new one, never half of it


def _safe_weight_task(vehicle, case: str, omega_min: float, nodes: int, low: float, high: float,
                      tolerance: float) -> dict:
    from pipeline.studies.safe_weight import search

    return search(vehicle, case, omega_min, nodes, low, high, tolerance).to_dict()


def _submit_landings(client: Client, store: Path, landings: LandingCache, submitted: set[str]) -> dict:
    """The report's landing solves for one swept store (pipeline/report/landings.py), submitted to the cluster
    while the next specs sweep: key -> future, for those neither cached nor submitted yet."""
    # The store's derived groups, stored now (as hv report --write-back would) for the report to read. Its
    # chunks were decoded by plan_all before the cluster started, and the sweep that just ran wrote it whole.
    infos = open_inputs([store], ReportOptions(write_back=True), decode=False)
    jobs = [j for j in landings.missing(landing_plan(infos)) if j.key not in submitted]
    return {j.key: client.submit(solve_landing, j, pure=False, key=f"hv-landing-{j.key[:16]}") for j in jobs}


def reproduce(plan: Plan, out: Path | str, client: Client, vehicle, plan_path: Path | str = DEFAULT_PLAN,
              progress: bool = True, stream=None, grids: dict | None = None) -> Reproduction:
    """Sweep every spec of the plan into out/stores/NAME.zarr and write out/report.md. Every spec and store is
    checked before anything runs (`grids`: plan_all's answer, where the caller already has it); the safe-VTOL
    searches run on the cluster beside the sweeps and are kept in out/stores/safe_weight.json, keyed by what
    decides them, so a warm rerun repeats none; likewise the report's landings (out/landings.json), solved on
    the cluster after each store's sweep."""
    start = time.perf_counter()
    out = Path(out)
    stores = out / "stores"
    paths = spec_paths(plan, Path(plan_path))
    grids = grids if grids is not None else plan_all(plan, plan_path, out)  # the caller's, when it checked them
    stores.mkdir(parents=True, exist_ok=True)

    cache_path = stores / SAFE_WEIGHT_CACHE
    cache = _read_cache(cache_path)
    sw = plan.safe_weight
    keys = [_safe_weight_key(vehicle, c, sw) for c in sw.cases]
    futures = {k: client.submit(_safe_weight_task, vehicle, c.case, c.omega_min, c.nodes, *sw.range_lb,
                                sw.tolerance_lb, pure=False, key=f"hv-safe-weight-{k[:16]}")
               for k, c in zip(keys, sw.cases) if k not in cache}
    result = Reproduction(str(out), str(out / "report.md"), safe_weight_reused=len(keys) - len(futures))
    landings = LandingCache(out / LANDING_CACHE)
    landing_futures = {}
    for name, path in paths.items():
        summary = run_sweep(path, stores / f"{name}.zarr", client, progress=progress, stream=stream,
                            grid=grids[name])
        result.sweeps[name] = summary.to_dict()
        landing_futures |= _submit_landings(client, stores / f"{name}.zarr", landings, set(landing_futures))
    for k, fut in futures.items():
        cache[k] = fut.result()
    _write_cache(cache_path, cache)
    result.safe_weight = [cache[k] for k in keys]
    if landing_futures:  # none: an on-demand cluster that nothing needed stays unstarted
        wait(list(landing_futures.values()))
    for k, fut in landing_futures.items():
        if fut.status == "finished":  # one that raised is solved again by the report, which then says why
            landings.put(k, fut.result())
    landings.save()
    result.landings_solved = len(landing_futures)

    studies = {name: StudySpec(s.title, tuple(StudyCurve(c.label, c.store, dict(c.at)) for c in s.curves), s.paper)
               for name, s in plan.studies.items()}
    options = ReportOptions(safe_weight_records=result.safe_weight, studies=studies)
    reported = [stores / f"{name}.zarr" for name in paths]
    # hv reproduce made these stores and stored their derived groups (boundary, band) after each sweep
    # (_submit_landings); its report only reads them, so a cold run and a warm rerun give the same report.
    build_report(reported, out, vehicle, options)
    result.wall_s = time.perf_counter() - start
    (out / "reproduce.json").write_text(json.dumps(result.to_dict(), indent=2, default=float) + "\n")
    return result
