"""One run's futures graph: reference searches, chains in segments along kappa, sweeps back, rescues in weight,
and the typed bookkeeping that ties each future to the points it solves."""

from __future__ import annotations

import time
import uuid
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from distributed import Client, Future, as_completed

from model.ocp.reference import ReferencePoint
from model.ocp.result import PointResult, WarmStart
from pipeline import kill_at
from pipeline.analysis import bands as uncertainty
from pipeline.store.labels import StartLabel
from pipeline.store.schema import ANSWERED, BOUNDARY, CODE, FLAGS, REFERENCE_CODE, REFERENCE_FLAGS
from pipeline.sweep.grid import Chain, Grid
from pipeline.sweep.tasks import (
    PointOutput,
    StoredPoint,
    reference_task,
    solve_segment,
    solve_task,
    sweep_back,
    trim_task,
)
from pipeline.sweep.warm import read_warm

Index = tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Stored:
    """A reused point: its neighbours start from the solution the store holds."""

    index: Index


# What a point's neighbours start from: the future of the segment that solves it, or its stored solution.
Handle = Future | Stored


@dataclass(slots=True)
class Segment:
    """A task solving consecutive points of one branch of a chain, each warm-started from the one before."""

    indices: list[Index]
    prev: Index | None  # the point its first point starts from (None: the chain's root, a nominal chain)
    upstream: Future | None  # that point's segment, when this run solves it (a resubmission starts from it)
    label: str  # the start of its first point: "nominal" (a seed chain's root) or "prev"
    chain: Chain


@dataclass(slots=True)
class Tally:
    """What the run did, for the summary."""

    solve_s: float = 0.0
    build_s: float = 0.0
    check_s: float = 0.0  # the margins either side of each point and the sweeps back (their trials, mesh checks)
    trims: int = 0
    improved: int = 0
    rescued: int = 0
    references: int = 0
    reference_s: float = 0.0  # the reference searches' summed worker time
    # When the last reference search arrived: (perf_counter, the writer's busy_s then); None: none arrived.
    references_done: tuple[float, float] | None = None


@dataclass(slots=True)
class EarlyStop:
    """monte_carlo.stop_when_stable: samples complete in order, the band at each batch, where the run stopped."""

    rule: object  # the spec's stop_when_stable (batch, tolerance_ft, tolerance_kn)
    chains_left: Counter  # sample -> its chains not yet complete
    done_prefix: int = 0  # samples 1..done_prefix have every point arrived (or reused)
    band: uncertainty.GrowingBand | None = None  # the band so far, each sample read from the store once
    checked: list = field(default_factory=list)  # (samples, band) at each batch boundary
    stopped: dict = field(default_factory=dict)


# Dask's task priorities (higher runs first among the tasks that are ready; the segments of the chains have 0), by
# how much of the run waits on a task. A reference search heads its diagram's whole chain; a sweep back ends one
# (1-2 s each on fig4_oei, with the mesh checks) and, queued behind every segment submitted before it, the sweeps
# back all ran last, four of them on two workers. In submission order a worker that finished a search took that
# diagram's segments before the next diagram's search, which then started late: fig4_oei's 15,000 lb search 5.2 s
# into the run (docs/measurements.md, session 21). The order in which tasks run changes no stored number: each
# chain is the same sequence of solves whenever it runs.
REFERENCE_PRIORITY = 2
SWEEP_BACK_PRIORITY = 1
TRIM_PRIORITY = 2  # 10 ms each: at the start, never behind the last chain


def rescue_can_change(grid: Grid) -> bool:
    """Whether the rescue in weight may change a chain after its sweep back: it is on and there is a neighbour in
    weight to start from."""
    return grid.spec.continuation.weight_rescue and len(grid.coords["weight_lb"]) > 1


