"""The numbers of BF05's findings (section 5, Figs. 1-6) read from a study's reductions: ``dustsph findings``.

One row per grain size, between the first output (the injection) and the last, from the fields every
reduction and every reference set keeps (dustsph.reference: the radial profiles and masses at every time, the
(R, z) fields at the first, the Fig. 6 and the last time):

- the dust lost to the star (accreted) as a fraction of the injected dust, the dust mass-weighted mean radius
  and the fraction of the dust beyond ``outer_au`` (radial migration, the depleted outer disc);
- the largest surface-density dust-to-gas ratio and midplane dust-to-gas ratio and where (the pile-ups);
- the median midplane and surface dust-to-gas ratios over ``band_au`` (the midplane ratio rises, the surface
  ratio does not);
- the radii where mu = 1/St >= 1 in the midplane (Fig. 3's mu = 1 contour reaches the midplane there);
- H_dust/H_gas at the vertical-profile radius at the first, the Fig. 6 and the last time (Fig. 5's settling);
- the slope of the dust v_z against Garaud's -z/mu at the Fig. 6 time, weighted by the dust density, over
  the cells of ``band_au`` where mu >= ``mu_strong`` (Fig. 6);
- the peak midplane gas density and its radius;
- at Fig. 7's radii, the midplane Stokes number and the column-mean dust v_R at the end over Takeuchi & Lin's
  drift from the run's own gas (``vR_dust_TL``).

A comparison with BF05 point by point quotes them from a reference set; the command regenerates them.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from ..plots.figures import FIG6_TIME_YR, FIG7_RADII_AU

__all__ = ["findings", "markdown_table", "register"]

COLUMNS = {
    "t_end_yr": ("t end [yr]", "{:.0f}"),
    "lost_to_star": ("lost to star", "{:.3f}"),
    "mean_R_start_au": ("<R> start [au]", "{:.1f}"),
    "mean_R_end_au": ("<R> end [au]", "{:.1f}"),
    "outer_fraction_start": ("outer start", "{:.3f}"),
    "outer_fraction_end": ("outer end", "{:.3f}"),
    "max_sigma_ratio": ("max S_d/S_g", "{:.3g}"),
    "max_sigma_ratio_R_au": ("at [au]", "{:.1f}"),
    "max_eps_mid": ("max eps_mid", "{:.3g}"),
    "max_eps_mid_R_au": ("at [au]", "{:.1f}"),
    "eps_mid_start": ("eps_mid start", "{:.4f}"),
    "eps_mid_end": ("eps_mid end", "{:.4f}"),
    "sigma_ratio_end": ("S_d/S_g end", "{:.4f}"),
    "mu_above_1_from_au": ("mu>=1 from [au]", "{:.1f}"),
    "mu_above_1_to_au": ("to [au]", "{:.1f}"),
    "H_ratio_start": ("H_d/H_g start", "{:.3f}"),
    "H_ratio_fig6": ("H_d/H_g Fig. 6", "{:.3f}"),
    "H_ratio_end": ("H_d/H_g end", "{:.3f}"),
    "fig6_slope": ("Fig. 6 slope", "{:.3f}"),
    "peak_rho_gas_mid_end": ("peak rho_g [g/cm3]", "{:.3g}"),
    "peak_rho_gas_mid_R_au": ("at [au]", "{:.2f}"),
    **{f"stokes_{r:g}au": (f"St {r:g} au", "{:.3g}") for r in FIG7_RADII_AU},
    **{f"drift_over_TL_{r:g}au": (f"v_R/TL {r:g} au", "{:.2f}") for r in FIG7_RADII_AU},
}


def _integral(R, f):
    f = np.where(np.isfinite(f), f, 0.0)  # trapezoids (numpy < 2 has no np.trapezoid)
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(R)))


def _time_with_fields(ds, var, target_yr):
    """Index of the time nearest ``target_yr`` after injection at which ``var`` holds values (a reference set
    keeps two-dimensional fields at a few times only); None if none does."""
    tsi = ds["time_since_injection_yr"].values
    a = ds[var].values
    have = [i for i in range(len(tsi)) if np.isfinite(a[i]).any()]
    if not have:
        return None
    return min(have, key=lambda i: abs(tsi[i] - target_yr))


def findings(ds, outer_au: float = 150.0, band_au=(50.0, 250.0), mu_strong: float = 5.0) -> dict:
    """The numbers of one grain size's reduction ``ds`` (an xarray Dataset from ``dustsph reduce``)."""
    R = ds["R"].values
    tsi = ds["time_since_injection_yr"].values
    first, last = 0, len(tsi) - 1
    sig_d = ds["sigma_dust"].values
    out = {"grain": ds.attrs.get("grain_label", "?"), "t_end_yr": float(tsi[last] - tsi[first])}

    def mass(i, mask=None):
        f = 2 * np.pi * R * sig_d[i]
        return _integral(R, f if mask is None else np.where(mask, f, 0.0))

    def mean_R(i):
        return _integral(R, 2 * np.pi * R**2 * sig_d[i]) / mass(i)

    injected = float(ds["mass_dust"].values[first])
    accreted = ds["accreted_mass_dust"].values
    out["lost_to_star"] = float(accreted[last] - accreted[first]) / injected if injected > 0 else np.nan
    out["mean_R_start_au"], out["mean_R_end_au"] = mean_R(first), mean_R(last)
    outer = R >= outer_au
    out["outer_fraction_start"] = mass(first, outer) / mass(first)
    out["outer_fraction_end"] = mass(last, outer) / mass(last)
    for key, var in (("max_sigma_ratio", "sigma_ratio"), ("max_eps_mid", "epsilon_mid")):
        v = ds[var].values[last]
        k = int(np.nanargmax(v)) if np.isfinite(v).any() else None
        out[key] = float(v[k]) if k is not None else np.nan
        out[key + "_R_au"] = float(R[k]) if k is not None else np.nan
    band = (R >= band_au[0]) & (R <= band_au[1])
    out["eps_mid_start"] = float(np.nanmedian(ds["epsilon_mid"].values[first][band]))
    out["eps_mid_end"] = float(np.nanmedian(ds["epsilon_mid"].values[last][band]))
    out["sigma_ratio_end"] = float(np.nanmedian(ds["sigma_ratio"].values[last][band]))
    st = ds["stokes_mid"].values[last]
    coupled = np.isfinite(st) & (st <= 1.0) & (sig_d[last] > 0)
    out["mu_above_1_from_au"] = float(R[coupled].min()) if coupled.any() else np.nan
    out["mu_above_1_to_au"] = float(R[coupled].max()) if coupled.any() else np.nan
    r_prof = float(ds.attrs.get("profile_radius_au", 150.0))
    ratio = ds["H_dust"].values / ds["H_gas"].values
    i6 = int(np.argmin(np.abs(tsi - tsi[first] - FIG6_TIME_YR)))
    for key, i in (("H_ratio_start", first), ("H_ratio_fig6", i6), ("H_ratio_end", last)):
        ok = np.isfinite(ratio[i])
        out[key] = float(np.interp(r_prof, R[ok], ratio[i][ok])) if ok.sum() >= 2 else np.nan
    out["fig6_slope"] = np.nan
    j = _time_with_fields(ds, "vz_dust", tsi[first] + FIG6_TIME_YR)
    if j is not None:
        vz, vg = ds["vz_dust"].values[j], ds["vz_garaud"].values[j]
        w = ds["rho_dust"].values[j]
        m = np.isfinite(vz) & np.isfinite(vg) & np.isfinite(w) & (ds["mu"].values[j] >= mu_strong)
        m &= band[:, None]
        if m.any() and np.sum(w[m] * vg[m] ** 2) > 0:
            out["fig6_slope"] = float(np.sum(w[m] * vz[m] * vg[m]) / np.sum(w[m] * vg[m] ** 2))
        out["fig6_time_yr"] = float(tsi[j] - tsi[first])
    rho = ds["rho_gas_mid"].values[last]
    k = int(np.nanargmax(rho))
    out["peak_rho_gas_mid_end"], out["peak_rho_gas_mid_R_au"] = float(rho[k]), float(R[k])
    out["peak_rho_gas_mid_start"] = float(np.nanmax(ds["rho_gas_mid"].values[first]))
    for r in FIG7_RADII_AU:
        st, v, tl = (ds[var].values[last] for var in ("stokes_mid", "vR_dust_mean", "vR_dust_TL"))
        ok = np.isfinite(st) & np.isfinite(v) & np.isfinite(tl)
        inside = ok.sum() >= 2 and R[ok].min() <= r <= R[ok].max()
        out[f"stokes_{r:g}au"] = float(np.interp(r, R[ok], st[ok])) if inside else np.nan
        out[f"drift_over_TL_{r:g}au"] = (
            float(np.interp(r, R[ok], v[ok]) / np.interp(r, R[ok], tl[ok])) if inside else np.nan
        )
    return out


