"""Uniform periodic box of gas (density tests and benchmarks): cubic lattice or random positions."""
from __future__ import annotations

import numpy as np

from ..io import Snapshot
from ..particles import GAS, Particles
from . import lattice, require

PARAMS = {
    "n_x": (16, "particles along each side [-]"),
    "L": (1.0, "box side [code length]"),
    "rho": (1.0, "density [code density]"),
    "cs": (1.0, "isothermal sound speed [code velocity]"),
    "jitter": (0.0, "random displacement as a fraction of the spacing [-]"),
    "random": (False, "uniform random positions instead of a lattice"),
    "seed": (1, "random seed [-]"),
}
PHYSICS = {"eos": "isothermal"}


def check(p):
    require(p, ("L", "rho", "cs"), {"n_x": 4})


def build(p, physics):
    n = p["n_x"]
    L = p["L"]
    dx = L / n
    rng = np.random.default_rng(p["seed"])
    if p["random"]:
        pos = rng.uniform(-0.5 * L, 0.5 * L, size=(n**3, 3))
    else:
        pos = lattice(n, n, n, dx, dx, dx, (-0.5 * L,) * 3)
        pos += p["jitter"] * dx * rng.uniform(-0.5, 0.5, size=pos.shape)
    N = len(pos)
    m = p["rho"] * L**3 / N
    physics.update(cs0=p["cs"], box=[L, L, L])
    parts = Particles(pos, np.zeros((N, 3)), np.full(N, m), np.full(N, 1.2 * dx), np.full(N, GAS, np.int8),
                      np.arange(N))
    return Snapshot(parts, config={"setup": {"problem": "box", **p}, "physics": physics})
