"""Exact constraint Jacobian and Lagrangian Hessian of the NLP from compiled per-evaluation derivatives of f_bar.

The SX virtual machine spends most of an IPOPT iteration in the Hessian of the 2M-1 dynamics evaluations.
Here one C function computes f_bar, its Jacobian and its weighted Hessian for a single evaluation (compiled
once per machine, independent of the mesh) and is mapped over the evaluations; the rest of the NLP is cheap
and stays SX. The assembly is exact: with the outputs F of f_bar replaced by their second-order model about
the current point, U0 = U(w), F~(U) = F0 + J0 (U - U0) and the curvature 1/2 dU' Hm dU added to the Lagrangian,
the value, Jacobian and Hessian of the surrogate at w equal those of the NLP. The constraints g themselves are
evaluated the same way (nlp_constraints), with the compiled f_bar alone.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

import casadi as ca

from model.compiled import compiled_or_interpreted
from model.dynamics import ModelFunctions
from model.normalization import NU, NX

NZ = NX + NU + 2  # inputs of one evaluation: x_bar, c_bar, vbar, P_a
NF = NX + 1  # outputs: xdot_bar, inflow residual


def node_functions(fns: ModelFunctions) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(node_fj(z, p) -> F, J;  node_fjh(z, p, m) -> F, J, triu Hessian of m'F;  node_f(z, p) -> F) for one
    evaluation of f_bar."""
    z, p, m = ca.SX.sym("z", NZ), ca.SX.sym("p", fns.f_bar.size1_in(4)), ca.SX.sym("m", NF)
    F = ca.vertcat(*fns.f_bar(z[:NX], z[NX:NX + NU], z[NX + NU], z[-1], p))
    J = ca.jacobian(F, z)
    H = ca.triu(ca.hessian(ca.dot(m, F), z)[0])
    return (ca.Function("hv_node_fj", [z, p], [F, J]), ca.Function("hv_node_fjh", [z, p, m], [F, J, H]),
            ca.Function("hv_node_f", [z, p], [F]))


@lru_cache(maxsize=8)
def model_key(fns: ModelFunctions) -> str:
    """What the functions built from a model for a mesh are a function of, to name their compiled library without
    generating its C: the library fingerprint (model.version: the graphs the code builds, so neither a comment
    edit nor a changed IPOPT option, search strategy or bound builds a library again) and this model's own graphs
    (its fits and optional terms)."""
    from model.version import library_fingerprint

    digest = hashlib.sha256(library_fingerprint().encode())
    for f in (fns.f, fns.f_bar, fns.f_sim, fns.outputs):
        digest.update(f.serialize().encode())
    return digest.hexdigest()


@lru_cache(maxsize=4)
def node_derivatives(fns: ModelFunctions, compiled: bool = True) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The per-evaluation functions, compiled where gcc works (else the SX virtual machine, same values)."""
    functions = node_functions(fns)
    if not compiled:
        return functions
    return compiled_or_interpreted(functions, key=f"node functions {model_key(fns)}")  # type: ignore[return-value]


def constraint_parts(tr, fns: ModelFunctions) -> tuple[ca.Function, ca.Function]:
    """The SX parts of g around the per-evaluation f_bar: (w, q) -> the evaluations' inputs U, and (w, q, F) -> g."""
    w, q = ca.SX.sym("w", tr.n_w), ca.SX.sym("q", tr.nlp["p"].numel())
    U = tr.node_inputs(w, q)
    F0 = ca.SX.sym("F0", NF, U.size2())
    return (ca.Function("hv_inputs_g", [w, q], [U]), ca.Function("hv_g_parts", [w, q, F0], [tr.g_split(w, q, F0)]))


def nlp_constraints(tr, fns: ModelFunctions, compiled: bool = True,
                    parts: tuple[ca.Function, ca.Function] | None = None) -> ca.Function:
    """g(x, p) of a HermiteSimpson transcription with f_bar evaluated per evaluation by node_f (compiled where
    gcc works): the same arithmetic as the SX expression of g, without the virtual machine's cost. parts:
    constraint_parts(tr, fns), or the same compiled (bitwise the same values)."""
    f = node_derivatives(fns, compiled)[2]
    inputs, parts_ = parts or constraint_parts(tr, fns)
    W, Q = ca.MX.sym("x", tr.n_w), ca.MX.sym("p", tr.nlp["p"].numel())
    n = inputs.size2_out(0)
    return ca.Function("hv_g", [W, Q], [parts_(W, Q, f.map(n)(inputs(W, Q), Q[:f.size1_in(1)]))])


