"""Boundary-point solves with real IPOPT at small node counts: constraints honoured, failures reported, warm
starts effective, verification able to fail."""

import dataclasses
import math
import time

import numpy as np
import pytest

from model.dynamics import model_functions
from model.ocp.driver import Driver, SolverOptions, driver_for
from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions, solve_point
from model.ocp.verify import DEFAULT_TOLERANCE, verify
from model.units import DEG, KN_TO_FT_S

pytestmark = pytest.mark.solver  # real IPOPT solves

COND = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, V_c_kn=0.0)
N11 = Structure(nodes=11)
FAST = PointOptions(max_nodes=11, coarse_first=False)  # may cluster the 11 nodes, never adds any


@pytest.fixture(scope="module")
def heavy(vehicle):
    return vehicle.with_weight(14000)


@pytest.fixture(scope="module")
def solved(heavy):
    return solve_point(heavy, COND, N11, FAST)


def test_solution_is_verified_and_on_the_ray(solved, heavy):
    r = solved
    assert r.status == "verified", r.attempts
    assert r.max_interval_error <= 1.0 and r.max_violation < 1e-6
    assert r.rho >= 0
    # Eq. 42 in normalized units: (h0 - h_c)/R * cos(kappa) = V0 * 100/(Omega_0 R) * sin(kappa).
    R, scale = heavy["R_ft"], 100 / (heavy["Omega0_rad_s"] * heavy["R_ft"])
    k = COND.kappa_deg * DEG
    assert (r.h0_ft - COND.h_c_ft) / R * math.cos(k) == pytest.approx(r.V0_kn * KN_TO_FT_S * scale * math.sin(k),
                                                                      abs=1e-6)
    # A plausible H-V boundary point for this case (paper Table 2: 72.9 ft, 14.3 kn at N = 11).
    assert 40 < r.h0_ft < 110 and 3 < r.V0_kn < 30


def test_terminal_constraints(solved, heavy):
    tr = solved.trajectory
    assert abs(tr.h_ft[-1]) < 1e-6
    assert tr.w_ft_s[-1] <= heavy["w_f_max_ft_s"] + 1e-6  # sink rate (eq. 46)
    assert tr.u_ft_s[-1] <= heavy["u_f_max_ft_s"] + 1e-6  # eq. 45
    assert heavy["theta_f_min_deg"] - 1e-6 <= tr.theta_deg[-1] <= heavy["theta_f_max_deg"] + 1e-6  # eq. 44
    assert tr.i_n_deg[-1] >= heavy["i_n_f_min_deg"] - 1e-6  # eq. 47


def test_path_constraints_and_rates(solved, heavy):
    tr = solved.trajectory
    eps = 1e-6
    assert np.all(np.abs(tr.theta_deg) <= heavy["theta_max_deg"] + eps)
    assert np.all(tr.Omega_bar >= heavy["Omega_bar_min"] - eps) and np.all(tr.Omega_bar <= heavy["Omega_bar_max"] + eps)
    assert np.all(tr.h_ft >= -eps)
    assert np.all(np.abs(tr.stick) <= 1 + eps)
    sigma = heavy["sigma"]
    assert np.all(tr.C_T <= heavy["C_T_max_over_sigma"] * sigma + eps)
    assert np.all((tr.i_n_deg >= -eps) & (tr.i_n_deg <= heavy["i_n_max_deg"] + eps))
    rate = np.abs(np.diff(tr.i_n_deg)) / np.diff(tr.t_s)
    assert np.all(rate <= heavy["i_n_rate_max_deg_s"] * (1 + 1e-6))
    # The paper notes the nacelle-rate limit is active during optimal flights.
    assert np.max(rate) > 0.9 * heavy["i_n_rate_max_deg_s"]


def test_trim_at_failure(solved, heavy):
    tr = solved.trajectory
    assert tr.q_deg_s[0] == pytest.approx(0, abs=1e-9) and tr.Omega_bar[0] == pytest.approx(1, abs=1e-9)
    assert tr.i_n_deg[0] == pytest.approx(90, abs=1e-9)
    fns = model_functions()
    p = fns.parameters(heavy)
    x0 = [tr.w_ft_s[0], tr.u_ft_s[0], tr.theta_deg[0] * DEG, 0, heavy["Omega0_rad_s"], tr.h_ft[0], 0]
    c0 = [tr.C_T[0], tr.stick[0], tr.i_n_deg[0] * DEG]
    xdot, res = fns.f(x0, c0, tr.inflow_bar[0], tr.power_required_hp[0] * 550, p)
    xdot = np.asarray(xdot).ravel()
    assert np.max(np.abs(xdot[:6])) < 1e-6 and abs(float(res)) < 1e-8  # steady level flight, Omega steady
    # Power available starts at the trim power and decays to one engine's rating (eq. 17).
    assert tr.power_available_hp[0] == pytest.approx(tr.power_required_hp[0], rel=1e-9)
    assert tr.power_available_hp[-1] == pytest.approx(heavy["P_OEI_hp"], rel=1e-3)


def test_verification_can_fail(solved, heavy):
    fns = model_functions()
    tr = solved.trajectory
    X = np.vstack([tr.w_ft_s, tr.u_ft_s, tr.theta_deg * DEG, tr.q_deg_s * DEG, tr.Omega_bar * heavy["Omega0_rad_s"],
                   tr.h_ft, tr.x_ft])
    C = np.vstack([tr.C_T, tr.stick, tr.i_n_deg * DEG])
    P_case = heavy["P_OEI_hp"] * 550
    args = (C, tr.t_s, tr.power_required_hp[0] * 550, P_case, fns.parameters(heavy), DEFAULT_TOLERANCE)
    assert verify(fns, X, *args).passed
    bad = X.copy()
    bad[5, 5] += 2.0  # a node 2 ft off the flow of its neighbour
    check = verify(fns, bad, *args)
    assert not check.passed and check.worst_state == "h" and check.worst_interval in (4, 5)


