"""Uniform periodic box of gas (density tests and benchmarks): cubic lattice or random positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import Snapshot
from ..params import Table, param
from ..particles import GAS, Particles
from . import lattice


@dataclass(frozen=True)
class Params(Table):
    n_x: int = param(16, "particles along each side", ge=4)
    L: float = param(1.0, "box side", unit="code length", gt=0)
    rho: float = param(1.0, "density", unit="code density", gt=0)
    cs: float = param(1.0, "isothermal sound speed", unit="code velocity", gt=0)
    jitter: float = param(0.0, "random displacement as a fraction of the spacing", ge=0)
    random: bool = param(False, "uniform random positions instead of a lattice")
    seed: int = param(1, "random seed", ge=0)


PHYSICS = {"eos": "isothermal"}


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
    parts = Particles(
        pos, np.zeros((N, 3)), np.full(N, m), np.full(N, 1.2 * dx), np.full(N, GAS, np.int8), np.arange(N)
    )
    return Snapshot(parts, config={"setup": {"problem": "box", **p}, "physics": physics})
