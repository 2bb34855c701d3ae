"""Speed of the model layer: dynamics evaluations per second (single call and mapped) and trim solve time.

Run: .venv/bin/python benchmarks/bench_model.py   (prints one line per figure; numbers vary with machine load)
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from model.dynamics import model_functions
from model.params import load_vehicle
from model.trim import trim, trim_unknowns
from model.units import DEG


def rate(fn, seconds: float = 1.0) -> float:
    """Calls per second of fn over about `seconds`."""
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - start)


def main() -> None:
    vehicle = load_vehicle()
    fns = model_functions()
    p = fns.parameters(vehicle)
    hover = trim(vehicle, 0.0)
    w, theta, C_T, s_bar, vbar = trim_unknowns(hover)
    x = np.array([w, 0.0, theta, 0.0, vehicle["Omega0_rad_s"], 50.0, 0.0])
    c = np.array([C_T, s_bar, 90 * DEG])

    single = rate(lambda: fns.f(x, c, vbar, 1e6, p))
    print(f"dynamics f, single call:      {single:12,.0f} evaluations/s")
    n = 1000
    rng = np.random.default_rng(0)
    X = x[:, None] + rng.normal(0, 1, (7, n)) * np.array([5, 20, 0.1, 0.1, 2, 10, 10])[:, None]
    C = np.tile(c[:, None], (1, n))
    fmap = fns.f.map(n)
    # p is passed once and broadcast by map (one parameter set, many states: the collocation pattern).
    mapped = rate(lambda: fmap(X, C, np.full((1, n), vbar), np.full((1, n), 1e6), p)) * n
    print(f"dynamics f, mapped x{n}:     {mapped:12,.0f} evaluations/s  ({mapped / single:.1f}x single)")
    sim = rate(lambda: fns.f_sim(x, c, 1e6, p))
    print(f"f_sim (Newton inflow), single:{sim:12,.0f} evaluations/s")

    trim(vehicle, 20.0)  # build the trim solvers outside the timing
    cold = [_timed(lambda: trim(vehicle, 20.0)) for _ in range(20)]
    guess = trim_unknowns(trim(vehicle, 10.0))
    warm = [_timed(lambda: trim(vehicle, 20.0, guess=guess)) for _ in range(20)]
    print(f"trim solve at 20 kn, cold:    {statistics.median(cold) * 1e3:12.2f} ms median of 20")
    print(f"trim solve at 20 kn, warm:    {statistics.median(warm) * 1e3:12.2f} ms median of 20 (from 10 kn)")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