def test_warm_start_same_point_fewer_iterations(solved, heavy):
    again = solve_point(heavy, COND, N11, FAST, warm=solved.warm)
    assert again.status == "verified" and again.attempts[0]["strategy"] == "warm"
    assert again.h0_ft == pytest.approx(solved.h0_ft, abs=0.05)
    assert again.iterations < solved.attempts[0]["iterations"]
    # A neighbouring ray: the warm start converges, verified, in fewer iterations than a cold start does.
    neighbour = dataclasses.replace(COND, kappa_deg=41.0)
    cold = solve_point(heavy, neighbour, N11, dataclasses.replace(FAST, multistart=False, tf_guesses_s=(4.0,)))
    warm = solve_point(heavy, neighbour, N11, FAST, warm=solved.warm)
    assert warm.status == "verified" and len(warm.attempts) == 1
    assert cold.attempts[0]["status"] == "converged"
    assert warm.iterations < cold.attempts[0]["iterations"]
    assert abs(warm.h0_ft - solved.h0_ft) < 5.0  # the neighbour stays on the same branch


def test_overrides_need_no_rebuild_and_move_the_point(solved, heavy):
    before = driver_for.cache_info().currsize
    more_power = solve_point(heavy.with_overrides({"K_ind": 1.3}), COND, N11, FAST, warm=solved.warm)
    assert driver_for.cache_info().currsize == before
    assert more_power.status == "verified"
    assert more_power.h0_ft > solved.h0_ft + 1.0  # more induced power needed: a larger unsafe region


@pytest.mark.reliability
def test_impossible_case_is_a_status_not_an_exception(vehicle):
    # 60 iterations an attempt: every attempt of the ladder ends with the constraints violated at 30,000 lb
    options = PointOptions(solver=SolverOptions(max_iter=60, max_wall_time_s=30), refine=False)
    r = solve_point(vehicle.with_weight(30000), COND, N11, options)
    assert r.status in ("infeasible", "iteration_limit", "time_limit", "solver_error")
    assert r.trajectory is None and r.attempts


@pytest.mark.reliability
def test_a_points_wall_time_budget_covers_all_its_attempts(vehicle):
    # The ladder here is three cold starts; IPOPT's per-call cap alone would let each run for the whole budget.
    options = PointOptions(solver=SolverOptions(max_iter=150, max_wall_time_s=0.02), refine=False)
    r = solve_point(vehicle.with_weight(30000), COND, N11, options)
    assert r.status == "time_limit" and len(r.attempts) == 1, r.attempts
    assert r.trajectory is None and r.warm is None  # its solve_s (about 0.02 s): benchmarks/bench_timings.py


@pytest.mark.reliability
def test_a_spent_budget_ends_the_point_as_time_limit_even_after_a_verified_answer(heavy, solved, monkeypatch):
    """The clock never decides which answer wins: a ladder cut short by its wall-time budget (here after the warm
    start verified, before the cold starts an exhaustive search runs) ends as time_limit, not with the answer it
    had so far, which a faster machine would have replaced by the best of every start."""
    real = Driver.solve

    def slow(self, *args, **kwargs):  # every IPOPT call made 0.6 s slower, outside IPOPT's own clock
        out = real(self, *args, **kwargs)
        time.sleep(0.6)
        return out

    monkeypatch.setattr(Driver, "solve", slow)
    options = dataclasses.replace(FAST, exhaustive=True, solver=SolverOptions(max_wall_time_s=1.0))
    r = solve_point(heavy, COND, N11, options, warm=solved.warm)
    # Exhaustive would go on to three cold starts; the budget lets one more attempt start after the warm one.
    assert r.status == "time_limit" and [a["strategy"].split(":")[0] for a in r.attempts] == ["warm", "cold"], \
        r.attempts
    assert "wall-time budget" in r.message


def test_pilot_delay_holds_trim_controls(heavy):
    cond = dataclasses.replace(COND, delay_s=0.5)
    r = solve_point(heavy, cond, Structure(nodes=11, delay_nodes=3), FAST)
    assert r.converged
    tr = r.trajectory
    held = tr.t_s <= 0.5 + 1e-9
    assert held.sum() == 3
    for control in (tr.C_T, tr.stick, tr.i_n_deg):
        assert np.allclose(control[held], control[0], atol=1e-9)
    assert tr.t_s[2] == pytest.approx(0.5)


def test_paper_options_constant_nacelle_free_at_failure_and_rate_scale(heavy, solved):
    # Constant optimized nacelle angle, free at failure: one angle for the whole flight, within [60, 95] deg.
    const = solve_point(heavy, dataclasses.replace(COND, i_n0_deg=None), Structure(nodes=11, constant_nacelle=True),
                        FAST)
    assert const.converged
    i_n = const.trajectory.i_n_deg
    assert np.allclose(i_n, i_n[0], atol=1e-7) and 60 - 1e-6 <= i_n[0] <= 95 + 1e-6
    # The paper: holding the nacelle enlarges the diagram relative to optimal nacelle control.
    if const.status == "verified":
        assert const.rho >= solved.rho - 1e-6
    # Control rates ten times faster (the paper's study) can only help: a smaller or equal distance rho.
    fast = solve_point(heavy, dataclasses.replace(COND, rate_scale=10.0), N11, FAST, warm=solved.warm)
    assert fast.converged and fast.rho <= solved.rho + 1e-6
    assert np.max(np.abs(np.diff(fast.trajectory.i_n_deg)) / np.diff(fast.trajectory.t_s)) <= 75.0 * (1 + 1e-6)
