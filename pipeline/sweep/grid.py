"""A validated sweep spec expanded into its grid: axes, variants, one job per point, chains along kappa."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from model.atmosphere import at_ambient, power_available_aeo_hp
from model.ocp.driver import SolverOptions
from model.ocp.problem import Conditions, Structure
from model.ocp.reference import Branch, ReferenceSearch
from model.ocp.result import STATUSES
from model.ocp.sensitivity import PARAMETERS as SENSITIVITY_PARAMETERS
from model.ocp.sensitivity import SENSITIVITY_STATUS, SENSITIVITY_VERSION
from model.ocp.sensitivity import UNITS as SENSITIVITY_UNITS
from model.ocp.solve import PointOptions
from model.ocp.transcription import nlp_dimensions
from model.params import ConfigError, Vehicle, earth_axis_sink, load_vehicle
from model.version import code_fingerprint
from pipeline.errors import SpecError
from pipeline.sweep.spec import SweepSpec, grid_size

# Point dimensions in storage order; the variant dimension (perturbation or sample) is inserted before kappa.
BASE_DIMS = ("case", "weight_lb", "omega_min", "delay_s", "nodes")
HASH_VERSION = 2  # bump when the meaning of a stored point changes without a code change in model/


@dataclass(frozen=True)
class Variant:
    """One parameter set of the sweep: nominal, one-at-a-time perturbation, or Monte Carlo sample."""

    label: str
    overrides: dict[str, float]
    parameter: str = ""  # the perturbed parameter ('' for nominal and samples)
    value: float = float("nan")


@dataclass(frozen=True)
class PointJob:
    """Everything a worker needs to solve one point; small and picklable (the solver is never shipped)."""

    index: tuple[int, ...]
    vehicle: Vehicle
    conditions: Conditions
    structure: Structure
    options: PointOptions
    point_hash: int
    sensitivities: bool = False  # also compute the point's sensitivities (model/ocp/sensitivity.py)


@dataclass(frozen=True)
class TrimJob:
    index: tuple[int, ...]  # its place in the store's trim variables: Grid.trim_dims
    vehicle: Vehicle
    speeds_kn: tuple[float, ...]
    trim_hash: int = 0


@dataclass(frozen=True)
class ReferenceJob:
    """The search for one diagram's reference point (`h_c_ft: auto`): everything but kappa of its chain."""

    index: tuple[int, ...]  # the chain's head (every point coordinate but kappa)
    vehicle: Vehicle
    case: str
    structure: Structure
    options: PointOptions
    search: ReferenceSearch
    delay_s: float  # the scan's, h_c's and the low end's (under a delay rule: the lower branch's)
    conditions: dict  # the other Conditions fields shared by the chain (rate_scale, i_n0_deg, tf_max_s)
    reference_hash: int
    upper: Branch | None = None  # the high end's own delay, under a delay rule


@dataclass
class Chain:
    """Points sharing every coordinate but kappa, in solve order: the start, then outward up, then down."""

    start: tuple[int, ...]
    up: list[tuple[int, ...]]
    down: list[tuple[int, ...]]
    root: tuple[int, ...] | None = None  # the variant-0 chain start it is seeded from (None for variant 0)
    reference: ReferenceJob | None = None  # the search its h_c comes from ('auto'), else None

    @property
    def head(self) -> tuple[int, ...]:
        return self.start[:-1]

    def in_kappa_order(self) -> list[tuple[int, ...]]:
        return [*reversed(self.down), self.start, *self.up]


@dataclass
class Grid:
    spec: SweepSpec
    spec_path: Path
    vehicle: Vehicle  # the sweep's base vehicle (file + spec overrides)
    coords: dict[str, list]
    variant_dim: str | None
    variants: list[Variant]
    jobs: dict[tuple[int, ...], PointJob]
    chains: list[Chain]
    trims: list[TrimJob]
    h_c_ft: np.ndarray  # (case, weight); NaN where 'auto'

    largest: dict[int, Structure] = field(default_factory=dict)  # per nodes value: finest reachable mesh
    ambient_dims: tuple[str, ...] = ()  # the spec's ambient axes (after BASE_DIMS)
    ambient: dict = field(default_factory=dict)  # index over ambient_dims -> model.atmosphere.Ambient (or None)
    chunks_checked: str | None = None  # the store whose every chunk plan_sweep decoded for this grid

    @property
    def dims(self) -> tuple[str, ...]:
        return BASE_DIMS + self.ambient_dims + ((self.variant_dim,) if self.variant_dim else ()) + ("kappa_deg",)

    @property
    def earth_sink(self) -> bool:
        """Whether the sweep's touchdown sink-rate limit is the earth-axis one (one NLP row more)."""
        return earth_axis_sink(self.vehicle)

    @property
    def trim_dims(self) -> tuple[str, ...]:
        """The dimensions of a trim (before its speed): weight, the ambient axes, the variant."""
        return ("weight_lb",) + self.ambient_dims + ((self.variant_dim,) if self.variant_dim else ())

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(self.coords[d]) for d in self.dims)

    @property
    def store_inputs(self):
        """What the store's layout takes from the solver and the vehicle model, as plain data
        (pipeline.store.layout.StoreInputs): the store itself imports nothing of model/."""
        return store_inputs(self)


