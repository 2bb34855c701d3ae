"""Hermite-Simpson collocation of the boundary-point problem (eqs. 48-59) into one sparse SX NLP.

Decision vector w = [X (7 x M), C (3 x M), vbar at nodes (M), vbar at midpoints (M-1), X at midpoints (7 x M-1),
tau_f, rho] (then e, in the margin problem: margin.py), normalized (eqs. 32-34), node-major. Separated form: the
midpoint states are variables and the Hermite interpolation (eq. 58) a constraint, so every dynamics evaluation
depends on its own variables only and the exact Hessian stays block-sparse (about a third of the compressed form's
cost). M nodes = optional pilot-delay phase (controls held at trim) + free phase, sharing the node between them.
The inflow is an algebraic variable with eq. 21 as its residual at nodes and midpoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from model.dynamics import ModelFunctions
from model.normalization import NU, NX, seconds_per_tau
from model.ocp.problem import (
    MARGIN_BOUNDS,
    MARGIN_PARAMS,
    POINT_PARAMS,
    Bounds,
    Structure,
    ground_clearance,
    initial_trim,
    margin_constraints,
    objective,
    power_available,
    rate_limits,
    ray_constraint,
    touchdown_sink,
)
from model.params import SymParams

VBAR_BOUNDS = (0.02, 10.0)  # keeps the inflow on the physical (positive) branch of eq. 21


@dataclass
class Unpacked:
    """A decision vector split into the problem's quantities (normalized units)."""

    X: np.ndarray  # (7, M)
    C: np.ndarray  # (3, M)
    V: np.ndarray  # (M,)
    Vm: np.ndarray  # (M-1,)
    Xm: np.ndarray  # (7, M-1)
    tau_f: float
    rho: float
    e: float = float("nan")  # the margin problem's relaxation (margin.py); NaN in the ray problem


