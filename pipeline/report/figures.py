"""Figures of sweep stores (matplotlib, PNG and PDF): H-V diagrams, optimal landings, Table 4 tornado, Monte Carlo band.

Every figure has axes with units, a legend and a caption line naming the case, Omega_min and the spec. Figures
are drawn on matplotlib's object API (no pyplot state) and saved without timestamps, so the same store gives
the same files.
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pipeline.analysis.boundary import RAY, Boundary, boundary_of, flag_name
from pipeline.analysis.quality import BIT, flagged
from pipeline.errors import AnalysisError
from pipeline.report.landings import LANDING_VARS
from pipeline.values import flag_codes

# Quality flags that keep a point in the boundary but are worth seeing on the figure.
MARKED_FLAGS = ("tf_at_bound", "family_change", "mesh_dependent", "over_power")
ROLES = ("high hover", "knee", "low hover")


def save(fig: Figure, stem: Path) -> list[Path]:
    """The figure as stem.png (150 dpi) and stem.pdf, without creation dates."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    png, pdf = stem.with_suffix(".png"), stem.with_suffix(".pdf")
    fig.savefig(png, dpi=150, metadata={"Software": None})
    fig.savefig(pdf, metadata={"CreationDate": None, "ModDate": None, "Producer": None})
    return [png, pdf]


def spec_label(ds: xr.Dataset) -> str:
    """'spec NAME: DESCRIPTION' from the store's attributes."""
    try:
        spec = json.loads(ds.attrs.get("spec", "{}"))
    except (TypeError, ValueError):
        spec = {}
    name = spec.get("name") or ds.attrs.get("title", "store")
    desc = spec.get("description") or ds.attrs.get("description", "")
    return f"spec {name}" + (f": {desc}" if desc else "")


def caption(ds: xr.Dataset, at: Mapping) -> str:
    """The caption line: case, Omega_min, nodes, delay, the other fixed coordinates, and the spec."""
    parts = []
    if "case" in at:
        parts.append(str(at["case"]).upper())
    if "omega_min" in at:
        parts.append(rf"$\bar{{\Omega}}_{{min}}$ = {float(at['omega_min']):g}")
    if "weight_lb" in at:
        parts.append(f"W = {float(at['weight_lb']):,.0f} lb")
    if "nodes" in at:
        parts.append(f"{int(at['nodes'])} nodes")
    if "pilot_delay_s" in ds.coords:  # a delay rule: the delay of each ray's branch
        parts.append(f"pilot delay by branch ({ds['pilot_delay_s'].attrs.get('comment', 'problem.delay_rule')})")
    elif "delay_s" in at:
        parts.append(f"pilot delay {float(at['delay_s']):g} s")
    if "pressure_altitude_ft" in at:
        parts.append(f"pressure altitude {float(at['pressure_altitude_ft']):,.0f} ft")
    if "oat_c" in at:
        parts.append(f"OAT {float(at['oat_c']):g} °C")
    if "isa_dev_c" in at:
        parts.append(f"ISA{float(at['isa_dev_c']):+g} °C")
    for k, v in at.items():
        if k not in ("case", "omega_min", "weight_lb", "nodes", "delay_s", "pressure_altitude_ft", "oat_c",
                     "isa_dev_c"):
            parts.append(f"{k} {v}")
    return ", ".join(parts) + "; " + spec_label(ds)


def _caption(fig: Figure, text: str) -> None:
    """The caption line under the axes (room for two lines of it is kept free of the layout)."""
    # Wrapped here, not by matplotlib (wrap=True re-measures the mathtext word by word: seconds per figure).
    width = int(fig.get_figwidth() * 20)  # characters of 6.5 pt text that fit the width, with wide glyphs
    fig.text(0.01, 0.005, textwrap.fill(text, width, break_on_hyphens=False), fontsize=6.5, ha="left", va="bottom")
    bottom = 0.3 / fig.get_figheight()
    if fig.get_layout_engine() is not None:
        fig.get_layout_engine().set(rect=(0, bottom, 1, 1 - bottom))