def markdown_table(rows: list[dict]) -> str:
    """The rows of :func:`findings` as a Markdown table (one line per grain size)."""
    head = "| grain | " + " | ".join(label for label, _ in COLUMNS.values()) + " |"
    lines = [head, "|" + " --- |" * (len(COLUMNS) + 1)]
    for r in rows:
        cells = [r["grain"]] + [
            "-" if not np.isfinite(r.get(k, np.nan)) else fmt.format(r[k]) for k, (_, fmt) in COLUMNS.items()
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


NEEDED = (
    "sigma_dust", "sigma_ratio", "epsilon_mid", "stokes_mid", "H_dust", "H_gas", "mass_dust",
    "accreted_mass_dust", "rho_gas_mid", "rho_dust", "vz_dust", "vz_garaud", "mu", "time_since_injection_yr",
    "vR_dust_mean", "vR_dust_TL",
)  # fmt: skip


def _cmd(args) -> int:
    from .netcdf import read_netcdf

    rows = []
    for path in args.reductions:
        ds = read_netcdf(path)
        missing = [v for v in NEEDED if v not in ds.variables]
        if missing:
            raise ValueError(f"{path}: not a dustsph reduction with dust (missing {', '.join(missing)})")
        rows.append((float(ds.attrs.get("grain_size_cm", np.nan)), findings(ds, args.outer_au, args.band_au)))
    rows = [r for _, r in sorted(rows, key=lambda x: x[0])]
    if args.json:  # NaN (no such radius, no Fig. 6 cell) as null
        json.dump([{k: None if v != v else v for k, v in r.items()} for r in rows], sys.stdout, indent=1)
        print()
    else:
        print(markdown_table(rows))
    return 0


def register(subparsers) -> None:
    """Add the ``findings`` sub-command."""
    p = subparsers.add_parser(
        "findings",
        help="the numbers of BF05's findings (migration, pile-ups, dust-to-gas ratios, settling, Fig. 6's "
        "slope, peak gas density) per grain size from reduced netCDF files",
        description=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument(
        "reductions", nargs="+", metavar="FILE.nc", help="reductions (dustsph reduce), one per grain size"
    )
    p.add_argument("--outer-au", type=float, default=150.0, help="outer disc: R >= this [au] (default 150)")
    p.add_argument(
        "--band-au",
        type=float,
        nargs=2,
        default=(50.0, 250.0),
        metavar=("FROM", "TO"),
        help="radii of the median dust-to-gas ratios and of Fig. 6's slope [au] (default 50 250)",
    )
    p.add_argument("--json", action="store_true", help="one JSON list instead of the table")
    p.set_defaults(func=_cmd)
