"""Sweep specifications (configs/sweeps/*.yaml): the schema, loading, and validation down to one-line errors."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from model.atmosphere import Ambient, AmbientError
from model.params import VEHICLE_CONFIG
from pipeline.limits import LIMITS, MAX_NODES
from pipeline.yaml_schema import Strict, load_validated

CASES = ("oei", "aei")
DEFAULT_MAX_POINTS = 20_000
# Hard caps, checked on the numbers before any list is built: beyond them a spec is a typo or a runaway (a
# million points is days of solves on a workstation and gigabytes of store; raise max_points up to it).
HARD_MAX_POINTS = 1_000_000
MAX_AXIS_COUNT = 10_000  # values of one Range axis (10,000 rays are 0.018 deg apart)
MAX_SAMPLES = 100_000


Finite = Annotated[float, Field(allow_inf_nan=False)]


def _within(values, limit: str) -> None:
    """ValueError for the first value outside LIMITS[limit] (the ranges the command line uses too)."""
    for v in values:
        problem = LIMITS[limit].problem(v)
        if problem:
            raise ValueError(f"{v:g}: {problem}")


AMBIENT_DIMS = ("pressure_altitude_ft", "oat_c", "isa_dev_c")


class Range(Strict):
    """`count` values from `start` to `stop` inclusive (an alternative to a list)."""

    start: Finite
    stop: Finite
    count: int = Field(ge=1, le=MAX_AXIS_COUNT)

    def values(self) -> list[float]:
        if self.count == 1:
            return [float(self.start)]
        step = (self.stop - self.start) / (self.count - 1)
        return [float(self.start + i * step) for i in range(self.count)]


class Axes(Strict):
    case: list[Literal["oei", "aei"]] = Field(min_length=1)
    weight_lb: list[Finite] = Field(min_length=1)
    kappa_deg: list[Finite] | Range | None = None
    # A margin field (a grid of fixed starts) instead of rays: both axes, and no kappa_deg.
    speed_kn: list[Finite] | Range | None = None
    height_ft: list[Finite] | Range | None = None
    omega_min: list[Finite] = Field(min_length=1)
    delay_s: list[Finite] = Field(default=[0.0], min_length=1)
    nodes: list[int] = Field(default=[11], min_length=1)
    # Ambient axes (model/atmosphere.py); each one given adds a dimension. Without a temperature axis every
    # point flies on the ISA day of its pressure altitude.
    pressure_altitude_ft: list[Finite] | None = Field(default=None, min_length=1)
    oat_c: list[Finite] | None = Field(default=None, min_length=1)
    isa_dev_c: list[Finite] | None = Field(default=None, min_length=1)


    @field_validator("case", "weight_lb", "omega_min", "delay_s", "nodes", "pressure_altitude_ft", "oat_c",
                     "isa_dev_c")
    @classmethod
    def _distinct(cls, v):
        if v is not None and len(set(v)) != len(v):
            raise ValueError("values must be distinct")
        return v

    @model_validator(mode="after")
    def _kind(self):
        field = (self.speed_kn is not None, self.height_ft is not None)
        if self.kappa_deg is not None and any(field):
            raise ValueError("kappa_deg (rays) and speed_kn/height_ft (a margin field): give one kind of axes")
        if self.kappa_deg is None and not all(field):
            raise ValueError("kappa_deg (rays), or speed_kn and height_ft together (a margin field), is needed")
        if self.is_field and self.ambient_dims():
            raise ValueError("a margin field: no ambient axes (give a fixed `ambient` instead)")
        return self

    @property
    def is_field(self) -> bool:
        """A margin field: a grid of fixed starts (speed_kn x height_ft) instead of rays."""
        return self.kappa_deg is None

    @model_validator(mode="after")
    def _ambient(self):
        if self.oat_c is not None and self.isa_dev_c is not None:
            raise ValueError("oat_c and isa_dev_c: give one temperature axis")
        self.ambient_states({})  # every combination physical
        return self

    def ambient_dims(self) -> tuple[str, ...]:
        return tuple(d for d in AMBIENT_DIMS if getattr(self, d) is not None)

    def ambient_states(self, fixed: dict) -> dict[tuple[int, ...], Ambient]:
        """Per index of the ambient axes, the ambient state (the scalar `ambient` of the spec where an axis is
        not given); AmbientError, as a ValueError naming the axis, for an impossible one."""
        dims = self.ambient_dims()
        values = [getattr(self, d) for d in dims]
        out = {}
        for idx in itertools.product(*(range(len(v)) for v in values)):
            at = fixed | {d: v[i] for d, v, i in zip(dims, values, idx)}
            try:
                out[idx] = Ambient.from_options(at.get("pressure_altitude_ft", 0.0), at.get("oat_c"),
                                                at.get("isa_dev_c"))
            except AmbientError as exc:
                raise ValueError(str(exc)) from None
        return out

    @field_validator("kappa_deg")
    @classmethod
    def _kappa(cls, v):
        values = v.values() if isinstance(v, Range) else v
        if not values:
            raise ValueError("empty axis")
        if len(set(values)) != len(values):
            raise ValueError("values must be distinct")
        if any(not -90.0 <= k <= 90.0 for k in values):
            raise ValueError("kappa must lie in [-90, 90] deg")
        return v

    @field_validator("speed_kn", "height_ft")
    @classmethod
    def _starts(cls, v, info):
        if v is None:
            return v
        values = v.values() if isinstance(v, Range) else v
        if not values:
            raise ValueError("empty axis")
        if sorted(set(values)) != list(values):
            raise ValueError("values must be distinct and ascending")
        if info.field_name == "speed_kn" and any(not 0.0 <= x <= 200.0 for x in values):
            raise ValueError("speeds must lie in [0, 200] kn")
        if info.field_name == "height_ft" and any(not 0.0 < x <= 5000.0 for x in values):
            raise ValueError("heights must lie in (0, 5000] ft")
        return v

    @field_validator("weight_lb")
    @classmethod
    def _weights(cls, v):
        _within(v, "weight_lb")
        return v

    @field_validator("omega_min")
    @classmethod
    def _omega(cls, v):
        if any(not 0.0 < w < 1.0 for w in v):
            raise ValueError("omega_min is a fraction of the nominal rotor speed, in (0, 1)")
        return v

    @field_validator("delay_s")
    @classmethod
    def _delay(cls, v):
        _within(v, "delay_s")
        return v

    @field_validator("nodes")
    @classmethod
    def _nodes(cls, v):
        if any(n < 3 for n in v):
            raise ValueError("at least 3 nodes")
        if any(n > MAX_NODES for n in v):
            raise ValueError(f"at most {MAX_NODES} nodes")
        return v

    def kappas(self) -> list[float]:
        if self.kappa_deg is None:
            return []
        return self.kappa_deg.values() if isinstance(self.kappa_deg, Range) else list(self.kappa_deg)

    def speeds(self) -> list[float]:
        """A margin field's speeds (kn), ascending ([] for rays)."""
        return [] if self.speed_kn is None else self.speed_kn.values() if isinstance(self.speed_kn, Range) \
            else list(self.speed_kn)

    def heights(self) -> list[float]:
        """A margin field's heights (ft), ascending ([] for rays)."""
        return [] if self.height_ft is None else self.height_ft.values() if isinstance(self.height_ft, Range) \
            else list(self.height_ft)


