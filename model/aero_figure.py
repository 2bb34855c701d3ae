"""Figure of every aerodynamic fit over its GTRS table points (the paper's Fig. 2, extended to all tables)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from model import aero_fit
from model.aero import AeroModel
from model.paths import GTRS_DIR

ALPHA = np.arange(-180.0, 180.001, 0.1)
FULL = (-180.0, 180.0)
FLAP_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
MODE_I_N_DEG = {"heli": 90.0, "airplane": 0.0}


def _panel(ax, title: str, ylabel: str, xlabel: str, xlim=FULL) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_xlim(*xlim)
    if xlim == FULL:
        ax.set_xticks(range(-180, 181, 60))
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)


def _autoscale_y(ax, curves: list[tuple[np.ndarray, np.ndarray]], xlim) -> None:
    """y-limits from what lies inside xlim (matplotlib would use the whole curve)."""
    inside = [y[(x >= xlim[0]) & (x <= xlim[1])] for x, y in curves]
    lo, hi = min(v.min() for v in inside), max(v.max() for v in inside)
    pad = 0.06 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _draw(ax, fit_x, fit_y, node_x, node_y, color, label=None) -> None:
    ax.plot(fit_x, fit_y, "-", color=color, lw=1, label=label)
    ax.plot(node_x, node_y, "o", ms=2.5, mfc="none", color=color, mew=0.8)


def _fuselage(axes, aero: AeroModel) -> None:
    curves = aero_fit.fuselage_tables(GTRS_DIR)["curves"]
    panels = [
        ("L_over_q_ft2", "fuselage_L", "L/q (ft$^2$)", FULL),
        ("D_over_q_ft2", "fuselage_D", "D/q (ft$^2$)", FULL),
        ("M_over_q_ft3", "fuselage_M", "M/q (ft$^3$)", FULL),
        ("D_over_q_ft2", "fuselage_D", "D/q (ft$^2$)", (-30.0, 30.0)),
    ]
    for ax, (table, curve, label, xlim) in zip(axes, panels):
        alpha, values = curves[table]
        fit = aero.at_alpha_deg(curve, ALPHA)
        _draw(ax, ALPHA, fit, alpha, values, "tab:blue")
        zoom = " (zoom)" if xlim != FULL else ""
        k = aero.fits["fuselage"][table]["harmonics"]
        _panel(ax, f"Fuselage {label.split(' ')[0]}, K={k}{zoom}", label, r"$\alpha_F$ (deg)", xlim)
        _autoscale_y(ax, [(ALPHA, fit), (alpha, values)], xlim)


def _wing(ax, aero: AeroModel, coef: str, mode: str, xlim=FULL) -> None:
    curves = aero_fit.wing_tables(GTRS_DIR)["curves"]
    drawn = []
    for flap, color in zip(aero_fit.FLAP_LABELS, FLAP_COLORS):
        alpha, values = curves[(coef, mode, flap)]
        fit = aero.at_alpha_deg(
            f"wing_{coef}", ALPHA, flap_deg=aero_fit.flap_deg(flap), i_n_deg=MODE_I_N_DEG[mode]
        )
        _draw(ax, ALPHA, fit, alpha, values, color, f"flap {flap}")
        drawn += [(ALPHA, fit), (alpha, values)]
    k = max(r["harmonics"] for r in aero.fits["wing"][coef][mode])
    zoom = " (zoom)" if xlim != FULL else ""
    title = f"Wing $C_{{{coef[1]}}}$, {mode} mode ($i_n$={MODE_I_N_DEG[mode]:.0f}$^\\circ$), K={k}{zoom}"
    _panel(ax, title, f"$C_{{{coef[1]}}}$", r"$\alpha_W$ (deg)", xlim)
    _autoscale_y(ax, drawn, xlim)


def _wing_cm(ax, aero: AeroModel) -> None:
    _, _, rows = aero_fit.read_table(GTRS_DIR / "wing_Cm.csv")
    data = np.array(rows, dtype=float)
    i_n_deg = np.linspace(-5.0, 95.0, 201)
    for j, (flap, color) in enumerate(zip(aero_fit.FLAP_LABELS, FLAP_COLORS), start=1):
        fit = aero.wing_Cm(np.radians(i_n_deg), aero_fit.flap_deg(flap))
        _draw(ax, i_n_deg, fit, 90.0 - data[:, 0], data[:, j], color, f"flap {flap}")
    ax.plot(
        i_n_deg, aero.wing_Cm(np.radians(i_n_deg), 60.0), ":", color="gray", lw=1, label="flap 60 (blend)"
    )
    _panel(ax, "Wing-pylon $C_m$ (quartic in $\\beta_M$)", "$C_m$", r"$i_n = 90 - \beta_M$ (deg)", (-5, 95))
    ax.legend(fontsize=6)


def _wing_flap_blend(ax, aero: AeroModel) -> None:
    """C_L at alpha = 8 deg over flap and nacelle angle: the Lagrange (flap) and linear (i_n) blends."""
    flap = np.linspace(0.0, 75.0, 151)
    a = math.radians(8.0)
    for i_n_deg, style in ((0.0, "-"), (45.0, "--"), (90.0, ":")):
        cl, _ = aero.wing_CL_CD(math.cos(a), math.sin(a), math.radians(i_n_deg), flap)
        ax.plot(flap, cl, style, color="k", lw=1, label=f"fit, $i_n$={i_n_deg:.0f}$^\\circ$")
    curves = aero_fit.wing_tables(GTRS_DIR)["curves"]
    for mode, marker in (("airplane", "s"), ("heli", "o")):
        nodes = [curves[("CL", mode, f)] for f in aero_fit.FLAP_LABELS]
        at_8 = [values[alpha == 8.0][0] for alpha, values in nodes]
        flaps = [aero_fit.flap_deg(f) for f in aero_fit.FLAP_LABELS]
        ax.plot(flaps, at_8, marker, ms=5, mfc="none", color="tab:purple", label=f"table, {mode}")
    _panel(ax, "Wing $C_L$ at $\\alpha$=8$^\\circ$ vs flap (cubic Lagrange)", "$C_L$", "flap (deg)", (-2, 77))
    ax.legend(fontsize=6)


def _htail_cl(ax, aero: AeroModel, xlim=FULL) -> None:
    _, alpha, de_deg, values = aero_fit.htail_cl_tables(GTRS_DIR)
    colors = matplotlib.colormaps["coolwarm"](np.linspace(0.0, 1.0, de_deg.size))
    drawn = []
    for col, (de, color) in enumerate(zip(de_deg, colors)):
        fit = aero.at_alpha_deg("htail_CL", ALPHA, de_deg=de)
        _draw(ax, ALPHA, fit, alpha, values[:, col], color, f"$\\delta_e$={de:+g}")
        drawn += [(ALPHA, fit), (alpha, values[:, col])]
    zoom = " (zoom)" if xlim != FULL else ""
    k = aero.fits["htail_CL"]["harmonics"]
    _panel(ax, f"H-tail $C_L$, K={k}, cubic in $\\delta_e${zoom}", "$C_{L,H}$", r"$\alpha_H$ (deg)", xlim)
    _autoscale_y(ax, drawn, xlim)
    ax.legend(fontsize=5.5, ncol=2)


def _htail_cl_vs_de(ax, aero: AeroModel) -> None:
    """The cubic in elevator at a few tail angles, against the seven table columns."""
    _, alpha, de_deg, values = aero_fit.htail_cl_tables(GTRS_DIR)
    de = np.linspace(-22.0, 22.0, 89)
    for a_deg, color in zip((-40.0, -16.0, 12.0, 20.0, 140.0), ("C0", "C1", "C2", "C3", "C4")):
        c, s = math.cos(math.radians(a_deg)), math.sin(math.radians(a_deg))
        fit = aero.htail_CL(c, s, np.radians(de))
        row = int(np.flatnonzero(alpha == a_deg)[0])
        _draw(ax, de, fit, de_deg, values[row], color, f"$\\alpha_H$={a_deg:+g}")
    _panel(ax, "H-tail $C_L$ vs elevator (cubic)", "$C_{L,H}$", r"$\delta_e$ (deg)", (-22, 22))
    ax.legend(fontsize=6)


def _htail_cd(ax, aero: AeroModel) -> None:
    _, _, rows = aero_fit.read_table(GTRS_DIR / "htail_CD.csv")
    data = np.array(rows, dtype=float)
    _draw(ax, ALPHA, aero.at_alpha_deg("htail_CD", ALPHA), data[:, 0], data[:, 1], "tab:blue")
    k = aero.fits["htail_CD"]["harmonics"]
    _panel(ax, f"H-tail $C_D$, $\\delta_e$=0, K={k} (optional)", "$C_{D,H}$", r"$\alpha_H$ (deg)")


def plot_fits(out_path: Path, aero: AeroModel | None = None) -> Path:
    """Draw all fits over their table points into one PNG; returns the path written."""
    aero = aero or AeroModel.load()
    fig = Figure(figsize=(22, 15.5))
    FigureCanvasAgg(fig)  # Agg, without pyplot's global state: safe in tests and worker processes
    axes = fig.subplots(4, 5)
    _fuselage(axes[0, :4], aero)
    _htail_cd(axes[0, 4], aero)
    for row, coef in ((1, "CL"), (2, "CD")):
        _wing(axes[row, 0], aero, coef, "heli")
        _wing(axes[row, 1], aero, coef, "airplane")
        _wing(axes[row, 2], aero, coef, "heli", xlim=(-30.0, 30.0))
        _wing(axes[row, 3], aero, coef, "airplane", xlim=(-30.0, 30.0))
    # Where the airplane-mode core table (to +-40 deg) meets the heli-mode extension (from +-50 deg).
    _wing(axes[1, 4], aero, "CL", "airplane", xlim=(20.0, 100.0))
    _wing(axes[2, 4], aero, "CD", "airplane", xlim=(-130.0, -30.0))
    axes[1, 0].legend(fontsize=6)
    _wing_cm(axes[3, 0], aero)
    _wing_flap_blend(axes[3, 1], aero)
    _htail_cl(axes[3, 2], aero)
    _htail_cl(axes[3, 3], aero, xlim=(-30.0, 30.0))
    _htail_cl_vs_de(axes[3, 4], aero)
    fig.suptitle("XV-15 aerodynamic fits (lines) over GTRS CR-166536 table nodes (circles)", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=100)
    return out_path


if __name__ == "__main__":
    print(plot_fits(Path("out/aero_fits.png")))
