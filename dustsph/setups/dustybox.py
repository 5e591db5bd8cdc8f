"""DUSTYBOX (Laibe & Price 2011): a uniform periodic gas-dust mixture with a velocity difference and no
pressure gradient. Gas on a cubic lattice; dust on the same lattice shifted by ``dust_offset`` of a spacing
in every direction (0.5: body-centred, so no two particles coincide)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import Snapshot
from ..params import Table, param
from . import lattice, two_fluid


@dataclass(frozen=True)
class Params(Table):
    n_x: int = param(8, "particles of each species along x (and y, z)", ge=4)
    L: float = param(1.0, "box side", unit="code length", gt=0)
    rho_gas: float = param(1.0, "gas density", unit="code density", gt=0)
    dust_to_gas: float = param(1.0, "dust-to-gas density ratio", gt=0)
    K: float = param(1.0, "drag coefficient (drag_mode constant-K)", unit="code density / code time", gt=0)
    cs: float = param(1.0, "isothermal sound speed", unit="code velocity", gt=0)
    vg0: float = param(0.0, "initial gas velocity along x", unit="code velocity")
    vd0: float = param(1.0, "initial dust velocity along x", unit="code velocity")
    dust_offset: float = param(0.5, "shift of the dust lattice in units of the spacing")


PHYSICS = {"eos": "isothermal", "drag_mode": "constant-K", "zeta": 0.0, "av_all_pairs": False}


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
    return Snapshot(
        parts,
        config={"setup": {"problem": "dustybox", **p}, "physics": physics},
        grain_size_cm=0.0,
        grain_density_gcc=physics["grain_density_gcc"],
    )