def store_inputs(grid: Grid):
    """The store's plain-data inputs for this grid: the largest NLP's sizes (nodes, variables, constraints), the
    sensitivity parameters and their units, the all-engines power available per trim. Checks first that the
    solver's vocabularies are the ones the store records (pipeline/store/schema.py)."""
    from pipeline.store.layout import StoreInputs  # here: the workers that import this module need no Zarr
    from pipeline.store.schema import FLAGS, SENSITIVITY_FLAGS

    if sorted(STATUSES) != sorted(FLAGS) or tuple(SENSITIVITY_STATUS) != SENSITIVITY_FLAGS:
        raise RuntimeError("the solver's statuses differ from the store's (pipeline/store/schema.py): a status the"
                           " store cannot record; add it there, at the end (stored codes must not change)")
    dims = [nlp_dimensions(s, earth_sink=grid.earth_sink) for s in grid.largest.values()]
    n_node, n_w, n_g = (max(d[i] for d in dims) for i in range(3))
    aeo = np.full(tuple(len(grid.coords[d]) for d in grid.trim_dims), np.nan)
    for job in grid.trims:
        aeo[job.index] = power_available_aeo_hp(job.vehicle)
    return StoreInputs(n_node, n_w, n_g, tuple(SENSITIVITY_PARAMETERS), tuple(SENSITIVITY_UNITS), aeo, NOMINAL_SAMPLE)


def point_options(spec: SweepSpec) -> PointOptions:
    s = spec.solver
    return PointOptions(solver=SolverOptions(max_iter=s.max_iter, max_wall_time_s=s.max_wall_time_s),
                        refine=s.refine, max_nodes=s.max_nodes, multistart=s.multistart, exhaustive=s.exhaustive,
                        coarse_first=s.coarse_first, tf_guesses_s=tuple(s.tf_guesses_s),
                        branch_search=s.branch_search, margin_check=s.margin_check)


def reference_search(spec: SweepSpec) -> ReferenceSearch:
    r = spec.reference.search
    return ReferenceSearch(tuple(r.heights_ft), r.tolerance_ft, tuple(r.speeds_kn))


NOMINAL_SAMPLE = 0  # a Monte Carlo sweep's sample 0 is the nominal parameter set (the draws follow it)


def variants(spec: SweepSpec, origin: str, base: Vehicle | None = None) -> tuple[str | None, list[Variant]]:
    """The variant dimension's name and its members. A Monte Carlo sweep's members are the nominal set (the
    base vehicle's values of the sampled parameters) and then the draws, so that sample i > 0 is the draw i-1."""
    if spec.perturbations:
        out = [Variant("nominal", {})]
        for name, values in spec.perturbations.items():
            out += [Variant(f"{name}={v:g}", {name: v}, name, v) for v in values]
        labels = [v.label for v in out]
        if len(set(labels)) != len(labels):
            raise SpecError(f"{origin}: perturbations: repeated value")
        return "perturbation", out
    if spec.monte_carlo:
        mc = spec.monte_carlo
        rng = np.random.default_rng(mc.seed)
        draws = {name: _draw(mc.parameters[name], mc.samples, rng) for name in sorted(mc.parameters)}
        known = base.values if base is not None else {}
        nominal = Variant("nominal", {n: float(known[n]) for n in draws if n in known})  # unknown: refused below
        return "sample", [nominal] + [Variant(f"sample {i + 1}", {n: float(d[i]) for n, d in draws.items()})
                                      for i in range(mc.samples)]
    return None, [Variant("nominal", {})]


def _draw(d, n: int, rng: np.random.Generator) -> np.ndarray:
    if d.distribution == "uniform":
        return rng.uniform(d.low, d.high, n)
    if d.distribution == "triangular":
        return rng.triangular(d.low, d.mode, d.high, n)
    lo = -np.inf if d.low is None else (d.low - d.mean) / d.std
    hi = np.inf if d.high is None else (d.high - d.mean) / d.std
    from scipy import stats  # imported where used: about 0.6 s, and every worker imports this module

    return stats.truncnorm.rvs(lo, hi, loc=d.mean, scale=d.std, size=n, random_state=rng)


