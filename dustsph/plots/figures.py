"""The figures of BF05 (Barriere-Fouchet et al. 2005, Figs. 1-6) and one beyond it (Fig. 7), from reductions.

Every function takes the reductions of a study (a list or dict of :class:`xarray.Dataset`, one run per grain
size, as read by :func:`dustsph.analysis.reduce.read_netcdf`; several reductions of one run are joined along
time) and an output path stem, writes ``stem.png`` and ``stem.pdf``, and returns the Figure (the caller may
``fig.clear()`` it). Nothing here reads a snapshot. A grain size a figure wants but the study lacks is left
out and named in a red note at the bottom, never faked; the grey note below it gives the disc parameters (H/R
at R0, eos, N_gas) the figure depends on.

===================  =========================================================================================
``fig1_faceon``      face-on midplane dust density, one panel per size, shared log colour scale (g cm-3)
``fig2_edgeon``      edge-on (y = 0) dust density per size, with the rho_gas = 1.9e-22 g cm-3 contour
``fig3_mu_contours`` mu = 1 contours at the end for 100 um, 1 mm, 1 cm (mu = 0.5 for 10 cm), over rho_gas
``fig4_dust_to_gas`` midplane volume ratio rho_d/rho_g against R, and Sigma_d/Sigma_g beside it, per size
``fig5_vertical_profiles``  rho_dust(z) at R = 150 au for 100 um, one curve per time, light (early) to dark
``fig6_vz_contours`` v_z of 1 mm and 100 um dust 400 yr after injection: simulation beside -z/mu (Garaud)
``fig7_radial_drift`` dust v_R against grain size at several radii, with the Takeuchi & Lin (2002) curve
===================  =========================================================================================
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib as mpl
import matplotlib.ticker as mticker
import numpy as np
import xarray as xr
from matplotlib.colors import BoundaryNorm, LogNorm, Normalize
from matplotlib.lines import Line2D

from .. import units
from ..analysis.reduce import combine_by_grain_size
from .style import DENSITY_CMAP, VELOCITY_CMAP, add_notes, figure_style, new_figure, pretty_size, save_figure

__all__ = [
    "FIGURES",
    "LOWRES_SIZES",
    "draw_figures",
    "fig1_faceon",
    "fig2_edgeon",
    "fig3_mu_contours",
    "fig4_dust_to_gas",
    "fig5_vertical_profiles",
    "fig6_vz_contours",
    "fig7_radial_drift",
]

LOWRES_SIZES = ("1um", "10um", "100um", "1mm", "1cm", "10cm", "1m", "10m")  # BF05 low-resolution study
FIG3_LEVELS = {"100um": 1.0, "1mm": 1.0, "1cm": 1.0, "10cm": 0.5}  # BF05 Fig. 3
FIG5_SIZE = "100um"
FIG5_RADIUS_AU = 150.0
FIG6_SIZES = ("1mm", "100um")
FIG6_TIME_YR = 400.0
FIG7_RADII_AU = (30.0, 100.0, 200.0)
GAS_CONTOUR_GCC = 1.9e-22  # BF05 Fig. 2 outermost contour

RHO_LABEL = r"$\rho_{\rm dust}$ [g cm$^{-3}$]"
RHO_GAS_LABEL = r"$\rho_{\rm gas}$ [g cm$^{-3}$]"


# ------------------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------------------
def _canon(label) -> str:
    return units.format_length_cm(units.parse_length_cm(label))


def _study(datasets) -> dict[str, xr.Dataset]:
    if isinstance(datasets, xr.Dataset):
        datasets = [datasets]
    return combine_by_grain_size(datasets)


def _pick(study, wanted, add_extra=False):
    """(present labels in the wanted order [+ extra sizes of the study], missing labels)."""
    wanted = [_canon(w) for w in wanted]
    present = [w for w in wanted if w in study]
    missing = [w for w in wanted if w not in study]
    if add_extra:
        extra = [k for k in study if k not in wanted]
        present = sorted(present + extra, key=units.parse_length_cm)
    return present, missing


def _missing_note(missing) -> str:
    if not missing:
        return ""
    return "Not in this study, left out: " + ", ".join(pretty_size(m) for m in missing)


def _params_note(study) -> str:
    if not study:
        return ""
    ds = next(iter(study.values()))
    a = ds.attrs
    txt = (
        f"H/R = {float(a.get('H_over_R', float('nan'))):.3g} at R0 = {float(a.get('R0_au', 100.0)):g} au, "
        f"eos {a.get('eos', '?')}, N_gas = {int(ds['n_gas'].values[-1])}"
    )
    fb = a.get("disc_parameter_fallbacks", "none")
    if fb and fb != "none":
        txt += f" (fallbacks: {fb})"
    return txt + f"; dustsph {a.get('dustsph_version', '?')}"


def _tsi(ds_t) -> float:
    return float(ds_t["time_since_injection_yr"].values)


def _log_radius_axis(ax):
    """A logarithmic R axis labelled in plain numbers at 1, 2, 3 and 5 x 10^k (matplotlib's default writes
    every minor tick of a short log axis as 3x10^1, 4x10^1, ..., and they overlap)."""
    ax.set_xscale("log")

    def label(v, _pos):
        lead = v / 10 ** math.floor(math.log10(v) + 1e-9) if v > 0 else 0
        return f"{v:g}" if round(lead) in (1, 2, 3, 5) and abs(lead - round(lead)) < 1e-6 else ""

    ax.xaxis.set_major_formatter(mticker.FuncFormatter(label))
    ax.xaxis.set_minor_formatter(mticker.FuncFormatter(label))


def _density_norm(arrays, decades=6.0):
    vals = [np.asarray(a, dtype=float) for a in arrays]
    pos = np.concatenate([v[np.isfinite(v) & (v > 0)].ravel() for v in vals]) if vals else np.array([])
    if pos.size == 0:
        return LogNorm(1e-30, 1e-29)
    vmax = float(pos.max())
    vmin = max(float(pos.min()), vmax * 10.0 ** (-decades))
    if vmin >= vmax:
        vmin = vmax / 10.0
    return LogNorm(vmin, vmax)


def _density_cmap():
    return mpl.colormaps[DENSITY_CMAP].with_extremes(bad="black", under="black")


def _grid_shape(n, ncols):
    ncols = max(1, min(ncols, n))
    return math.ceil(n / ncols), ncols


def _empty_panel(ax, text):
    ax.text(
        0.5,
        0.5,
        text,
        ha="center",
        va="center",
        transform=ax.transAxes,
        color="#B22222",
        fontsize=8,
        wrap=True,
    )


def _finish(fig, study, missing, out, title=None):
    if title:
        fig.suptitle(title)
    add_notes(fig, _params_note(study), _missing_note(missing))
    save_figure(fig, out)
    return fig


def _symlog_levels(values, decades=3.0):
    """Symmetric contour levels -hi..-lo, lo..hi in 1-2-5 steps for |v| spanning decades (log-R maps mix Omega
    values orders of magnitude apart); lo..hi from the 5th to the 99th percentile of |values| (> 0)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size == 0:
        return np.linspace(-1.0, 1.0, 9)
    hi = float(np.percentile(v, 99))
    lo = max(float(np.percentile(v, 5)), hi * 10.0 ** (-decades))
    steps = [
        m * 10.0**k
        for k in range(int(np.floor(np.log10(lo))) - 1, int(np.ceil(np.log10(hi))) + 1)
        for m in (1.0, 2.0, 5.0)
    ]
    pos = [x for x in steps if lo <= x <= hi]
    if len(pos) < 2:
        return np.linspace(-hi, hi, 9)
    return np.array([-x for x in reversed(pos)] + pos)