class HermiteSimpson:
    """The NLP for one Structure: symbolic expressions plus the bookkeeping to bound and unpack it."""

    def __init__(self, structure: Structure, fns: ModelFunctions, margin: bool = False, earth_sink: bool = False):
        # earth_sink (the vehicle's touchdown_sink_earth) is a build option, not a parameter: the paper's
        # body-axis limit stays a bound on w_f and its NLP has no extra row, so it solves exactly as before.
        self.structure = structure
        self.margin = margin
        self.earth_sink = earth_sink
        na, nb = structure.delay_nodes, structure.nodes
        self.n_delay_intervals = max(na - 1, 0)
        M = self.M = na + nb - (1 if na else 0)
        frac_a, frac_b = structure.fractions()
        self.fractions = (frac_a, frac_b)

        X, C = ca.SX.sym("X", NX, M), ca.SX.sym("C", NU, M)
        V, Vm = ca.SX.sym("V", 1, M), ca.SX.sym("Vm", 1, M - 1)
        Xm = ca.SX.sym("Xm", NX, M - 1)
        tau_f, rho = ca.SX.sym("tau_f"), ca.SX.sym("rho")
        n_p = fns.n_p
        n_margin = len(MARGIN_PARAMS) if margin else 0
        q = ca.SX.sym("q", n_p + len(POINT_PARAMS) + n_margin)
        p = q[:n_p]
        P = SymParams(p)
        kappa, V_c, h_c, P_case, delay_s, rate_scale = (q[n_p + i] for i in range(len(POINT_PARAMS)))
        spt = seconds_per_tau(P)

        # Node times (s, from the failure) and interval lengths (normalized time).
        t_b = delay_s + ca.DM(frac_b).T * tau_f * spt
        dtau_b = ca.DM(np.diff(frac_b)).T * tau_f
        if na:
            t_a = ca.DM(frac_a).T * delay_s
            t = ca.horzcat(t_a, t_b[:, 1:])
            dtau = ca.horzcat(ca.DM(np.diff(frac_a)).T * delay_s / spt, dtau_b)
        else:
            t, dtau = t_b, dtau_b

        trim_res, P_r0 = initial_trim(fns, X[:, 0], C[:, 0], V[0], P, p)
        P_a = power_available(t, P_r0, P_case, P)

        # Dynamics at the nodes and midpoints (eqs. 56-59), written against placeholders Fp for the outputs of
        # f_bar so the derivative code (derivatives.py) can evaluate f_bar and its derivatives per node.
        Xk, Xk1 = X[:, :-1], X[:, 1:]
        C_mid = 0.5 * (C[:, :-1] + C[:, 1:])
        P_a_mid = power_available(0.5 * (t[:, :-1] + t[:, 1:]), P_r0, P_case, P)
        U = ca.vertcat(ca.horzcat(X, Xm), ca.horzcat(C, C_mid), ca.horzcat(V, Vm), ca.horzcat(P_a, P_a_mid))
        Fp = ca.SX.sym("Fp", NX + 1, 2 * M - 1)
        F, res_nodes = Fp[:NX, :M], Fp[NX, :M]
        F_mid, res_mid = Fp[:NX, M:], Fp[NX, M:]
        Fk, Fk1 = F[:, :-1], F[:, 1:]
        dt_rep = ca.repmat(dtau, NX, 1)
        hermite = Xm - (0.5 * (Xk + Xk1) - (Fk1 - Fk) * dt_rep / 8.0)
        defects = Xk1 - Xk - dt_rep / 6.0 * (Fk + 4.0 * F_mid + Fk1)

        groups: list[tuple[str, ca.SX, float, float]] = [
            ("defects", ca.vec(defects), 0.0, 0.0),
            ("hermite_midpoints", ca.vec(hermite), 0.0, 0.0),
            ("inflow_nodes", ca.vec(res_nodes), 0.0, 0.0),
            ("inflow_midpoints", ca.vec(res_mid), 0.0, 0.0),
            ("initial_trim", trim_res, 0.0, 0.0),
            ("ray", ray_constraint(X[:, 0], rho, kappa, V_c, h_c), 0.0, 0.0),
        ]
        # Above the ground until touchdown (h >= 0 is a bound on every node; this keeps a margin before the
        # last interval, so the final node is the first ground contact).
        tau_nodes = t / t[-1]
        tau_mid = 0.5 * (tau_nodes[:, :-1] + tau_nodes[:, 1:])
        clear = ca.horzcat(ground_clearance(X[5, 0], tau_nodes[:, 1:M - 1], P),
                           ground_clearance(X[5, 0], tau_mid, P))
        groups.append(("ground_clearance", (ca.horzcat(X[5, 1:M - 1], Xm[5, :]) - clear).T, 0.0, np.inf))
        if na > 1:  # pilot delay: the controls stay at their trim values
            groups.append(("delay_hold", ca.vec(C[:, 1:na] - ca.repmat(C[:, 0], 1, na - 1)), 0.0, 0.0))
        if structure.constant_nacelle:
            groups.append(("constant_nacelle", (C[2, 1:] - C[2, 0]).T, 0.0, 0.0))
        # Control rates (eq. 38) on the free phase, by forward differences: |dc| <= rate * dtau.
        k0 = self.n_delay_intervals
        dC = C[:, k0 + 1:] - C[:, k0:-1]
        r = ca.repmat(rate_limits(P, rate_scale), 1, nb - 1) * ca.repmat(dtau_b, NU, 1)
        groups.append(("rate_low", ca.vec(dC + r), 0.0, np.inf))
        groups.append(("rate_high", ca.vec(dC - r), -np.inf, 0.0))
        e = ca.SX.sym("e")
        if margin:  # the landing margin: the limits that can make a fixed start infeasible, relaxed by e
            relaxed = margin_constraints(X, C, e, q[n_p + len(POINT_PARAMS):], P, earth_sink)
            groups += [(name, expr, 0.0, np.inf) for name, expr in relaxed]
        elif earth_sink:  # eq. 46 on -hdot: a function of w, u and theta, so a row where w alone was a bound
            groups.append(("touchdown_sink", touchdown_sink(X, P), 0.0, np.inf))

        self.group_slices: dict[str, slice] = {}
        lbg, ubg, start = [], [], 0
        for name, expr, lo, hi in groups:
            n = expr.numel()
            self.group_slices[name] = slice(start, start + n)
            lbg.append(np.full(n, lo))
            ubg.append(np.full(n, hi))
            start += n
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.w = ca.vertcat(ca.vec(X), ca.vec(C), ca.vec(V), ca.vec(Vm), ca.vec(Xm), tau_f, rho,
                            *([e] if margin else []))
        g_split = ca.vertcat(*[g[1] for g in groups])
        # Per evaluation: (x_bar, c_bar, vbar, P_a) in the rows of U, the outputs (xdot_bar, res) in Fp.
        self.node_inputs = ca.Function("node_inputs", [self.w, q], [U])
        self.g_split = ca.Function("g_split", [self.w, q, Fp], [g_split])
        xdot_bar, res = fns.f_bar.map(2 * M - 1)(U[:NX, :], U[NX:NX + NU, :], U[NX + NU, :], U[-1, :], p)
        self.n_p = n_p
        self.nlp = {"x": self.w, "p": q, "f": e if margin else objective(rho),
                    "g": self.g_split(self.w, q, ca.vertcat(xdot_bar, res))}
        self.n_w = self.w.numel()
        self.times_s = ca.Function("times", [self.w, q], [t.T])

    # Layout -----------------------------------------------------------------------------------------------
    def unpack(self, w: np.ndarray) -> Unpacked:
        w = np.asarray(w, float).ravel()
        M, i = self.M, 0
        X = w[i:i + NX * M].reshape(M, NX).T
        i += NX * M
        C = w[i:i + NU * M].reshape(M, NU).T
        i += NU * M
        V = w[i:i + M]
        Vm = w[i + M:i + 2 * M - 1]
        i += 2 * M - 1
        Xm = w[i:i + NX * (M - 1)].reshape(M - 1, NX).T
        k = len(w) - (3 if self.margin else 2)
        return Unpacked(X, C, V, Vm, Xm, float(w[k]), float(w[k + 1]), float(w[-1]) if self.margin else np.nan)

    def pack(self, u: Unpacked) -> np.ndarray:
        tail = [u.tau_f, u.rho] + ([0.0 if np.isnan(u.e) else u.e] if self.margin else [])
        return np.concatenate([u.X.T.ravel(), u.C.T.ravel(), u.V, u.Vm, u.Xm.T.ravel(), tail])

    def variable_bounds(self, b: Bounds) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: path bounds everywhere, initial bounds at node 0, terminal bounds at the last node."""
        lo, hi = self.variable_bound_expressions(b)
        return np.asarray(ca.DM(lo), float).ravel(), np.asarray(ca.DM(hi), float).ravel()

    def variable_bound_expressions(self, b: Bounds, inf: float = np.inf):
        """lbx, ubx as column vectors of the bounds' own kind (numbers or CasADi symbols)."""
        M = self.M

        def column(x):
            return ca.vec(ca.DM(x) if isinstance(x, np.ndarray) else x)

        def nodes(path, initial, final, pick):
            path, initial, final = column(path), column(initial), column(final)
            return ca.vec(ca.horzcat(initial, ca.repmat(path, 1, M - 2), pick(path, final)))

        # Midpoint states stay unbounded, as they were when eliminated (compressed form): same problem.
        free_mid = ca.DM.ones(NX * (M - 1), 1) * inf
        out = []
        for k, (pick, sign) in enumerate(((ca.fmax, -1.0), (ca.fmin, 1.0))):
            out.append(ca.vertcat(
                nodes(b.x_path[k], b.x_initial[k], b.x_final[k], pick),
                nodes(b.c_path[k], b.c_initial[k], b.c_final[k], pick),
                ca.DM.ones(2 * M - 1, 1) * VBAR_BOUNDS[k], sign * free_mid, b.tf_tau[k], 0.0 if k == 0 else inf,
                *([MARGIN_BOUNDS[k]] if self.margin else [])))
        return out[0], out[1]

    def node_times(self, w: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Node times in seconds after the failure."""
        return np.asarray(self.times_s(w, q)).ravel()


# Rows of the start's conditions: level flight at the failure (trim.level_flight_residual: wdot, udot, qdot, hdot) and
# the ray (problem.ray_constraint: V0, h0); of the margin's touchdown limits (problem.margin_constraints).
TRIM_ROWS, RAY_ROWS, MARGIN_TOUCHDOWN_ROWS = 4, 2, 6


@lru_cache(maxsize=64)
def nlp_dimensions(structure: Structure, margin: bool = False, earth_sink: bool = False) -> tuple[int, int, int]:
    """(nodes in all phases, NLP variables, NLP constraints) of a structure, for sizing stored solutions: counted
    from the layout above, not built (a client sizing a store then builds no model functions: 0.2-0.3 s of a
    sweep's setup). tests/test_collocation.py checks them against HermiteSimpson's own on ten kinds of structure."""
    na, nb = structure.delay_nodes, structure.nodes
    M = na + nb - (1 if na else 0)
    n_w = NX * M + NU * M + M + (M - 1) + NX * (M - 1) + 2 + (1 if margin else 0)
    n_g = (2 * NX * (M - 1) + M + (M - 1) + TRIM_ROWS + RAY_ROWS + (M - 2) + (M - 1)  # dynamics, start, ground
           + (NU * (na - 1) if na > 1 else 0) + ((M - 1) if structure.constant_nacelle else 0)
           + 2 * NU * (nb - 1))  # the control rates, low and high
    if margin:
        n_g += MARGIN_TOUCHDOWN_ROWS + (M - 1)  # and the rotor speed at every node after the first
    elif earth_sink:
        n_g += 1
    return M, n_w, n_g