def point_hash(vehicle: Vehicle, cond: Conditions, structure: Structure, options: PointOptions,
               extra: dict | None = None) -> int:
    """64-bit content hash of everything that determines a point: parameters, coordinates, options, code (and,
    for an 'auto' reference, how it is searched: the h_c it finds is a function of the rest)."""
    return _hash({
        "parameters": dict(vehicle.values),
        "conditions": dataclasses.asdict(cond),
        "structure": dataclasses.asdict(structure),
        "options": repr(options),
    } | (extra or {}))


def _hash(content: dict) -> int:
    payload = json.dumps(content | {"v": HASH_VERSION, "code": code_fingerprint()}, sort_keys=True, default=float)
    return int.from_bytes(hashlib.sha256(payload.encode()).digest()[:8], "little") or 1  # 0 means 'none'


def build_grid(spec: SweepSpec, spec_path: Path | str, extra_overrides: dict[str, float] | None = None,
               recorded_vehicle: dict[str, float] | None = None) -> Grid:
    """Expand and check the whole grid before anything runs (every vehicle variant is validated here).

    extra_overrides: --set; recorded_vehicle: every parameter of the vehicle a store recorded (hv verify), applied
    over the file and the spec's overrides as they were when it was written."""
    spec_path = Path(spec_path)
    origin = str(spec_path)
    if spec.axes.is_field:
        raise SpecError(f"{origin}: a margin field (axes speed_kn x height_ft) has no rays: pipeline/sweep/field.py")
    n = grid_size(spec)
    if n > spec.max_points:
        raise SpecError(f"{origin}: max_points: the grid has {n} points, more than max_points = {spec.max_points}")
    base, bases, ambient = _base_vehicles(spec, spec_path, extra_overrides, recorded_vehicle)
    a = spec.axes
    variant_dim, members = variants(spec, origin, base)
    coords: dict[str, list] = {"case": list(a.case), "weight_lb": list(a.weight_lb), "omega_min": list(a.omega_min),
                               "delay_s": list(a.delay_s), "nodes": list(a.nodes), "kappa_deg": a.kappas()}
    if variant_dim:
        coords[variant_dim] = [v.label for v in members] if variant_dim == "perturbation" else list(
            range(len(members)))
    ambient_dims = a.ambient_dims()
    for d in ambient_dims:
        coords[d] = list(getattr(a, d))
    ambient_index = list(ambient)
    h_c = _reference_heights(spec, origin)
    vehicles = _point_vehicles(spec, origin, bases, ambient_index, variant_dim, members)

    plan = _DiagramPlan.of(spec, coords["kappa_deg"])
    jobs: dict[tuple[int, ...], PointJob] = {}
    chains: list[Chain] = []
    roots: dict[tuple[int, ...], tuple[int, ...]] = {}
    largest: dict[int, Structure] = {}
    for ic, iw, io, idl, inn, ia, iv in itertools.product(*(range(len(coords[d])) for d in BASE_DIMS),
                                                           ambient_index, range(len(members))):
        head = (ic, iw, io, idl, inn) + ia + ((iv,) if variant_dim else ())
        chain, structure = plan.diagram(head, vehicles[iw, io, ia, iv], a.case[ic], a.delay_s[idl], a.nodes[inn],
                                        float(h_c[ic, iw]), jobs, origin)
        largest[a.nodes[inn]] = plan.options.largest_mesh(
            dataclasses.replace(structure, delay_nodes=spec.problem.delay_nodes))
        key = (ic, iw, io, idl, inn) + ia
        if iv == 0:
            roots[key] = chain.start
        else:
            chain.root = roots[key]
        chains.append(chain)

    # A trim's index is its place in the store: (weight, the ambient axes, the variant if any).
    trims = [TrimJob((iw, *ia) + ((iv,) if variant_dim else ()), vehicles[iw, 0, ia, iv], tuple(spec.trim.speeds_kn),
                     _hash({"parameters": dict(vehicles[iw, 0, ia, iv].values), "speeds_kn": spec.trim.speeds_kn}))
             for iw in range(len(a.weight_lb)) for ia in ambient_index for iv in range(len(members))]
    # The sink-rate axes choose the NLP's rows, so the store's multiplier width (nlp_g) and every stored warm
    # start assume one choice for the whole sweep.
    if len({earth_axis_sink(job.vehicle) for job in jobs.values()} | {earth_axis_sink(base)}) > 1:
        raise SpecError(f"{origin}: touchdown_sink_earth: one value for the whole sweep (it picks the NLP's rows)")
    return Grid(spec, spec_path, base, coords, variant_dim, members, jobs, chains, trims, h_c, largest,
                ambient_dims, ambient)