HeightByWeight = dict[Finite, Finite]  # weight (lb, finite) -> h_c (ft)
Auto = Literal["auto"]


class ReferenceSearchSpec(Strict):
    """How `h_c_ft: auto` is found (model.ocp.reference): hover checks at these heights, ends to tolerance_ft;
    small-speed lines at speeds_kn where hover is safe at every height."""

    heights_ft: list[Finite] = Field(default=[4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0],
                                     min_length=2)
    tolerance_ft: Finite = Field(default=1.0, gt=0)
    speeds_kn: list[Finite] = Field(default=[5.0, 10.0, 20.0])

    @field_validator("heights_ft")
    @classmethod
    def _heights(cls, v):
        if any(h <= 0 or h > 5000 for h in v) or sorted(set(v)) != list(v):
            raise ValueError("heights must be distinct, ascending, in (0, 5000] ft")
        return v

    @field_validator("speeds_kn")
    @classmethod
    def _speeds(cls, v):
        if any(not 0 < x <= 60 for x in v):
            raise ValueError("speeds must lie in (0, 60] kn")
        return v


class Reference(Strict):
    """The reference point (V_c, h_c) of eq. 41. h_c: 'auto' (the middle of the unsafe hover interval, searched
    per diagram as the paper places it), one height, one per case, or one per case and weight."""

    V_c_kn: Finite = 0.0
    h_c_ft: Auto | Finite | dict[Literal["oei", "aei"], Finite | HeightByWeight] = "auto"
    search: ReferenceSearchSpec = ReferenceSearchSpec()

    @field_validator("h_c_ft")
    @classmethod
    def _heights(cls, v):
        values = [v] if not isinstance(v, dict) else [x for per in v.values()
                                                      for x in (per.values() if isinstance(per, dict) else [per])]
        _within([x for x in values if isinstance(x, float)], "h_c_ft")
        return v

    @field_validator("V_c_kn")
    @classmethod
    def _speed(cls, v):
        _within([v], "V_c_kn")
        return v

    @property
    def auto(self) -> bool:
        return self.h_c_ft == "auto"

    def h_c(self, case: str, weight_lb: float) -> float:
        """h_c for one case and weight (NaN for 'auto'); raises KeyError naming what is missing."""
        h = self.h_c_ft
        if h == "auto":
            return float("nan")
        if isinstance(h, float):
            return h
        if case not in h:
            raise KeyError(f"h_c_ft.{case}")
        per_case = h[case]
        if isinstance(per_case, float):
            return per_case
        if weight_lb not in per_case:
            raise KeyError(f"h_c_ft.{case}.{weight_lb:g}")
        return per_case[weight_lb]


