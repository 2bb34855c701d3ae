"""Aerodynamic fits: accuracy at the GTRS nodes, smoothness across +-180 deg, CasADi/numpy agreement,
blend exactness and reproducibility of configs/aero_fits.json."""

import csv
import json
import math

import casadi as ca
import numpy as np
import pytest

from model import aero_fit
from model.aero import AeroModel
from model.paths import AERO_FITS_JSON, GTRS_DIR

FLAPS = ("0/0", "20/12.5", "40/25", "75/47")
MODE_I_N = {"heli": math.pi / 2.0, "airplane": 0.0}
FUSELAGE = {"L_over_q_ft2": "fuselage_L", "D_over_q_ft2": "fuselage_D", "M_over_q_ft3": "fuselage_M"}

# Absolute caps on the node errors (max, rms). The tables are printed to 2-3 digits and have kinks
# (stall breaks, the +-40/+-50 seam between the core and the extension pages, the fuselage M/q spike
# at -90 deg) that any C2 fit must round; with K = 24 harmonics (model/aero_fit.py says why) the caps
# sit ~10-20% above what the fits achieve, so they catch a regression, and all are small against each
# curve's range:
#   fuselage L/q 0.55 ft^2 of +-45; D/q 0.9 ft^2 of 1.6..116 (and 0.35 ft^2 in the drag bucket |a| <= 20);
#   M/q 18 ft^3 of -440..670 (~1.5%); wing C_L 0.085 (~4% of C_Lmax, at the stall peaks), rms 0.022;
#   wing C_D 0.011, and in the attached range |a| <= 8 deg 0.005 in airplane mode (cruise drag, C_D0
#   from 0.017) and 0.011 in heli mode (bumpier table, C_D0 from 0.21); tail C_L 0.14 at its jagged
#   -18..-12 deg stall nodes, rms 0.045 per elevator column and 0.034 over all; tail C_D 0.01.
#   C_m interpolates its nodes exactly.
CAPS = {
    "fuselage/L_over_q_ft2": (0.55, 0.18),
    "fuselage/D_over_q_ft2": (0.9, 0.28),
    "fuselage/M_over_q_ft3": (18.0, 7.0),
    "wing/CL": (0.085, 0.022),
    "wing/CD": (0.011, 0.0045),
    "htail/CL": (0.14, 0.034),
    "htail/CL/column": (0.14, 0.045),
    "htail/CD": (0.01, 0.0023),
}
ATTACHED_CD_CAP = {"airplane": 0.005, "heli": 0.011}


# ------------------------------------------------------------------------------------------------
# Tables read straight from the CSVs (independently of model.aero_fit)
# ------------------------------------------------------------------------------------------------


def _rows(name: str) -> tuple[list[str], list[list[str]]]:
    with open(GTRS_DIR / name, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    return rows[0], rows[1:]


def _distinct(alpha, values):
    """Drop +180 deg, the same direction as -180 deg."""
    alpha, values = np.asarray(alpha, float), np.asarray(values, float)
    keep = alpha < 180.0
    return alpha[keep], values[keep]


def _fuselage_nodes():
    header, rows = _rows("fuselage_LDM_over_q.csv")
    data = np.array(rows, float)
    return {name: _distinct(data[:, 0], data[:, j]) for j, name in enumerate(header[1:], start=1)}


def _wing_nodes():
    _, rows = _rows("wing_CL_CD.csv")
    out = {}
    for flap, mode, coef, alpha, value in rows:
        out.setdefault((coef, mode, flap), []).append((float(alpha), float(value)))
    return {k: _distinct(*np.array(sorted(v)).T) for k, v in out.items()}


def _htail_nodes():
    header, rows = _rows("htail_CL.csv")
    data = np.array(rows, float)
    de = [float(h.removeprefix("de")) for h in header[1:]]
    return {d: _distinct(data[:, 0], data[:, j]) for j, d in enumerate(de, start=1)}


def _stats(err):
    err = np.asarray(err)
    return float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())