def recorded_grid(attrs) -> Grid:
    """The grid a sweep with a store's recorded spec and vehicle runs under the current code. The spec is read as
    JSON and validated, never evaluated; any attribute that does not expand raises (ValueError, KeyError,
    TypeError or a SpecError)."""
    spec = SweepSpec.model_validate(json.loads(attrs["spec"]))
    vehicle = json.loads(attrs["vehicle"])
    if not isinstance(vehicle, dict):
        raise TypeError("the vehicle attribute is not a mapping")
    # The stored vehicle holds every parameter value the sweep used (file, spec overrides, --set): given as
    # overrides of the default file they are exactly those values, whatever the files say today.
    return build_grid(spec.model_copy(update={"vehicle": None}), Path(attrs.get("spec_file", "spec")),
                      recorded_vehicle=vehicle)


def _base_vehicles(spec: SweepSpec, spec_path: Path, extra_overrides: dict[str, float] | None,
                   recorded_vehicle: dict[str, float] | None):
    """The sweep's vehicle (file, spec overrides, --set), the same at each ambient state, and those states."""
    origin = str(spec_path)
    # Applied, such an override would be recorded as the sweep's vehicle while every point flies the axis' value.
    for where, overrides in ((f"{origin}: overrides.", spec.overrides), ("--set ", extra_overrides or {})):
        for name in overrides:
            axis = axis_controlling(spec, name)
            if axis is not None:
                raise SpecError(f"{where}{name}: set at every point by the spec's {axis}; change the spec instead")
    try:
        base = load_vehicle(spec.vehicle_path(spec_path))
        base = base.with_overrides(spec.overrides, origin=f"{origin}: overrides")
        base = base.with_overrides(extra_overrides or {}, origin="--set")
        base = base.with_overrides(recorded_vehicle or {}, origin="the store's vehicle")
        ambient = spec.ambient_states()
        # The grid's vehicle stays the sea-level one (stored as the sweep's vehicle); its points fly at theirs.
        bases = {ia: base if state is None else at_ambient(base, state) for ia, state in ambient.items()}
    except ConfigError as exc:
        raise SpecError(f"{origin}: vehicle: {exc}" if spec.vehicle else str(exc)) from None
    return base, bases, ambient


def axis_controlling(spec: SweepSpec, name: str) -> str | None:
    """The part of the spec that sets vehicle parameter `name` at every point (None: nothing does)."""
    if name == "weight_lb":
        return "axes.weight_lb"
    if name == "Omega_bar_min":
        return "axes.omega_min"
    if name in (spec.perturbations or {}):
        return f"perturbations.{name}"
    if spec.monte_carlo is not None and name in spec.monte_carlo.parameters:
        return f"monte_carlo.parameters.{name}"
    if name in ("rho_slug_ft3", "P_OEI_hp") and any(s is not None for s in spec.ambient_states().values()):
        return "ambient condition (density and one-engine power follow from it)"
    return None


def _reference_heights(spec: SweepSpec, origin: str) -> np.ndarray:
    """h_c per (case, weight): the spec's number, or NaN where the reference search places it ('auto')."""
    a = spec.axes
    h_c = np.empty((len(a.case), len(a.weight_lb)))
    for (ic, case), (iw, weight) in itertools.product(enumerate(a.case), enumerate(a.weight_lb)):
        try:
            h_c[ic, iw] = spec.reference.h_c(case, weight)
        except KeyError as exc:
            raise SpecError(f"{origin}: reference.{exc.args[0]}: missing (one height per case and weight)") from None
    return h_c


def _point_vehicles(spec: SweepSpec, origin: str, bases: dict, ambient_index: list, variant_dim: str | None,
                    members: list) -> dict[tuple, Vehicle]:
    """The vehicle of every (weight, Omega_bar_min, ambient state, variant), each validated."""
    a = spec.axes
    vehicles: dict[tuple, Vehicle] = {}
    for (iw, weight), (io, omega), ia, (iv, var) in itertools.product(enumerate(a.weight_lb), enumerate(a.omega_min),
                                                                       ambient_index, enumerate(members)):
        where = (f"monte_carlo.parameters (sample {iv})" if variant_dim == "sample"
                 else f"perturbations.{var.parameter}" if var.parameter else "axes")
        try:
            v = bases[ia].with_overrides({"weight_lb": weight, "Omega_bar_min": omega}, origin=f"{origin}: axes")
            vehicles[iw, io, ia, iv] = v.with_overrides(var.overrides, origin=f"{origin}: {where}")
        except ConfigError as exc:
            raise SpecError(str(exc)) from None
    return vehicles


