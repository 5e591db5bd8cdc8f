"""The BF05 gas disc (BF05 section 4; PHYSICS.md section 1).

Sigma = Sigma_0 (R/R0)^-p from R_in to R_out, sampled exactly by inverting the enclosed mass
M(<R) ~ R^(2-p), with azimuth and height from a Halton sequence (``placement = quasi-random``, shifted by the
seed: the local density of a random draw fluctuates by ~1/sqrt(neighbours), which the start converts into
particle noise) or from independent random draws (``random``); vertically Gaussian with H = c_s / Omega
(``H_code = H``, hydrostatic) or, BF05's choice (section 3.5: the disc is unresolved where h > H), with
H_code = max(H, h_est), h_est = hfact^1.5 (m sqrt(2 pi) / Sigma)^(1/2) the smoothing length a Gaussian layer
of that thickness would have, which starts the unresolved disc out of vertical equilibrium (it breathes);
locally isothermal c_s = cs0 (R/R0)^-q with cs0 = (H/R)_0 v_K(R0); Keplerian rotation v = sqrt(G M / R)
(BF05), or optionally corrected for the midplane pressure gradient, v_phi^2 = v_K^2 - c_s^2 (p + q + 3/2).

Viscosity: BF05's Murray (1996) term zeta on all pairs, plus by default the noise viscosity ``av_noise`` (a
linear term on the pair velocities left after a linear reconstruction, zero in the disc's smooth shear;
a deliberate change from BF05, measured in docs/physics.md, Particle noise): with BF05's viscosity alone
the low-resolution disc's particles keep a velocity dispersion of 0.5-1 c_s.
``av_noise=0 H_code=max placement=random`` and the physics ``h_from=all`` give BF05's scheme; the disc's
viscosity before issue 26 was ``av_noise=0 av_beta=1`` (beta behind Balsara's switch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import units
from ..io import Snapshot
from ..params import Table, param
from ..particles import GAS, Particles


@dataclass(frozen=True)
class Params(Table):
    """The disc's parameters; the study's ``disc:`` block is this table (workflow schema and checks)."""

    N_gas: int = param(
        25000, "number of gas particles (BF05: ~25 000 low, ~160 000 high resolution)", ge=10, le=100_000_000
    )
    M_gas: float = param(0.0099, "gas disc mass (BF05: 0.0099)", unit="M_sun", gt=0, le=1)
    M_star: float = param(1.0, "star mass", unit="M_sun", gt=0)
    R_in_au: float = param(0.5, "inner radius (BF05: 0.5); must be smaller than R_out_au", unit="au", gt=0)
    R_out_au: float = param(300.0, "outer radius (BF05: 300)", unit="au", gt=0, le=100_000)
    p: float = param(1.5, "surface density index, Sigma ~ R^-p (BF05: 3/2)", ge=0, lt=2)
    q: float = param(0.375, "sound speed index, c_s ~ R^-q, T ~ R^-2q (BF05: 3/8)", ge=0, le=2)
    H_over_R: float = param(
        0.1,
        "aspect ratio H/R at R0_au (not in our copy of BF05: 0.1 makes their ~25 000-particle disc "
        "unresolved only inside 20-40 au, as they say; 0.05 is the thinner alternative; PHYSICS.md sec. 1)",
        gt=0,
        le=1,
    )
    R0_au: float = param(100.0, "reference radius of the power laws (BF05: 100)", unit="au", gt=0)
    r_acc_au: float = param(
        0.4, "accretion radius of the star (BF05: 0.4); must be smaller than R_in_au", unit="au", gt=0
    )
    r_escape_au: float = param(
        3000.0,
        "particles beyond this radius are removed and counted as escaped; 0 = never; must exceed R_out_au",
        unit="au",
        ge=0,
    )
    zeta: float = param(0.1, "artificial viscosity parameter zeta (BF05's name for alpha)", ge=0, le=10)
    av_beta: float = param(
        0.0,
        "quadratic viscosity beta on approaching pairs (before issue 26 the disc used 1 behind Balsara's "
        "switch against the particle noise; av_noise does that better)",
        ge=0,
        le=10,
    )
    av_switch: str = param(
        "balsara",
        "switch on the beta term: 'balsara' (off in smooth shear flow), 'none' (beta everywhere) or "
        "'reconstructed' (beta on the approach left after a linear reconstruction)",
        choices=("balsara", "none", "reconstructed"),
    )
    av_noise: float = param(
        5.0,
        "linear viscosity on the pair velocity left after a linear reconstruction to the pair's midpoint: "
        "damps the particle noise, not the disc's shear (docs/physics.md, Particle noise)",
        ge=0,
        le=10,
        bf05=0,
    )
    pressure_corrected: bool = param(
        False, "start with pressure-corrected instead of Keplerian rotation", bf05=False
    )
    seed: int = param(42, "random seed of the particle placement", ge=0)
    placement: str = param(
        "quasi-random",
        "particle placement: 'random' (independent draws) or 'quasi-random' (a Halton sequence in "
        "enclosed mass, azimuth and the vertical Gaussian's cumulative, shifted by the seed)",
        choices=("random", "quasi-random"),
    )
    H_code: str = param(
        "H",
        "vertical start: 'max' (Gaussian of H_code = max(H, h), BF05 section 3.5) or 'H' (the hydrostatic "
        "Gaussian of H everywhere, as Phantom)",
        choices=("max", "H"),
        bf05="max",
    )

    def check(self, where: str = "") -> None:
        w = where
        if not self.R_in_au < self.R_out_au:
            raise ValueError(
                f"{w}R_in_au = {self.R_in_au:g} must be smaller than {w}R_out_au = {self.R_out_au:g}"
            )
        if not self.r_acc_au < self.R_in_au:
            raise ValueError(
                f"{w}r_acc_au = {self.r_acc_au:g} must be smaller than {w}R_in_au = {self.R_in_au:g}"
            )
        if self.r_escape_au and self.r_escape_au <= self.R_out_au:
            raise ValueError(
                f"{w}r_escape_au = {self.r_escape_au:g} must exceed {w}R_out_au = {self.R_out_au:g} (or be 0)"
            )


PHYSICS = {"eos": "power-law", "gravity": True}


def sigma0(M_gas, R_in, R_out, R0, p):
    """Sigma at R0 (code units) for a disc of mass M_gas between R_in and R_out."""
    a = 2.0 - p
    return M_gas * a / (2 * math.pi * R0**p * (R_out**a - R_in**a))


def halton(n: int, bases=(2, 3, 5)) -> np.ndarray:
    """The first n points (indices 1..n) of the Halton sequence in the given prime bases, (n, len(bases)):
    the radical inverse of the index in each base, a low-discrepancy sequence of the unit cube."""
    out = np.zeros((n, len(bases)))
    for k, b in enumerate(bases):
        idx = np.arange(1, n + 1, dtype=np.int64)
        f = 1.0
        while np.any(idx > 0):
            f /= b
            out[:, k] += f * (idx % b)
            idx //= b
    return out


def normal_quantile(u: np.ndarray) -> np.ndarray:
    """The standard normal quantile of u in (0, 1), by interpolation in a table of the cumulative
    (|x| <= 8, error < 1e-7 of the Gaussian's width)."""
    x = np.linspace(-8.0, 8.0, 160001)
    cdf = 0.5 * (1.0 + np.array([math.erf(v / math.sqrt(2.0)) for v in x]))
    return np.interp(u, cdf, x)


def _draws(rng, n: int, placement: str):
    """(u, phi, zeta): enclosed-mass fraction, azimuth and a standard normal deviate per particle, from
    independent draws (the order of the original set-up: u, phi, then the normals) or from a Halton
    sequence shifted by a random vector modulo 1 (Cranley-Patterson rotation: the seed still matters)."""
    if placement == "random":
        u = rng.random(n)
        phi = rng.uniform(0.0, 2 * math.pi, n)
        return u, phi, rng.standard_normal(n)
    pts = (halton(n) + rng.random(3)) % 1.0
    eps = 0.5 / n  # keep the cumulative away from 0 and 1
    return pts[:, 0], 2 * math.pi * pts[:, 1], normal_quantile(np.clip(pts[:, 2], eps, 1.0 - eps))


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
    u, phi, zeta = _draws(rng, N, prm["placement"])
    R = (R_in**a + u * (R_out**a - R_in**a)) ** (1.0 / a)
    cs0 = prm["H_over_R"] * math.sqrt(gm / R0)
    cs = cs0 * (R / R0) ** (-q)
    omega = np.sqrt(gm / R**3)
    H = cs / omega
    m = prm["M_gas"] / N
    hfact = physics["hfact"]
    sig = sigma0(prm["M_gas"], R_in, R_out, R0, p_) * (R / R0) ** (-p_)
    h_est = hfact**1.5 * np.sqrt(m * math.sqrt(2 * math.pi) / sig)
    Hc = np.maximum(H, h_est) if prm["H_code"] == "max" else H
    z = Hc * zeta
    rho = sig / (math.sqrt(2 * math.pi) * Hc) * np.exp(-0.5 * (z / Hc) ** 2)
    h = hfact * (m / rho) ** (1 / 3)
    vphi2 = gm / R
    if prm["pressure_corrected"]:
        vphi2 = np.maximum(vphi2 - cs**2 * (p_ + q + 1.5), 0.0)
    vphi = np.sqrt(vphi2)
    pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
    vel = np.stack([-vphi * np.sin(phi), vphi * np.cos(phi), np.zeros(N)], axis=1)
    physics.update(
        cs0=cs0,
        q=q,
        R0=R0,
        M_star=gm,
        r_acc=units.au_to_code(prm["r_acc_au"]),
        r_escape=units.au_to_code(prm["r_escape_au"]),
        zeta=prm["zeta"],
        av_beta=prm["av_beta"],
        av_switch=prm["av_switch"],
        av_noise=prm["av_noise"],
    )
    parts = Particles(pos, vel, np.full(N, m), h, np.full(N, GAS, np.int8), np.arange(N))
    unresolved = float(np.mean(h_est > H))
    return Snapshot(
        parts,
        config={"setup": {"problem": "disc", **prm, "unresolved_fraction": unresolved}, "physics": physics},
    )
