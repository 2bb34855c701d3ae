"""model/roots.py's brentq against scipy.optimize.brentq: the same points evaluated, the same root, to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize

from model.roots import brentq

FUNCTIONS = {
    "cubic": lambda x: x ** 3 - 2.0,
    "cos": lambda x: math.cos(x) - x,
    "steep": lambda x: math.tanh(40.0 * (x - 0.3)),
    "flat": lambda x: (x - 1.1) ** 5,
    "kink": lambda x: abs(x - 0.7) * (x - 0.7) + 1e-3 * (x - 0.7),
    "margin-like": lambda x: 0.42 * math.tanh((x - 96.26) / 9.0) - 0.01 * math.sin(x),  # a hover end's shape
}
BRACKETS = {"cubic": (0.0, 3.0), "cos": (-1.0, 2.0), "steep": (-2.0, 5.0), "flat": (0.0, 2.0), "kink": (-3.0, 1.0),
            "margin-like": (64.0, 128.0)}


def _traced(f):
    seen: list[float] = []

    def g(x):
        seen.append(x)
        return f(x)

    return g, seen


def _outcome(solver, f, a, b, **kw):
    """(the root or the exception's type, every point evaluated in order)."""
    g, seen = _traced(f)
    try:
        return solver(g, a, b, **kw), seen
    except (ValueError, RuntimeError) as exc:
        return type(exc), seen


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@pytest.mark.parametrize(("xtol", "rtol"), [(2e-12, 4 * np.finfo(float).eps), (0.25, 1e-6), (1e-3, 1e-3)])
@pytest.mark.parametrize("swap", [False, True])
def test_brentq_evaluates_what_scipy_evaluates(name, xtol, rtol, swap):
    """Each point is a margin solve in the reference search: the same points in the same order, the same root
    (or the same failure to converge)."""
    a, b = BRACKETS[name][::-1] if swap else BRACKETS[name]
    ours = _outcome(brentq, FUNCTIONS[name], a, b, xtol=xtol, rtol=rtol, maxiter=100)
    assert ours == _outcome(optimize.brentq, FUNCTIONS[name], a, b, xtol=xtol, rtol=rtol, maxiter=100)
    if name != "flat" or xtol > 1e-6:  # (x - 1.1)^5 at 2e-12: neither converges in 100 iterations
        assert isinstance(ours[0], float)


def test_brentq_on_random_smooth_functions_matches_scipy():
    rng = np.random.default_rng(7)
    converged = 0
    for _ in range(300):
        c = rng.normal(size=4)
        r = rng.uniform(-1.0, 1.0)

        def f(x, c=c, r=r):
            return (x - r) * (1.0 + c[0] ** 2 + c[1] * math.sin(3 * x) ** 2) + c[2] * (x - r) ** 3

        kw = {"xtol": 10.0 ** rng.uniform(-12, -1), "rtol": 10.0 ** rng.uniform(-12, -3), "maxiter": 40}
        ours = _outcome(brentq, f, -2.0, 2.0, **kw)
        assert ours == _outcome(optimize.brentq, f, -2.0, 2.0, **kw)
        converged += isinstance(ours[0], float)
    assert converged > 150  # most of them bracket a root


def test_brentq_refuses_what_scipy_refuses():
    for kw in ({"xtol": 0.0}, {"rtol": 1e-17}, {"xtol": 1e-15, "maxiter": 3}):
        f = (lambda x: (x - 1.1) ** 5) if "maxiter" in kw else (lambda x: x - 0.1)
        ours = _outcome(brentq, f, 0.0, 2.0, **kw)
        assert ours[0] in (ValueError, RuntimeError)
        assert ours == _outcome(optimize.brentq, f, 0.0, 2.0, **kw)
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.5 else x - 0.7, 0.0, 1.0)
    assert brentq(lambda x: x, 0.0, 1.0) == 0.0  # an end that is a root is the root
