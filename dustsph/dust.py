"""Dust injection (BF05 section 4): dust particles on top of the gas particles, same velocities.

The dust mass is a fraction ``dust_fraction`` of the total (gas + dust) mass (BF05: 1 %), shared equally by
one dust particle per gas particle; grain radius and intrinsic density go to the snapshot's dust attributes.
"""

from __future__ import annotations

import numpy as np

from . import units
from .io import Snapshot
from .particles import DUST, GAS, Particles


def add_dust(
    snap: Snapshot, grain_size, dust_fraction: float = 0.01, grain_density_gcc: float = 1.0
) -> Snapshot:
    """A new snapshot with dust added on top of the gas of ``snap`` (which must hold gas only).

    ``grain_size`` is a label with a unit ('1mm', '10cm', ...) or a number in cm.
    """
    s_cm = units.parse_length_cm(grain_size)
    if not 0.0 < dust_fraction < 1.0:
        raise ValueError(f"dust_fraction={dust_fraction!r} must be between 0 and 1 (exclusive)")
    if not (np.isfinite(grain_density_gcc) and grain_density_gcc > 0):
        raise ValueError(f"grain_density={grain_density_gcc!r} g/cm^3 must be finite and > 0")
    p = snap.particles
    if p.count(DUST):
        raise ValueError("the snapshot already holds dust; add-dust needs a gas-only (relaxed) snapshot")
    gas = p.select(p.species == GAS)
    n = gas.n
    m_gas = gas.mass.sum()
    m_dust_total = m_gas * dust_fraction / (1.0 - dust_fraction)
    dust = Particles(
        gas.pos.copy(),
        gas.vel.copy(),
        np.full(n, m_dust_total / n),
        gas.h.copy(),
        np.full(n, DUST, np.int8),
        gas.ids.max() + 1 + np.arange(n),
        np.zeros(n),
    )
    config = dict(snap.config)
    physics = dict(config.get("physics", {}))
    physics["grain_size_cm"] = s_cm
    physics["grain_density_gcc"] = float(grain_density_gcc)
    config["physics"] = physics
    config["dust"] = {
        "grain_size": str(grain_size),
        "grain_label": units.format_length_cm(s_cm),
        "grain_size_cm": s_cm,
        "dust_fraction": dust_fraction,
        "grain_density_gcc": float(grain_density_gcc),
    }
    initial = snap.initial_mass.copy()
    initial[DUST] += m_dust_total
    return Snapshot(
        Particles.concatenate([gas, dust]),
        time=snap.time,
        step=snap.step,
        config=config,
        accreted_mass=snap.accreted_mass,
        escaped_mass=snap.escaped_mass,
        accreted_count=snap.accreted_count,
        escaped_count=snap.escaped_count,
        initial_mass=initial,
        grain_size_cm=s_cm,
        grain_density_gcc=float(grain_density_gcc),
        t_inject=snap.time,
    )
