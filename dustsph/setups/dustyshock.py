"""DUSTYSHOCK (Laibe & Price 2012, MNRAS 420, 2365, section 4.4): an isothermal shock tube of a gas-dust
mixture in a 3D periodic tube (the geometry of :mod:`dustsph.setups.sod`), both fluids with the same
left and right densities (dust-to-gas ``dust_to_gas``), at rest, constant drag coefficient K and
backreaction. For strong drag (K large) the mixture moves as one isothermal gas of density rho_g + rho_d and
sound speed c_s sqrt(rho_g / (rho_g + rho_d)): the exact solution of that Riemann problem is the reference
(tests/test_dustyshock.py). The dust lattice is shifted by half a spacing across the tube.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import Snapshot
from ..params import Table, param
from ..particles import DUST, GAS, Particles
from .sod import tube


@dataclass(frozen=True)
class Params(Table):
    n_x: int = param(100, "particles of each fluid along x in the left half", ge=4)
    n_yz: int = param(10, "particles across the tube (left state; the right state's h needs 10)", ge=4)
    L: float = param(1.0, "half-length of the tube", unit="code length", gt=0)
    rho_L: float = param(1.0, "left gas density", unit="code density", gt=0)
    rho_R: float = param(0.125, "right gas density", unit="code density", gt=0)
    dust_to_gas: float = param(1.0, "dust-to-gas density ratio on both sides", gt=0)
    K: float = param(1000.0, "drag coefficient (drag_mode constant-K)", unit="code density / code time", gt=0)
    cs: float = param(1.0, "isothermal sound speed", unit="code velocity", gt=0)


PHYSICS = {
    "eos": "isothermal",
    "drag_mode": "constant-K",
    "backreaction": True,
    "zeta": 1.0,
    "av_beta": 2.0,
    "av_all_pairs": False,
}


def build(p, physics):
    L = p["L"]
    eps = p["dust_to_gas"]
    gpos, gvel, gmass, gh, W = tube(p["n_x"], p["n_yz"], L, p["rho_L"], p["rho_R"], 0.0, 0.0)
    dpos, dvel, dmass, dh, _ = tube(
        p["n_x"], p["n_yz"], L, eps * p["rho_L"], eps * p["rho_R"], 0.0, 0.0, shift=0.5
    )
    ng, nd = len(gpos), len(dpos)
    physics.update(cs0=p["cs"], box=[2 * L, W, W], drag_K=p["K"])
    parts = Particles(
        np.concatenate([gpos, dpos]),
        np.concatenate([gvel, dvel]),
        np.concatenate([gmass, dmass]),
        np.concatenate([gh, dh]) / 2 ** (1 / 3),  # h guess for the number density of both fluids
        np.concatenate([np.full(ng, GAS, np.int8), np.full(nd, DUST, np.int8)]),
        np.arange(ng + nd),
    )
    return Snapshot(
        parts,
        config={"setup": {"problem": "dustyshock", **p}, "physics": physics},
        grain_size_cm=0.0,
        grain_density_gcc=physics["grain_density_gcc"],
    )