def _zlim_where(z, mask, floor):
    """1.25 x the largest |z| where mask holds (at least ``floor``, at most the grid)."""
    zz = np.broadcast_to(np.abs(np.asarray(z))[None, :], mask.shape)
    top = float(zz[mask].max()) if np.any(mask) else float(np.abs(z).max())
    return min(max(1.25 * top, floor), float(np.abs(z).max()))


# ------------------------------------------------------------------------------------------------------------
# Fig. 1 and 2: face-on and edge-on dust densities
# ------------------------------------------------------------------------------------------------------------
def fig1_faceon(datasets, out, sizes=None, ncols: int = 4):
    """BF05 Fig. 1: face-on midplane (z = 0) dust density at the end of each run, one panel per grain size,
    one shared logarithmic colour scale in g cm-3 (black: no dust)."""
    study = _study(datasets)
    present, missing = _pick(study, sizes or LOWRES_SIZES, add_extra=sizes is None)
    nrows, ncols = _grid_shape(max(len(present), 1), ncols)
    fig = new_figure(max(2.2 * ncols + 1.0, 5.6), 2.2 * nrows + 0.7, compressed=True)
    with figure_style():
        axes = fig.subplots(nrows, ncols, squeeze=False)
        ends = [study[k].isel(time=-1) for k in present]
        norm = _density_norm([e["rho_dust_faceon"].values for e in ends])
        cmap = _density_cmap()
        mappable = None
        for ax, label, e in zip(axes.flat, present, ends, strict=False):
            x, y = e["x"].values, e["y"].values
            mappable = ax.pcolormesh(
                x,
                y,
                np.ma.masked_invalid(e["rho_dust_faceon"].values.T),
                norm=norm,
                cmap=cmap,
                shading="nearest",
                rasterized=True,
            )
            ax.set_aspect("equal")
            ax.set_title(f"{pretty_size(label)}, {_tsi(e):.0f} yr after injection")
            ax.set_xlabel("x [au]")
            ax.set_ylabel("y [au]")
        for ax in list(axes.flat)[len(present) :]:
            ax.set_axis_off()
        if not present:
            axes.flat[0].set_axis_on()
            axes.flat[0].set_xlabel("x [au]")
            axes.flat[0].set_ylabel("y [au]")
            _empty_panel(axes.flat[0], "none of the grain sizes of this figure is in the study")
        if mappable is not None:
            fig.colorbar(mappable, ax=axes, label=RHO_LABEL, shrink=0.9, extend="min")
    return _finish(fig, study, missing, out, "Face-on dust density in the midplane (z = 0), end of each run")


