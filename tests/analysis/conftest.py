"""Synthetic discs for the analysis and plot tests: particles sampling a known analytic density.

Positions come from a scrambled Sobol sequence (seeded) pushed through the inverse CDFs of the analytic disc
rho(R, z) = Sigma(R) / (sqrt(2 pi) H) exp(-z^2 / 2 H^2), Sigma ∝ R^-p on [R_in, R_out], H = (H/R)_0 R^(1+f):
a quiet start, so that interpolation errors are the kernel's smoothing, not Poisson noise.
Smoothing lengths are h = h_fact (m / rho(r_b))^(1/3) from the analytic density.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm, qmc

from dustsph import units
from dustsph.io import Snapshot, write_snapshot
from dustsph.particles import DUST, GAS, Particles


class AnalyticDisc:
    """A power-law, Gaussian-in-z disc (code units) and a quiet particle sampling of it."""

    def __init__(self, n, seed=1, mass=1.0, p=1.5, hr0=0.1, flare=0.125, R_in=0.5, R_out=2.0, hfact=1.2):
        self.n, self.mass, self.p, self.hr0, self.flare = n, mass, p, hr0, flare
        self.R_in, self.R_out, self.hfact = R_in, R_out, hfact
        u = qmc.Sobol(3, scramble=True, seed=seed).random(n)
        a = 2.0 - p
        R = (R_in**a + u[:, 0] * (R_out**a - R_in**a)) ** (1.0 / a)
        z = self.H(R) * norm.ppf(u[:, 1])
        phi = 2.0 * np.pi * u[:, 2]
        self.pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
        self.m = np.full(n, mass / n)
        self.sigma0 = mass * a / (2.0 * np.pi * (R_out**a - R_in**a))
        self.h = hfact * (self.m / self.rho(R, z)) ** (1.0 / 3.0)

    def H(self, R):
        return self.hr0 * np.asarray(R) ** (1.0 + self.flare)

    def sigma(self, R):
        R = np.asarray(R, dtype=float)
        inside = (R >= self.R_in) & (R <= self.R_out)
        return np.where(inside, self.sigma0 * np.where(R > 0, R, 1.0) ** -self.p, 0.0)

    def rho(self, R, z):
        H = self.H(R)
        return self.sigma(R) / (np.sqrt(2 * np.pi) * H) * np.exp(-0.5 * np.asarray(z) ** 2 / H**2)

    def h_mid(self, R):
        """Analytic smoothing length in the midplane at R."""
        with np.errstate(divide="ignore"):
            return self.hfact * (self.m[0] / self.rho(R, 0.0 * np.asarray(R))) ** (1.0 / 3.0)


def disc_config(grain="1mm", hr0=0.05, R_in_au=10.0, R_out_au=300.0):
    """A run config following the disc set-up conventions (code units in 'physics')."""
    cfg = {
        "physics": {"eos": "power-law", "cs0": hr0 * 1.0, "q": 0.375, "R0": 1.0, "M_star": 1.0},
        "setup": {
            "problem": "disc",
            "p": 1.5,
            "q": 0.375,
            "H_over_R": hr0,
            "R0_au": 100.0,
            "R_in_au": R_in_au,
            "R_out_au": R_out_au,
        },
        "dust": {"grain_size": grain},
        "run": {},
    }
    return cfg


def make_disc_snapshot(
    path,
    n=4096,
    seed=3,
    grain="1mm",
    time=0.0,
    settle=1.0,
    drift=0.0,
    shrink=1.0,
    with_dust=True,
    hr0=0.05,
    t_inject=None,
    accreted_dust=0.0,
):
    """Write a synthetic gas + dust disc snapshot (BF05-like: 0.01 Msun gas, 1 % dust, 10-300 au).

    The dust sits on the gas particles with its heights multiplied by ``settle`` (< 1: settled dust) and its
    radii by ``shrink`` (< 1: migrated inwards), falls towards the midplane with v_z = -z Omega / 3, and
    drifts radially with v_R = -drift v_K (H/R)^2.
    """
    R_in, R_out = units.au_to_code(10.0), units.au_to_code(300.0)
    gas = AnalyticDisc(n, seed=seed, mass=0.0099, p=1.5, hr0=hr0, flare=0.125, R_in=R_in, R_out=R_out)
    R = np.hypot(gas.pos[:, 0], gas.pos[:, 1])
    gas.h = np.minimum(gas.h, gas.H(R))  # as in a run: no kernel reaches far beyond the particles
    vk = np.sqrt(1.0 / R)
    ehat = gas.pos[:, :2] / R[:, None]
    vel = np.zeros((n, 3))
    vel[:, 0] = -vk * ehat[:, 1]
    vel[:, 1] = vk * ehat[:, 0]
    parts = [
        Particles(
            gas.pos, vel, gas.m, gas.h, np.full(n, GAS, np.int8), np.arange(n), gas.rho(R, gas.pos[:, 2])
        )
    ]
    if with_dust:
        dpos = gas.pos.copy()
        dpos[:, 2] *= settle
        dpos[:, :2] *= shrink
        dvel = vel.copy()
        omega = np.sqrt(1.0 / R**3)
        dvel[:, 2] = -dpos[:, 2] * omega / 3.0
        dvel[:, :2] += (-drift * vk * (hr0 * R**0.125) ** 2)[:, None] * ehat
        dh = gas.h * (settle * shrink**2) ** (1.0 / 3.0)
        parts.append(
            Particles(
                dpos, dvel, gas.m * 0.01, dh, np.full(n, DUST, np.int8), np.arange(n, 2 * n), np.zeros(n)
            )
        )
    snap = Snapshot(
        Particles.concatenate(parts),
        time=time,
        config=disc_config(grain, hr0=hr0),
        t_inject=t_inject,
        accreted_mass=[0.0, accreted_dust],
        grain_size_cm=units.parse_length_cm(grain) if with_dust else None,
        grain_density_gcc=1.0 if with_dust else None,
    )
    return write_snapshot(path, snap)


@pytest.fixture(scope="session")
def analytic_disc():
    """The AnalyticDisc class."""
    return AnalyticDisc


@pytest.fixture(scope="session")
def disc_snapshot():
    """The make_disc_snapshot function."""
    return make_disc_snapshot