CASE_WORDS = {"oei": "one engine inoperative", "aei": "all engines inoperative"}
AVOID_ALPHA = 0.22  # light enough that the points and the other weights' curves show through


def diagram_title(ds: xr.Dataset, bds: xr.Dataset, fixed: Mapping) -> str:
    """The diagram's title in words: the case, the weight(s), Omega_min and the vehicle file, not the spec's name."""
    parts = []
    if "case" in fixed:
        parts.append(CASE_WORDS.get(str(fixed["case"]), str(fixed["case"])))
    weights = sorted(float(w) for w in np.atleast_1d(bds["weight_lb"].values))
    if weights:
        parts.append(f"{weights[0]:,.0f} lb" if len(weights) == 1 else f"{weights[0]:,.0f} to {weights[-1]:,.0f} lb")
    if "omega_min" in fixed:
        parts.append(rf"$\bar{{\Omega}}_{{min}}$ = {float(fixed['omega_min']):g}")
    vehicle = Path(str(ds.attrs.get("vehicle_file", ""))).name
    return "H–V diagram: " + ", ".join(parts) + (f" (vehicle {vehicle})" if vehicle else "")


def diagram_axes(ax, ds: xr.Dataset, bds: xr.Dataset, fixed: Mapping) -> None:
    """The H-V diagrams of every weight of `fixed` (the other non-kappa coordinates) drawn on `ax`, as the
    paper's Figs. 4 and 7 and a flight manual's chart: the unsafe region shaded and labelled "avoid", closed
    along V = 0 (the unsafe hover interval), the boundary curves, the reference point, the rays' points, the
    knee, ground rays, flagged and left-out points, a legend."""
    weights = [float(w) for w in bds["weight_lb"].values]
    colors = colormaps["viridis"](np.linspace(0.05, 0.85, max(len(weights), 2)))
    s_codes = flag_codes(ds["status"])
    pts = ds[["V0_kn", "h0_ft", "status", "quality"]].sel(dict(fixed)).load()
    any_flagged = any_left = any_ground = any_open = any_shaded = False
    regions = []
    for w, color in zip(weights, colors):
        sel = {**fixed, "weight_lb": w}
        b = boundary_of(bds, **sel)
        p = pts.sel(weight_lb=w)
        V, h, st, q = (p[n].values for n in ("V0_kn", "h0_ft", "status", "quality"))
        reason = bds["ray_reason"].sel(sel).values
        ground = st == s_codes.get("ground", -1)
        h = np.where(ground, 0.0, h)
        used = reason == 0
        label = f"{w:,.0f} lb" + ("" if b.status == "closed" else f" ({b.status.replace('_', ' ')})")
        # The reference search proved hover unsafe up to h_high but found no safe start above it: the high hover
        # is only bounded below there, and the curve's top is the rays' extrapolation.
        open_top = "h_high_open" in ds and bool(np.asarray(ds["h_high_open"].sel(sel).values).any())
        if open_top:
            h_open = float(np.nanmax(ds["h_high_ft"].sel(sel).values))
            label += f" (high hover ≥ {h_open:.0f} ft)"
            ax.plot([0.0], [h_open], "^", color=color, ms=8, mec="k", mew=0.5, clip_on=False)
            any_open = True
        poly = b.polygon()
        if poly is not None:  # closed: the curve runs from the high hover to the low hover, both at V = V_c
            ax.fill(b.V_kn, b.h_ft, color=color, alpha=AVOID_ALPHA, lw=0, zorder=0)
            if abs(b.V_kn[-1] - b.V_kn[0]) < 1e-6:  # both ends on the hover axis: the unsafe hover heights
                ax.plot([b.V_kn[-1], b.V_kn[0]], [b.h_ft[-1], b.h_ft[0]], "-", color=color, lw=3.0,
                        solid_capstyle="butt", clip_on=False)
            regions.append(poly)
            any_shaded = True
        if b.V_kn.size:
            ax.plot(b.V_kn, b.h_ft, "-", color=color, lw=1.6, label=label)
        else:
            ax.plot([], [], "-", color=color, label=label)
        ax.plot(V[used & ~ground], h[used & ~ground], "o", color=color, ms=3.5)
        ax.plot(V[used & ground], h[used & ground], "v", color=color, ms=5)
        marked = used & ((q & sum(BIT[f] for f in MARKED_FLAGS)) != 0)
        ax.plot(V[marked], h[marked], "s", mfc="none", mec="tab:orange", ms=8, mew=1.2)
        left = ~used & np.isfinite(V) & np.isfinite(h)
        ax.plot(V[left], h[left], "x", color="tab:red", ms=6, mew=1.4)
        if np.isfinite(b.knee_speed_kn):
            ax.plot([b.knee_speed_kn], [b.knee_height_ft], "*", color=color, ms=11, mec="k", mew=0.5)
        ref = ds[["V_c_kn", "h_c_ft"]].sel(sel)
        V_c, h_c = float(np.nanmax(ref["V_c_kn"].values)), float(np.nanmax(ref["h_c_ft"].values))
        if np.isfinite(V_c) and np.isfinite(h_c):
            ax.plot([V_c], [h_c], "P", color=color, ms=8, mec="k", mew=0.5, clip_on=False)
        any_flagged |= bool(marked.any())
        any_left |= bool(left.any())
        any_ground |= bool((used & ground).any())
    if len(weights) == 1 and regions:  # one diagram: its characteristic points named where they are
        named = (("high hover", (0.0, b.high_hover_ft), "bottom"), ("low hover", (0.0, b.low_hover_ft), "top"),
                 ("knee", (b.knee_speed_kn, b.knee_height_ft), "bottom"))
        for text, at, va in named:
            if np.all(np.isfinite(at)):
                ax.annotate(f"{text} {at[1]:.0f} ft" if text != "knee" else f"knee {at[0]:.1f} kn", at,
                            xytext=(6, 4 if va == "bottom" else -4), textcoords="offset points", fontsize=8, va=va)
    if regions:  # the label inside the largest region, where it has room
        spot = max(regions, key=lambda r: r.area).representative_point()
        ax.text(spot.x, spot.y, "AVOID", ha="center", va="center", fontsize=11, fontweight="bold", color="0.15")
    handles, labels = ax.get_legend_handles_labels()
    keys = []
    if any_shaded:
        keys.append((Patch(color=colors[0], alpha=AVOID_ALPHA + 0.1),
                     "avoid: no safe landing after an engine failure"))
        keys.append((Line2D([], [], color="0.3", lw=3.0), "unsafe hover heights (closing edge, V = 0)"))
    keys += [(Line2D([], [], ls="none", marker="o", color="0.3", ms=4), "boundary point (one ray)"),
             (Line2D([], [], ls="none", marker="*", color="0.5", mec="k", ms=10), "knee (largest speed)"),
             (Line2D([], [], ls="none", marker="P", color="0.5", mec="k", ms=8), "reference point (rays' origin)")]
    if any_ground:
        keys.append((Line2D([], [], ls="none", marker="v", color="0.3", ms=5), "ray unsafe to the ground"))
    if any_open:
        keys.append((Line2D([], [], ls="none", marker="^", color="0.5", mec="k", ms=8),
                     "hover unsafe at least up to here (high hover not bracketed)"))
    if any_flagged:
        keys.append((Line2D([], [], ls="none", marker="s", mfc="none", mec="tab:orange", ms=8),
                     "flagged, kept (" + ", ".join(f.replace("_", " ") for f in MARKED_FLAGS) + ")"))
    if any_left:
        keys.append((Line2D([], [], ls="none", marker="x", color="tab:red", ms=6), "left out (failed or flagged)"))
    ax.legend(handles + [k[0] for k in keys], labels + [k[1] for k in keys], fontsize=8, loc="upper right")
    ax.set_xlabel("speed at engine failure V₀, kn")
    ax.set_ylabel("height at engine failure h₀, ft")
    ax.set_xlim(0, ax.get_xlim()[1] * 1.08)  # room right of the knee for its label
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)


