"""Reduce dustsph snapshots to gridded, azimuthally averaged fields in physical units (netCDF via xarray).

One call reduces the snapshots of ONE run (one grain size) to one :class:`xarray.Dataset` with a time axis.
All values come from SPH kernel interpolation (:mod:`dustsph.analysis.interpolate`), never from counting
particles in bins. Units: au, yr, g cm-3, g cm-2, cm s-1, s-1, Msun (masses); attributes follow CF conventions
(``units``, ``long_name``).

Contents (dimensions in brackets):

- meridional maps [time, R, z]: azimuthal averages of rho_gas, rho_dust, epsilon = rho_dust / rho_gas, the
  mass-weighted mean velocities v_R, v_z, v_phi of each species (<rho v>_phi / <rho>_phi), mu (BF05 eq. 21)
  and the Garaud et al. (2004) velocity v_z = -z/mu (BF05 eq. 22, ``vz_garaud``);
- slices: face-on midplane (z = 0) [time, x, y] and edge-on (y = 0) [time, x, z_edge] of rho_gas and rho_dust;
- radial profiles [time, R]: Sigma_gas, Sigma_dust (exact column-kernel averages), their ratio, midplane
  densities and their ratio, rms heights H_gas, H_dust of the interpolated densities, column mass-weighted
  mean v_R of each species, the midplane Stokes number and the Takeuchi & Lin (2002) drift velocity
  (``vR_dust_TL``, with the measured gas v_R), the measured midplane gas v_phi;
- time-independent theory profiles [R]: Omega_K, v_K, c_s, H/R, eta_TL, the pressure-supported v_phi,g;
- vertical profiles at R = ``profile_radius_au`` (default 150 au, BF05 Fig. 5) [time, z_vprof];
- per time: masses on particles, accreted and escaped masses, and grid-mass / particle-mass checks.

NaN marks values that are undefined: velocities where the species has no mass, epsilon where rho_gas = 0,
vz_garaud where mu = 0. A gas-only snapshot (no dust group) still reduces: its dust fields are filled with 0
(attribute ``dust_present = 0`` for a dataset without any dust), never NaN.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__, units
from ..eos import sound_speed
from ..io import list_snapshots, read_snapshot
from ..particles import DUST, GAS
from . import theory
from .interpolate import azimuthal_average, azimuthal_column, slice_map

__all__ = [
    "GRID_DEFAULTS",
    "combine_by_grain_size",
    "disc_parameters",
    "expand_snapshot_paths",
    "read_netcdf",
    "reduce_snapshots",
    "write_netcdf",
]

GRID_DEFAULTS = dict(
    nR=64,
    nz=64,
    nxy=128,
    nz_edge=64,
    nz_vprof=101,
    r_spacing="log",
    z_spacing="sinh",
    r_min_au=None,
    r_max_au=None,
    z_max_au=None,
    extent_au=None,
    z_edge_max_au=None,
    profile_radius_au=150.0,
)
R_SPACINGS = ("log", "linear")
Z_SPACINGS = ("sinh", "linear")
Z_STRETCH = (
    4.0  # z = z_max sinh(a xi) / sinh(a), xi uniform in [-1, 1]: 27x finer at the midplane than at the top
)
TIMES = ("all", "last")

SIGMA_GCM2 = units.UMASS_G / units.UDIST_CM**2
AU_PER_CODE = units.code_to_au(1.0)


# ------------------------------------------------------------------------------------------------------------
# disc parameters and grids
# ------------------------------------------------------------------------------------------------------------
def disc_parameters(config: dict, gas_pos: np.ndarray | None = None) -> dict:
    """Disc parameters (code units) from a run's config, with fallbacks.

    Uses ``config['physics']`` (eos, cs0, q, R0, M_star) and ``config['setup']`` (p, H_over_R, R0_au,
    R_in_au, R_out_au). Missing values fall back to: M_star = 1, R0 = 1 (100 au), q = 0.375, p = 1.5,
    cs0 = (H/R)_0 v_K(R0) with (H/R)_0 = setup H_over_R (else 0.05), R_in/R_out = the extent of the gas
    particles ``gas_pos`` (else 0.5 and 300 au). ``sources`` lists what came from a fallback.
    """
    phys = dict(config.get("physics", {}) or {})
    setup = dict(config.get("setup", {}) or {})
    fallbacks = []
    M_star = float(phys.get("M_star", 1.0))
    if "R0" in phys:
        R0 = float(phys["R0"])
    elif "R0_au" in setup:
        R0 = units.au_to_code(float(setup["R0_au"]))
    else:
        R0 = 1.0
        fallbacks.append("R0=100au")
    eos = phys.get("eos", "power-law")
    q_cs = float(phys.get("q", setup.get("q", 0.375)))
    if "q" not in phys and "q" not in setup:
        fallbacks.append("q=0.375")
    if eos == "isothermal":
        q_cs = 0.0
    if "cs0" in phys:
        cs0 = float(phys["cs0"])
        hr0 = cs0 / math.sqrt(M_star / R0)
    else:
        hr0 = float(setup.get("H_over_R", 0.05))
        if "H_over_R" not in setup:
            fallbacks.append("H_over_R=0.05")
        cs0 = hr0 * math.sqrt(M_star / R0)
        fallbacks.append("cs0 from H_over_R")
    p = float(setup.get("p", 1.5))
    if "p" not in setup:
        fallbacks.append("p=1.5")
    R_in = R_out = None
    if "R_in_au" in setup:
        R_in = units.au_to_code(float(setup["R_in_au"]))
    if "R_out_au" in setup:
        R_out = units.au_to_code(float(setup["R_out_au"]))
    if (R_in is None or R_out is None) and gas_pos is not None and len(gas_pos):
        Rg = np.hypot(gas_pos[:, 0], gas_pos[:, 1])
        R_in = float(max(Rg.min(), 1e-3 * Rg.max())) if R_in is None else R_in
        R_out = float(Rg.max()) if R_out is None else R_out
        fallbacks.append("R range from particles")
    if R_in is None:
        R_in = units.au_to_code(0.5)
        fallbacks.append("R_in=0.5au")
    if R_out is None:
        R_out = units.au_to_code(300.0)
        fallbacks.append("R_out=300au")
    return dict(
        M_star=M_star,
        R0=R0,
        eos=eos if eos in ("isothermal", "power-law") else "power-law",
        cs0=cs0,
        q=q_cs,
        p=p,
        H_over_R=hr0,
        R_in=R_in,
        R_out=R_out,
        fallbacks=fallbacks,
        physics=dict(eos=eos if eos in ("isothermal", "power-law") else "power-law", cs0=cs0, q=q_cs, R0=R0),
    )


def _cs_at_R(R, disc):
    R = np.asarray(R, dtype=np.float64)
    pos = np.zeros((R.size, 3))
    pos[:, 0] = R.ravel()
    return sound_speed(pos, disc["physics"]).reshape(R.shape)


def _scale_height(R, disc):
    return _cs_at_R(R, disc) / theory.keplerian_omega(R, disc["M_star"])


def _make_grid(
    disc,
    gas_pos,
    gas_h,
    *,
    nR,
    nz,
    nxy,
    nz_edge,
    nz_vprof,
    r_spacing,
    z_spacing,
    r_min_au,
    r_max_au,
    z_max_au,
    extent_au,
    z_edge_max_au,
    profile_radius_au,
):
    for name, v in (("nR", nR), ("nz", nz), ("nxy", nxy), ("nz_edge", nz_edge), ("nz_vprof", nz_vprof)):
        if int(v) != v or v < 2:
            raise ValueError(f"{name} must be an integer >= 2, got {v!r}")
    if r_spacing not in R_SPACINGS:
        raise ValueError(f"r_spacing {r_spacing!r} unknown; allowed: {', '.join(R_SPACINGS)}")
    if z_spacing not in Z_SPACINGS:
        raise ValueError(f"z_spacing {z_spacing!r} unknown; allowed: {', '.join(Z_SPACINGS)}")
    rmin = units.au_to_code(r_min_au) if r_min_au is not None else disc["R_in"]
    rmax = units.au_to_code(r_max_au) if r_max_au is not None else disc["R_out"]
    if not (rmax > rmin >= 0):
        raise ValueError(
            f"need 0 <= r_min < r_max, got {units.code_to_au(rmin)} and {units.code_to_au(rmax)} au"
        )
    if r_spacing == "log":
        if rmin <= 0:
            raise ValueError("log-spaced R needs r_min > 0 (use --r-spacing linear for R from 0)")
        R = np.geomspace(rmin, rmax, int(nR))
    else:
        R = np.linspace(rmin, rmax, int(nR))
    zmax = units.au_to_code(z_max_au) if z_max_au is not None else 3.5 * float(_scale_height(rmax, disc))
    # the slices reach as far as the gas kernels do (99.9 % of them), so the gas surface (BF05 Fig. 2) is
    # inside
    reach_R = (
        float(np.percentile(np.hypot(gas_pos[:, 0], gas_pos[:, 1]) + 2 * gas_h, 99.9)) if len(gas_h) else 0
    )
    reach_z = float(np.percentile(np.abs(gas_pos[:, 2]) + 2 * gas_h, 99.9)) if len(gas_h) else 0
    ext = units.au_to_code(extent_au) if extent_au is not None else max(rmax, reach_R)
    zedge = units.au_to_code(z_edge_max_au) if z_edge_max_au is not None else max(zmax, reach_z)
    if zmax <= 0 or ext <= 0 or zedge <= 0:
        raise ValueError("z_max, extent and z_edge_max must be positive")
    rprof = units.au_to_code(profile_radius_au)
    if rprof <= 0:
        raise ValueError("profile_radius_au must be positive")
    zpmax = 4.0 * float(_scale_height(rprof, disc))
    xi = np.linspace(-1.0, 1.0, int(nz))
    z = zmax * (np.sinh(Z_STRETCH * xi) / np.sinh(Z_STRETCH) if z_spacing == "sinh" else xi)
    return dict(
        R=R,
        z=z,
        xy=np.linspace(-ext, ext, int(nxy)),
        z_edge=np.linspace(-zedge, zedge, int(nz_edge)),
        z_vprof=np.linspace(-zpmax, zpmax, int(nz_vprof)),
        R_prof=rprof,
    )


# ------------------------------------------------------------------------------------------------------------
# per-snapshot reduction (code units inside)
# ------------------------------------------------------------------------------------------------------------
def _cyl_velocities(pos, vel):
    R = np.hypot(pos[:, 0], pos[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        vR = np.where(R > 0, (pos[:, 0] * vel[:, 0] + pos[:, 1] * vel[:, 1]) / R, 0.0)
        vphi = np.where(R > 0, (pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]) / R, 0.0)
    return vR, vphi


def _ratio(num, den, fill=np.nan):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), fill)


def _reduce_species(p, sel, grid):
    """All gridded sums for one species (code units). Returns a dict of arrays, or None if no particles."""
    if not np.any(sel):
        return None
    pos = p.pos[sel]
    vel = p.vel[sel]
    m = p.mass[sel]
    h = p.h[sel]
    vR, vphi = _cyl_velocities(pos, vel)
    w = np.stack([m, m * vR, m * vel[:, 2], m * vphi], axis=1)
    R, z = grid["R"], grid["z"]
    mer = azimuthal_average(pos, h, w, R, z)
    mid = azimuthal_average(pos, h, w, R, np.zeros(1))[:, 0, :]
    col, colz2 = azimuthal_column(pos, h, w[:, :2], R)
    vp = azimuthal_average(pos, h, w[:, [0, 2]], np.array([grid["R_prof"]]), grid["z_vprof"])[0]
    face = slice_map(pos, h, m, grid["xy"], grid["xy"], "xy", 0.0)
    edge = slice_map(pos, h, m, grid["xy"], grid["z_edge"], "xz", 0.0)
    Rb = np.hypot(pos[:, 0], pos[:, 1])
    in_range = (Rb >= R[0]) & (Rb <= R[-1])
    rho = mer[..., 0]
    sig = col[:, 0]
    return dict(
        rho=rho,
        vR=_ratio(mer[..., 1], rho),
        vz=_ratio(mer[..., 2], rho),
        vphi=_ratio(mer[..., 3], rho),
        rho_mid=mid[:, 0],
        vphi_mid=_ratio(mid[:, 3], mid[:, 0]),
        sigma=sig,
        vR_mean=_ratio(col[:, 1], sig),
        H=np.sqrt(np.maximum(_ratio(colz2[:, 0], sig), 0.0)),
        rho_vprof=vp[:, 0],
        vz_vprof=_ratio(vp[:, 1], vp[:, 0]),
        faceon=face,
        edgeon=edge,
        mass=float(m.sum()),
        mass_in_range=float(m[in_range].sum()),
        mass_grid=float(np.trapezoid(2.0 * np.pi * R * sig, R)) if len(R) > 1 else float("nan"),
    )


def _zeros_like_species(grid):
    nR, nz, nxy, nzp = len(grid["R"]), len(grid["z"]), len(grid["xy"]), len(grid["z_vprof"])
    nze = len(grid["z_edge"])
    z2 = np.zeros((nR, nz))
    zR = np.zeros(nR)
    return dict(
        rho=z2,
        vR=z2,
        vz=z2,
        vphi=z2,
        rho_mid=zR,
        vphi_mid=zR,
        sigma=zR,
        vR_mean=zR,
        H=zR,
        rho_vprof=np.zeros(nzp),
        vz_vprof=np.zeros(nzp),
        faceon=np.zeros((nxy, nxy)),
        edgeon=np.zeros((nxy, nze)),
        mass=0.0,
        mass_in_range=0.0,
        mass_grid=0.0,
    )


def _reduce_one(snap, grid, disc, grain_code):
    """Reduce one snapshot to a dict of physical-unit arrays."""
    p = snap.particles
    g = _reduce_species(p, p.species == GAS, grid)
    d = _reduce_species(p, p.species == DUST, grid)
    if g is None:
        raise ValueError("snapshot has no gas particles: cannot compute rho_gas, mu or epsilon")
    has_dust = d is not None
    if d is None:
        d = _zeros_like_species(grid)
    R, z = grid["R"], grid["z"]
    omega = theory.keplerian_omega(R, disc["M_star"])
    cs = _cs_at_R(R, disc)
    vk = theory.keplerian_velocity(R, disc["M_star"])
    out = {}
    out["rho_gas"] = units.code_to_gcc(g["rho"])
    out["rho_dust"] = units.code_to_gcc(d["rho"])
    eps = _ratio(d["rho"], g["rho"])
    out["epsilon"] = eps if has_dust else np.zeros_like(eps)
    for sp, dd in (("gas", g), ("dust", d)):
        for v in ("vR", "vz", "vphi"):
            out[f"{v}_{sp}"] = units.code_to_cms(dd[v])
    if grain_code is not None:
        s, rho_int = grain_code
        mu = theory.mu_parameter(g["rho"], cs[:, None], omega[:, None], s, rho_int)
        vzg = theory.garaud_vz(z[None, :], omega[:, None], mu)
        mu_mid = theory.mu_parameter(g["rho_mid"], cs, omega, s, rho_int)
        st_mid = _ratio(np.ones_like(mu_mid), mu_mid)
        mu_vp = theory.mu_parameter(
            g["rho_vprof"],
            _cs_at_R(grid["R_prof"], disc),
            theory.keplerian_omega(grid["R_prof"], disc["M_star"]),
            s,
            rho_int,
        )
        vzg_vp = theory.garaud_vz(
            grid["z_vprof"], theory.keplerian_omega(grid["R_prof"], disc["M_star"]), mu_vp
        )
    else:
        mu = np.zeros_like(g["rho"])
        vzg = np.zeros_like(g["rho"])
        st_mid = np.zeros_like(R)
        vzg_vp = np.zeros_like(grid["z_vprof"])
    out["mu"] = mu
    out["vz_garaud"] = units.code_to_cms(vzg)
    # radial profiles
    out["sigma_gas"] = g["sigma"] * SIGMA_GCM2
    out["sigma_dust"] = d["sigma"] * SIGMA_GCM2
    out["sigma_ratio"] = _ratio(d["sigma"], g["sigma"]) if has_dust else np.zeros_like(R)
    out["rho_gas_mid"] = units.code_to_gcc(g["rho_mid"])
    out["rho_dust_mid"] = units.code_to_gcc(d["rho_mid"])
    out["epsilon_mid"] = _ratio(d["rho_mid"], g["rho_mid"]) if has_dust else np.zeros_like(R)
    out["H_gas"] = units.code_to_au(g["H"])
    out["H_dust"] = units.code_to_au(d["H"])
    out["vR_gas_mean"] = units.code_to_cms(g["vR_mean"])
    out["vR_dust_mean"] = units.code_to_cms(d["vR_mean"])
    out["vphi_gas_mid"] = units.code_to_cms(g["vphi_mid"])
    out["stokes_mid"] = st_mid
    hr = cs / vk
    p_tl, q_tl = theory.tl_exponents(disc["p"], disc["q"])
    eta = theory.eta_takeuchi_lin(hr, p_tl, q_tl)
    vrg = np.nan_to_num(g["vR_mean"], nan=0.0)
    if grain_code is not None:
        vtl = theory.drift_velocity_takeuchi_lin(np.nan_to_num(st_mid, nan=0.0), eta, vk, vrg)
        vtl = np.where(g["sigma"] > 0, vtl, np.nan)
    else:
        vtl = np.zeros_like(R)
    out["vR_dust_TL"] = units.code_to_cms(vtl)
    out["rho_gas_vprof"] = units.code_to_gcc(g["rho_vprof"])
    out["rho_dust_vprof"] = units.code_to_gcc(d["rho_vprof"])
    out["vz_dust_vprof"] = units.code_to_cms(d["vz_vprof"])
    out["vz_garaud_vprof"] = units.code_to_cms(vzg_vp)
    for sp, dd in (("gas", g), ("dust", d)):
        out[f"rho_{sp}_faceon"] = units.code_to_gcc(dd["faceon"])
        out[f"rho_{sp}_edgeon"] = units.code_to_gcc(dd["edgeon"])
    out["mass_gas"] = g["mass"]
    out["mass_dust"] = d["mass"]
    out["grid_mass_ratio_gas"] = _ratio(np.array(g["mass_grid"]), np.array(g["mass_in_range"]))
    out["grid_mass_ratio_dust"] = (
        _ratio(np.array(d["mass_grid"]), np.array(d["mass_in_range"])) if has_dust else np.array(0.0)
    )
    out["accreted_mass_gas"], out["accreted_mass_dust"] = (float(v) for v in snap.accreted_mass)
    out["escaped_mass_gas"], out["escaped_mass_dust"] = (float(v) for v in snap.escaped_mass)
    out["n_gas"] = int(np.count_nonzero(p.species == GAS))
    out["n_dust"] = int(np.count_nonzero(p.species == DUST))
    theory_prof = dict(
        Omega=omega / units.UTIME_S,
        v_K=units.code_to_cms(vk),
        cs_mid=units.code_to_cms(cs),
        H_over_R=hr,
        eta_TL=eta,
        vphi_gas_TL=units.code_to_cms(theory.gas_rotation_velocity(vk, hr, p_tl, q_tl)),
    )
    return out, theory_prof, has_dust


# ------------------------------------------------------------------------------------------------------------
# metadata: names, units, long names
# ------------------------------------------------------------------------------------------------------------
_G = "g cm-3"
_V = "cm s-1"
VARIABLES = {
    # name: (dims, units, long_name)
    "rho_gas": (("time", "R", "z"), _G, "azimuthally averaged gas density"),
    "rho_dust": (("time", "R", "z"), _G, "azimuthally averaged dust density"),
    "epsilon": (("time", "R", "z"), "1", "volume dust-to-gas ratio rho_dust/rho_gas (NaN where rho_gas = 0)"),
    "vR_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean radial velocity of the gas"),
    "vz_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean vertical velocity of the gas"),
    "vphi_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean azimuthal velocity of the gas"),
    "vR_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean radial velocity of the dust"),
    "vz_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean vertical velocity of the dust"),
    "vphi_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean azimuthal velocity of the dust"),
    "mu": (("time", "R", "z"), "1", "mu = 1/(Omega t_s), orbital over stopping time (BF05 eq. 21)"),
    "vz_garaud": (
        ("time", "R", "z"),
        _V,
        "Garaud et al. 2004 settling velocity -z/mu = -Omega^2 t_s z (BF05 eq. 22)",
    ),
    "rho_gas_faceon": (("time", "x", "y"), _G, "gas density in the midplane slice z = 0"),
    "rho_dust_faceon": (("time", "x", "y"), _G, "dust density in the midplane slice z = 0"),
    "rho_gas_edgeon": (("time", "x", "z_edge"), _G, "gas density in the edge-on slice y = 0"),
    "rho_dust_edgeon": (("time", "x", "z_edge"), _G, "dust density in the edge-on slice y = 0"),
    "sigma_gas": (("time", "R"), "g cm-2", "azimuthally averaged gas surface density"),
    "sigma_dust": (("time", "R"), "g cm-2", "azimuthally averaged dust surface density"),
    "sigma_ratio": (("time", "R"), "1", "surface-density dust-to-gas ratio Sigma_dust/Sigma_gas"),
    "rho_gas_mid": (("time", "R"), _G, "azimuthally averaged midplane gas density"),
    "rho_dust_mid": (("time", "R"), _G, "azimuthally averaged midplane dust density"),
    "epsilon_mid": (("time", "R"), "1", "midplane volume dust-to-gas ratio"),
    "H_gas": (
        ("time", "R"),
        "au",
        "rms height of the interpolated gas density, sqrt(int rho z^2 dz / Sigma)",
    ),
    "H_dust": (("time", "R"), "au", "dust scale height: rms height of the interpolated dust density"),
    "vR_gas_mean": (("time", "R"), _V, "column mass-weighted mean radial velocity of the gas"),
    "vR_dust_mean": (("time", "R"), _V, "column mass-weighted mean radial velocity of the dust"),
    "vphi_gas_mid": (("time", "R"), _V, "mass-weighted azimuthal mean gas v_phi in the midplane"),
    "stokes_mid": (("time", "R"), "1", "midplane Stokes number Omega t_s = 1/mu(z = 0)"),
    "vR_dust_TL": (
        ("time", "R"),
        _V,
        "Takeuchi & Lin 2002 dust drift velocity at the midplane (measured gas v_R, St = stokes_mid)",
    ),
    "rho_gas_vprof": (("time", "z_vprof"), _G, "azimuthally averaged gas density at R = profile_radius_au"),
    "rho_dust_vprof": (("time", "z_vprof"), _G, "azimuthally averaged dust density at R = profile_radius_au"),
    "vz_dust_vprof": (("time", "z_vprof"), _V, "mass-weighted mean dust v_z at R = profile_radius_au"),
    "vz_garaud_vprof": (("time", "z_vprof"), _V, "Garaud v_z = -z/mu at R = profile_radius_au"),
    "mass_gas": (("time",), "Msun", "gas mass on particles"),
    "mass_dust": (("time",), "Msun", "dust mass on particles"),
    "accreted_mass_gas": (("time",), "Msun", "gas mass accreted by the star"),
    "accreted_mass_dust": (("time",), "Msun", "dust mass accreted by the star"),
    "escaped_mass_gas": (("time",), "Msun", "gas mass removed beyond the outer boundary"),
    "escaped_mass_dust": (("time",), "Msun", "dust mass removed beyond the outer boundary"),
    "grid_mass_ratio_gas": (
        ("time",),
        "1",
        "int 2 pi R Sigma_gas dR on the R grid / gas particle mass in R range",
    ),
    "grid_mass_ratio_dust": (
        ("time",),
        "1",
        "int 2 pi R Sigma_dust dR on the R grid / dust particle mass in R range",
    ),
    "n_gas": (("time",), "1", "number of gas particles"),
    "n_dust": (("time",), "1", "number of dust particles"),
}
THEORY_VARIABLES = {
    "Omega": (("R",), "s-1", "Keplerian angular frequency at the midplane"),
    "v_K": (("R",), _V, "Keplerian velocity at the midplane"),
    "cs_mid": (("R",), _V, "sound speed of the equation of state"),
    "H_over_R": (("R",), "1", "aspect ratio c_s/v_K"),
    "eta_TL": (("R",), "1", "Takeuchi & Lin 2002 eta at the midplane, -(H/R)^2 (p + q)"),
    "vphi_gas_TL": (("R",), _V, "pressure-supported gas rotation (Takeuchi & Lin 2002 eq. 7, midplane)"),
}
COORDS = {
    "time": ("yr", "time since the start of the simulation"),
    "time_since_injection_yr": ("yr", "time since dust injection"),
    "R": ("au", "cylindrical radius"),
    "z": ("au", "height above the midplane"),
    "z_edge": ("au", "height above the midplane (edge-on slice)"),
    "x": ("au", "x (face-on and edge-on slices)"),
    "y": ("au", "y (face-on slice)"),
    "z_vprof": ("au", "height above the midplane for the vertical profiles at R = profile_radius_au"),
}
_DUST_VARS = (
    "rho_dust",
    "epsilon",
    "vR_dust",
    "vz_dust",
    "vphi_dust",
    "rho_dust_faceon",
    "rho_dust_edgeon",
    "sigma_dust",
    "sigma_ratio",
    "rho_dust_mid",
    "epsilon_mid",
    "H_dust",
    "vR_dust_mean",
    "rho_dust_vprof",
    "vz_dust_vprof",
)


# ------------------------------------------------------------------------------------------------------------
# public API
# ------------------------------------------------------------------------------------------------------------
def expand_snapshot_paths(paths) -> list[Path]:
    """Files as given; a directory stands for its ``snap_NNNNN.h5`` files. Raises ValueError if none."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = list_snapshots(p)
            if not found:
                raise ValueError(f"{p}: directory holds no snapshots snap_NNNNN.h5")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise ValueError(f"{p}: no such snapshot file or run directory")
    if not out:
        raise ValueError("no snapshots given")
    return out


