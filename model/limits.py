"""The physically possible range of a number, one class for every range the tool checks: the vehicle file's
parameters (model/params.py), the command line's options and the sweep specs' axes (pipeline/cli/args.py)."""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

# Units that are not worth printing after a bound.
_UNITLESS = ("", "-", "1")


@dataclass(frozen=True)
class Limit:
    """A number's unit and its range: finite, and within the bounds given (None: unbounded on that side)."""

    unit: str
    what: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def problem(self, value: float) -> str | None:
        """What is wrong with value, e.g. "must be > 0 lb (gross weight)" (None: nothing).

        The parenthesis says what the number is where the limit knows it (an option's range), else the value
        (a parameter's range: the caller names the parameter)."""
        tail = f" ({self.what})" if self.what else f" (got {value:g})"
        if not math.isfinite(value):
            return "must be a finite number" + tail
        unit = "" if self.unit in _UNITLESS else f" {self.unit}"
        for bound, ok, word in ((self.gt, operator.gt, ">"), (self.ge, operator.ge, ">="),
                                (self.lt, operator.lt, "<"), (self.le, operator.le, "<=")):
            if bound is not None and not ok(value, bound):
                return f"must be {word} {bound:g}{unit}" + tail
        return None