class Distribution(Strict):
    """One uncertain parameter of a Monte Carlo sweep. normal: mean, std (truncated to [low, high] if given);
    uniform: low, high; triangular: low, mode, high."""

    distribution: Literal["normal", "uniform", "triangular"]
    mean: Finite | None = None
    std: Finite | None = None
    mode: Finite | None = None
    low: Finite | None = None
    high: Finite | None = None


    @model_validator(mode="after")
    def _complete(self):
        need = {"normal": ("mean", "std"), "uniform": ("low", "high"), "triangular": ("low", "mode", "high")}
        for name in need[self.distribution]:
            if getattr(self, name) is None:
                raise ValueError(f"{self.distribution} needs '{name}'")
        if self.distribution == "normal" and self.std <= 0:
            raise ValueError("std must be > 0")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError("low must be < high")
        if self.distribution == "triangular" and not self.low <= self.mode <= self.high:
            raise ValueError("mode must lie in [low, high]")
        if (self.distribution == "normal" and self.low is not None and self.high is not None
                and not self.low <= self.mean <= self.high):
            raise ValueError("mean must lie in [low, high]")
        return self


class StopWhenStable(Strict):
    """Stop submitting samples once the band is stable: after every `batch` samples (in sample order) the
    5/50/95 % quantiles of every ray are compared with those of the batch before; when no quantile moved more
    than tolerance_ft in height and tolerance_kn in speed on any ray, no further sample is submitted."""

    batch: int = Field(ge=5)
    tolerance_ft: Finite = Field(gt=0)
    tolerance_kn: Finite = Field(gt=0)


class MonteCarlo(Strict):
    """`samples` parameter sets drawn from `parameters`, after the nominal one: the `sample` dimension has
    samples + 1 members and sample 0 is the nominal set (coordinate `sample_is_nominal`), the expansion point
    of the linearized band and the seed of every sample's chain; the quantiles leave it out."""

    samples: int = Field(ge=1, le=MAX_SAMPLES)
    seed: int = Field(default=0, ge=0)  # numpy's generators take seeds >= 0
    parameters: dict[str, Distribution] = Field(min_length=1)
    stop_when_stable: StopWhenStable | None = None

    @model_validator(mode="after")
    def _batches(self):
        s = self.stop_when_stable
        if s is not None and 2 * s.batch > self.samples:
            raise ValueError(f"stop_when_stable.batch: {s.batch} leaves fewer than two batches in {self.samples}"
                             f" samples (nothing to compare)")
        return self


