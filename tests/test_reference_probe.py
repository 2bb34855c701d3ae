"""The reference search's warm start moved to the new height (predicted) and the probe of each end (_Scan.settle):
a check across a doubling converges in a few iterations to the same margin, and an end one chain of warm starts
found moves where another family of landings is safe inside it (issue 18)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from model.normalization import STATE_NAMES
from model.ocp.margin import _transcription, margin_structure
from model.ocp.problem import Structure
from model.ocp.reference import PREDICT_RATIO, Branch, Check, _Scan, find_reference, margin_check, predicted
from model.ocp.result import WarmStart
from model.params import load_vehicle
from pipeline.sweep.grid import build_grid
from pipeline.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
N11 = Structure(nodes=11)
H = STATE_NAMES.index("h")


def test_a_warm_start_from_far_away_is_moved_to_the_new_height():
    structure = margin_structure(N11)
    tr = _transcription(structure, True)  # HermiteSimpson's own layout, built
    rng = np.random.default_rng(0)
    w = rng.uniform(0.5, 1.5, tr.n_w)
    lam_x, lam_g = rng.normal(size=tr.n_w), rng.normal(size=len(tr.lbg))
    warm = WarmStart(structure, w.copy(), lam_x, lam_g)
    moved = predicted(warm, 100.0, 200.0)
    a, b = tr.unpack(w), tr.unpack(moved.w)
    assert np.allclose(b.X[H], 2.0 * a.X[H]) and np.allclose(b.Xm[H], 2.0 * a.Xm[H])
    assert b.tau_f == pytest.approx(math.sqrt(2.0) * a.tau_f)
    others = [k for k in range(len(STATE_NAMES)) if k != H]
    assert np.array_equal(b.X[others], a.X[others]) and np.array_equal(b.C, a.C) and b.e == a.e and b.rho == a.rho
    assert np.array_equal(warm.w, w)  # the neighbour's own solution is left as it was
    assert moved.lam_x is lam_x and moved.lam_g is lam_g
    assert predicted(warm, 100.0, 100.0 * PREDICT_RATIO) is warm  # a near neighbour is used as it is
    assert predicted(warm, 100.0, 100.0 / PREDICT_RATIO) is warm


@pytest.mark.solver
def test_a_check_across_a_doubling_is_cheaper_from_the_moved_start_and_gives_the_same_margin():
    v = load_vehicle().with_weight(14000)
    below = margin_check(v, "oei", 64.0, 0.0, N11)
    plain = margin_check(v, "oei", 128.0, 0.0, N11, near=(below,), cold=False)
    moved = margin_check(v, "oei", 128.0, 0.0, N11, near=(below,), cold=False, predict=True)
    assert plain.status == moved.status == "verified"
    assert moved.margin == pytest.approx(plain.margin, abs=1e-6)
    assert moved.iterations < plain.iterations


class _TwoFamilies(_Scan):
    """A line of starts with two families of landings (no solves): the chain follows one, whose end is at
    `chain_ft`; the probe's starts reach the other, with its end at `other_ft`. Above the high end (below the
    low end) a family is safe: m = (end - h) / 100 (high end), (h - end) / 100 (low end)."""

    def __init__(self, chain_ft: float, other_ft: float, high: bool):
        super().__init__(None, "oei", 0.0, Branch(N11, 0.0), {}, [], 300)
        self.chain_ft, self.other_ft, self.sign = chain_ft, other_ft, (1.0 if high else -1.0)
        self.found_other = False
        self.probed: list[float] = []

    def m(self, h: float, end: float) -> float:
        return self.sign * (end - h) / 100.0

    def _check(self, h: float, m: float) -> Check:
        return Check(h, 0.0, m <= 0, "verified", 5.0, m, WarmStart(N11, np.zeros(1), None, None))

    def __call__(self, h: float, cold: bool = True) -> Check:
        if h not in self.verdicts:  # after the probe found the other family, the chain follows it from there
            self.verdicts[h] = self._check(h, self.m(h, self.other_ft if self.found_other else self.chain_ft))
        return self.verdicts[h]

    def probe(self, h: float, heights: list[float]) -> Check:
        self.probed.append(h)
        c = self._check(h, min(self.m(h, self.other_ft), self.m(h, self.chain_ft)))
        self.found_other = self.found_other or c.safe
        self.verdicts[h] = c
        return c


@pytest.mark.parametrize("high", [True, False])
def test_an_end_moves_where_another_family_is_safe_inside_it(high):
    chain, other, unsafe = (220.0, 214.5, 128.0) if high else (10.0, 13.5, 64.0)
    scan = _TwoFamilies(chain, other, high)
    scan(unsafe)
    root = scan.root(256.0 if high else 4.0, unsafe, 1.0)
    assert root == pytest.approx(chain, abs=0.25)
    settled = scan.settle(root, unsafe, [4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0], 1.0)
    assert settled == pytest.approx(other, abs=0.25)
    assert len(scan.probed) == 2  # the probe that found the other family, then one inside the moved end
    # Where the probe finds nothing safe, the end stays.
    alone = _TwoFamilies(chain, chain + (5.0 if high else -5.0), high)
    alone(unsafe)
    root = alone.root(256.0 if high else 4.0, unsafe, 1.0)
    assert alone.settle(root, unsafe, [], 1.0) == root and len(alone.probed) == 1


@pytest.mark.solver
def test_a_high_end_lies_on_the_lower_family_and_no_safe_landing_lies_inside():
    """certification_oei's 14,000 lb diagram at 7,000 ft, ISA (civil delay rule): near its high end the margin has
    two families of landings, each safe where the other is not. The end lies on the lower one (307.4 ft), and no
    safe landing the search found lies inside the interval it reports. Which step finds that family depends on the
    last bits of the arithmetic: on the project's machine until 2026-12-25 the chain of warm starts ended at 315.5
    ft and its probe, a verified safe landing 1 ft inside, moved the end down (probe_shift_ft 8.1); on an AMD EPYC
    the same tree's chain lands on 307.46 ft itself (probe_shift_ft 0). The probe's own rule is tested without
    solves above (test_an_end_moves_where_another_family_is_safe_inside_it)."""
    spec = ROOT / "configs" / "sweeps" / "certification_oei.yaml"
    grid = build_grid(load_spec(spec), spec)
    job = next(c.reference for c in grid.chains
               if c.reference is not None and c.reference.index == (0, 2, 0, 0, 0, 3, 0))
    assert job.vehicle["weight_lb"] == 14000
    r = find_reference(job.vehicle, job.case, job.structure, job.options, job.search, job.delay_s, job.upper,
                       **job.conditions)
    assert r.status == "hover" and not r.open_top
    assert r.probe_shift_ft >= 0.0 and r.h_high_ft < 312.0
    upper = [c for c in r.checks if c.V_kn == 0.0 and c.warm is not None and c.warm.structure.delay_nodes > 0]
    assert not [c.h_ft for c in upper if c.safe and r.h_low_ft + 1.0 < c.h_ft < r.h_high_ft - 1.0]
    assert any(c.safe and r.h_high_ft - 1.5 <= c.h_ft <= r.h_high_ft + 1.0 for c in upper)
