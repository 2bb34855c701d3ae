"""Fit smooth models to the GTRS aerodynamic tables and write them to configs/aero_fits.json.

Run ``python -m model.aero_fit`` to regenerate the JSON from ``configs/gtrs/*.csv``; ``--scan``
prints the error/ringing metrics for a range of harmonic counts (what the choices below rest on).

Method, per curve C(alpha) over the full circle:
  C(alpha) = a0 + sum_{k=1..K} (a_k cos k alpha + b_k sin k alpha)
fitted by regularised least squares. GTRS interpolates its tables linearly, so the function we
approximate is the piecewise-linear interpolant of the printed nodes. The objective is
  integral over the circle of (C - linear interpolant)^2      (dense 0.5-deg samples, trapezoid weights)
  + NODE_WEIGHT * mean over the printed nodes of (C - node)^2
  + RIDGE * sum_k k^4 (a_k^2 + b_k^2)                          (= 2 RIDGE * mean of C''(alpha)^2)
with the first two terms normalised to unit total weight, so RIDGE is dimensionless. The integral
term makes the weighting follow angle, not node count (the stall region has nodes every 0.5-4 deg,
the post-stall range every 10 deg) and fills gaps with the straight line GTRS uses (the tail table has
no nodes between -12 and +8 deg). The node term pulls the fit onto the printed values. The k^4 ridge
term damps high harmonics so they don't ring between sparse nodes.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from model.paths import AERO_FITS_JSON, GTRS_DIR

FIT_STEP_DEG = 0.5
NODE_WEIGHT = 4.0
RIDGE = 3.0e-6

FLAP_LABELS = ("0/0", "20/12.5", "40/25", "75/47")
WING_MODES = ("heli", "airplane")
HTAIL_DE_REF_DEG = 20.0
HTAIL_DE_POWER = 3

# Harmonics per curve: an accuracy/cost compromise read off --scan. Every harmonic costs instructions in
# every dynamics evaluation and, above all, in the exact Hessian IPOPT evaluates at every collocation point
# (about 60x the function), so the count sets the speed of every boundary-point solve. At K = 24 the wing
# C_L is within about 0.02 rms (0.05-0.07 at the stall peaks) and C_D within 0.004 rms; K = 48 would halve
# those errors at twice the cost. With RIDGE = 3e-6 the k^4 penalty already damps k ~ 24 by a fifth, which
# keeps truncation ringing below the table's own scatter (slope total-variation ratio 0.9-1.3 in --scan).
SCAN_RMS_MARGIN = 1.1
HARMONICS = {
    "fuselage/L_over_q_ft2": 24,
    "fuselage/D_over_q_ft2": 24,
    "fuselage/M_over_q_ft3": 24,
    "wing/CL/heli": 24,
    "wing/CL/airplane": 24,
    "wing/CD/heli": 24,
    "wing/CD/airplane": 24,
    "htail/CL": 24,
    "htail/CD": 24,
}


# ---------------------------------------------------------------------------------------------
# Reading the tables
# ---------------------------------------------------------------------------------------------


def read_table(path: Path) -> tuple[str, list[str], list[list[str]]]:
    """Return (source comment, header, data rows) of a GTRS CSV whose first line is '# source'."""
    with open(path, newline="") as fh:
        lines = [row for row in csv.reader(fh) if row]
    if not lines[0][0].startswith("#"):
        raise ValueError(f"{path}: expected a '# source' comment line first")
    source = ",".join(lines[0]).lstrip("#").strip()
    return source, lines[1], lines[2:]


def circle_nodes(alpha_deg: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted distinct nodes on [-180, 180): +180 is the same direction as -180, so drop it."""
    order = np.argsort(alpha_deg, kind="stable")
    alpha_deg, values = alpha_deg[order], values[order]
    if alpha_deg[-1] == 180.0:
        if alpha_deg[0] != -180.0 or abs(values[-1] - values[0]) > 1e-12:
            raise ValueError("table is not periodic: value at +180 differs from -180")
        alpha_deg, values = alpha_deg[:-1], values[:-1]
    return alpha_deg, values


def fuselage_tables(gtrs_dir: Path) -> dict:
    """{curve name: (alpha nodes, values)} for L/q, D/q, M/q, plus the source line."""
    source, header, rows = read_table(gtrs_dir / "fuselage_LDM_over_q.csv")
    data = np.array(rows, dtype=float)
    curves = {name: circle_nodes(data[:, 0], data[:, j]) for j, name in enumerate(header[1:], start=1)}
    return {"source": f"fuselage_LDM_over_q.csv: {source}", "curves": curves}