def complete_chains(grid: Grid, state) -> set[Index]:
    """The heads of the chains a run completed (every point flagged `swept_back`): the only ones a later run
    reuses. A chain killed before it was complete (a point unflagged: not yet arrived, its sweep back not in,
    the flags half written) is solved again whole, so that its answers are those of an uninterrupted run; its
    stored points are not even warm starts. Where the rescue in weight may change chains, it couples those of
    one weight group (every coordinate but weight and kappa): a chain is complete only with all of its group."""
    flagged = {c.head for c in grid.chains if all(state.swept_back[i] for i in c.in_kappa_order())}
    if not rescue_can_change(grid):
        return flagged
    w = grid.dims.index("weight_lb")
    groups: dict[Index, set[Index]] = {}
    for c in grid.chains:
        groups.setdefault(c.head[:w] + c.head[w + 1:], set()).add(c.head)
    return {h for h in flagged if groups[h[:w] + h[w + 1:]] <= flagged}


class ChainGraph:
    """One run's graph and its bookkeeping: references, chains in segments, sweeps back, rescues in weight."""

    def __init__(self, grid: Grid, store_path: Path, client: Client, state, reusable: set[Index], force: bool,
                 bar):
        self.grid, self.store_path, self.client, self.state = grid, store_path, client, state
        self.reusable, self.force, self.bar = reusable, force, bar
        self.run_id = uuid.uuid4().hex[:8]
        self.writer = None
        self.tally = Tally()
        self.per_task = grid.spec.continuation.points_per_task
        self.constant_nacelle = grid.spec.problem.constant_nacelle
        self.segments: dict[Future, Segment] = {}
        self.handles: dict[Index, Handle] = {}
        self.dead: set[Future] = set()  # segments whose worker died (their own fault, or an upstream's)
        # chain head -> its reference: a future of the search, the stored ReferencePoint, or None (fixed h_c)
        self.references: dict[Index, Future | ReferencePoint | None] = {}
        self.ref_futures: dict[Future, object] = {}  # future -> ReferenceJob
        self.backs: dict[Future, Chain] = {}  # sweeps back in flight
        self.trims: dict[Future, object] = {}  # future -> TrimJob
        self.latest: dict[Index, PointOutput | _Written] = {}  # each point's newest output of this run
        self.computed_points: set[Index] = set()
        self.waiting: dict[Index, set[Index]] = {}  # chain head -> points still to arrive before its sweep back
        self.chain_of = {i: c for c in grid.chains for i in c.in_kappa_order()}
        self.queue = None
        self.messages: dict[Index, str] = {}
        # Bounded memory: chains beyond the nominal ones wait here and are submitted in a window of points in
        # flight; without a sweep back nothing later needs a written point's trajectory or solution (a rescue in
        # weight reads its neighbour back from the store), so only a slim record of it is kept.
        self.window = grid.spec.continuation.max_points_in_flight
        self.keep_outputs = grid.spec.continuation.sweep_back
        self.pending: deque[Chain] = deque()
        self.in_flight = 0
        self.roots = {c.root for c in grid.chains if c.root is not None}  # seed chains later submitted
        self._root_seed: dict[Index, Future] = {}
        # Chains the rescue in weight may still change (a point unanswered after the sweep back): flagged
        # complete only once the rescue has ended (rescue_in_weight). A kill between their flags leaves a weight
        # group part flagged, and complete_chains reuses a group only whole.
        self.rescue_pending: dict[Index, Chain] = {}
        self.rescues = rescue_can_change(grid)
        self.sample_axis = len(grid.dims) - 2 if grid.variant_dim == "sample" else None
        mc = grid.spec.monte_carlo
        self.early = EarlyStop(mc.stop_when_stable if mc is not None else None,
                               Counter(c.head[self.sample_axis] for c in grid.chains) if self.sample_axis
                               else Counter(), band=uncertainty.GrowingBand(store_path))

    # Submission ---------------------------------------------------------------------------------------------
    def reference_of(self, chain: Chain):
        """The chain's reference: None (fixed h_c), a future of the search, or the stored search result."""
        job = chain.reference
        if job is None:
            return None
        if job.index in self.references:
            return self.references[job.index]
        st = self.state
        if (not self.force and st is not None and st.reference_hash[job.index] == np.uint64(job.reference_hash)
                and st.reference_status[job.index] not in (REFERENCE_CODE["not_run"], REFERENCE_CODE["crashed"],
                                                       REFERENCE_CODE["unresolved"])):
            ref = ReferencePoint(REFERENCE_FLAGS[st.reference_status[job.index]], float(st.h_c_ft[job.index]),
                                 float(st.V_c_kn[job.index]), float(st.h_low_ft[job.index]),
                                 float(st.h_high_ft[job.index]), bool(st.h_high_open[job.index]))
        else:
            ref = self.client.submit(reference_task, job, pure=False, priority=REFERENCE_PRIORITY,
                                     key=f"hv-reference-{self.run_id}-{'-'.join(map(str, job.index))}")
            self.ref_futures[ref] = job
        self.references[job.index] = ref
        return ref

    def read_warm(self, index: Index) -> WarmStart | None:
        """A stored point's solution as a warm start for this sweep's NLP (its sink-rate axes decide its size)."""
        return read_warm(self.store_path, index, self.constant_nacelle, self.grid.earth_sink)

    def upstream_of(self, prev):
        if prev is None:
            return None
        h = self.handles[prev]
        if isinstance(h, Stored):
            if prev in self.roots:
                return self.root_seed(prev)
            return self.read_warm(h.index)  # a reused neighbour's solution
        return h

    def root_seed(self, root: Index) -> Future:
        """What the chains of a reused nominal start are seeded from: its first solve, solved again (once per
        run, never written). Not the stored answer: that is the answer after its chain's sweep back, without the
        families a branch search hands on, and an uninterrupted run seeds them from the first solve (issue 22,
        item 2: a resume must store what an uninterrupted run stores)."""
        if root not in self._root_seed:
            nominal = self.chain_of[root]
            self._root_seed[root] = self.client.submit(
                solve_segment, (self.grid.jobs[root],), None, self.reference_of(nominal), "nominal", pure=False,
                key=f"hv-seed-{self.run_id}-{'-'.join(map(str, root))}")
        return self._root_seed[root]

    def submit(self, indices: list, prev, chain: Chain, label: str, tag: str = ""):
        upstream = self.upstream_of(prev)
        if isinstance(upstream, Future) and upstream in self.dead:  # its upstream died: start cold
            upstream = None
        fut = self.client.submit(solve_segment, tuple(self.grid.jobs[i] for i in indices), upstream,
                                 self.reference_of(chain), label, pure=False,
                                 key=f"hv-points-{self.run_id}{tag}-{'-'.join(map(str, indices[0]))}-{len(indices)}")
        self.segments[fut] = Segment(indices, prev, upstream if isinstance(upstream, Future) else None, label, chain)
        self.in_flight += len(indices)
        for i in indices:
            self.handles[i] = fut
        if self.queue is not None:
            self.queue.add(fut)
        return fut

    def walk(self, points: list, prev, chain: Chain, label: str) -> None:
        """Submit a branch (the points after `prev`) as segments, stepping over reused points."""
        run: list = []
        for idx in points:
            if idx in self.reusable:
                if run:
                    self.submit(run, prev, chain, label)
                    prev, label = run[-1], "prev"
                    run = []
                self.handles[idx] = Stored(idx)
                prev, label = idx, "prev"
                continue
            run.append(idx)
            if len(run) == self.per_task:
                self.submit(run, prev, chain, label)
                prev, label, run = run[-1], "prev", []
        if run:
            self.submit(run, prev, chain, label)

    def submit_all(self) -> None:
        """The nominal chains (they seed the others) and the trims now; the other chains in sample order as
        the window allows (`top_up`)."""
        grid = self.grid
        for chain in grid.chains:
            if chain.root is None:
                self.submit_chain(chain)
            else:
                self.pending.append(chain)
        if self.sample_axis is not None:
            self.pending = deque(sorted(self.pending, key=lambda c: (c.head[self.sample_axis], c.head)))
        st = self.state
        self.trims = {self.client.submit(trim_task, t, key=f"hv-trim-{self.run_id}-{'-'.join(map(str, t.index))}",
                                         pure=False, priority=TRIM_PRIORITY): t
                      for t in grid.trims
                      if self.force or st is None or st.trim_hash[t.index] != np.uint64(t.trim_hash)}

    def submit_chain(self, chain: Chain) -> None:
        todo = [i for i in chain.in_kappa_order() if i not in self.reusable]
        self.waiting[chain.head] = set(todo)
        self.walk([chain.start], chain.root, chain, "nominal")
        for branch in (chain.up, chain.down):
            self.walk(branch, chain.start, chain, "prev")
        if not todo:
            self.chain_done(chain)

    def top_up(self) -> None:
        """Submit waiting chains while fewer than `max_points_in_flight` points are in flight."""
        while self.pending and self.in_flight < self.window and not self.early.stopped:
            self.submit_chain(self.pending.popleft())

    def chain_done(self, chain: Chain) -> None:
        """Every point of the chain has arrived (or was reused): its sweep back, then the bookkeeping of a
        sample (the early stop is judged at each batch of samples complete in order)."""
        self.waiting.pop(chain.head, None)
        if not self.maybe_sweep_back(chain):
            self.complete(chain)
        if not self.keep_outputs:
            for i in chain.in_kappa_order():
                if i not in self.roots:
                    self.handles.pop(i, None)
        if self.sample_axis is None:
            return
        early = self.early
        early.chains_left[chain.head[self.sample_axis]] -= 1
        n = len(self.grid.variants) - 1
        while early.done_prefix < n and early.chains_left[early.done_prefix + 1] == 0:
            early.done_prefix += 1
            if early.rule is not None and early.done_prefix % early.rule.batch == 0 and not early.stopped:
                self.judge_stability(early.done_prefix)

    def judge_stability(self, samples: int) -> None:
        """monte_carlo.stop_when_stable: the band of the first `samples` draws against the batch before."""
        early, rule = self.early, self.early.rule
        self.writer.flush()
        band = early.band.band_of_first(samples)
        early.checked.append((samples, band))
        if len(early.checked) < 2:
            return
        move_ft, move_kn = uncertainty.band_moves(early.checked[-2][1], band)
        if move_ft <= rule.tolerance_ft and move_kn <= rule.tolerance_kn:
            not_submitted = len({c.head[self.sample_axis] for c in self.pending})
            early.stopped = {"samples": samples, "compared_with": early.checked[-2][0], "move_ft": move_ft,
                             "move_kn": move_kn, "tolerance_ft": rule.tolerance_ft,
                             "tolerance_kn": rule.tolerance_kn, "not_submitted": not_submitted}
            self.pending.clear()

    def maybe_sweep_back(self, chain: Chain) -> bool:
        """Once every point of a chain has arrived: sweep it back (unless it has nothing new and was swept).
        Whether a sweep back was submitted."""
        spec = self.grid.spec
        order = chain.in_kappa_order()
        fresh = [i for i in order if i in self.latest]
        if not spec.continuation.sweep_back:
            return False
        if not fresh and self.state is not None and all(self.state.swept_back[i] for i in order):
            return False
        parts = [self.latest.get(i) or self.stored_point(i) for i in order]
        fut = self.client.submit(sweep_back, tuple(self.grid.jobs[i] for i in order), parts,
                                 self.reference_value(chain), chain.start, 6, spec.solver.mesh_check, pure=False,
                                 priority=SWEEP_BACK_PRIORITY,
                                 key=f"hv-back-{self.run_id}-{'-'.join(map(str, chain.head))}-{len(self.backs)}")
        self.backs[fut] = chain
        if self.queue is not None:
            self.queue.add(fut)
        return True

    def complete(self, chain: Chain) -> None:
        """The chain is complete: its points flagged `swept_back`, the flag a later run reuses a chain by
        (pipeline/sweep/run.py, complete_chains). Until then its points are provisional: a run killed before
        this solves the chain again whole, as an uninterrupted run would have. A chain the rescue in weight may
        still change waits for the rescue's end."""
        order = chain.in_kappa_order()
        if self.rescues and any(self.status_of(i) not in ANSWERED for i in order):
            self.rescue_pending[chain.head] = chain
            return
        unflagged = [i for i in order if not self.flagged(i)]
        if unflagged:  # a chain reused whole is flagged already (and may come before the writer exists)
            self.writer.mark_swept_back(unflagged)

    def status_of(self, idx) -> str:
        out = self.latest.get(idx)
        return out.result.status if out is not None else FLAGS[self.state.status[idx]]

    def flagged(self, idx) -> bool:
        """Whether the point's flag is already 1 in the store (then it need not be written again)."""
        out = self.latest.get(idx)
        if out is not None:
            return bool(out.swept_back)
        return self.state is not None and bool(self.state.swept_back[idx])

    def reference_value(self, chain: Chain):
        ref = self.reference_of(chain)
        return ref.result() if isinstance(ref, Future) else ref

    def stored_point(self, idx) -> StoredPoint:
        st = self.state
        status = FLAGS[st.status[idx]]
        warm = self.read_warm(idx) if status == "verified" else None
        return StoredPoint(idx, status, float(st.rho[idx]), warm)

    # Collection ---------------------------------------------------------------------------------------------
    def collect(self) -> None:
        futures = list(self.ref_futures) + list(self.segments) + list(self.trims) + list(self.backs)
        if not futures:  # nothing to solve: an on-demand cluster stays unstarted (pipeline/sweep/cluster.py)
            return
        # The client's own loop: as_completed would otherwise look for a default client (there may be none).
        self.queue = as_completed(futures, loop=self.client.loop)
        for fut in self.queue:
            if fut in self.trims:
                if fut.status == "finished":
                    self.writer.write_trim(fut.result())
                    self.tally.trims += 1
            elif fut in self.ref_futures:
                self.ref_futures.pop(fut)
                if fut.status == "finished":
                    out = fut.result()
                    self.writer.write_reference(out)
                    kill_at.reached("reference")  # tests only
                    self.tally.references += 1
                    self.tally.reference_s += out.seconds
                    self.tally.references_done = (time.perf_counter(), self.writer.busy_s)
                    if out.message:
                        self.messages[out.index] = out.message
            elif fut in self.backs:
                chain = self.backs.pop(fut)
                if fut.status == "finished":
                    outs = fut.result()
                    self.tally.improved += sum(o.result.improved and StartLabel.parse(o.result.start).pass_ is not None
                                              for o in outs)
                    self.tally.check_s += sum(o.back_s for o in outs)
                    for out in outs:
                        self.write(out, count=False)
                    kill_at.reached("back")  # tests only: the sweep back journalled, the chain not complete
                    self.complete(chain)
            else:
                self.collect_segment(fut)

    def collect_segment(self, fut) -> None:
        seg = self.segments.pop(fut)
        indices, prev, upstream, label, chain = seg.indices, seg.prev, seg.upstream, seg.label, seg.chain
        if fut.status == "finished":
            outputs = fut.result()
        elif upstream is not None and upstream in self.dead:
            # Collateral of a dead upstream segment (tasks never raise; a worker died): submitted again,
            # from the upstream's own resubmission if it had one, else cold.
            self.dead.add(fut)
            self.in_flight -= len(indices)
            self.submit(indices, prev, chain, label, tag=f"-retry{len(self.dead)}")
            return
        else:  # its own worker process died, repeatedly (the scheduler retries elsewhere first)
            self.dead.add(fut)
            message = f"{type(fut.exception()).__name__}: {fut.exception()}".splitlines()[0]
            outputs = [PointOutput(i, self.grid.jobs[i].point_hash, PointResult(status="crashed"), None, "", message)
                       for i in indices]
        self.in_flight -= len(indices)
        for out in outputs:
            self.write(out)
            self.bar.update(out.result.status)
            kill_at.reached("point")  # tests only
        if fut not in self.dead and not self.roots.intersection(indices):  # a root seeds chains not yet submitted
            fut.release()
        waiting = self.waiting[chain.head]
        waiting.difference_update(indices)
        if not waiting:
            self.chain_done(chain)
        self.top_up()

    def write(self, out: PointOutput, count: bool = True) -> None:
        self.writer.write_point(out)
        self.latest[out.index] = out if self.keep_outputs else _slim(out)
        if count:
            self.computed_points.add(out.index)
            self.tally.solve_s += out.result.solve_s
            self.tally.build_s += out.result.build_s
            self.tally.check_s += out.result.check_s
        if out.message:
            self.messages[out.index] = out.message

    def rescue_in_weight(self) -> None:
        """Points of this run that found no answer, started from their nearest verified neighbour in weight (same
        kappa and other coordinates), round after round while any is rescued; rescued chains are swept back.
        Then the chains that waited for it are complete."""
        self._rescue_rounds()
        for chain in self.rescue_pending.values():
            unflagged = [i for i in chain.in_kappa_order() if not self.flagged(i)]
            if unflagged:
                self.writer.mark_swept_back(unflagged)
        self.rescue_pending.clear()

    def _rescue_rounds(self) -> None:
        w_axis = self.grid.dims.index("weight_lb")
        n_w = len(self.grid.coords["weight_lb"])
        for _ in range(max(n_w - 1, 0)):
            self.writer.flush()  # every source is read back from the store (weight_neighbour)
            failed = [i for i in sorted(self.computed_points)
                      if self.latest[i].result.status not in ANSWERED]
            if not failed:
                return
            futures = {}
            for idx in failed:
                source = self.weight_neighbour(idx, w_axis, n_w)
                if source is None:
                    continue
                chain = self.chain_of[idx]
                fut = self.client.submit(solve_task, self.grid.jobs[idx], source, "weight",
                                         self.reference_value(chain), pure=False,
                                         key=f"hv-rescue-{self.run_id}-{'-'.join(map(str, idx))}-{len(futures)}")
                futures[fut] = idx
            rescued_chains = {}
            for fut in as_completed(list(futures), loop=self.client.loop):
                if fut.status != "finished":
                    continue
                out = fut.result()
                if out.result.status in BOUNDARY:
                    self.tally.rescued += 1
                    self.write(out, count=False)
                    chain = self.chain_of[out.index]
                    rescued_chains[chain.head] = chain
            if not rescued_chains:
                return
            for chain in rescued_chains.values():
                self.maybe_sweep_back(chain)
            backs = list(self.backs)
            self.queue = as_completed(backs, loop=self.client.loop)
            for fut in self.queue:
                chain = self.backs.pop(fut)
                if fut.status == "finished":
                    for out in fut.result():
                        self.write(out, count=False)

    def weight_neighbour(self, idx, w_axis: int, n_w: int):
        """The verified solution nearest in weight at the same kappa and other coordinates (this run's or stored),
        always as the store holds it (its solution, no branch-search families): a resumed run, which finds some
        of them stored, then starts the rescue from exactly what an uninterrupted run starts it from."""
        for step in range(1, n_w):
            for j in (idx[w_axis] - step, idx[w_axis] + step):
                if not 0 <= j < n_w:
                    continue
                other = idx[:w_axis] + (j,) + idx[w_axis + 1:]
                out = self.latest.get(other)
                if out is not None and out.result.status == "verified":
                    warm = self.read_warm(other)
                    return StoredPoint(other, "verified", float(out.result.rho), warm) if warm is not None else None
                if out is None and self.state is not None and self.state.status[other] == CODE["verified"]:
                    return self.stored_point(other)
        return None

    def failure_list(self) -> list[dict]:
        out = []
        for idx in sorted(self.computed_points):
            r = self.latest[idx]
            if r.result.status not in ANSWERED:  # no_region is an answer, not a failure
                out.append({"status": r.result.status, "message": r.message, "worker": r.worker,
                            **{d: _coord(self.grid, d, i) for d, i in zip(self.grid.dims, idx)}})
        return out


@dataclass(slots=True)
class _Outcome:
    status: str
    rho: float
    improved: bool
    start: str = ""


@dataclass(slots=True)
class _Written:
    """What the run keeps of a written point it will not warm-start from (no trajectory, no solutions): the
    fields of a PointOutput its bookkeeping reads, in a few hundred bytes."""

    index: tuple
    result: _Outcome
    worker: str
    message: str
    swept_back: bool
    carry: None = None


def _slim(out: PointOutput) -> _Written:
    r = out.result
    return _Written(out.index, _Outcome(r.status, float(r.rho), bool(r.improved)), out.worker, out.message,
                    bool(out.swept_back))


def _coord(grid: Grid, dim: str, i: int):
    value = grid.coords[dim][i]
    return value.item() if isinstance(value, np.generic) else value
