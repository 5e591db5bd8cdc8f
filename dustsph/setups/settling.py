"""Vertical settling column: a local box at R0 (periodic in x and y, open in z) with vertical gravity
-Omega^2 z, gas in vertical hydrostatic equilibrium (Gaussian, H = (H/R) R0), dust on top of the gas.

Gas layers sit at the equal-mass quantiles of the Gaussian out to +-z_max_H H, each a square lattice of
n_xy^2 particles (alternate layers shifted by half a spacing); the xy spacing equals the midplane layer
spacing. Epstein drag gives t_s = s rho_int / (rho_g c_s): strong drag, terminal velocity -Omega^2 t_s z;
weak drag, damped oscillation z'' + z'/t_s + Omega^2 z = 0 (PHYSICS.md section 7). With grain_size_cm = 0
the column holds gas only (relax it, then ``add-dust``).
"""
from __future__ import annotations

import math

import numpy as np

from .. import units
from ..io import Snapshot
from ..particles import DUST, GAS, Particles
from .disc import sigma0

PARAMS = {
    "R0_au": (100.0, "radius of the column [au]"),
    "H_over_R": (0.05, "aspect ratio H/R [-]"),
    "M_star": (1.0, "star mass [M_sun]"),
    "rho0_gcc": (0.0, "midplane gas density [g/cm^3]; 0 = that of the BF05 disc at R0"),
    "grain_size_cm": (0.01, "grain radius [cm]; 0 = gas only"),
    "grain_density_gcc": (1.0, "intrinsic grain density [g/cm^3]"),
    "dust_to_gas": (0.01, "dust-to-gas mass ratio [-]"),
    "n_z": (40, "gas layers across the column [-]"),
    "n_xy": (6, "particles per side of a layer [-]"),
    "z_max_H": (3.0, "column half-height in units of H [-]"),
    "zeta": (0.1, "artificial viscosity parameter [-]"),
}
PHYSICS = {"eos": "isothermal", "drag_mode": "physical", "av_all_pairs": False}


def check(p):
    for k in ("R0_au", "H_over_R", "M_star", "grain_density_gcc", "dust_to_gas", "z_max_H"):
        if not p[k] > 0:
            raise ValueError(f"{k}={p[k]} must be > 0")
    if p["grain_size_cm"] < 0 or p["rho0_gcc"] < 0:
        raise ValueError("grain_size_cm and rho0_gcc must be >= 0")
    if p["n_z"] < 8 or p["n_xy"] < 4:
        raise ValueError(f"n_z={p['n_z']} must be >= 8 and n_xy={p['n_xy']} >= 4")


def _gauss_quantile(u):
    """Inverse of the standard normal CDF by bisection on math.erf (u in (0, 1))."""
    out = np.empty_like(u)
    for i, ui in enumerate(u):
        a, b = -10.0, 10.0
        for _ in range(80):
            m = 0.5 * (a + b)
            if 0.5 * (1 + math.erf(m / math.sqrt(2))) < ui:
                a = m
            else:
                b = m
        out[i] = 0.5 * (a + b)
    return out


def build(p, physics):
    R0 = units.au_to_code(p["R0_au"])
    gm = p["M_star"]
    omega = math.sqrt(gm / R0**3)
    H = p["H_over_R"] * R0
    cs = H * omega
    if p["rho0_gcc"] > 0:
        rho0 = units.gcc_to_code(p["rho0_gcc"])
    else:
        sig = sigma0(0.0099, units.au_to_code(0.5), units.au_to_code(300.0), R0, 1.5)
        rho0 = sig / (math.sqrt(2 * math.pi) * H)
    nz = p["n_z"]
    nxy = p["n_xy"]
    zmax = p["z_max_H"] * H
    fmax = math.erf(p["z_max_H"] / math.sqrt(2))  # mass fraction within +-zmax
    u = 0.5 + 0.5 * fmax * ((np.arange(nz) + 0.5) / nz * 2 - 1)
    zl = H * _gauss_quantile(u)
    sigma_col = rho0 * math.sqrt(2 * math.pi) * H * fmax
    dz_mid = (sigma_col / nz) / rho0
    dxy = dz_mid
    Lxy = nxy * dxy
    m = sigma_col * Lxy * Lxy / (nz * nxy * nxy)
    xs = (np.arange(nxy) + 0.5) * dxy - 0.5 * Lxy
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    layers = []
    for k, z in enumerate(zl):
        sh = 0.5 * dxy * (k % 2)
        xy = np.stack([X.ravel() + sh, Y.ravel() + sh], axis=1)
        xy -= Lxy * np.floor(xy / Lxy + 0.5)
        layers.append(np.column_stack([xy, np.full(len(xy), z)]))
    g = np.concatenate(layers)
    N = len(g)
    rho = rho0 * np.exp(-0.5 * (g[:, 2] / H) ** 2)
    h = physics["hfact"] * (m / rho) ** (1 / 3)
    physics.update(cs0=cs, box=[Lxy, Lxy, 0.0], omega_z=omega, zeta=p["zeta"])
    gas = Particles(g, np.zeros((N, 3)), np.full(N, m), h, np.full(N, GAS, np.int8), np.arange(N))
    cfg = {"setup": {"problem": "settling", **p, "H": H, "omega": omega, "rho0": rho0, "z_max": zmax},
           "physics": physics}
    if p["grain_size_cm"] <= 0:
        return Snapshot(gas, config=cfg)
    physics.update(grain_size_cm=p["grain_size_cm"], grain_density_gcc=p["grain_density_gcc"])
    dust = Particles(g.copy(), np.zeros((N, 3)), np.full(N, m * p["dust_to_gas"]), h.copy(),
                     np.full(N, DUST, np.int8), N + np.arange(N))
    cfg["t_inject"] = 0.0
    return Snapshot(Particles.concatenate([gas, dust]), config=cfg, grain_size_cm=p["grain_size_cm"],
                    grain_density_gcc=p["grain_density_gcc"])