class DelayRule(Strict):
    """Pilot delay by branch, as certification practice applies it: `upper_s` on the rays of the upper
    (high-hover) branch, kappa >= split_kappa_deg, `lower_s` below (the low-hover branch, near the ground,
    where the pilot is already acting). `basis` records where the numbers come from. The upper curve runs from
    the knee to the high hover, so the split belongs just below the knee ray (the certification specs: -50 deg);
    the reference search finds the high hover at the upper delay and h_c at the lower (model/ocp/reference.py)."""

    upper_s: Finite = 1.0
    lower_s: Finite = 0.0
    split_kappa_deg: Finite = Field(default=0.0, ge=-90.0, le=90.0)
    basis: str = Field(default="civil: 1 s on the upper branch, none on the lower (military practice: 2 s)",
                       min_length=1)

    @field_validator("upper_s", "lower_s")
    @classmethod
    def _delays(cls, v):
        _within([v], "delay_s")
        return v

    def delay_s(self, kappa_deg: float) -> float:
        return self.upper_s if kappa_deg >= self.split_kappa_deg else self.lower_s


class Problem(Strict):
    """Options of the boundary-point problem shared by every point of the sweep."""

    delay_nodes: int = Field(default=4, ge=2, le=MAX_NODES)
    delay_rule: DelayRule | None = None  # the delay per ray by branch (then axes.delay_s stays [0])
    nacelle_at_failure_deg: Finite | Literal["free"] = 90.0
    constant_nacelle: bool = False
    rate_scale: Finite = 1.0
    tf_max_s: Finite = 30.0

    @field_validator("nacelle_at_failure_deg")
    @classmethod
    def _nacelle(cls, v):
        _within([v] if isinstance(v, float) else [], "nacelle_deg")
        return v

    @field_validator("rate_scale")
    @classmethod
    def _rate_scale(cls, v):
        _within([v], "rate_scale")
        return v

    @field_validator("tf_max_s")
    @classmethod
    def _tf_max(cls, v):
        _within([v], "tf_max_s")
        return v



class Solver(Strict):
    """How hard each point is tried (model.ocp.solve.PointOptions and the IPOPT caps)."""

    refine: bool = True
    max_nodes: int = Field(default=41, ge=0, le=81)  # below the nodes axis: may cluster, never add nodes
    multistart: bool = True
    exhaustive: bool = False
    coarse_first: bool = True
    tf_guesses_s: list[Finite] = Field(default=[2.0, 4.0, 8.0, 16.0], min_length=1)
    # Every point: warm starts from each solved neighbour and every cold start, the lowest verified kept. Off by
    # default: the margin check (below) catches a point on a worse branch (a safe start just inside it) and solves
    # it again from that landing; on Figs. 4 and 7 the branch search changed no answer by 0.1 ft and cost 2-3x
    # (docs/measurements.md, issue 18).
    branch_search: bool = False
    # After the sweep back, each verified point solved again on 2N-1 nodes: flags answers that move > 2 %.
    mesh_check: bool = False
    # Each verified point checked against the landing margin just inside (unsafe) and just outside (safe) the
    # boundary, solved again from the margin's safe landing where it is not on the boundary (not_boundary).
    margin_check: bool = True
    max_iter: int = Field(default=500, ge=1)
    max_wall_time_s: Finite = Field(default=60.0, gt=0)  # a point's total over its attempts (and each IPOPT call's)

    @field_validator("tf_guesses_s")
    @classmethod
    def _tf_guesses(cls, v):
        _within(v, "tf_guess_s")
        return v



class Continuation(Strict):
    """Where each chain along kappa starts (the nearest kappa of the axis); it then runs outward both ways,
    `points_per_task` consecutive points to a task (a crash loses at most the tasks in flight)."""

    start_kappa_deg: Finite = Field(default=40.0, ge=-90.0, le=90.0)
    points_per_task: int = Field(default=6, ge=1, le=1000)  # consecutive points of a branch solved in one task
    # After the outward passes, each chain is swept back both ways (every point warm from each neighbour) until
    # no point improves; points still failing then start from their verified neighbours in weight.
    sweep_back: bool = True
    weight_rescue: bool = True
    # Chains beyond the nominal ones are submitted while fewer than this many points are in flight, topped up
    # as they finish: the client's memory and the scheduler's graph do not grow with the number of samples.
    max_points_in_flight: int = Field(default=512, ge=1)



class Trim(Strict):
    speeds_kn: list[Finite] = Field(default=[0.0, 20.0, 40.0, 60.0], min_length=1)

    @field_validator("speeds_kn")
    @classmethod
    def _speeds(cls, v):
        _within(v, "speed_kn")
        return v