def _injection_time(snaps, paths):
    """Dust injection time (code units) and where it came from."""
    cfg = snaps[-1][1].config
    for where, sec in (("run.", cfg.get("run")), ("dust.", cfg.get("dust")), ("", cfg)):
        if not isinstance(sec, dict):
            continue
        if sec.get("t_inject") is not None:
            return float(sec["t_inject"]), f"config {where}t_inject"
        if sec.get("t_inject_yr") is not None:
            return units.yr_to_code(float(sec["t_inject_yr"])), f"config {where}t_inject_yr"
    first_path = snaps[0][0]
    rundir = list_snapshots(first_path.parent)
    if first_path not in rundir:  # not a run directory's snap_NNNNN.h5: do not guess from its neighbours
        rundir = []
    for cand in rundir[:64]:  # earliest snapshot of the run that holds dust
        if cand == first_path:
            break
        try:
            s = read_snapshot(cand)
        except ValueError:
            continue
        if s.grain_size_cm is not None:
            return float(s.time), f"first dust snapshot of the run directory ({cand.name})"
    for path, s in snaps:
        if s.grain_size_cm is not None:
            return float(s.time), f"first dust snapshot given ({path.name})"
    return float(snaps[0][1].time), f"first snapshot given ({snaps[0][0].name}; no dust)"