def derivative_parts(tr, fns: ModelFunctions, compiled: bool = True) -> tuple[ca.Function, ...]:
    """The SX parts of the Jacobian and Hessian around the per-evaluation functions: (inner_h, inner_j, inputs,
    inputs_j). They hold the start's trim equations and their second derivatives (about 39,000 of inner_h's
    48,000 instructions at N = 11), which is why they are worth compiling (compiled.Deferred)."""
    fj, fjh, _ = node_derivatives(fns, compiled)  # their output sparsity, the same compiled or not
    w = ca.SX.sym("w", tr.n_w)
    q = ca.SX.sym("q", tr.nlp["p"].numel())
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", tr.lbg.size)
    U = tr.node_inputs(w, q)
    K = U.size2()
    F0 = ca.SX.sym("F0", NF, K)
    J0 = ca.SX.sym("J0", ca.repmat(fj.sparsity_out(1), 1, K))
    Hm = ca.SX.sym("Hm", ca.repmat(fjh.sparsity_out(2), 1, K))
    U0 = ca.SX.sym("U0", NZ, K)
    dU = U - U0
    F_model = ca.horzcat(*[F0[:, k] + ca.mtimes(J0[:, k * NZ:(k + 1) * NZ], dU[:, k]) for k in range(K)])
    g_model = tr.g_split(w, q, F_model)
    curvature = 0.0
    for k in range(K):
        Hk = Hm[:, k * NZ:(k + 1) * NZ]
        curvature += 0.5 * ca.bilin(Hk + Hk.T - ca.diag(ca.diag(Hk)), dU[:, k], dU[:, k])
    objective = ca.Function("objective", [tr.w, tr.nlp["p"]], [tr.nlp["f"]])
    lagrangian = lam_f * objective(w, q) + ca.dot(lam_g, g_model) + curvature
    at_w = [U0, U]
    hess = ca.triu(ca.hessian(lagrangian, w)[0])
    hess = ca.substitute(hess, *at_w)
    jac = ca.substitute(ca.jacobian(g_model, w), *at_w)
    # Weights of the outputs of each evaluation in the Lagrangian (g is linear in them).
    m = ca.reshape(ca.jacobian(ca.dot(lam_g, tr.g_split(w, q, F0)), ca.vec(F0)), NF, K)
    inner_h = ca.Function("hv_hess_parts", [w, q, lam_f, lam_g, F0, J0, Hm], [hess])
    inner_j = ca.Function("hv_jac_parts", [w, q, F0, J0], [tr.g_split(w, q, F0), jac])
    inputs = ca.Function("hv_inputs", [w, q, lam_g], [U, m])
    inputs_j = ca.Function("hv_inputs_j", [w, q], [U])
    return inner_h, inner_j, inputs, inputs_j


def nlp_derivatives(tr, fns: ModelFunctions, compiled: bool = True,
                    parts: tuple[ca.Function, ...] | None = None) -> dict[str, ca.Function]:
    """nlpsol options jac_g and hess_lag for a HermiteSimpson transcription (its node_inputs and g_split).
    parts: derivative_parts(tr, fns), or the same compiled (bitwise the same values)."""
    fj, fjh, _ = node_derivatives(fns, compiled)
    inner_h, inner_j, inputs, inputs_j = parts or derivative_parts(tr, fns, compiled)
    K = inputs_j.size2_out(0)
    n_p = fj.size1_in(1)
    W, Q = ca.MX.sym("x", tr.n_w), ca.MX.sym("p", tr.nlp["p"].numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.lbg.size)
    Um, mm = inputs(W, Q, LG)
    Fh, Jh, Hh = fjh.map(K)(Um, Q[:n_p], mm)
    hess_lag = ca.Function("hv_hess_lag", [W, Q, LF, LG], [inner_h(W, Q, LF, LG, Fh, Jh, Hh)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    Fj, Jj = fj.map(K)(inputs_j(W, Q), Q[:n_p])
    g, J = inner_j(W, Q, Fj, Jj)
    jac_g = ca.Function("hv_jac_g", [W, Q], [g, J], ["x", "p"], ["g", "jac_g_x"])
    return {"jac_g": jac_g, "hess_lag": hess_lag}