def diagram_figure(ds: xr.Dataset, bds: xr.Dataset, fixed: Mapping, stem: Path, title: str | None = None) -> list[Path]:
    """The H-V diagram figure (diagram_axes) with its title in words and caption, as stem.png and stem.pdf."""
    fig = Figure(figsize=(7.5, 5.6), layout="constrained")
    ax = fig.add_subplot()
    diagram_axes(ax, ds, bds, fixed)
    ax.set_title(title or diagram_title(ds, bds, fixed), fontsize=10)
    _caption(fig, caption(ds, fixed))
    return save(fig, stem)


def landing_rays(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping) -> dict[str, int]:
    """The rays whose stored landings represent the diagram's three characteristic points: the usable ray with
    a trajectory nearest kappa = +90 (high hover), the one nearest the knee's angle, the one nearest -90 (low
    hover). Reads only the first node's time of each ray."""
    reason = bds["ray_reason"].sel(dict(sel)).values
    has = np.isfinite(ds["t_s"].sel(dict(sel)).isel(node=0).values)
    ok = np.flatnonzero((reason == 0) & has)
    if ok.size == 0:
        return {}
    kappa = ds[RAY].values.astype(float)
    knee = float(bds["knee_kappa_deg"].sel(dict(sel)))
    out = {"high hover": int(ok[np.argmax(kappa[ok])])}
    if np.isfinite(knee):
        out["knee"] = int(ok[np.argmin(np.abs(kappa[ok] - knee))])
    out["low hover"] = int(ok[np.argmin(kappa[ok])])
    return out