def wing_tables(gtrs_dir: Path) -> dict:
    """{(coef, mode, flap label): (alpha nodes, values)} from the long-format wing table."""
    source, header, rows = read_table(gtrs_dir / "wing_CL_CD.csv")
    if header != ["flap", "mode", "coef", "alpha_deg", "value"]:
        raise ValueError(f"wing_CL_CD.csv: unexpected header {header}")
    grouped: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
    for flap, mode, coef, alpha, value in rows:
        grouped.setdefault((coef, mode, flap), []).append((float(alpha), float(value)))
    curves = {}
    for key, pairs in grouped.items():
        arr = np.array(pairs)
        curves[key] = circle_nodes(arr[:, 0], arr[:, 1])
    return {"source": f"wing_CL_CD.csv: {source}", "curves": curves}


def flap_deg(label: str) -> float:
    """'20/12.5' (flap/flaperon) -> 20.0, the flap angle the model is parameterised by."""
    return float(label.split("/")[0])


# ---------------------------------------------------------------------------------------------
# Fourier least squares
# ---------------------------------------------------------------------------------------------


def fourier_basis(alpha_deg: np.ndarray, harmonics: int) -> np.ndarray:
    """Columns [1, cos a, ..., cos K a, sin a, ..., sin K a] (the layout of the coefficient vector)."""
    a = np.radians(np.asarray(alpha_deg, dtype=float))
    k = np.arange(1, harmonics + 1)
    return np.hstack([np.ones((a.size, 1)), np.cos(np.outer(a, k)), np.sin(np.outer(a, k))])


def ridge_diagonal(harmonics: int) -> np.ndarray:
    """sqrt of the k^4 penalty per coefficient; the constant term is free."""
    k2 = np.arange(1, harmonics + 1, dtype=float) ** 2
    return np.sqrt(RIDGE) * np.concatenate([[0.0], k2, k2])


