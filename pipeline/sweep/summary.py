"""What a sweep run did (the closing summary, its one-line log form) and what `hv sweep --fail-on` counts."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from pipeline.analysis.quality import QUALITY_FLAGS
from pipeline.store.schema import FAILED, FLAGS


@dataclass
class SweepSummary:
    """What a run did. counts: statuses over the whole store after the run; computed: of this run's solves."""

    store: str
    points: int
    reused: int
    computed: int
    counts: dict[str, int]
    computed_counts: dict[str, int]
    trims: int
    wall_s: float
    solve_s: float
    build_s: float
    workers: int
    parallel_efficiency: float  # the work done (solves, builds, reference searches, checks) / (wall x worker threads)
    dashboard: str = ""
    created_store: bool = False
    failures: list[dict] = field(default_factory=list)
    quality: dict[str, int] = field(default_factory=dict)  # points carrying each quality flag (analysis/quality.py)
    improved: int = 0  # points the sweep back improved (a margin field: the pass across)
    across_tried: int = -1  # a margin field: starts the pass across solved again (-1: a ray sweep)
    rescued: int = 0  # failed points solved from a neighbour in weight
    references: int = 0  # reference searches run
    stale: int = 0  # stored results whose hash no longer matched (solved again)
    finished: str = ""  # UTC, ISO 8601
    startup_s: float = 0.0  # starting the cluster before the run (set by `hv sweep`; not in wall_s)
    stopped_early: dict = field(default_factory=dict)  # monte_carlo.stop_when_stable: where and why it stopped
    reference_s: float = 0.0  # the reference searches' summed worker time
    check_s: float = 0.0  # the margins either side of the points and the sweeps back, summed worker time
    # The wall time split on the client's clock (pipeline/sweep/run.py wall_phases): setup_s, reference_search_s,
    # solves_s, writing_s; they add up to wall_s. Empty where the run did not time them (a margin field).
    phases: dict[str, float] = field(default_factory=dict)
    # The wall time until the last result was stored: what the store's `runs` record says (it is written before
    # the run ends), and so what the one-line summary says too, in the log and in the record alike.
    recorded_wall_s: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        """The run in one line, for logs (`hv sweep --one-line`, the store's `runs` record)."""
        startup = f" (+{self.startup_s:.1f} s starting the cluster)" if self.startup_s > 0 else ""
        return (f"{self.finished} {self.store}: {self.stale} stale, {self.reused} reused, {self.computed} solved, "
                f"{len(self.failures)} failed in {self.line_wall_s:.1f} s{startup}")

    @property
    def line_wall_s(self) -> float:
        return self.wall_s if self.recorded_wall_s is None else self.recorded_wall_s

    def text(self) -> str:
        """The closing summary: each count once, with what it means; the wall time split into its parts; the
        work done against the time the worker threads had."""
        counts = ", ".join(f"{v} {k}" for k, v in self.counts.items() if v) or "none"
        flags = ", ".join(f"{v} {k}" + (" (another start beat the chain's first answer)" if k == "improved" else "")
                          for k, v in self.quality.items() if v) or "none"
        lines = [f"{self.store}: {plural(self.points, 'point')}: {self.computed} solved by this run,"
                 f" {self.reused} reused from the store" + (f" ({self.stale} of the solved were stale)"
                                                              if self.stale else ""),
                 f"  status of every point now: {counts}",
                 f"  quality flags (a point may have several; docs/sweeps.md): {flags}",
                 (f"  {plural(self.references, 'reference search', 'reference searches')},"
                  f" {plural(self.trims, 'trim')}; the sweep back improved {plural(self.improved, 'point')},"
                  f" the rescue in weight solved {plural(self.rescued, 'failed point')}") if self.across_tried < 0
                 else (f"  the pass across solved {plural(self.across_tried, 'unsafe start')} next to safe ones again"
                       f" from their landings: {plural(self.improved, 'margin')} lowered")]
        if self.phases:
            p = self.phases
            lines.append(f"  wall {self.wall_s:.1f} s: setup {p['setup_s']:.1f} s, reference search"
                         f" {p['reference_search_s']:.1f} s, solves {p['solves_s']:.1f} s,"
                         f" writing {p['writing_s']:.1f} s")
        else:
            lines.append(f"  wall {self.wall_s:.1f} s")
        work = self.solve_s + self.build_s + self.reference_s + self.check_s
        lines.append(f"  work {work:.1f} s on {plural(self.workers, 'worker thread')} (solves {self.solve_s:.1f} s,"
                     f" solver builds {self.build_s:.1f} s, reference searches {self.reference_s:.1f} s,"
                     f" margin checks and sweeps back {self.check_s:.1f} s):"
                     f" {100 * self.parallel_efficiency:.0f} % of the time they had")
        if self.stopped_early:
            lines.append(f"  stopped early: the band was stable after {self.stopped_early['samples']} samples"
                         f" ({self.stopped_early['not_submitted']} samples not submitted)")
        return "\n".join(lines)


def plural(n: int, one: str, many: str | None = None) -> str:
    """'1 point', '2 points' (or the given plural)."""
    return f"{n} {one if n == 1 else (many or one + 's')}"


# What `hv sweep --fail-on` names: a status, 'failed' (every status without an answer: pipeline/store/schema.py's
# FAILED), or a quality flag (pipeline/analysis/quality.py).
FAIL_ON_CATEGORIES = {"failed": FAILED}


def parse_fail_on(text: str) -> tuple[str, ...]:
    """The names of a --fail-on list; ValueError naming the first unknown one."""
    names = tuple(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    known = tuple(dict.fromkeys((*FLAGS, *FAIL_ON_CATEGORIES, *QUALITY_FLAGS)))
    for name in names:
        if name not in known:
            raise ValueError(f"'{name}' is no status, category or quality flag (one of: {', '.join(known)})")
    if not names:
        raise ValueError("empty list")
    return names


def fail_on_hits(summary: SweepSummary, names: tuple[str, ...]) -> dict[str, int]:
    """How many points of the store (after the run) carry each named status, category or flag; only those > 0."""
    out = {}
    for name in names:
        if name in FAIL_ON_CATEGORIES:
            count = sum(summary.counts.get(s, 0) for s in FAIL_ON_CATEGORIES[name])
        elif name in FLAGS:
            count = summary.counts.get(name, 0)
        else:
            count = summary.quality.get(name, 0)
        if count:
            out[name] = count
    return out