def _landings(ds: xr.Dataset, sel: Mapping, rays: Mapping[str, int]) -> dict[str, dict]:
    picked = ds[list(LANDING_VARS) + ["V0_kn", "h0_ft"]].sel(dict(sel)).isel({RAY: list(rays.values())}).load()
    out = {}
    for j, (role, k) in enumerate(rays.items()):
        one = picked.isel({RAY: j})
        n = np.isfinite(one["t_s"].values)
        out[role] = {"kappa": float(ds[RAY].values[k]), "V0": float(one["V0_kn"]), "h0": float(one["h0_ft"]),
                     **{v: one[v].values[n] for v in LANDING_VARS}}
    return out


def landing_figures(ds: xr.Dataset, bds: xr.Dataset, sel: Mapping, stem_path: Path, stem_states: Path,
                    solved: Mapping | None = None) -> list[Path]:
    """The optimal landings from the high-hover point, the knee and the low-hover point, as the paper's Figs.
    5/6 (OEI) and 8/9 (AEI): height vs distance; states, controls and power vs time. `solved`: the landings
    solved at those points (pipeline/report/landings.py); without it, the stored trajectories of the rays
    nearest them, and the caption says so."""
    if solved:
        data = dict(solved)
    else:
        rays = landing_rays(ds, bds, sel)
        if not rays:
            raise AnalysisError(f"no usable ray with a stored trajectory at {dict(sel)}")
        data = _landings(ds, sel, rays)
    styles = dict(zip(ROLES, ("tab:blue", "tab:green", "tab:red")))
    label = {r: f"{r}: κ = {d['kappa']:.4g}°, V₀ = {d['V0']:.1f} kn, h₀ = {d['h0']:.0f} ft" for r, d in data.items()}
    cap = caption(ds, sel) + ("; landings solved at the characteristic points" if solved else
                              "; landings of the stored rays nearest the characteristic points")

    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.add_subplot()
    for role, d in data.items():
        ax.plot(d["x_ft"], d["h_ft"], "-o", ms=3, color=styles[role], label=label[role])
    ax.set_xlabel("horizontal distance x, ft")
    ax.set_ylabel("height h, ft")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Optimal landings after the failure: height vs distance")
    _caption(fig, cap)
    paths = save(fig, stem_path)

    panels = [("u_ft_s", "u, ft/s"), ("w_ft_s", "w, ft/s"), ("theta_deg", "θ, deg"), ("Omega_bar", r"$\bar{\Omega}$"),
              ("C_T", "C_T"), ("i_n_deg", "nacelle i_n, deg"), ("stick", r"stick $\bar{s}$"), ("power", "power, hp"),
              ("h_ft", "h, ft")]
    # Fixed margins: a constrained layout of nine axes costs seconds per figure.
    fig = Figure(figsize=(10.0, 8.0))
    axes = fig.subplots(3, 3, sharex=True, gridspec_kw={"left": 0.07, "right": 0.985, "bottom": 0.09, "top": 0.885,
                                                        "wspace": 0.28, "hspace": 0.12})
    for ax, (name, ylabel) in zip(axes.ravel(), panels):
        for role, d in data.items():
            if name == "power":
                ax.plot(d["t_s"], d["power_required_hp"], "-", color=styles[role])
                ax.plot(d["t_s"], d["power_available_hp"], "--", color=styles[role])
            else:
                ax.plot(d["t_s"], d[name], "-", color=styles[role], marker=".", ms=3)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time after failure t, s")
    fig.legend([Line2D([], [], color=styles[r]) for r in data], [label[r] for r in data], fontsize=8,
               loc="upper center", bbox_to_anchor=(0.5, 0.955), ncols=len(data), frameon=False)
    axes[2, 1].legend([Line2D([], [], color="0.3"), Line2D([], [], color="0.3", ls="--")],
                      ["required", "available"], fontsize=7)
    fig.suptitle("Optimal landings after the failure: states, controls and power", y=0.99)
    _caption(fig, cap)
    return paths + save(fig, stem_states)


