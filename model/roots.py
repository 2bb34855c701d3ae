"""Brent's root bracketing method (scipy.optimize.brentq's algorithm, step for step), without scipy.optimize.

Importing scipy.optimize costs a process 0.3-0.5 s (it loads the whole package: linear programming, global
optimizers, scipy.linalg), and every sweep worker and client imports the reference search, whose roots are the
only use of it there (docs/measurements.md, session 21). The iteration below is Charles Harris's brentq.c, which
scipy wraps; tests/test_roots.py checks that it evaluates the same points and returns the same root, to the bit,
as scipy.optimize.brentq on a set of functions (the margin searches' answers are unchanged by it).
"""

from __future__ import annotations

import math
from collections.abc import Callable

EPS = 2.220446049250313e-16


def brentq(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12, rtol: float = 4 * EPS,
           maxiter: int = 100) -> float:
    """A root of f in [a, b], where f(a) and f(b) differ in sign, to within xtol + rtol |x| (as scipy's brentq:
    ValueError for a bracket without a sign change or bad tolerances, RuntimeError where maxiter iterations do
    not converge, ValueError where f gives NaN). An exception f raises goes through."""
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < 4 * EPS:
        raise ValueError(f"rtol too small ({rtol:g} < {4 * EPS:g})")

    def value(x: float) -> float:
        y = float(f(x))
        if math.isnan(y):  # as scipy: a NaN would steer the steps silently
            raise ValueError(f"the function value at x={x:f} is NaN; solver cannot continue")
        return y

    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = value(xpre), value(xcur)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate (inverse quadratic)
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = value(xcur)
    raise RuntimeError(f"brentq: failed to converge after {maxiter} iterations, value is {xcur!r}")
