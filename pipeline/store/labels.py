"""Start labels: the string a winning start is recorded as ('warm:prev+refine@pass2'), parsed and rebuilt."""

from __future__ import annotations

from dataclasses import dataclass

_PASS = "@pass"
_REFINE = "+refine"


@dataclass(frozen=True)
class StartLabel:
    """A winning start, as the solver and the sweep label it.

    kind: how it started ('warm', 'seed', 'cold', 'rescue', 'coarse_to_fine', ...; model/ocp/solve.py);
    source: what follows the first ':' (the neighbour a warm or seed start came from, 'prev', 'weight', ...;
    a cold start's guess 'tf=4,rho=4'); refine: a finer mesh re-solved from it ('+refine'); pass_: the sweep
    back's pass that improved the point ('@pass2'; pipeline/sweep/tasks.py), None outside one.
    `label` is exactly the string that is recorded, and `StartLabel.parse(s).label == s` for every label made.
    """

    kind: str
    source: str = ""
    refine: bool = False
    pass_: int | None = None

    @classmethod
    def parse(cls, label: str | None) -> StartLabel:
        """ValueError for a string no start is labelled with (what `label` would not give back)."""
        text = label or "none"
        head, mark, number = text.rpartition(_PASS)
        pass_ = None
        if mark:
            if not number.isdigit() or str(int(number)) != number:
                raise ValueError(f"start label {label!r}: '{_PASS}' without a pass number")
            text, pass_ = head, int(number)
        refine = text.endswith(_REFINE)
        text = text.removesuffix(_REFINE)
        kind, _, source = text.partition(":")
        out = cls(kind, source, refine, pass_)
        if not kind or "@" in text or out.label != (label or "none"):
            raise ValueError(f"start label {label!r}: not a start's label")
        return out

    @property
    def label(self) -> str:
        head = f"{self.kind}:{self.source}" if self.source else self.kind
        return head + (_REFINE if self.refine else "") + (f"{_PASS}{self.pass_}" if self.pass_ is not None else "")

    @property
    def winner(self) -> str:
        """The name of the start that won, as the store's `start` variable records it (schema.START_KINDS): the
        neighbour for a warm or seed start ('warm:prev' -> 'prev'), otherwise the kind ('cold:tf=4' -> 'cold')."""
        if self.kind in ("warm", "seed") and self.source:
            return self.source.split(":")[0]
        return self.kind

    def in_pass(self, n: int) -> StartLabel:
        """The same start, as it won in the sweep back's pass n."""
        return StartLabel(self.kind, self.source, self.refine, n)


def start_kind(label: str | None) -> str:
    """'warm:prev+refine@pass2' -> 'prev', 'cold:tf=4,rho=4' -> 'cold', 'coarse_to_fine' -> 'coarse_to_fine';
    'none' for a string that is no start's label."""
    try:
        return StartLabel.parse(label).winner
    except ValueError:
        return "none"
