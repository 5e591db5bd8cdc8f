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
import os
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__, units
from ..io import list_snapshots, read_snapshot
from ..kernel import kernel_code, support
from ..particles import DUST, GAS
from . import theory
from .grid import GridSpec, _cs_at_R, disc_parameters, make_grid
from .interpolate import azimuthal_average, azimuthal_column, slice_map
from .netcdf import combine_by_grain_size, read_netcdf, write_netcdf
from .variables import _DUST_VARS, COORDS, THEORY_VARIABLES, VARIABLES

__all__ = [
    "GridSpec",
    "combine_by_grain_size",
    "disc_parameters",
    "expand_snapshot_paths",
    "read_netcdf",
    "reduce_snapshots",
    "write_netcdf",
]

TIMES = ("all", "last")
SIGMA_GCM2 = units.UMASS_G / units.UDIST_CM**2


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


def _reduce_species(p, sel, grid, kernel):
    """All gridded sums for one species (code units) with the run's ``kernel``. Returns a dict of arrays,
    or None if no particles."""
    if not np.any(sel):
        return None
    pos = p.pos[sel]
    vel = p.vel[sel]
    m = p.mass[sel]
    h = p.h[sel]
    vR, vphi = _cyl_velocities(pos, vel)
    w = np.stack([m, m * vR, m * vel[:, 2], m * vphi], axis=1)
    R, z = grid["R"], grid["z"]
    mer = azimuthal_average(pos, h, w, R, z, kernel=kernel)
    mid = azimuthal_average(pos, h, w, R, np.zeros(1), kernel=kernel)[:, 0, :]
    col, colz2 = azimuthal_column(pos, h, w[:, :2], R, kernel=kernel)
    vp = azimuthal_average(pos, h, w[:, [0, 2]], np.array([grid["R_prof"]]), grid["z_vprof"], kernel=kernel)[
        0
    ]
    face = slice_map(pos, h, m, grid["xy"], grid["xy"], "xy", 0.0, kernel=kernel)
    edge = slice_map(pos, h, m, grid["xy"], grid["z_edge"], "xz", 0.0, kernel=kernel)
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


def _reduce_one(snap, grid, disc, grain_code, kernel):
    """Reduce one snapshot to a dict of physical-unit arrays."""
    p = snap.particles
    g = _reduce_species(p, p.species == GAS, grid, kernel)
    d = _reduce_species(p, p.species == DUST, grid, kernel)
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
    last = snaps[-1][1]
    if last.t_inject is not None:
        return float(last.t_inject), "snapshot t_inject"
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
    paths, grid: GridSpec | None = None, *, times: str = "all", t_inject_yr: float | None = None, **options
) -> xr.Dataset:
    """Reduce the snapshots of one run (one grain size) to an :class:`xarray.Dataset` (see module docstring).

    Parameters
    ----------
    paths : snapshot files and/or run directories (all ``snap_NNNNN.h5`` inside), of ONE run.
    grid : the grid options (:class:`~dustsph.analysis.grid.GridSpec`; nR, nz, nxy, nz_edge, nz_vprof,
        r_spacing, z_spacing, r_min_au, r_max_au, z_max_au, extent_au, z_edge_max_au, profile_radius_au).
    times : 'all' (a time axis over every snapshot) or 'last' (the latest snapshot only).
    t_inject_yr : dust injection time [yr]; default the snapshot's ``t_inject``, else the time of the first
        dust snapshot in the run directory (else of the first snapshot given).
    **options : grid options as keywords, instead of ``grid``.

    Returns
    -------
    xarray.Dataset with dimension ``time`` (length >= 1), CF attributes, and attributes ``grain_size_cm``,
    ``grain_label``, ``grain_density_gcc``, ``config`` (JSON), ``dustsph_version``, ``dust_present``,
    ``kernel``.

    Raises
    ------
    ValueError
        No snapshots, unreadable files, snapshots of different grain sizes, duplicate times, bad grid options.
    """
    if grid is None:
        grid = GridSpec.from_dict(options)
    elif options:
        raise ValueError(
            f"give the grid options either as a GridSpec or as keywords, not both ({', '.join(options)})"
        )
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
    kernel = (first.config.get("physics") or {}).get("kernel", "M4")
    spec = grid
    grid = make_grid(
        disc, first.particles.pos[gsel], first.particles.h[gsel], spec, support(kernel_code(kernel))
    )
    grain_code = None
    if grain_cm is not None:
        grain_code = (units.cm_to_code(grain_cm), units.gcc_to_code(grain_gcc))
    rows = []
    any_dust = False
    theory_prof = None
    for path, s in snaps:
        try:
            out, theory_prof, has_dust = _reduce_one(s, grid, disc, grain_code, kernel)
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
            "R_spacing": spec.r_spacing,
            "z_spacing": spec.z_spacing,
            "kernel": kernel,
            "interpolation": (
                f"SPH {kernel} kernel interpolation (the run's kernel): exact azimuthal ring averages "
                "(Gauss-Legendre in phi), column-kernel surface densities, point-sampled slices"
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
