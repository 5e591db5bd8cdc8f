"""Problem set-ups. One contract for all (DESIGN.md): each module defines ``Params`` (a parameter table,
:mod:`dustsph.params`: defaults, units, ranges and cross-checks), ``PHYSICS`` (the physics defaults the
problem needs) and ``build(params, physics) -> Snapshot`` (``params``: the checked values as a dict).
:func:`make` resolves ``--set`` overrides, validates and builds.
"""

from __future__ import annotations

import importlib

import numpy as np

from ..config import apply_settings, check_physics, default_physics

PROBLEMS = ("sod", "box", "dustybox", "dustywave", "dustyshock", "settling", "disc")


def get(problem: str):
    if problem not in PROBLEMS:
        raise ValueError(f"unknown problem {problem!r}; allowed: {', '.join(PROBLEMS)}")
    return importlib.import_module(f".{problem}", __name__)


def make(problem: str, settings: list[str] | None = None):
    """Build the initial conditions of ``problem`` with ``key=value`` overrides; returns a Snapshot."""
    mod = get(problem)
    values: dict = {}
    physics = default_physics()
    physics.update(getattr(mod, "PHYSICS", {}))
    apply_settings(settings or [], mod.Params, values, physics)
    params = mod.Params.from_dict(values).to_dict()
    snap = mod.build(params, physics)
    check_physics(snap.config["physics"])
    snap.particles.validate()
    return snap


def two_fluid(gas_pos, dust_pos, vel, m_gas: float, m_dust: float, h: float):
    """Particles of a gas-dust mixture: gas first, then dust, equal masses per species, one h guess."""
    from ..particles import DUST, GAS, Particles

    ng, nd = len(gas_pos), len(dust_pos)
    return Particles(
        np.concatenate([gas_pos, dust_pos]),
        vel,
        np.concatenate([np.full(ng, m_gas), np.full(nd, m_dust)]),
        np.full(ng + nd, h),
        np.concatenate([np.full(ng, GAS, np.int8), np.full(nd, DUST, np.int8)]),
        np.arange(ng + nd),
    )


def lattice(nx: int, ny: int, nz: int, dx: float, dy: float, dz: float, origin=(0.0, 0.0, 0.0)):
    """Cubic lattice of nx*ny*nz points (cell centres), as an (N,3) array."""
    x = origin[0] + (np.arange(nx) + 0.5) * dx
    y = origin[1] + (np.arange(ny) + 0.5) * dy
    z = origin[2] + (np.arange(nz) + 0.5) * dz
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
