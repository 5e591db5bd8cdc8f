"""Isothermal shock tube in a 3D periodic tube (x in [-L, L), discontinuities at x = 0 and x = +-L).

Equal-mass particles on cubic-like lattices: spacing dx in the dense left state; in the right state the
cross-section holds round(n_yz (rho_R/rho_L)^(1/3)) particles and the x-spacing makes the density exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import Snapshot
from ..params import Table, param
from ..particles import GAS, Particles
from . import lattice


@dataclass(frozen=True)
class Params(Table):
    n_x: int = param(200, "particles along x in the left half", ge=4)
    n_yz: int = param(8, "particles across the tube (left state)", ge=4)
    L: float = param(1.0, "half-length of the tube", unit="code length", gt=0)
    rho_L: float = param(1.0, "left density", unit="code density", gt=0)
    rho_R: float = param(0.25, "right density", unit="code density", gt=0)
    v_L: float = param(0.0, "left velocity", unit="code velocity")
    v_R: float = param(0.0, "right velocity", unit="code velocity")
    cs: float = param(1.0, "isothermal sound speed", unit="code velocity", gt=0)


PHYSICS = {"eos": "isothermal", "zeta": 1.0, "av_beta": 2.0, "av_all_pairs": False}


def tube(n_x, n_yz, L, rho_L, rho_R, v_L, v_R, shift=0.0):
    """Equal-mass lattices of one fluid in the tube x in [-L, L) (left state x < 0): positions, velocities,
    masses, h guesses and the tube's width. ``shift``: offset of the lattice across the tube in units of the
    left spacing (another fluid on the same tube without coincident particles)."""
    dx = L / n_x
    nyz = n_yz
    W = nyz * dx
    m = rho_L * dx**3
    left = lattice(n_x, nyz, nyz, dx, dx, dx, (-L, -0.5 * W, -0.5 * W))
    nyz_r = max(2, int(round(nyz * (rho_R / rho_L) ** (1 / 3))))
    dyz = W / nyz_r
    dx_r = m / (rho_R * dyz * dyz)
    nx_r = int(round(L / dx_r))
    dx_r = L / nx_r
    right = lattice(nx_r, nyz_r, nyz_r, dx_r, dyz, dyz, (0.0, -0.5 * W, -0.5 * W))
    m_r = rho_R * L * W * W / len(right)
    pos = np.concatenate([left, right])
    if shift:
        pos[:, 1:] += shift * dx
        pos[:, 1:] -= W * np.floor(pos[:, 1:] / W + 0.5)
    vel = np.zeros_like(pos)
    vel[: len(left), 0] = v_L
    vel[len(left) :, 0] = v_R
    mass = np.concatenate([np.full(len(left), m), np.full(len(right), m_r)])
    h = np.concatenate([np.full(len(left), 1.2 * dx), np.full(len(right), 1.2 * dx_r)])
    return pos, vel, mass, h, W


def build(p, physics):
    L = p["L"]
    pos, vel, mass, h, W = tube(p["n_x"], p["n_yz"], L, p["rho_L"], p["rho_R"], p["v_L"], p["v_R"])
    N = len(pos)
    physics.update(cs0=p["cs"], box=[2 * L, W, W])
    parts = Particles(pos, vel, mass, h, np.full(N, GAS, np.int8), np.arange(N))
    return Snapshot(parts, config={"setup": {"problem": "sod", **p}, "physics": physics})