def target_samples(alpha_nodes: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense samples of the periodic linear interpolant plus the nodes, with their sqrt-weights.

    Returns (alpha_deg, target, sqrt_weight); the integral samples and the nodes each carry
    total weight 1 and NODE_WEIGHT respectively.
    """
    grid = np.arange(-180.0, 180.0, FIT_STEP_DEG)
    closed_alpha = np.append(alpha_nodes, alpha_nodes[0] + 360.0)
    closed_values = np.append(values, values[0])
    target = np.interp(grid, closed_alpha, closed_values)
    grid_w = np.full(grid.size, 1.0 / grid.size)
    node_w = np.full(alpha_nodes.size, NODE_WEIGHT / alpha_nodes.size)
    return (
        np.concatenate([grid, alpha_nodes]),
        np.concatenate([target, values]),
        np.sqrt(np.concatenate([grid_w, node_w])),
    )


def solve_ridge(design: np.ndarray, target: np.ndarray, sqrt_w: np.ndarray, ridge: np.ndarray) -> np.ndarray:
    """min |sqrt_w (design c - target)|^2 + |ridge * c|^2, via lstsq on the stacked system."""
    lhs = np.vstack([design * sqrt_w[:, None], np.diag(ridge)])
    rhs = np.concatenate([target * sqrt_w, np.zeros(ridge.size)])
    return np.linalg.lstsq(lhs, rhs, rcond=None)[0]


def fit_fourier(alpha_nodes: np.ndarray, values: np.ndarray, harmonics: int) -> np.ndarray:
    """Coefficient vector [a0, a_1..a_K, b_1..b_K] of the fit to one table curve."""
    alpha, target, sqrt_w = target_samples(alpha_nodes, values)
    return solve_ridge(fourier_basis(alpha, harmonics), target, sqrt_w, ridge_diagonal(harmonics))


def fourier_eval(coeffs: np.ndarray, alpha_deg: np.ndarray) -> np.ndarray:
    harmonics = (len(coeffs) - 1) // 2
    return fourier_basis(alpha_deg, harmonics) @ coeffs


# ---------------------------------------------------------------------------------------------
# Quality metrics
# ---------------------------------------------------------------------------------------------


def error_stats(fit_values: np.ndarray, alpha_nodes: np.ndarray, values: np.ndarray) -> dict:
    """RMS and max |fit - node| over the distinct nodes, and where the max occurs."""
    err = fit_values - values
    i = int(np.argmax(np.abs(err)))
    return {
        "rms_error": float(np.sqrt(np.mean(err**2))),
        "max_abs_error": float(abs(err[i])),
        "max_error_at_alpha_deg": float(alpha_nodes[i]),
    }


def ringing(coeffs: np.ndarray, alpha_nodes: np.ndarray, values: np.ndarray) -> float:
    """Largest excursion of the fit, between two nodes, outside the band of its own values there.

    Only intervals whose end nodes are not local extrema of the table count: a smooth curve must
    round a peak, but between monotone nodes a fit that leaves its own end values is ringing.
    """
    n = alpha_nodes.size
    prev_v, next_v = np.roll(values, 1), np.roll(values, -1)
    extremum = (values - prev_v) * (next_v - values) <= 0.0
    at_nodes = fourier_eval(coeffs, alpha_nodes)
    dense = np.arange(-180.0, 180.0, 0.1)
    fit = fourier_eval(coeffs, dense)
    idx = np.searchsorted(alpha_nodes, dense, side="right") - 1  # -1 wraps to the last node
    lo_i, hi_i = idx % n, (idx + 1) % n
    band_lo = np.minimum(at_nodes[lo_i], at_nodes[hi_i])
    band_hi = np.maximum(at_nodes[lo_i], at_nodes[hi_i])
    excursion = np.maximum(np.maximum(band_lo - fit, fit - band_hi), 0.0)
    excursion[extremum[lo_i] | extremum[hi_i]] = 0.0
    return float(excursion.max())


def slope_tv_ratio(coeffs: np.ndarray, alpha_nodes: np.ndarray, values: np.ndarray) -> float:
    """Total variation of the fit's slope over that of the table polyline (sum of its slope jumps).

    A smooth curve through kinked data rounds the kinks and comes out at or below 1; Gibbs-type
    ringing of a truncated series adds slope reversals and pushes it above 1.
    """
    step = np.radians(0.05)
    slope = np.diff(fourier_eval(coeffs, np.arange(-180.0, 180.0, 0.05))) / step
    fit_tv = np.abs(np.diff(slope, append=slope[0])).sum()
    closed_alpha = np.radians(np.append(alpha_nodes, alpha_nodes[0] + 360.0))
    chord = np.diff(np.append(values, values[0])) / np.diff(closed_alpha)
    table_tv = np.abs(np.diff(chord, append=chord[0])).sum()
    return float(fit_tv / table_tv)


def fourier_record(coeffs: np.ndarray, alpha_nodes: np.ndarray, values: np.ndarray, source: str) -> dict:
    harmonics = (len(coeffs) - 1) // 2
    return {
        "source": source,
        "harmonics": harmonics,
        "a0": float(coeffs[0]),
        "a": [float(c) for c in coeffs[1 : harmonics + 1]],
        "b": [float(c) for c in coeffs[harmonics + 1 :]],
        "n_nodes": int(alpha_nodes.size),
        **error_stats(fourier_eval(coeffs, alpha_nodes), alpha_nodes, values),
        "max_ringing_between_nodes": ringing(coeffs, alpha_nodes, values),
        "slope_tv_ratio": slope_tv_ratio(coeffs, alpha_nodes, values),
    }


# ---------------------------------------------------------------------------------------------
# The individual tables
# ---------------------------------------------------------------------------------------------


def fit_fuselage(gtrs_dir: Path) -> dict:
    tables = fuselage_tables(gtrs_dir)
    out = {}
    for name, (alpha, values) in tables["curves"].items():
        coeffs = fit_fourier(alpha, values, HARMONICS[f"fuselage/{name}"])
        out[name] = fourier_record(coeffs, alpha, values, f"{tables['source']} [{name}]")
    return out


def fit_wing(gtrs_dir: Path) -> dict:
    tables = wing_tables(gtrs_dir)
    out: dict = {
        "flap_labels": list(FLAP_LABELS),
        "flap_nodes_deg": [flap_deg(f) for f in FLAP_LABELS],
        "blend": "C = w C_heli + (1 - w) C_airplane, w = i_n / (pi/2); cubic Lagrange in flap_deg on the "
        "coefficient vectors",
    }
    for coef in ("CL", "CD"):
        out[coef] = {}
        for mode in WING_MODES:
            records = []
            for flap in FLAP_LABELS:
                alpha, values = tables["curves"][(coef, mode, flap)]
                coeffs = fit_fourier(alpha, values, HARMONICS[f"wing/{coef}/{mode}"])
                source = f"{tables['source']} [flap {flap}, {mode}, {coef}]"
                records.append({"flap": flap, **fourier_record(coeffs, alpha, values, source)})
            out[coef][mode] = records
    return out


def fit_wing_cm(gtrs_dir: Path) -> dict:
    """Interpolating quartic in u = beta_M / 90 deg = 1 - i_n / (pi/2), one per flap (exact at nodes)."""
    source, header, rows = read_table(gtrs_dir / "wing_Cm.csv")
    data = np.array(rows, dtype=float)
    u = data[:, 0] / 90.0
    if tuple(header[1:]) != FLAP_LABELS:
        raise ValueError(f"wing_Cm.csv: unexpected flap columns {header[1:]}")
    records = []
    for j, flap in enumerate(FLAP_LABELS, start=1):
        vander = np.vander(u, u.size, increasing=True)
        coeffs = np.linalg.solve(vander, data[:, j])
        stats = error_stats(vander @ coeffs, data[:, 0], data[:, j])
        stats["max_error_at_beta_M_deg"] = stats.pop("max_error_at_alpha_deg")
        records.append({"flap": flap, "poly_u_ascending": [float(c) for c in coeffs], **stats})
    return {
        "source": f"wing_Cm.csv: {source}",
        "variable": "u = beta_M / 90 deg = 1 - i_n / (pi/2)",
        "form": "Cm = sum_m c_m u^m, interpolating the 5 beta_M nodes (0, 15, 30, 60, 90 deg)",
        "beta_M_nodes_deg": [float(b) for b in data[:, 0]],
        "flap_labels": list(FLAP_LABELS),
        "flap_nodes_deg": [flap_deg(f) for f in FLAP_LABELS],
        "per_flap": records,
    }


def htail_cl_tables(gtrs_dir: Path) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(source, alpha nodes, elevator angles in deg, values[alpha, elevator])."""
    source, header, rows = read_table(gtrs_dir / "htail_CL.csv")
    data = np.array(rows, dtype=float)
    de_deg = np.array([float(h.removeprefix("de")) for h in header[1:]])
    columns = [circle_nodes(data[:, 0], data[:, j]) for j in range(1, data.shape[1])]
    alpha = columns[0][0]
    return f"htail_CL.csv: {source}", alpha, de_deg, np.column_stack([v for _, v in columns])


def fit_htail_cl(gtrs_dir: Path) -> dict:
    """Joint fit C_L = sum_j (de/de_ref)^j F_j(alpha) to all elevator columns at once."""
    source, alpha_nodes, de_deg, values = htail_cl_tables(gtrs_dir)
    harmonics = HARMONICS["htail/CL"]
    n_coef = 2 * harmonics + 1
    blocks, targets, weights = [], [], []
    for col, de in enumerate(de_deg):
        alpha, target, sqrt_w = target_samples(alpha_nodes, values[:, col])
        basis = fourier_basis(alpha, harmonics)
        x = de / HTAIL_DE_REF_DEG
        blocks.append(np.hstack([x**j * basis for j in range(HTAIL_DE_POWER + 1)]))
        targets.append(target)
        weights.append(sqrt_w / np.sqrt(de_deg.size))
    ridge = np.tile(ridge_diagonal(harmonics), HTAIL_DE_POWER + 1)
    coeffs = solve_ridge(np.vstack(blocks), np.concatenate(targets), np.concatenate(weights), ridge)
    terms = [coeffs[j * n_coef : (j + 1) * n_coef] for j in range(HTAIL_DE_POWER + 1)]

    per_column = []
    all_err = []
    for col, de in enumerate(de_deg):
        x = de / HTAIL_DE_REF_DEG
        column_coeffs = sum(x**j * t for j, t in enumerate(terms))  # the series at this elevator angle
        fit = fourier_eval(column_coeffs, alpha_nodes)
        all_err.append(fit - values[:, col])
        per_column.append(
            {
                "de_deg": float(de),
                **error_stats(fit, alpha_nodes, values[:, col]),
                "max_ringing_between_nodes": ringing(column_coeffs, alpha_nodes, values[:, col]),
                "slope_tv_ratio": slope_tv_ratio(column_coeffs, alpha_nodes, values[:, col]),
            }
        )
    all_err = np.concatenate(all_err)
    return {
        "source": source,
        "form": "C_L = sum_j (de / de_ref)^j F_j(alpha), F_j Fourier series",
        "de_ref_deg": HTAIL_DE_REF_DEG,
        "harmonics": harmonics,
        "terms": [
            {
                "a0": float(t[0]),
                "a": [float(c) for c in t[1 : 1 + harmonics]],
                "b": [float(c) for c in t[1 + harmonics :]],
            }
            for t in terms
        ],
        "n_nodes": int(values.size),
        "rms_error": float(np.sqrt(np.mean(all_err**2))),
        "max_abs_error": float(np.abs(all_err).max()),
        "per_elevator": per_column,
    }


def fit_htail_cd(gtrs_dir: Path) -> dict:
    source, _, rows = read_table(gtrs_dir / "htail_CD.csv")
    data = np.array(rows, dtype=float)
    alpha, values = circle_nodes(data[:, 0], data[:, 1])
    coeffs = fit_fourier(alpha, values, HARMONICS["htail/CD"])
    return fourier_record(coeffs, alpha, values, f"htail_CD.csv: {source}")


def build_fits(gtrs_dir: Path = GTRS_DIR) -> dict:
    """Everything that goes into aero_fits.json (a pure function of the CSVs and the settings above)."""
    return {
        "generated_by": "model/aero_fit.py (python -m model.aero_fit); regenerate, do not edit by hand",
        "method": {
            "series": "C(alpha) = a0 + sum_k a_k cos(k alpha) + b_k sin(k alpha), alpha in rad, full circle",
            "objective": "L2 distance to the piecewise-linear table interpolant + NODE_WEIGHT * mean squared "
            "node error + RIDGE * sum_k k^4 (a_k^2 + b_k^2)",
            "fit_step_deg": FIT_STEP_DEG,
            "node_weight": NODE_WEIGHT,
            "ridge": RIDGE,
            "errors": "rms/max over the distinct table nodes (+180 is the same node as -180)",
            "max_ringing_between_nodes": "largest excursion of the fit outside the band of its own values at "
            "two bracketing nodes, over intervals whose nodes are not table extrema",
            "slope_tv_ratio": "total variation of dC/dalpha of the fit over that of the table polyline "
            "(<= ~1: no extra wiggles)",
        },
        "fuselage": fit_fuselage(gtrs_dir),
        "wing": fit_wing(gtrs_dir),
        "wing_Cm": fit_wing_cm(gtrs_dir),
        "htail_CL": fit_htail_cl(gtrs_dir),
        "htail_CD": fit_htail_cd(gtrs_dir),
    }


def write_fits(fits: dict, path: Path = AERO_FITS_JSON) -> Path:
    path.write_text(json.dumps(fits, indent=1) + "\n")
    return path


# ---------------------------------------------------------------------------------------------
# Harmonic scan (for choosing HARMONICS)
# ---------------------------------------------------------------------------------------------


def scan(gtrs_dir: Path, harmonics: list[int]) -> None:
    """Print node rms / max error and slope-TV ratio vs K for every single-variable curve."""
    curves = {f"fuselage/{n}": c for n, c in fuselage_tables(gtrs_dir)["curves"].items()}
    for (coef, mode, flap), c in wing_tables(gtrs_dir)["curves"].items():
        curves[f"wing/{coef}/{mode}/{flap}"] = c
    _, alpha, de_deg, values = htail_cl_tables(gtrs_dir)
    for col, de in enumerate(de_deg):
        curves[f"htail/CL/de{de:+g} (alone)"] = (alpha, values[:, col])
    _, _, rows = read_table(gtrs_dir / "htail_CD.csv")
    data = np.array(rows, dtype=float)
    curves["htail/CD"] = circle_nodes(data[:, 0], data[:, 1])
    print(f"{'curve':28s}" + "".join(f"{'K=' + str(k):>22s}" for k in harmonics) + "  suggested K")
    print(f"{'':28s}" + f"{'rms':>9s}{'max':>8s}{'tv':>5s}" * len(harmonics))
    for name, (alpha, values) in curves.items():
        cells, rms = [], []
        for k in harmonics:
            coeffs = fit_fourier(alpha, values, k)
            s = error_stats(fourier_eval(coeffs, alpha), alpha, values)
            tv = slope_tv_ratio(coeffs, alpha, values)
            cells.append(f"{s['rms_error']:9.2g}{s['max_abs_error']:8.2g}{tv:5.2f}")
            rms.append(s["rms_error"])
        suggested = next(k for k, r in zip(harmonics, rms) if r <= SCAN_RMS_MARGIN * rms[-1])
        print(f"{name:28s}" + "".join(cells) + f"{suggested:8d}")


def main(argv: list[str] | None = None) -> None:
    """Command line; argv=None means all defaults, so another CLI can call main() without its own
    sys.argv leaking in (``python -m model.aero_fit`` passes sys.argv[1:])."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gtrs-dir", type=Path, default=GTRS_DIR)
    parser.add_argument("--out", type=Path, default=AERO_FITS_JSON)
    parser.add_argument("--scan", type=int, nargs="*", metavar="K", help="print metrics for these K and exit")
    args = parser.parse_args([] if argv is None else argv)
    if args.scan is not None:
        scan(args.gtrs_dir, args.scan or [16, 24, 32, 40, 48, 64])
        return
    path = write_fits(build_fits(args.gtrs_dir), args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