def fig2_edgeon(datasets, out, sizes=None, ncols: int = 2):
    """BF05 Fig. 2: edge-on (y = 0 slice) dust density at the end of each run, one panel per grain size,
    shared log colour scale; the cyan line is the rho_gas = 1.9e-22 g cm-3 contour of the same slice."""
    study = _study(datasets)
    present, missing = _pick(study, sizes or LOWRES_SIZES, add_extra=sizes is None)
    nrows, ncols = _grid_shape(max(len(present), 1), ncols)
    fig = new_figure(max(3.4 * ncols + 1.0, 5.6), 1.55 * nrows + 0.8)
    with figure_style():
        axes = fig.subplots(nrows, ncols, squeeze=False)
        ends = [study[k].isel(time=-1) for k in present]
        norm = _density_norm([e["rho_dust_edgeon"].values for e in ends])
        cmap = _density_cmap()
        mappable = None
        for ax, label, e in zip(axes.flat, present, ends, strict=False):
            x, z = e["x"].values, e["z_edge"].values
            mappable = ax.pcolormesh(
                x,
                z,
                np.ma.masked_invalid(e["rho_dust_edgeon"].values.T),
                norm=norm,
                cmap=cmap,
                shading="nearest",
                rasterized=True,
            )
            gas = e["rho_gas_edgeon"].values.T
            if np.nanmax(gas) > GAS_CONTOUR_GCC:
                ax.contour(x, z, gas, levels=[GAS_CONTOUR_GCC], colors="cyan", linewidths=0.8)
            else:
                ax.text(
                    0.02,
                    0.92,
                    "rho_gas < 1.9e-22 everywhere",
                    transform=ax.transAxes,
                    color="cyan",
                    fontsize=6.5,
                    va="top",
                )
            ax.set_title(f"{pretty_size(label)}, {_tsi(e):.0f} yr after injection")
            ax.set_xlabel("x [au]")
            ax.set_ylabel("z [au]")
        for ax in list(axes.flat)[len(present) :]:
            ax.set_axis_off()
        if not present:
            axes.flat[0].set_axis_on()
            axes.flat[0].set_xlabel("x [au]")
            axes.flat[0].set_ylabel("z [au]")
            _empty_panel(axes.flat[0], "none of the grain sizes of this figure is in the study")
        if mappable is not None:
            fig.colorbar(mappable, ax=axes, label=RHO_LABEL, shrink=0.9, extend="min")
        if present:
            axes.flat[0].legend(
                handles=[
                    Line2D([], [], color="cyan", lw=0.8, label=r"$\rho_{\rm gas}$ = 1.9e-22 g cm$^{-3}$")
                ],
                loc="lower left",
                fontsize=6.5,
                framealpha=0.6,
            )
    return _finish(fig, study, missing, out, "Edge-on dust density (slice y = 0), end of each run")