@dataclass(frozen=True)
class _DiagramPlan:
    """What every diagram of a spec shares: the problem and solver options, the rays, the reference search."""

    spec: SweepSpec
    options: PointOptions
    kappas: list
    search: ReferenceSearch
    shared: dict  # Conditions fields every point of the spec has
    start_k: int  # the ray each chain starts from

    @classmethod
    def of(cls, spec: SweepSpec, kappas: list) -> _DiagramPlan:
        p = spec.problem
        i_n0 = None if p.nacelle_at_failure_deg == "free" else float(p.nacelle_at_failure_deg)
        start_k = int(np.argmin([abs(k - spec.continuation.start_kappa_deg) for k in kappas]))
        return cls(spec, point_options(spec), kappas, reference_search(spec),
                   {"rate_scale": p.rate_scale, "i_n0_deg": i_n0, "tf_max_s": p.tf_max_s}, start_k)

    def structure(self, nodes: int, delay_s: float, origin: str) -> Structure:
        p = self.spec.problem
        try:
            return Structure(nodes=nodes, delay_nodes=p.delay_nodes if delay_s > 0 else 0,
                             constant_nacelle=p.constant_nacelle)
        except ValueError as exc:
            raise SpecError(f"{origin}: axes.nodes: {exc}") from None

    def diagram(self, head: tuple, vehicle: Vehicle, case: str, delay: float, nodes: int, h_c_ft: float,
                jobs: dict, origin: str) -> tuple[Chain, Structure]:
        """One diagram: its reference job, a point job per ray (added to jobs), and its chain along kappa."""
        spec, p, shared, options = self.spec, self.spec.problem, self.shared, self.options
        structure = self.structure(nodes, delay, origin)

        def branch_structure(delay_s: float) -> Structure:
            return dataclasses.replace(structure, delay_nodes=p.delay_nodes if delay_s > 0 else 0)

        sweeping = {"sweep_back": spec.continuation.sweep_back, "weight_rescue": spec.continuation.weight_rescue}
        ref_job = None
        extra = dict(sweeping) | ({"sensitivities": SENSITIVITY_VERSION} if spec.sensitivities else {})
        if spec.reference.auto:
            ref_delay, ref_structure, upper = delay, structure, None
            ref_content = {"search": dataclasses.asdict(self.search), "case": case, "delay_s": delay} | shared
            if p.delay_rule is not None:  # the hover interval's high end at the upper branch's delay
                ref_delay, ref_structure = p.delay_rule.lower_s, branch_structure(p.delay_rule.lower_s)
                upper = Branch(branch_structure(p.delay_rule.upper_s), p.delay_rule.upper_s)
                ref_content |= {"delay_s": ref_delay, "upper_delay_s": upper.delay_s}
            ref_job = ReferenceJob(head, vehicle, case, ref_structure, options, self.search, ref_delay, shared,
                                   point_hash(vehicle, Conditions(case=case, delay_s=ref_delay, **shared),
                                              ref_structure, options, {"reference": ref_content}), upper)
            extra["reference"] = ref_content
        for ik, kappa in enumerate(self.kappas):
            ray_delay, ray_structure = delay, structure
            if p.delay_rule is not None:  # the delay of the ray's branch
                ray_delay = p.delay_rule.delay_s(kappa)
                ray_structure = branch_structure(ray_delay)
            try:
                cond = Conditions(case=case, kappa_deg=kappa, h_c_ft=h_c_ft, V_c_kn=spec.reference.V_c_kn,
                                  delay_s=ray_delay, **shared)
            except ValueError as exc:
                raise SpecError(f"{origin}: problem: {exc}") from None
            jobs[head + (ik,)] = PointJob(head + (ik,), vehicle, cond, ray_structure, options,
                                          point_hash(vehicle, cond, ray_structure, options, extra),
                                          spec.sensitivities)
        k0, n = self.start_k, len(self.kappas)
        chain = Chain(start=head + (k0,), up=[head + (k,) for k in range(k0 + 1, n)],
                      down=[head + (k,) for k in range(k0 - 1, -1, -1)], reference=ref_job)
        return chain, structure