def tornado_figure(rows: Sequence, ds: xr.Dataset, stem: Path) -> list[Path]:
    """Table 4 as a tornado: per parameter the change of h0 (and V0) from the nominal point for each value
    used, largest effect on top (rows: pipeline.analysis.perturbation.perturbation_table for one diagram)."""
    pert = [r for r in rows if r.label != "nominal"]
    params = sorted({r.parameter for r in pert},
                    key=lambda p: max((abs(r.dh0_ft) for r in pert if r.parameter == p and r.dh0_ft is not None),
                                      default=-1.0))
    fig = Figure(figsize=(9.0, 0.55 * len(params) + 2.2), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    nominal = next((r for r in rows if r.label == "nominal"), None)
    for ax, (key, unit, title) in zip(axes, (("dh0_ft", "ft", "Δh₀"), ("dV0_kn", "kn", "ΔV₀"))):
        for y, p in enumerate(params):
            mine = sorted((r for r in pert if r.parameter == p), key=lambda r: (r.value is None, r.value))
            for r in mine:
                d = getattr(r, key)
                up = r.value is not None and r.nominal_value is not None and r.value > r.nominal_value
                if d is None:
                    ax.text(0, y, "left out", fontsize=7, ha="center", va="center", color="tab:red")
                    continue
                ax.barh(y, d, height=0.6, color="tab:red" if up else "tab:blue", alpha=0.75)
                # The value used, inside the bar's end (outside, it would run into the tick labels).
                ax.text(d, y, f" {r.value:g} " if r.value is not None else "", fontsize=7, va="center",
                        ha="right" if d >= 0 else "left", color="white", fontweight="bold")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel(f"{title} from the nominal point, {unit}")
        ax.grid(axis="x", alpha=0.3)
    names = []
    for p in params:
        nom = next((r.nominal_value for r in pert if r.parameter == p), None)
        names.append(f"{p} (nominal {nom:g})" if nom is not None else p)
    axes[0].set_yticks(range(len(params)), names, fontsize=8)
    axes[0].legend([Line2D([], [], color="tab:red", lw=6, alpha=0.75),
                    Line2D([], [], color="tab:blue", lw=6, alpha=0.75)],
                   ["value above nominal", "value below nominal"], fontsize=7, loc="best", framealpha=0.9)
    head = "Table 4: effects of model parameter uncertainty"
    if nominal is not None and nominal.h0_ft is not None:
        head += f" (nominal h₀ = {nominal.h0_ft:.1f} ft, V₀ = {nominal.V0_kn:.2f} kn, κ = {nominal.kappa_deg:g}°)"
    fig.suptitle(head, fontsize=10)
    _caption(fig, caption(ds, rows[0].diagram if rows else {}))
    return save(fig, stem)


def monte_carlo_figure(band: xr.Dataset, ds: xr.Dataset, at: Mapping, stem: Path,
                       nominal: tuple[np.ndarray, np.ndarray, str] | None = None) -> list[Path]:
    """The Monte Carlo band on the boundary: the 5-95 % envelope of the samples' boundary points along each ray
    (and between rays), with the nominal curve (or the samples' median where no nominal store is given)."""
    one = band.sel(dict(at))
    qs = [float(q) for q in one["quantile"].values]
    lo, hi = qs.index(min(qs)), qs.index(max(qs))
    fig = Figure(figsize=(7.0, 5.2), layout="constrained")
    ax = fig.add_subplot()

    def curve(q):
        V, h = one["curve_V_kn"].values[q], one["curve_h_ft"].values[q]
        keep = np.isfinite(V)
        return V[keep], h[keep]

    (V_lo, h_lo), (V_hi, h_hi) = curve(lo), curve(hi)
    if V_lo.size and V_hi.size:
        ax.fill(np.r_[V_lo, V_hi[::-1]], np.r_[h_lo, h_hi[::-1]], color="tab:blue", alpha=0.25, lw=0,
                label=f"{100 * qs[lo]:g}–{100 * qs[hi]:g} % of {band.attrs.get('samples', '?')} samples")
    for j, k in enumerate(one[RAY].values):
        ax.plot(one["V_kn"].values[[lo, hi], j], one["h_ft"].values[[lo, hi], j], "-", color="tab:blue", lw=3,
                alpha=0.6, label="envelope on each ray" if j == 0 else None)
    if nominal is not None:
        ax.plot(nominal[0], nominal[1], "k-", lw=1.6, label=nominal[2])
    elif 0.5 in qs:
        V, h = curve(qs.index(0.5))
        ax.plot(V, h, "k--", lw=1.4, label="median of the samples (no nominal store given)")
    ax.set_xlabel("speed at engine failure V₀, kn")
    ax.set_ylabel("height at engine failure h₀, ft")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Monte Carlo band on the H–V boundary")
    _caption(fig, caption(ds, at))
    return save(fig, stem)


def diagram_status_text(bds: xr.Dataset, sel: Mapping) -> str:
    one = bds.sel(dict(sel))
    return flag_name(one["boundary_status"], int(one["boundary_status"]))


def study_figure(curves: Sequence[tuple[str, Boundary]], title: str, caption_text: str, stem: Path) -> list[Path]:
    """One study of the paper's Section VIII: the boundaries of the same diagram under each setting on one axes
    (label, Boundary), each with its knee; a diagram that did not close is named so in the legend."""
    fig = Figure(figsize=(7.5, 5.6), layout="constrained")
    ax = fig.add_subplot()
    colors = colormaps["plasma"](np.linspace(0.0, 0.8, max(len(curves), 2)))
    styles = ("-", "--", "-.", ":")
    for i, ((label, b), color) in enumerate(zip(curves, colors)):
        text = label + ("" if b.status == "closed" else f" ({b.status.replace('_', ' ')})")
        ax.plot(b.V_kn, b.h_ft, styles[i % len(styles)], color=color, lw=1.6, label=text)
        if np.isfinite(b.knee_speed_kn):
            ax.plot([b.knee_speed_kn], [b.knee_height_ft], "*", color=color, ms=11, mec="k", mew=0.5)
    ax.plot([], [], ls="none", marker="*", color="0.5", mec="k", ms=10, label="knee (largest speed)")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("speed at engine failure V₀, kn")
    ax.set_ylabel("height at engine failure h₀, ft")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    _caption(fig, caption_text)
    return save(fig, stem)


def wat_figure(ds: xr.Dataset, stem: Path) -> list[Path]:
    """The flight manual's altitude-weight limit chart (a WAT chart): pressure altitude against the largest
    weight whose H-V diagram has no unsafe hover height, one line per temperature; above a line's weight the
    H-V chart's avoid area exists. Ends of searches that did not bracket the limit are marked, not drawn."""
    fig = Figure(figsize=(5.2, 4.6))
    ax = fig.add_subplot()
    h = ds["pressure_altitude_ft"].values
    codes = ds["status"].attrs["flag_meanings"].split()
    colors = colormaps["plasma"](np.linspace(0.1, 0.8, ds.sizes["isa_dev_c"]))
    for j, dev in enumerate(ds["isa_dev_c"].values):
        w = ds["safe_weight_lb"].values[:, j]
        lo, hi = ds["bracket_low_lb"].values[:, j], ds["bracket_high_lb"].values[:, j]
        ok = np.isfinite(w)
        ax.plot(w[ok], h[ok], "o-", color=colors[j], label=f"ISA{dev:+g} °C")
        ax.errorbar(w[ok], h[ok], xerr=[w[ok] - lo[ok], hi[ok] - w[ok]], fmt="none", ecolor=colors[j], capsize=2)
        for i in np.flatnonzero(~ok):
            ax.annotate(codes[int(ds["status"].values[i, j])].replace("_", " "), (0.02, h[i]),
                        xycoords=("axes fraction", "data"), fontsize=6, color=colors[j])
    ax.set_xlabel("gross weight, lb")
    ax.set_ylabel("pressure altitude, ft")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, title="temperature", title_fontsize=7)
    vehicle = Path(str(ds.attrs.get("vehicle_file", ""))).name  # which vehicle: paper's or flight (issue 19)
    ax.set_title(f"{ds.attrs.get('case', '').upper()} altitude–weight limit for vertical operations"
                 + (f" (vehicle {vehicle})" if vehicle else ""), fontsize=9)
    fig.subplots_adjust(bottom=0.2)
    _caption(fig, "Largest weight at which an engine failure in hover lands safely from every height (bisection "
                  "on weight with hover checks; bars: the bracket). Heavier: the H-V chart has an avoid area in "
                  "hover. Engine model and basis: configs/xv15.yaml 'engine'.")
    return save(fig, stem)