# ------------------------------------------------------------------------------------------------------------
# Fig. 3: mu contours
# ------------------------------------------------------------------------------------------------------------
def fig3_mu_contours(datasets, out, levels=None):
    """BF05 Fig. 3: contours mu = 1 (mu = 0.5 for 10 cm) in the (R, z) plane at the end of each run, over the
    azimuthally averaged gas density (grey). Inside a contour drag dominates (orbital time > stopping
    time)."""
    levels = {_canon(k): float(v) for k, v in (levels or FIG3_LEVELS).items()}
    study = _study(datasets)
    present, missing = _pick(study, list(levels))
    fig = new_figure(6.4, 3.6)
    with figure_style():
        ax = fig.subplots()
        colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
        handles = []
        zfloor = 0.0
        masks = []
        if present:
            ref = study[present[0]].isel(time=-1)
            R, z = ref["R"].values, ref["z"].values
            gas = np.ma.masked_invalid(ref["rho_gas"].values.T)
            m = ax.pcolormesh(
                R,
                z,
                gas,
                norm=_density_norm([ref["rho_gas"].values], decades=8),
                cmap=mpl.colormaps["Greys"].with_extremes(bad="white", under="white"),
                shading="nearest",
                rasterized=True,
            )
            fig.colorbar(m, ax=ax, label=RHO_GAS_LABEL + f" ({pretty_size(present[0])} run)", extend="min")
            zfloor = 4.0 * float(np.min(np.abs(np.diff(z))))
        for i, label in enumerate(present):
            e = study[label].isel(time=-1)
            mu = e["mu"].values
            lev = levels[label]
            c = colors[i % len(colors)]
            inside = np.isfinite(mu) & (mu >= lev)
            masks.append(inside)
            txt = f"{pretty_size(label)}: μ = {lev:g} ({_tsi(e):.0f} yr after injection)"
            if np.any(inside) and not np.all(inside[np.isfinite(mu)]):
                ax.contour(
                    e["R"].values,
                    e["z"].values,
                    np.nan_to_num(mu.T, nan=0.0),
                    levels=[lev],
                    colors=[c],
                    linewidths=1.4,
                )
            elif np.any(inside):
                txt += ", everywhere"
            else:
                txt += ", never reached"
            handles.append(Line2D([], [], color=c, lw=1.4, label=txt))
        if present:
            _log_radius_axis(ax)
            allmask = np.logical_or.reduce(masks) if masks else np.zeros((1, 1), bool)
            zl = _zlim_where(z, allmask, zfloor)
            ax.set_ylim(-zl, zl)
            ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.8)
        else:
            _empty_panel(ax, "none of 100 μm, 1 mm, 1 cm, 10 cm is in the study")
        ax.set_xlabel("R [au]")
        ax.set_ylabel("z [au]")
    return _finish(
        fig, study, missing, out, r"Strong-drag regions: contours of $\mu = 1/(\Omega t_s)$, end of each run"
    )