@pytest.fixture(scope="module")
def aero():
    return AeroModel.load()


@pytest.fixture(scope="module")
def fits():
    return json.loads(AERO_FITS_JSON.read_text())


def _direct_series(rec, alpha_deg):
    """Reference evaluation with cos(k alpha) from numpy, not the recurrence."""
    a = np.radians(np.asarray(alpha_deg, float))
    k = np.arange(1, len(rec["a"]) + 1)
    return rec["a0"] + np.cos(np.outer(a, k)) @ rec["a"] + np.sin(np.outer(a, k)) @ rec["b"]


# ------------------------------------------------------------------------------------------------
# Accuracy at the nodes: equal to what the JSON records, and below the caps
# ------------------------------------------------------------------------------------------------


def _check(recorded, err, cap):
    rms, mx = _stats(err)
    assert rms == pytest.approx(recorded["rms_error"], rel=1e-9, abs=1e-12)
    assert mx == pytest.approx(recorded["max_abs_error"], rel=1e-9, abs=1e-12)
    assert mx <= cap[0] and rms <= cap[1], (mx, rms, cap)


def test_fuselage_node_errors(aero, fits):
    for table, (alpha, values) in _fuselage_nodes().items():
        err = aero.at_alpha_deg(FUSELAGE[table], alpha) - values
        _check(fits["fuselage"][table], err, CAPS[f"fuselage/{table}"])
    alpha, values = _fuselage_nodes()["D_over_q_ft2"]
    bucket = np.abs(alpha) <= 20.0
    assert np.abs(aero.at_alpha_deg("fuselage_D", alpha[bucket]) - values[bucket]).max() < 0.35


def test_wing_node_errors(aero, fits):
    for (coef, mode, flap), (alpha, values) in _wing_nodes().items():
        i_n_deg = math.degrees(MODE_I_N[mode])
        fit = aero.at_alpha_deg(f"wing_{coef}", alpha, flap_deg=float(flap.split("/")[0]), i_n_deg=i_n_deg)
        rec = fits["wing"][coef][mode][FLAPS.index(flap)]
        assert rec["flap"] == flap
        _check(rec, fit - values, CAPS[f"wing/{coef}"])
        if coef == "CD":
            attached = np.abs(alpha) <= 8.0
            assert np.abs(fit - values)[attached].max() < ATTACHED_CD_CAP[mode]


def test_htail_node_errors(aero, fits):
    rec = fits["htail_CL"]
    all_err = []
    for col, (de, (alpha, values)) in enumerate(_htail_nodes().items()):
        err = aero.at_alpha_deg("htail_CL", alpha, de_deg=de) - values
        assert rec["per_elevator"][col]["de_deg"] == de
        _check(rec["per_elevator"][col], err, CAPS["htail/CL/column"])
        all_err.append(err)
    _check(rec, np.concatenate(all_err), CAPS["htail/CL"])

    _, rows = _rows("htail_CD.csv")
    alpha, values = _distinct(*np.array(rows, float).T)
    _check(fits["htail_CD"], aero.at_alpha_deg("htail_CD", alpha) - values, CAPS["htail/CD"])


def test_wing_cm_interpolates_table(aero, fits):
    header, rows = _rows("wing_Cm.csv")
    data = np.array(rows, float)
    i_n = np.radians(90.0 - data[:, 0])
    for j, flap in enumerate(header[1:], start=1):
        fit = aero.wing_Cm(i_n, float(flap.split("/")[0]))
        _check(fits["wing_Cm"]["per_flap"][j - 1], fit - data[:, j], (1e-12, 1e-12))


# ------------------------------------------------------------------------------------------------
# Smoothness and periodicity
# ------------------------------------------------------------------------------------------------


def _all_outputs(aero, c, s, i_n, flap, de):
    return [
        *aero.fuselage(c, s),
        *aero.wing_CL_CD(c, s, i_n, flap),
        aero.htail_CL(c, s, de),
        aero.htail_CD(c, s),
    ]