def reduce_snapshots(
    paths,
    *,
    nR: int = 64,
    nz: int = 64,
    nxy: int = 128,
    nz_edge: int = 64,
    nz_vprof: int = 101,
    r_spacing: str = "log",
    z_spacing: str = "sinh",
    r_min_au: float | None = None,
    r_max_au: float | None = None,
    z_max_au: float | None = None,
    extent_au: float | None = None,
    z_edge_max_au: float | None = None,
    profile_radius_au: float = 150.0,
    times: str = "all",
    t_inject_yr: float | None = None,
) -> xr.Dataset:
    """Reduce the snapshots of one run (one grain size) to an :class:`xarray.Dataset` (see module docstring).

    Parameters
    ----------
    paths : snapshot files and/or run directories (all ``snap_NNNNN.h5`` inside), of ONE run.
    nR, nz : points of the meridional (R, z) grid.
    nxy : points per side of the face-on (x, y) slice and along x of the edge-on slice.
    nz_edge : points along z of the edge-on (x, z_edge) slice (linear spacing).
    nz_vprof : points of the vertical profile at ``profile_radius_au``.
    r_spacing : 'log' (default) or 'linear' spacing of R.
    z_spacing : 'sinh' (default: z = z_max sinh(4 xi)/sinh(4), 27 times finer at the midplane than at
        |z| = z_max, so thin inner and settled layers are resolved) or 'linear'.
    r_min_au, r_max_au : R range [au]; default the disc's R_in, R_out from the config (else the gas extent).
    z_max_au : half height of the (R, z) grid and edge-on slice [au]; default 3.5 H(R_max).
    extent_au : half width of the face-on / edge-on slices [au]; default max(R_max, the radius within which
        99.9 % of the gas kernels R_b + 2 h_b lie).
    z_edge_max_au : half height of the edge-on slice [au]; default max(z_max, the height within which 99.9 %
        of the gas kernels |z_b| + 2 h_b lie), so that the gas surface (BF05 Fig. 2 contour) is inside.
    profile_radius_au : radius of the vertical profiles [au] (BF05 Fig. 5: 150 au).
    times : 'all' (a time axis over every snapshot) or 'last' (the latest snapshot only).
    t_inject_yr : dust injection time [yr]; default the config's ``t_inject`` (code units; looked up in
        ``run``, then ``dust``, then the top level; ``t_inject_yr`` in years also accepted), else the time of
        the first dust snapshot in the run directory (else of the first snapshot given).

    Returns
    -------
    xarray.Dataset with dimension ``time`` (length >= 1), CF attributes, and attributes ``grain_size_cm``,
    ``grain_label``, ``grain_density_gcc``, ``config`` (JSON), ``dustsph_version``, ``dust_present``.

    Raises
    ------
    ValueError
        No snapshots, unreadable files, snapshots of different grain sizes, duplicate times, bad grid options.
    """
    if times not in TIMES:
        raise ValueError(f"times {times!r} unknown; allowed: {', '.join(TIMES)}")
    files = expand_snapshot_paths(paths)
    snaps = [(f, read_snapshot(f)) for f in dict.fromkeys(files)]
    snaps.sort(key=lambda ps: ps[1].time)
    tvals = [s.time for _, s in snaps]
    if len(set(tvals)) != len(tvals):
        dup = sorted({t for t in tvals if tvals.count(t) > 1})
        raise ValueError(
            f"several snapshots share the time {units.code_to_yr(dup[0]):.6g} yr: "
            "give the snapshots of one run"
        )
    sizes = {s.grain_size_cm for _, s in snaps if s.grain_size_cm is not None}
    if len(sizes) > 1:
        raise ValueError(
            "snapshots of different grain sizes ("
            + ", ".join(units.format_length_cm(x) for x in sorted(sizes))
            + "): reduce one run (one grain size) per call"
        )
    dens = {s.grain_density_gcc for _, s in snaps if s.grain_density_gcc is not None}
    grain_cm = sizes.pop() if sizes else None
    grain_gcc = dens.pop() if dens else None
    t_inj, t_inj_src = _injection_time(snaps, files)
    if t_inject_yr is not None:
        t_inj, t_inj_src = units.yr_to_code(float(t_inject_yr)), "given t_inject_yr"
    if times == "last":
        snaps = snaps[-1:]
    first = snaps[0][1]
    gsel = first.particles.species == GAS
    disc = disc_parameters(first.config, first.particles.pos[gsel])
    grid = _make_grid(
        disc,
        first.particles.pos[gsel],
        first.particles.h[gsel],
        nR=nR,
        nz=nz,
        nxy=nxy,
        nz_edge=nz_edge,
        nz_vprof=nz_vprof,
        r_spacing=r_spacing,
        z_spacing=z_spacing,
        r_min_au=r_min_au,
        r_max_au=r_max_au,
        z_max_au=z_max_au,
        extent_au=extent_au,
        z_edge_max_au=z_edge_max_au,
        profile_radius_au=profile_radius_au,
    )
    grain_code = None
    if grain_cm is not None:
        grain_code = (units.cm_to_code(grain_cm), units.gcc_to_code(grain_gcc))
    rows = []
    any_dust = False
    theory_prof = None
    for path, s in snaps:
        try:
            out, theory_prof, has_dust = _reduce_one(s, grid, disc, grain_code)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        any_dust |= has_dust
        rows.append(out)

    time_yr = np.array([units.code_to_yr(s.time) for _, s in snaps])
    coords = {
        "time": ("time", time_yr),
        "time_since_injection_yr": ("time", time_yr - units.code_to_yr(t_inj)),
        "R": ("R", units.code_to_au(grid["R"])),
        "z": ("z", units.code_to_au(grid["z"])),
        "z_edge": ("z_edge", units.code_to_au(grid["z_edge"])),
        "x": ("x", units.code_to_au(grid["xy"])),
        "y": ("y", units.code_to_au(grid["xy"])),
        "z_vprof": ("z_vprof", units.code_to_au(grid["z_vprof"])),
    }
    data_vars = {}
    for name, (dims, unit, long_name) in VARIABLES.items():
        arr = np.stack(
            [np.asarray(r[name], dtype=np.int64 if name.startswith("n_") else np.float64) for r in rows]
        )
        if not any_dust and name in _DUST_VARS:
            arr = np.zeros_like(arr)
        data_vars[name] = (dims, arr, {"units": unit, "long_name": long_name})
    for name, (dims, unit, long_name) in THEORY_VARIABLES.items():
        data_vars[name] = (
            dims,
            np.asarray(theory_prof[name], dtype=np.float64),
            {"units": unit, "long_name": long_name},
        )
    ds = xr.Dataset(data_vars, coords=coords)
    for c, (unit, long_name) in COORDS.items():
        ds[c].attrs.update(units=unit, long_name=long_name)
    ds["time"].attrs["standard_name"] = "time"
    ds["z"].attrs["positive"] = "up"
    ds["z_edge"].attrs["positive"] = "up"

    cfg = snaps[-1][1].config
    label = units.format_length_cm(grain_cm) if grain_cm is not None else "none"
    ds.attrs.update(
        {
            "Conventions": "CF-1.8",
            "title": f"dustsph reduction, grain size {label}",
            "source": f"dustsph {__version__}",
            "history": f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} dustsph reduce "
            f"({len(snaps)} snapshot(s))",
            "dustsph_version": __version__,
            "grain_size_cm": float(grain_cm) if grain_cm is not None else 0.0,
            "grain_label": label,
            "grain_density_gcc": float(grain_gcc) if grain_gcc is not None else 0.0,
            "dust_present": int(any_dust),
            "config": json.dumps(cfg, sort_keys=True, default=str),
            "snapshots": "\n".join(str(p) for p, _ in snaps),
            "H_over_R": float(disc["H_over_R"]),
            "R0_au": float(units.code_to_au(disc["R0"])),
            "eos": disc["eos"],
            "p_sigma": float(disc["p"]),
            "q_cs": float(disc["q"]),
            "disc_parameter_fallbacks": ", ".join(disc["fallbacks"]) or "none",
            "t_inject_yr": float(units.code_to_yr(t_inj)),
            "t_inject_source": t_inj_src,
            "profile_radius_au": float(units.code_to_au(grid["R_prof"])),
            "R_spacing": r_spacing,
            "z_spacing": z_spacing,
            "interpolation": (
                "SPH M4 kernel interpolation: exact azimuthal ring averages (Gauss-Legendre in phi), "
                "column-kernel surface densities, point-sampled slices"
            ),
            "velocity_averaging": "mass-weighted: <rho v>_phi / <rho>_phi (NaN where a species has no mass)",
            "dust_fields": (
                "interpolated from the dust particles"
                if any_dust
                else "no dust in these snapshots: dust fields are filled with 0 (not NaN); "
                "mu and vz_garaud are 0 without a grain size"
            ),
        }
    )
    return ds


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` to netCDF4 (zlib-compressed) atomically: a temporary file in the same folder, renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars}
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=enc)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_netcdf(path) -> xr.Dataset:
    """Load a reduction written by :func:`write_netcdf` into memory (file closed); ValueError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        ds = xr.load_dataset(path, engine="netcdf4")
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable netCDF file ({e})") from None
    if "grain_label" not in ds.attrs or "dustsph_version" not in ds.attrs:
        raise ValueError(f"{path}: not a dustsph reduction (no grain_label / dustsph_version attributes)")
    ds.attrs["source_file"] = str(path)
    return ds


def combine_by_grain_size(datasets) -> dict[str, xr.Dataset]:
    """Group reductions by grain size, sorted by size: {grain_label: Dataset}.

    Datasets of the same grain size and the same config (one run reduced in pieces) are joined along time;
    the same grain size with different configs raises ValueError (give one study at a time). Gas-only
    reductions (grain_label 'none') are dropped.
    """
    if isinstance(datasets, dict):
        datasets = list(datasets.values())
    groups: dict[float, list] = {}
    for ds in datasets:
        if not int(ds.attrs.get("dust_present", 1)) or ds.attrs.get("grain_label") == "none":
            continue
        groups.setdefault(float(ds.attrs["grain_size_cm"]), []).append(ds)
    out = {}
    for size in sorted(groups):
        dss = groups[size]
        cfgs = {d.attrs.get("config") for d in dss}
        if len(cfgs) > 1:
            names = ", ".join(str(d.attrs.get("source_file", "?")) for d in dss)
            raise ValueError(
                f"several runs of grain size {units.format_length_cm(size)} ({names}): "
                "give one run per grain size"
            )
        if len(dss) == 1:
            ds = dss[0]
        else:
            try:
                ds = xr.concat(
                    dss,
                    dim="time",
                    data_vars="minimal",
                    coords="minimal",
                    compat="override",
                    join="exact",
                    combine_attrs="override",
                )
            except ValueError:
                names = ", ".join(str(d.attrs.get("source_file", "?")) for d in dss)
                raise ValueError(
                    f"reductions of the {units.format_length_cm(size)} run on different grids ({names}): "
                    "reduce them with the same grid options"
                ) from None
            ds = ds.sortby("time")
            _, idx = np.unique(ds["time"].values, return_index=True)
            ds = ds.isel(time=np.sort(idx))
        out[ds.attrs["grain_label"]] = ds
    return out
