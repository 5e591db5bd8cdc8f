"""The BF05 gas disc (BF05 section 4; PHYSICS.md section 1).

Sigma = Sigma_0 (R/R0)^-p from R_in to R_out, sampled exactly by inverting the enclosed mass
M(<R) ~ R^(2-p) (random, seeded: no lattice, no rings); vertically Gaussian with H_code = max(H, h_est), where
H = c_s / Omega and h_est = hfact^1.5 (m sqrt(2 pi) / Sigma)^(1/2) is the smoothing length a Gaussian layer of
that thickness would have (BF05 section 3.5: the disc is unresolved where h > H); locally isothermal
c_s = cs0 (R/R0)^-q with cs0 = (H/R)_0 v_K(R0); Keplerian rotation v = sqrt(G M / R) (BF05), or optionally
corrected for the midplane pressure gradient, v_phi^2 = v_K^2 - c_s^2 (p + q + 3/2).

Viscosity: BF05's Murray (1996) term zeta on all pairs, plus by default a quadratic term beta = 1 behind
Balsara's switch (a deliberate change from BF05, measured in docs/physics.md): with beta = 0 the
low-resolution disc's particles keep a velocity dispersion of 0.6-0.8 c_s, whose asymmetric drift spoils the
rotation curve; the switched beta term brings it to 0.3-0.4 c_s without most of the shear viscosity an
unswitched beta adds.
``av_beta=0`` gives BF05's scheme.
"""
from __future__ import annotations

import math

import numpy as np

from .. import units
from ..io import Snapshot
from . import require
from ..particles import GAS, Particles

PARAMS = {
    "N_gas": (25000, "number of gas particles [-]"),
    "M_gas": (0.0099, "gas disc mass [M_sun]"),
    "M_star": (1.0, "star mass [M_sun]"),
    "R_in_au": (0.5, "inner radius [au]"),
    "R_out_au": (300.0, "outer radius [au]"),
    "p": (1.5, "surface density index, Sigma ~ R^-p [-]"),
    "q": (0.375, "sound speed index, c_s ~ R^-q (T ~ R^-2q) [-]"),
    "H_over_R": (0.05, "aspect ratio H/R at R0 [-]"),
    "R0_au": (100.0, "reference radius [au]"),
    "r_acc_au": (0.4, "accretion radius of the star [au]"),
    "r_escape_au": (3000.0, "particles beyond this radius are removed and counted as escaped [au]"),
    "zeta": (0.1, "artificial viscosity parameter zeta (BF05) [-]"),
    "av_beta": (1.0, "quadratic viscosity beta on approaching pairs, damps particle noise (BF05: 0) [-]"),
    "av_switch": ("balsara", "switch on the beta term: 'balsara' (off in smooth shear) or 'none' [-]"),
    "pressure_corrected": (False, "start with pressure-corrected instead of Keplerian rotation"),
    "seed": (42, "random seed [-]"),
}
PHYSICS = {"eos": "power-law", "gravity": True}


def check(p):
    require(p, ("M_gas", "M_star", "R_in_au", "R_out_au", "H_over_R", "R0_au", "r_acc_au"), {"N_gas": 10})
    if not p["R_in_au"] < p["R_out_au"]:
        raise ValueError(f"R_in_au={p['R_in_au']} must be smaller than R_out_au={p['R_out_au']}")
    if not p["r_acc_au"] < p["R_in_au"]:
        raise ValueError(f"r_acc_au={p['r_acc_au']} must be smaller than R_in_au={p['R_in_au']}")
    if p["p"] >= 2 or p["p"] < 0:
        raise ValueError(f"p={p['p']} must be in [0, 2)")
    if p["q"] < 0:
        raise ValueError(f"q={p['q']} must be >= 0")
    if p["r_escape_au"] and p["r_escape_au"] <= p["R_out_au"]:
        raise ValueError(f"r_escape_au={p['r_escape_au']} must exceed R_out_au={p['R_out_au']} (or be 0)")


def sigma0(M_gas, R_in, R_out, R0, p):
    """Sigma at R0 (code units) for a disc of mass M_gas between R_in and R_out."""
    a = 2.0 - p
    return M_gas * a / (2 * math.pi * R0**p * (R_out**a - R_in**a))


def build(prm, physics):
    rng = np.random.default_rng(prm["seed"])
    N = int(prm["N_gas"])
    R_in = units.au_to_code(prm["R_in_au"])
    R_out = units.au_to_code(prm["R_out_au"])
    R0 = units.au_to_code(prm["R0_au"])
    p_ = prm["p"]
    q = prm["q"]
    gm = prm["M_star"]
    a = 2.0 - p_
    u = rng.random(N)
    R = (R_in**a + u * (R_out**a - R_in**a)) ** (1.0 / a)
    phi = rng.uniform(0.0, 2 * math.pi, N)
    cs0 = prm["H_over_R"] * math.sqrt(gm / R0)
    cs = cs0 * (R / R0) ** (-q)
    omega = np.sqrt(gm / R**3)
    H = cs / omega
    m = prm["M_gas"] / N
    hfact = physics["hfact"]
    sig = sigma0(prm["M_gas"], R_in, R_out, R0, p_) * (R / R0) ** (-p_)
    h_est = hfact**1.5 * np.sqrt(m * math.sqrt(2 * math.pi) / sig)
    Hc = np.maximum(H, h_est)
    z = Hc * rng.standard_normal(N)
    rho = sig / (math.sqrt(2 * math.pi) * Hc) * np.exp(-0.5 * (z / Hc) ** 2)
    h = hfact * (m / rho) ** (1 / 3)
    vphi2 = gm / R
    if prm["pressure_corrected"]:
        vphi2 = np.maximum(vphi2 - cs**2 * (p_ + q + 1.5), 0.0)
    vphi = np.sqrt(vphi2)
    pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
    vel = np.stack([-vphi * np.sin(phi), vphi * np.cos(phi), np.zeros(N)], axis=1)
    physics.update(cs0=cs0, q=q, R0=R0, M_star=gm, r_acc=units.au_to_code(prm["r_acc_au"]),
                   r_escape=units.au_to_code(prm["r_escape_au"]), zeta=prm["zeta"], av_beta=prm["av_beta"],
                   av_switch=prm["av_switch"])
    parts = Particles(pos, vel, np.full(N, m), h, np.full(N, GAS, np.int8), np.arange(N))
    unresolved = float(np.mean(h_est > H))
    return Snapshot(parts, config={"setup": {"problem": "disc", **prm, "unresolved_fraction": unresolved},
                                   "physics": physics})