@pytest.mark.parametrize("i_n, flap, de", [(0.0, 0.0, 0.0), (math.pi / 2, 75.0, 0.3), (1.0, 33.0, -0.2)])
def test_c2_across_180_deg(aero, i_n, flap, de):
    """Value, d/dalpha and d2/dalpha2 agree on both sides of the +-180 deg seam (exact CasADi AD)."""
    alpha = ca.SX.sym("alpha")
    outs = ca.vertcat(*_all_outputs(aero, ca.cos(alpha), ca.sin(alpha), i_n, flap, de))
    d1 = ca.jacobian(outs, alpha)
    d2 = ca.vertcat(*[ca.hessian(outs[i], alpha)[0] for i in range(outs.numel())])
    f = ca.Function("f", [alpha], [outs, d1, d2])
    eps = 1e-9
    left, right = f(math.pi - eps), f(-math.pi + eps)
    scale = [np.abs(np.array(v)).max(axis=1) for v in f.map(73)(np.linspace(-3.1, 3.1, 73))]
    for order in range(3):
        gap = np.abs(np.array(left[order]) - np.array(right[order])).ravel()
        assert np.all(gap <= 1e-6 * (1.0 + scale[order])), (order, gap)


def test_periodic_in_numpy(aero):
    eps = 1e-9
    for curve in ("fuselage_L", "fuselage_D", "fuselage_M", "wing_CL", "wing_CD", "htail_CL", "htail_CD"):
        v = aero.at_alpha_deg(
            curve, [180.0 - eps, -180.0 + eps, 180.0], flap_deg=40.0, i_n_deg=30.0, de_deg=5.0
        )
        assert abs(v[0] - v[1]) < 1e-6 and abs(v[2] - v[1]) < 1e-6


def test_expressions_are_smooth_arithmetic(aero):
    """No atan2, abs, min/max, if_else or lookups: only +, -, *, / (and squares) of the inputs."""
    x = ca.SX.sym("x", 5)
    outs = _all_outputs(aero, x[0], x[1], x[2], x[3], x[4]) + [aero.wing_Cm(x[2], x[3])]
    f = ca.Function("f", [x], [ca.vertcat(*outs)])
    allowed = {
        ca.OP_CONST,
        ca.OP_INPUT,
        ca.OP_OUTPUT,
        ca.OP_ADD,
        ca.OP_SUB,
        ca.OP_MUL,
        ca.OP_DIV,
        ca.OP_NEG,
        ca.OP_SQ,
        ca.OP_TWICE,
        ca.OP_ASSIGN,
    }
    used = {f.instruction_id(k) for k in range(f.n_instructions())}
    assert used <= allowed, used - allowed


# ------------------------------------------------------------------------------------------------
# CasADi and numpy agree; degenerate inputs
# ------------------------------------------------------------------------------------------------


def test_casadi_sx_mx_dm_match_numpy(aero):
    rng = np.random.default_rng(0)
    n = 50
    alpha = rng.uniform(-math.pi, math.pi, n)
    r = rng.uniform(0.9, 1.1, n)  # not exactly unit length, as callers may pass
    c, s = r * np.cos(alpha), r * np.sin(alpha)
    i_n = rng.uniform(-0.05, math.pi / 2 + 0.1, n)
    flap = rng.uniform(0.0, 75.0, n)
    de = rng.uniform(-0.35, 0.35, n)

    ref = np.array(_all_outputs(aero, c, s, i_n, flap, de) + [aero.wing_Cm(i_n, flap)])

    for sym in (ca.SX, ca.MX):
        x = sym.sym("x", 5)
        outs = _all_outputs(aero, x[0], x[1], x[2], x[3], x[4]) + [aero.wing_Cm(x[2], x[3])]
        f = ca.Function("f", [x], [ca.vertcat(*outs)])
        got = np.array(f.map(n)(np.vstack([c, s, i_n, flap, de])))
        np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-11)

    k = 7
    dm = [ca.DM(v[k]) for v in (c, s, i_n, flap, de)]
    got = np.array([float(v) for v in _all_outputs(aero, *dm) + [aero.wing_Cm(dm[2], dm[3])]])
    np.testing.assert_allclose(got, ref[:, k], rtol=1e-11, atol=1e-11)

    scalar = [float(v) for v in _all_outputs(aero, c[k], s[k], i_n[k], flap[k], de[k])]
    np.testing.assert_allclose(scalar, ref[:-1, k], rtol=1e-12, atol=1e-12)