# ------------------------------------------------------------------------------------------------------------
# Fig. 4: dust-to-gas ratios
# ------------------------------------------------------------------------------------------------------------
def fig4_dust_to_gas(datasets, out, sizes=None):
    """BF05 Fig. 4: midplane volume dust-to-gas ratio against R (left) and the surface-density ratio (right)
    at the end of each run; dashed: the initial (global) dust-to-gas mass ratio."""
    study = _study(datasets)
    present, missing = _pick(study, sizes or LOWRES_SIZES, add_extra=sizes is None)
    fig = new_figure(7.4, 3.3)
    with figure_style():
        ax1, ax2 = fig.subplots(1, 2, sharey=True)
        colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
        ratio0 = []
        for i, label in enumerate(present):
            ds = study[label]
            e = ds.isel(time=-1)
            R = e["R"].values
            c = colors[i % len(colors)]
            for ax, var in ((ax1, "epsilon_mid"), (ax2, "sigma_ratio")):
                v = e[var].values.astype(float)
                v = np.where(np.isfinite(v) & (v > 0), v, np.nan)
                ax.plot(R, v, color=c, label=f"{pretty_size(label)} ({_tsi(e):.0f} yr)")
            first = ds.isel(time=0)
            mg, md = float(first["mass_gas"].values), float(first["mass_dust"].values)
            if mg > 0 and md > 0:
                ratio0.append(md / mg)
        allv = (
            np.concatenate(
                [
                    study[k].isel(time=-1)[v].values.ravel()
                    for k in present
                    for v in ("epsilon_mid", "sigma_ratio")
                ]
            )
            if present
            else np.array([])
        )
        allv = allv[np.isfinite(allv) & (allv > 0)]
        for ax in (ax1, ax2):
            _log_radius_axis(ax)
            ax.set_yscale("log")
            if allv.size:
                ax.set_ylim(max(float(allv.min()), 1e-4 * float(allv.max())) / 1.5, 1.5 * float(allv.max()))
            ax.set_xlabel("R [au]")
            if ratio0:
                ax.axhline(
                    float(np.median(ratio0)),
                    color="0.4",
                    ls="--",
                    lw=0.9,
                    label="initial mass ratio" if ax is ax1 else None,
                )
        ax1.set_ylabel(r"$\rho_{\rm dust} / \rho_{\rm gas}$ at z = 0")
        ax2.set_ylabel(r"$\Sigma_{\rm dust} / \Sigma_{\rm gas}$")
        ax2.yaxis.set_tick_params(labelleft=True)
        ax1.set_title("volume ratio in the midplane")
        ax2.set_title("surface-density ratio")
        if present:
            ax1.legend(fontsize=6.5, ncols=2)
        else:
            _empty_panel(ax1, "no grain size of this figure in the study")
    return _finish(fig, study, missing, out, "Dust-to-gas ratios at the end of each run")


# ------------------------------------------------------------------------------------------------------------
# Fig. 5: vertical profiles at R = 150 au
# ------------------------------------------------------------------------------------------------------------
def fig5_vertical_profiles(datasets, out, size: str = FIG5_SIZE):
    """BF05 Fig. 5: azimuthally averaged dust density against z at R = 150 au (the reduction's
    ``profile_radius_au``) for one grain size (100 um), one curve per output time, from dust injection (light)
    to the end (dark)."""
    study = _study(datasets)
    present, missing = _pick(study, [size])
    fig = new_figure(5.2, 3.6)
    with figure_style():
        ax = fig.subplots()
        title = f"Dust density against height, grain size {pretty_size(_canon(size))}"
        if present:
            ds = study[present[0]]
            tsi = ds["time_since_injection_yr"].values
            cmap = mpl.colormaps["Blues"]
            tnorm = Normalize(
                float(tsi.min()), float(tsi.max()) if tsi.max() > tsi.min() else float(tsi.min()) + 1
            )
            z = ds["z_vprof"].values
            for k in range(ds.sizes["time"]):
                frac = 0.25 + 0.75 * (k / max(ds.sizes["time"] - 1, 1))
                ax.plot(z, ds["rho_dust_vprof"].isel(time=k).values, color=cmap(frac), lw=1.1)
            sm = mpl.cm.ScalarMappable(
                norm=tnorm, cmap=mpl.colors.ListedColormap(cmap(np.linspace(0.25, 1, 256)))
            )
            fig.colorbar(sm, ax=ax, label="time since dust injection [yr]")
            title += f" at R = {float(ds.attrs.get('profile_radius_au', FIG5_RADIUS_AU)):g} au"
            ax.set_xlim(z.min(), z.max())
        else:
            _empty_panel(ax, f"{pretty_size(_canon(size))} is not in this study")
        ax.set_xlabel("z [au]")
        ax.set_ylabel(RHO_LABEL)
    return _finish(fig, study, missing, out, title)


