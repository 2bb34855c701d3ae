"""The formulation loopholes a review found, each shown open without our constraint and closed with it (real
IPOPT solves at 11 nodes): landings that touch the ground mid-flight, landings flying backward, and an
optimizer whose inflow differs from the simulation's."""

import numpy as np
import pytest

from model.dynamics import model_functions
from model.ocp.problem import Conditions, Structure
from model.ocp.solve import PointOptions, solve_point
from model.ocp.verify import ground_margin, newton_inflow

pytestmark = pytest.mark.solver  # real IPOPT solves

N11 = Structure(nodes=11)
ONE_COLD = PointOptions(tf_guesses_s=(4.0,), multistart=False, max_nodes=11, coarse_first=False)


# The loopholes were found (and are shown open here) with the earlier nominal reading of the calibration,
# u_max = 40 ft/s and I_R = 700 slug ft^2 (configs/xv15_umax40.yaml).
EARLIER = {"u_f_max_ft_s": 40.0, "I_R_slug_ft2": 700.0}


def _solve(vehicle, over, cond):
    return solve_point(vehicle.with_overrides(EARLIER | over), cond, N11, ONE_COLD)


def test_backward_landing_is_refused(vehicle):
    # 12,800 lb OEI, straight up from 50 ft: with eq. 45 alone the optimum lands flying backward at ~49 ft/s.
    cond = Conditions(case="oei", kappa_deg=88.0, h_c_ft=50.0)
    open_ = _solve(vehicle, {"weight_lb": 12800, "u_f_min_ft_s": -100.0}, cond)
    assert open_.status == "verified" and open_.trajectory.u_ft_s[-1] < -20.0
    closed = _solve(vehicle, {"weight_lb": 12800}, cond)
    assert closed.status == "verified"
    assert closed.trajectory.u_ft_s[-1] >= vehicle["u_f_min_ft_s"] - 1e-6


def test_ground_skimming_landing_is_refused(vehicle):
    # AEI 12,000 lb, kappa 20 deg from 100 ft: with h >= 0 alone the landing touches the ground mid-flight.
    cond = Conditions(case="aei", kappa_deg=20.0, h_c_ft=100.0)
    over = {"weight_lb": 12000, "Omega_bar_min": 0.6}
    open_ = _solve(vehicle, over | {"h_clear_ft": 0.0}, cond)
    assert open_.converged and np.min(open_.trajectory.h_ft[1:-1]) < 0.1
    closed = _solve(vehicle, over, cond)
    assert closed.status == "verified"
    tr = closed.trajectory
    tau = tr.t_s / tr.t_s[-1]
    margin = vehicle["h_clear_ft"] * tr.h_ft[0] / (tr.h_ft[0] + vehicle["h_clear_ft"]) * (1 - tau)
    assert np.all(tr.h_ft[1:-1] >= margin[1:-1] - 1e-6)
    assert np.min(tr.h_ft[1:-1][tau[1:-1] <= 0.8]) > 0.3  # well clear of the ground until the final approach
    assert ground_margin(np.vstack([tr.w_ft_s, tr.u_ft_s, np.radians(tr.theta_deg), tr.q_deg_s, tr.Omega_bar,
                                    tr.h_ft, tr.x_ft]), tr.t_s) > 0.0


def test_ground_margin_sees_a_dip_between_nodes():
    # Two nodes above ground, but descending fast into the first and climbing out of it: the cubic dips below.
    t = np.array([0.0, 1.0, 2.0])
    X = np.zeros((7, 3))
    X[5] = [5.0, 1.0, 0.0]
    X[2] = 0.0
    X[0] = [20.0, -20.0, 5.0]  # w positive down: hdot = -w at theta = 0
    assert ground_margin(X, t) < -0.5


def test_optimizer_inflow_is_the_simulations(vehicle):
    # A verified solution's algebraic inflow is, node by node, the root the simulation's Newton finds.
    r = solve_point(vehicle.with_weight(14000), Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0), N11,
                    ONE_COLD)
    assert r.status == "verified"
    fns = model_functions()
    tr = r.trajectory
    X = np.vstack([tr.w_ft_s, tr.u_ft_s, np.radians(tr.theta_deg), np.radians(tr.q_deg_s),
                   tr.Omega_bar * vehicle["Omega0_rad_s"], tr.h_ft, tr.x_ft])
    C = np.vstack([tr.C_T, tr.stick, np.radians(tr.i_n_deg)])
    p = fns.parameters(vehicle.with_weight(14000))
    v_sim = np.asarray(newton_inflow(fns).map(X.shape[1])(X, C, p)).ravel()
    assert np.max(np.abs(v_sim - tr.inflow_bar)) < 0.05
    assert r.attempts[0]["status"] == "converged"


@pytest.mark.parametrize("name", ["u_f_min_ft_s", "h_clear_ft", "vrs_blend"])
def test_new_parameters_are_documented(vehicle, name):
    assert "estimate" in vehicle.sources[name]