def test_recurrence_matches_direct_cosines(aero, fits):
    alpha = np.linspace(-180.0, 180.0, 721)
    for table, curve in FUSELAGE.items():
        np.testing.assert_allclose(
            aero.at_alpha_deg(curve, alpha),
            _direct_series(fits["fuselage"][table], alpha),
            rtol=1e-10,
            atol=1e-9,
        )


@pytest.mark.parametrize("c, s", [(1e-3, 0.0), (0.0, 0.0), (-1e-3, 1e-3), (0.0, -1e-6)])
def test_finite_near_zero_airspeed(aero, c, s):
    vals = _all_outputs(aero, c, s, 1.4, 40.0, 0.1)
    assert np.all(np.isfinite(vals))
    x = ca.SX.sym("x", 2)
    outs = ca.vertcat(*_all_outputs(aero, x[0], x[1], 1.4, 40.0, 0.1))
    f = ca.Function("f", [x], [outs, ca.jacobian(outs, x), ca.hessian(ca.sum1(outs), x)[0]])
    assert all(np.all(np.isfinite(np.array(v))) for v in f([c, s]))


# ------------------------------------------------------------------------------------------------
# Blends
# ------------------------------------------------------------------------------------------------


def test_wing_blend_exact_at_modes_and_flap_nodes(aero, fits):
    alpha = np.linspace(-180.0, 175.0, 72)
    a = np.radians(alpha)
    for coef_i, coef in enumerate(("CL", "CD")):
        for mode, i_n in MODE_I_N.items():
            for j, flap in enumerate(FLAPS):
                got = aero.wing_CL_CD(np.cos(a), np.sin(a), i_n, float(flap.split("/")[0]))[coef_i]
                want = _direct_series(fits["wing"][coef][mode][j], alpha)
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)


def test_wing_linear_in_nacelle_angle(aero):
    c, s = math.cos(0.2), math.sin(0.2)
    heli = np.array(aero.wing_CL_CD(c, s, math.pi / 2, 30.0))
    airplane = np.array(aero.wing_CL_CD(c, s, 0.0, 30.0))
    for w in (0.25, 0.5, 95.0 / 90.0):  # including the 95 deg extrapolation
        got = np.array(aero.wing_CL_CD(c, s, w * math.pi / 2, 30.0))
        np.testing.assert_allclose(got, w * heli + (1 - w) * airplane, atol=1e-12)


def test_cm_blend_exact_at_flap_nodes(aero, fits):
    i_n = np.radians(np.linspace(-5.0, 95.0, 41))
    u = 1.0 - i_n / (math.pi / 2)
    for j, flap in enumerate(FLAPS):
        poly = fits["wing_Cm"]["per_flap"][j]["poly_u_ascending"]
        want = sum(ck * u**m for m, ck in enumerate(poly))
        np.testing.assert_allclose(aero.wing_Cm(i_n, float(flap.split("/")[0])), want, atol=1e-12)


def test_htail_cl_is_polynomial_in_elevator(aero, fits):
    """sum_j x^j F_j with x = de/de_ref: check against the JSON terms directly."""
    terms = fits["htail_CL"]["terms"]
    de_ref = math.radians(fits["htail_CL"]["de_ref_deg"])
    alpha = np.linspace(-180.0, 175.0, 72)
    for de in (-0.3, 0.0, 0.17):
        want = sum((de / de_ref) ** j * _direct_series(t, alpha) for j, t in enumerate(terms))
        np.testing.assert_allclose(
            aero.at_alpha_deg("htail_CL", alpha, de_deg=math.degrees(de)), want, atol=1e-10
        )