# ------------------------------------------------------------------------------------------------------------
# Fig. 6: v_z contours, simulation against Garaud et al. (2004)
# ------------------------------------------------------------------------------------------------------------
def fig6_vz_contours(datasets, out, sizes=FIG6_SIZES, time_since_injection_yr: float = FIG6_TIME_YR):
    """BF05 Fig. 6: dust v_z in the (R, z) plane at the output closest to 400 yr after injection, simulation
    (left) beside the Garaud et al. (2004) strong-drag value -z/mu (right), one row per grain size (1 mm,
    100 um). Shared symmetric levels per row (m s-1, 1-2-5 steps over decades, because a log-R map mixes
    Omega values orders of magnitude apart); dashed black: mu = 1; blank: no dust."""
    study = _study(datasets)
    present, missing = _pick(study, sizes)
    nrows = max(len(present), 1)
    fig = new_figure(7.6, 2.5 * nrows + 0.7)
    with figure_style():
        axes = fig.subplots(nrows, 2, squeeze=False, sharex=True, sharey="row")
        for row, label in zip(axes, present, strict=False):
            ds = study[label]
            k = int(np.argmin(np.abs(ds["time_since_injection_yr"].values - time_since_injection_yr)))
            e = ds.isel(time=k)
            R, z = e["R"].values, e["z"].values
            sim = e["vz_dust"].values / 100.0
            rho = e["rho_dust"].values
            has = np.isfinite(sim) & (rho > 0)
            theo = np.where(has, e["vz_garaud"].values / 100.0, np.nan)
            mu = np.nan_to_num(e["mu"].values, nan=0.0)
            lev = _symlog_levels(np.concatenate([np.abs(sim[has]), np.abs(theo[has & (mu >= 1.0)])]))
            norm = BoundaryNorm(lev, 256, extend="both")
            colmax = np.max(np.where(has, rho, 0.0), axis=1, keepdims=True)
            zl = _zlim_where(z, has & (rho >= 1e-2 * colmax), 4.0 * float(np.min(np.abs(np.diff(z)))))
            cf = None
            for ax, field, name in (
                (row[0], sim, "simulation"),
                (row[1], theo, r"$-z/\mu$ (Garaud et al. 2004)"),
            ):
                ok = np.isfinite(field)
                if ok.any():
                    cf = ax.contourf(
                        R,
                        z,
                        np.ma.masked_invalid(field.T),
                        levels=lev,
                        cmap=VELOCITY_CMAP,
                        norm=norm,
                        extend="both",
                    )
                if (mu >= 1).any() and (mu < 1).any():
                    ax.contour(R, z, mu.T, levels=[1.0], colors="k", linewidths=0.7, linestyles="--")
                _log_radius_axis(ax)
                ax.set_ylim(-zl, zl)
                ax.set_title(f"{pretty_size(label)}, {name}, {_tsi(e):.0f} yr after injection", fontsize=8)
                ax.set_xlabel("R [au]")
                ax.set_ylabel("z [au]")
            if cf is not None:
                cb = fig.colorbar(cf, ax=list(row), label=r"$v_z$ [m s$^{-1}$]", shrink=0.95)
                cb.set_ticks(lev[:: max(1, len(lev) // 9)])
                cb.ax.tick_params(labelsize=6.5)
        if not present:
            for ax in axes.flat:
                ax.set_xlabel("R [au]")
                ax.set_ylabel("z [au]")
            _empty_panel(axes.flat[0], "neither 1 mm nor 100 μm is in the study")
    return _finish(
        fig,
        study,
        missing,
        out,
        f"Vertical dust velocity about {time_since_injection_yr:g} yr after injection",
    )


# ------------------------------------------------------------------------------------------------------------
# Fig. 7 (beyond BF05): radial drift against grain size
# ------------------------------------------------------------------------------------------------------------
def fig7_radial_drift(datasets, out, radii_au=FIG7_RADII_AU, sizes=None):
    """Beyond BF05: column mass-weighted mean dust v_R at the end of each run against grain size, at several
    radii (points), with the Takeuchi & Lin (2002) drift velocity (lines) computed from the reductions' gas
    (midplane Stokes number per unit size, eta_TL, v_K, the measured mean gas v_R; median over the runs)."""
    study = _study(datasets)
    present, missing = _pick(study, sizes or LOWRES_SIZES, add_extra=sizes is None)
    fig = new_figure(5.8, 3.8)
    with figure_style():
        ax = fig.subplots()
        colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
        if present:
            ends = {k: study[k].isel(time=-1) for k in present}
            ref = ends[present[0]]
            R = ref["R"].values
            radii = [r for r in radii_au if R.min() <= r <= R.max()]
            s_all = np.array([units.parse_length_cm(k) for k in present])
            s_curve = np.geomspace(min(s_all.min(), 1e-4) / 3.0, max(s_all.max(), 1e3) * 3.0, 300)
            for i, r in enumerate(radii):
                c = colors[i % len(colors)]
                st_per_cm, vrg = [], []
                pts_s, pts_v = [], []
                for e in ends.values():
                    st = float(np.interp(r, e["R"].values, np.nan_to_num(e["stokes_mid"].values, nan=np.inf)))
                    if np.isfinite(st) and st > 0:
                        st_per_cm.append(st / float(e.attrs["grain_size_cm"]))
                    vrg.append(float(np.interp(r, e["R"].values, np.nan_to_num(e["vR_gas_mean"].values))))
                    sd = float(np.interp(r, e["R"].values, e["sigma_dust"].values))
                    v = float(np.interp(r, e["R"].values, e["vR_dust_mean"].values))
                    if sd > 0 and np.isfinite(v):
                        pts_s.append(float(e.attrs["grain_size_cm"]))
                        pts_v.append(v / 100.0)
                eta = float(np.interp(r, R, ref["eta_TL"].values))
                vk = float(np.interp(r, R, ref["v_K"].values))
                if st_per_cm:
                    st_c = float(np.median(st_per_cm)) * s_curve
                    vr_gas = float(np.median(vrg))
                    v_tl = (vr_gas - eta * vk * st_c) / (1.0 + st_c**2) / 100.0
                    ax.plot(s_curve, v_tl, color=c, lw=1.2)
                ax.plot(pts_s, pts_v, "o", color=c, ms=4.5, label=f"R = {r:g} au")
            ax.axhline(0.0, color="0.6", lw=0.6)
            handles, _ = ax.get_legend_handles_labels()
            handles += [
                Line2D([], [], color="k", lw=1.2, label="Takeuchi & Lin (2002)"),
                Line2D([], [], color="k", marker="o", ls="", ms=4.5, label="simulation (end of run)"),
            ]
            ax.legend(handles=handles, fontsize=7, loc="lower left")
            ax.set_xlim(s_curve.min(), s_curve.max())
        else:
            _empty_panel(ax, "no grain size in the study")
        ax.set_xscale("log")
        ax.set_xlabel("grain size s [cm]")
        ax.set_ylabel(r"dust $v_R$ [m s$^{-1}$] (< 0: inward)")
    return _finish(fig, study, missing, out, "Radial drift velocity of the dust against grain size")


# ------------------------------------------------------------------------------------------------------------
# registry
# ------------------------------------------------------------------------------------------------------------
FIGURES = {
    "1": ("fig1_faceon", fig1_faceon),
    "2": ("fig2_edgeon", fig2_edgeon),
    "3": ("fig3_mu_contours", fig3_mu_contours),
    "4": ("fig4_dust_to_gas", fig4_dust_to_gas),
    "5": ("fig5_vertical_profiles", fig5_vertical_profiles),
    "6": ("fig6_vz_contours", fig6_vz_contours),
    "7": ("fig7_radial_drift", fig7_radial_drift),
}


def parse_figure_list(text) -> list[str]:
    """'all' or '1,2,5' (or 'fig1_faceon,...') -> figure keys; raises ValueError naming the choices."""
    if text is None or str(text).strip().lower() == "all":
        return list(FIGURES)
    keys = []
    names = {name: k for k, (name, _) in FIGURES.items()}
    for item in str(text).split(","):
        item = item.strip().lower()
        key = names[item] if item in names else item.removeprefix("fig")
        if key not in FIGURES:
            raise ValueError(
                f"figure {item!r} unknown; allowed: {', '.join(FIGURES)} or 'all' "
                f"({', '.join(n for n, _ in FIGURES.values())})"
            )
        if key not in keys:
            keys.append(key)
    return keys


def draw_figures(datasets, outdir, figures="all") -> list[Path]:
    """Draw the chosen figures (keys of :data:`FIGURES`, or 'all') into ``outdir``; returns the paths."""
    outdir = Path(outdir)
    keys = parse_figure_list(figures) if isinstance(figures, str) or figures is None else list(figures)
    study = _study(datasets)
    written = []
    for k in keys:
        name, func = FIGURES[k]
        fig = func(study, outdir / name)
        fig.clear()
        written += [outdir / f"{name}.png", outdir / f"{name}.pdf"]
    return written
