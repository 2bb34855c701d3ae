"""The safe-VTOL weight (where the H-V diagram shrinks to a point), the root in weight of the peak hover margin,
as a JSON-ready record."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

from model.ocp.problem import Structure
from model.ocp.reference import SafeWeight, safe_weight
from model.params import Vehicle


@dataclass
class SafeWeightRecord:
    """The search's answer: weight_lb, the root of the peak hover margin, inside bracket_lb = [low, high] (every
    hover height safe at low, some unsafe at high); evidence: the hover checks at each end."""

    case: str
    omega_min: float
    nodes: int
    delay_s: float
    status: str  # bracketed | safe_throughout | unsafe_throughout | unresolved at W lb (model.ocp.reference)
    weight_lb: float | None
    bracket_lb: list[float | None]
    tolerance_lb: float
    searched_lb: list[float]
    evidence: dict[str, dict] = field(default_factory=dict)  # 'low' / 'high': {weight_lb, verdict, checks}
    weights_tried: list[float] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    def text(self, timing: bool = True) -> str:
        head = f"{self.case.upper()} safe-VTOL weight (Omega_min {self.omega_min:g}, {self.nodes} nodes"
        head += f", delay {self.delay_s:g} s)" if self.delay_s else ")"
        lo, hi = self.searched_lb
        if self.status == "bracketed":
            low, high = self.bracket_lb
            lines = [(f"{head}: {self.weight_lb:,.0f} lb, bracket [{low:,.0f}, {high:,.0f}]"
                     f" lb (tolerance {self.tolerance_lb:g} lb)")]
        elif self.status == "safe_throughout":
            lines = [f"{head}: none up to {hi:,.0f} lb: every hover height is safe at {hi:,.0f} lb"]
        elif self.status == "unsafe_throughout":
            lines = [f"{head}: none down to {lo:,.0f} lb: some hover height is unsafe at {lo:,.0f} lb"]
        else:
            lines = [f"{head}: no answer: {self.status} (a hover margin there did not verify)"]
        for end in ("low", "high"):
            if end in self.evidence:
                e = self.evidence[end]
                lines.append(f"  at {e['weight_lb']:,.0f} lb: {e['verdict']}")
        tried = f"  weights tried: {', '.join(f'{w:,.1f}' for w in self.weights_tried)}"
        lines.append(tried + (f"; {self.wall_s:.0f} s" if timing else ""))
        return "\n".join(lines)


def _verdict(checks) -> str:
    if not checks:
        return "no hover check"
    peak = checks[-1]
    if peak.safe is None:
        return f"no verdict: the peak hover margin at {peak.h_ft:.1f} ft did not verify ({peak.status})"
    if not peak.safe:
        return (f"unsafe: a failure in hover at {peak.h_ft:.1f} ft has margin {peak.margin:+.3f} (verified; the"
                f" peak of {len(checks)} hover margins)")
    heights = sorted(c.h_ft for c in checks)
    return (f"safe: every hover margin is <= 0 ({len(checks)} heights {heights[0]:g}-{heights[-1]:g} ft, peak"
            f" {peak.margin:+.3f} at {peak.h_ft:.1f} ft, verified)")


def _checks(checks) -> list[dict]:
    return [{"h_ft": c.h_ft, "safe": c.safe, "status": c.status, "margin": c.margin if math.isfinite(c.margin)
             else None, "tf_s": None if not math.isfinite(c.tf_s) else c.tf_s} for c in checks]


def record(result: SafeWeight, case: str, omega_min: float, nodes: int, delay_s: float, low_lb: float,
           high_lb: float, tolerance_lb: float, wall_s: float) -> SafeWeightRecord:
    """The model's SafeWeight as a record (NaN bracket ends become None)."""
    bracket = [None if not math.isfinite(b) else float(b) for b in result.bracket_lb]
    evidence = {}
    for end, w in zip(("low", "high"), bracket):
        if w is not None and w in result.evidence:
            evidence[end] = {"weight_lb": w, "verdict": _verdict(result.evidence[w]),
                             "checks": _checks(result.evidence[w])}
    weight = float(result.weight_lb) if result.status == "bracketed" else None
    return SafeWeightRecord(case, float(omega_min), int(nodes), float(delay_s), result.status, weight, bracket,
                            float(tolerance_lb), [float(low_lb), float(high_lb)], evidence,
                            sorted(float(w) for w in result.evidence), wall_s)


def search(vehicle: Vehicle, case: str, omega_min: float | None = None, nodes: int = 11, low_lb: float = 11000.0,
           high_lb: float = 15000.0, tolerance_lb: float = 25.0, delay_s: float = 0.0) -> SafeWeightRecord:
    """The root in weight of the peak hover margin between low_lb and high_lb (model.ocp.reference.safe_weight)
    for one case."""
    if omega_min is not None:
        vehicle = vehicle.with_overrides({"Omega_bar_min": omega_min}, origin="--omega-min")
    omega = float(vehicle["Omega_bar_min"])
    structure = Structure(nodes=nodes, delay_nodes=4 if delay_s > 0 else 0)
    start = time.perf_counter()
    result = safe_weight(vehicle, case, structure, low_lb, high_lb, tolerance_lb, delay_s=delay_s)
    return record(result, case, omega, nodes, delay_s, low_lb, high_lb, tolerance_lb, time.perf_counter() - start)