# ------------------------------------------------------------------------------------------------
# Reproducibility and the figure
# ------------------------------------------------------------------------------------------------


# Rebuilt coefficients and error statistics against the stored ones: equal to within this (relative to the
# value, at least 1 absolute). BLAS kernels and library versions move the least-squares solutions in the last
# digits, never by this much.
FIT_TOLERANCE = 1e-7
ERRORS = "_abs_error_by_node"  # beside each rebuilt record's statistics: (node, |fit - table|) at every node


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= FIT_TOLERANCE * max(1.0, abs(a), abs(b))


def _assert_same(rebuilt, stored, path="fits"):
    """rebuilt (with ERRORS beside its statistics) against stored: keys, lengths, numbers within
    FIT_TOLERANCE. Where the maximum error sits (max_error_at_*) may differ only between ties: the
    rebuilt fit's error at the stored location must then equal its maximum within the tolerance."""
    if isinstance(rebuilt, dict):
        errors = rebuilt.get(ERRORS)
        assert isinstance(stored, dict) and rebuilt.keys() - {ERRORS} == stored.keys(), path
        for k in stored:
            if k.startswith("max_error_at_") and rebuilt[k] != stored[k]:
                assert errors is not None, (path, k, "no errors recorded for this record")
                at = {node: err for node, err in errors}
                assert stored[k] in at, (f"{path}.{k}", stored[k], "is not a node")
                assert _close(at[stored[k]], rebuilt["max_abs_error"]), (
                    f"{path}.{k}", rebuilt[k], stored[k], "not a tie", at[stored[k]], rebuilt["max_abs_error"])
                continue
            _assert_same(rebuilt[k], stored[k], f"{path}.{k}")
    elif isinstance(rebuilt, list):
        assert isinstance(stored, list) and len(rebuilt) == len(stored), path
        for i, (x, y) in enumerate(zip(rebuilt, stored)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(rebuilt, float) or isinstance(stored, float):
        assert _close(rebuilt, stored), (path, rebuilt, stored)
    else:
        assert rebuilt == stored, (path, rebuilt, stored)


def test_json_is_reproduced_by_fitting_code(fits, monkeypatch):
    real = aero_fit.error_stats

    def error_stats(fit_values, alpha_nodes, values):  # the real statistics, and every node's error kept
        errors = np.abs(np.asarray(fit_values) - np.asarray(values))
        return real(fit_values, alpha_nodes, values) | {
            ERRORS: [[float(a), float(e)] for a, e in zip(alpha_nodes, errors)]}

    monkeypatch.setattr(aero_fit, "error_stats", error_stats)
    _assert_same(json.loads(json.dumps(aero_fit.build_fits(GTRS_DIR))), fits)


def test_a_different_maximum_location_is_accepted_only_at_a_tie(fits):
    """The comparison above lets max_error_at_* differ only where the errors tie: not where they do not."""
    record = {"max_abs_error": 2.0, "max_error_at_alpha_deg": 10.0,
              ERRORS: [[10.0, 2.0], [20.0, 2.0 * (1 - 1e-12)], [30.0, 1.5]]}
    _assert_same(record, {"max_abs_error": 2.0, "max_error_at_alpha_deg": 20.0})  # a tie
    with pytest.raises(AssertionError, match="not a tie"):
        _assert_same(record, {"max_abs_error": 2.0, "max_error_at_alpha_deg": 30.0})
    with pytest.raises(AssertionError):
        _assert_same({"max_abs_error": 2.0 + 1e-3}, {"max_abs_error": 2.0})
    stored = fits["fuselage"]["D_over_q_ft2"]
    assert stored["max_error_at_alpha_deg"] in (-28.0, -152.0)  # the tie this tolerance is for


def test_figure_is_written(tmp_path, aero):
    from model.aero_figure import plot_fits

    path = plot_fits(tmp_path / "fits.png", aero)
    assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