class AmbientSpec(Strict):
    """The air every point of the sweep flies in: pressure altitude and outside air temperature (or its
    deviation from ISA; neither: the ISA day). model/atmosphere.py turns it into density and engine power."""

    pressure_altitude_ft: Finite = 0.0
    oat_c: Finite | None = None
    isa_dev_c: Finite | None = None

    @model_validator(mode="after")
    def _physical(self):
        if self.oat_c is not None and self.isa_dev_c is not None:
            raise ValueError("oat_c and isa_dev_c: give one (the other follows from the pressure altitude)")
        try:
            self.state()
        except AmbientError as exc:
            raise ValueError(str(exc)) from None
        return self

    def state(self) -> Ambient:
        return Ambient.from_options(self.pressure_altitude_ft, self.oat_c, self.isa_dev_c)


class SweepSpec(Strict):
    name: str = Field(min_length=1)
    description: str = ""
    vehicle: str | None = None  # path of the vehicle file, relative to the spec file; default configs/xv15.yaml
    overrides: dict[str, Finite] = Field(default_factory=dict)
    axes: Axes
    reference: Reference = Reference()
    perturbations: dict[str, list[Finite]] | None = None
    monte_carlo: MonteCarlo | None = None
    problem: Problem = Problem()
    solver: Solver = Solver()
    continuation: Continuation = Continuation()
    trim: Trim = Trim()
    max_points: int = Field(default=DEFAULT_MAX_POINTS, ge=1, le=HARD_MAX_POINTS)
    # Every verified point also gets its first-order sensitivities to every vehicle parameter, from the
    # solution's multipliers (model/ocp/sensitivity.py): dh0_dp, dV0_dp, elasticities in the store.
    sensitivities: bool = False
    # Not sea level on a standard day: every point's density and one-engine power from model/atmosphere.py.
    ambient: AmbientSpec | None = None


    @model_validator(mode="after")
    def _variants(self):
        if self.perturbations is not None and self.monte_carlo is not None:
            raise ValueError("perturbations and monte_carlo: choose one per sweep")
        if self.perturbations == {}:
            raise ValueError("perturbations: empty (name at least one parameter, or leave the key out)")
        for name, values in (self.perturbations or {}).items():
            if not values:
                raise ValueError(f"perturbations.{name}: empty axis")
        if self.problem.delay_rule is not None and self.axes.delay_s != [0.0]:
            raise ValueError("problem.delay_rule: sets the delay per ray; leave axes.delay_s out (or [0])")
        if self.axes.is_field:
            used = [name for name, given in (("perturbations", self.perturbations is not None),
                                             ("monte_carlo", self.monte_carlo is not None),
                                             ("problem.delay_rule", self.problem.delay_rule is not None),
                                             ("sensitivities", self.sensitivities)) if given]
            if used:
                raise ValueError(f"{used[0]}: not for a margin field (axes speed_kn x height_ft); sweep rays instead")
        if self.ambient is not None and self.axes.ambient_dims():
            raise ValueError("ambient: not with the ambient axes (axes.pressure_altitude_ft, oat_c, isa_dev_c);"
                             " give the fixed values as one-value axes")
        return self

    def ambient_states(self) -> dict[tuple[int, ...], Ambient]:
        """The ambient state per index of the ambient axes ({(): state} without axes; None: sea level, as the
        paper, untouched)."""
        if self.ambient is not None:
            return {(): self.ambient.state()}
        return self.axes.ambient_states({}) if self.axes.ambient_dims() else {(): None}

    def vehicle_path(self, spec_path: Path) -> Path:
        return VEHICLE_CONFIG if self.vehicle is None else (spec_path.parent / self.vehicle).resolve()


def load_spec(path: Path | str) -> SweepSpec:
    """Read and validate a sweep file; every problem raises SpecError with the file and the offending key."""
    return load_validated(path, SweepSpec, "sweep file", "a mapping of sweep settings")




def grid_size(spec: SweepSpec) -> int:
    """Points of the grid (cases x weights x omega_min x delays x nodes x variants x kappas)."""
    a = spec.axes
    ambient = math.prod(len(getattr(a, d)) for d in a.ambient_dims())
    variants = (1 + sum(len(v) for v in spec.perturbations.values()) if spec.perturbations
                else spec.monte_carlo.samples + 1 if spec.monte_carlo else 1)  # the nominal member first
    starts = len(a.speeds()) * len(a.heights()) if a.is_field else len(a.kappas())
    return math.prod((len(a.case), len(a.weight_lb), len(a.omega_min), len(a.delay_s), len(a.nodes), ambient,
                      variants, starts))