def _sigma(ds: xr.Dataset, at: Mapping) -> tuple[float, str]:
    """Density ratio of a diagram's air and how it reads (sea level, standard, where the store has none)."""
    from model.atmosphere import Ambient

    def value(name):
        if name in at:
            return float(at[name])
        if name in ds.coords and ds[name].ndim == 0:
            return float(ds[name].values)
        return None

    a = Ambient.from_options(value("pressure_altitude_ft"), value("oat_c"), value("isa_dev_c"))
    if a is None:
        return 1.0, "sea level, standard day"
    return a.sigma, (f"pressure altitude {a.pressure_altitude_ft:,.0f} ft, OAT {a.oat_c:.0f} °C "
                     f"(ISA{a.isa_dev_c:+.0f}), density altitude {a.density_altitude_ft:,.0f} ft")


def manual_chart(ds: xr.Dataset, bds: xr.Dataset, fixed: Mapping, stem: Path, wat: xr.Dataset | None = None
                 ) -> list[Path]:
    """The H-V chart as a flight manual prints it: height above ground against indicated airspeed, the avoid
    area of every weight shaded, the low hover, high hover and knee of the heaviest labelled, the surface and the
    case stated; with the WAT (altitude-weight) chart beside it when one is given."""
    sigma, air = _sigma(ds, fixed)
    root = np.sqrt(sigma)
    fig = Figure(figsize=(10.5 if wat is not None else 6.5, 5.4))
    ax = fig.add_subplot(1, 2 if wat is not None else 1, 1)
    weights = sorted(float(w) for w in bds["weight_lb"].values)
    colors = colormaps["viridis"](np.linspace(0.05, 0.85, max(len(weights), 2)))
    labelled, open_top = False, False
    curves = [(w, color, boundary_of(bds, **{**fixed, "weight_lb": w}),
               _no_flight_condition(ds, {**fixed, "weight_lb": w}))
              for w, color in zip(weights, colors)]
    top = 1.12 * max([float(np.nanmax(b.h_ft)) for _, _, b, none in curves if b.h_ft.size and not none] + [1.0])
    for w, color, b, no_flight in reversed(curves):  # heaviest (largest area) first, lighter on top
        if not b.V_kn.size:
            ax.plot([], [], color=color, label=f"{w:,.0f} lb: no avoid area")
            continue
        if no_flight:  # every start beyond the power available: the chart has nothing to say there
            ax.plot([], [], color=color, ls=":", label=f"{w:,.0f} lb: no flight condition (over power)")
            continue
        V = b.V_kn * root  # KIAS ~ KEAS = KTAS sqrt(sigma)
        if V[0] > 1e-9:  # open at the top (hover unsafe above every height searched): the area goes on up
            open_top = True
            ax.fill(np.r_[V[0], V, 0.0, 0.0], np.r_[top, b.h_ft, b.h_ft[-1], top], color=color, alpha=0.25, lw=0)
        else:
            ax.fill(np.r_[V, 0.0], np.r_[b.h_ft, b.h_ft[-1]], color=color, alpha=0.25, lw=0)  # closed along V = 0
        ax.plot(V, b.h_ft, "-", color=color, lw=1.5, label=f"{w:,.0f} lb" + (" (top open)" if V[0] > 1e-9 else ""))
        if not labelled:
            labelled = True
            for name, (x, y) in (("high hover", (0.0, b.high_hover_ft)), ("low hover", (0.0, b.low_hover_ft)),
                                 ("knee", (b.knee_speed_kn * root, b.knee_height_ft))):
                if np.isfinite(x) and np.isfinite(y):
                    ax.annotate(f"{name} {y:.0f} ft" + (f", {x:.0f} KIAS" if name == "knee" else ""), (x, y),
                                xytext=(-60 if name == "knee" else 6, 6), textcoords="offset points", fontsize=7)
                    ax.plot([x], [y], "k.", ms=4)
    ax.set_xlabel("indicated airspeed, KIAS")
    ax.set_ylabel("height above ground, ft AGL")
    ax.set_xlim(left=0)
    ax.set_ylim(0, top)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, title="gross weight", title_fontsize=7, loc="upper right")
    if open_top:
        ax.annotate("top open: hover unsafe above every height searched", (0.02, 0.97), xycoords="axes fraction",
                    va="top", fontsize=7)
    case = str(fixed.get("case", "")).upper()
    ax.set_title(f"Height–velocity diagram, {case} — AVOID the shaded area", fontsize=9)
    if wat is not None:
        ax2 = fig.add_subplot(1, 2, 2)
        _wat_axes(ax2, wat)
    fig.subplots_adjust(bottom=0.24, left=0.12 if wat is None else 0.08, right=0.97, wspace=0.3)
    case_text = {"OEI": "one engine inoperative, the other at its rating (model/atmosphere.py)",
                 "AEI": "all engines inoperative"}.get(case, case)
    _caption(fig, f"{case_text}; {air}. Smooth, level, hard surface; zero wind; landing within the touchdown limits "
                  f"of eqs. 43-47. KIAS = KTAS·√σ: position error and compressibility neglected. "
                  + ("Right: the altitude–weight limit of vertical operations (above a line's weight the chart "
                     "has an avoid area in hover). " if wat is not None else "") + spec_label(ds))
    return save(fig, stem)


def _no_flight_condition(ds: xr.Dataset, at: Mapping) -> bool:
    """Every boundary point of the diagram starts beyond the all-engines power available (over_power)."""
    over = flagged(ds, "over_power", dict(at))
    return over is not None and bool(over.size) and bool(over.all())


def _wat_axes(ax, ds: xr.Dataset) -> None:
    h = ds["pressure_altitude_ft"].values
    colors = colormaps["plasma"](np.linspace(0.1, 0.8, ds.sizes["isa_dev_c"]))
    for j, dev in enumerate(ds["isa_dev_c"].values):
        w = ds["safe_weight_lb"].values[:, j]
        ok = np.isfinite(w)
        ax.plot(w[ok], h[ok], "o-", color=colors[j], label=f"ISA{dev:+g} °C")
    ax.set_xlabel("gross weight, lb")
    ax.set_ylabel("pressure altitude, ft")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, title="temperature", title_fontsize=7)
    ax.set_title(f"{ds.attrs.get('case', '').upper()} altitude–weight limit, vertical operations", fontsize=9)
