"""DUSTYBOX (Laibe & Price 2011): a uniform periodic gas-dust mixture with a velocity difference and no
pressure gradient. Gas on a cubic lattice; dust on the same lattice shifted by ``dust_offset`` of a spacing
in every direction (0.5: body-centred, so no two particles coincide)."""
from __future__ import annotations

import numpy as np

from ..io import Snapshot
from . import lattice, require, two_fluid

PARAMS = {
    "n_x": (8, "particles of each species along x (and y, z) [-]"),
    "L": (1.0, "box side [code length]"),
    "rho_gas": (1.0, "gas density [code density]"),
    "dust_to_gas": (1.0, "dust-to-gas density ratio [-]"),
    "K": (1.0, "drag coefficient (drag_mode constant-K) [code density / code time]"),
    "cs": (1.0, "isothermal sound speed [code velocity]"),
    "vg0": (0.0, "initial gas velocity along x [code velocity]"),
    "vd0": (1.0, "initial dust velocity along x [code velocity]"),
    "dust_offset": (0.5, "shift of the dust lattice in units of the spacing [-]"),
}
PHYSICS = {"eos": "isothermal", "drag_mode": "constant-K", "zeta": 0.0, "av_all_pairs": False}


def check(p):
    require(p, ("L", "rho_gas", "dust_to_gas", "K", "cs"), {"n_x": 4})


def build(p, physics):
    n = p["n_x"]
    L = p["L"]
    dx = L / n
    g = lattice(n, n, n, dx, dx, dx, (-0.5 * L,) * 3)
    d = g + p["dust_offset"] * dx
    d -= L * np.floor(d / L + 0.5)
    N = len(g)
    mg = p["rho_gas"] * L**3 / N
    md = p["dust_to_gas"] * mg
    pos = np.concatenate([g, d])
    vel = np.zeros_like(pos)
    vel[:N, 0] = p["vg0"]
    vel[N:, 0] = p["vd0"]
    physics.update(cs0=p["cs"], box=[L, L, L], drag_K=p["K"])
    # h guess for the combined number density 2/dx^3 (the h-n solve refines it)
    parts = two_fluid(pos[:N], pos[N:], vel, mg, md, physics["hfact"] * dx / 2 ** (1 / 3))
    return Snapshot(parts, config={"setup": {"problem": "dustybox", **p}, "physics": physics},
                    grain_size_cm=0.0, grain_density_gcc=physics["grain_density_gcc"])
