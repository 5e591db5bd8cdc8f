"""Helpers of the BF05 disc checks (see conftest.py for the discs).

The relaxed discs and the dust runs take minutes to hours each. With ``DUSTSPH_TEST_CACHE=DIR`` their end
states are kept in DIR under names that hold the parameters and a hash of the dustsph source code, so a rerun
of the checks with unchanged code reuses them and any change of the code recomputes them; a computation in
progress writes a restart snapshot there every half orbit (``*_partial.h5``), from which a killed session's
rerun resumes. Without it every session recomputes.
"""

import hashlib
import os
from pathlib import Path

import numpy as np
from exact import settling_grain_stiff

import dustsph
from dustsph import setups, units
from dustsph.analysis.interpolate import _w_np
from dustsph.dust import add_dust
from dustsph.io import read_snapshot, write_snapshot
from dustsph.particles import GAS
from dustsph.simulation import Simulation

ORBIT = 2 * np.pi  # one orbit at 100 au in code units (1000 yr)


def _code_hash() -> str:
    h = hashlib.sha256()
    root = Path(dustsph.__file__).parent
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _cache_path(name: str) -> Path | None:
    cache = os.environ.get("DUSTSPH_TEST_CACHE")
    return Path(cache) / f"{name}_{_code_hash()}.h5" if cache else None


def _cached(name: str, compute):
    """The Snapshot ``compute(partial)`` returns, kept under DUSTSPH_TEST_CACHE when that is set; ``partial``
    is the restart file of the computation in progress (None without the cache)."""
    path = _cache_path(name)
    if path is None:
        return compute(None)
    if path.is_file():
        return read_snapshot(path, restart=True)
    partial = path.with_name(path.stem + "_partial.h5")
    snap = compute(partial)
    write_snapshot(path, snap)
    partial.unlink(missing_ok=True)
    return read_snapshot(path, restart=True)


def evolve(sim, duration):
    t_end = sim.time + duration
    while sim.time < t_end - 1e-9 * t_end:
        sim.advance(min(sim.timestep(), t_end - sim.time))
    return sim


def evolve_resumable(start, duration, config, partial):
    """Simulation from ``start`` evolved for ``duration``, in half orbits, each followed by a restart snapshot
    ``partial`` (when given); a ``partial`` of an earlier, killed computation is resumed from."""
    t_end = start.time + duration
    sim = Simulation(read_snapshot(partial, restart=True) if partial and partial.is_file() else start)
    while sim.time < t_end - 1e-9 * t_end:
        evolve(sim, min(0.5 * ORBIT, t_end - sim.time))
        if partial is not None:
            write_snapshot(partial, sim.snapshot(config))
    return sim


def relaxed_disc(settings: list[str]):
    """Snapshot of the gas disc ``settings`` (setup keys) after 8 orbits at 100 au."""

    def compute(partial):
        snap = setups.make("disc", settings)
        return evolve_resumable(snap, 8 * ORBIT, snap.config, partial).snapshot(snap.config)

    return _cached("relaxed_" + "_".join(s.replace("=", "") for s in settings), compute)


def dust_run(relaxed, tag: str, grain: str, duration: float):
    """(injected Particles, Simulation at ``duration`` after injection) for 1 % dust of ``grain`` on the
    relaxed gas (the Simulation rebuilt from the end state: bitwise the state of the run)."""
    ic = add_dust(relaxed, grain, dust_fraction=0.01)
    initial = ic.particles.copy()

    def compute(partial):
        return evolve_resumable(ic, duration, ic.config, partial).snapshot(ic.config)

    end = _cached(f"dust_{tag}_{grain}_{units.code_to_yr(duration):.0f}yr", compute)
    return initial, Simulation(end)


def radius_au(pos):
    return units.code_to_au(np.hypot(pos[:, 0], pos[:, 1]))


def _pairs(sim, rows):
    """(i, j, k, a) of every pair in the neighbour lists of ``rows`` (from the Simulation's last full
    evaluation): the particles, the list entry k and the index a of the row in ``rows``."""
    offs = sim.offs
    counts = offs[rows + 1] - offs[rows]
    first = np.repeat(offs[rows] - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
    k = first + np.arange(counts.sum())
    return np.repeat(rows, counts), sim.nbr[k], k, np.repeat(np.arange(len(rows)), counts)


def gas_velocity_at(sim, rows):
    """SPH interpolation sum_b m_b v_b W(r_ab, h_a) / sum_b m_b W(r_ab, h_a) over the gas neighbours b of
    each particle a in ``rows`` (M4 kernel; from the lists of the Simulation's last full evaluation)."""
    p = sim.p
    i, j, _, a = _pairs(sim, rows)
    q = np.linalg.norm(p.pos[i] - p.pos[j], axis=1) / p.h[i]
    w = _w_np(q, 0) * p.mass[j] * (p.species[j] == GAS)
    wsum = np.bincount(a, w, len(rows))
    return np.stack([np.bincount(a, w * p.vel[j, c], len(rows)) for c in range(3)], axis=1) / wsum[:, None]


def single_grain_vertical(start, ids, duration, n_steps=4000):
    """Height and vertical velocity after ``duration`` of the dust particles ``ids`` of the Simulation
    ``start`` as isolated grains: z'' = -Omega^2 z - z' / t_s(z) at fixed R, in gas at rest with the Gaussian
    profile of scale height H = c_s / Omega (exact.settling_grain_stiff), from their height and velocity in
    ``start``; t_s Epstein from the gas density at the grain there (mu = 1 / (Omega t_s), BF05 21).
    Returns (z, v_z, mu, Omega) in the order of ``ids``."""
    p = start.p
    row = {int(i): k for k, i in enumerate(p.ids)}
    d = np.array([row[int(i)] for i in ids], dtype=np.int64)
    R = np.hypot(p.pos[d, 0], p.pos[d, 1])
    om = np.sqrt(start.phys.M_star / R**3)
    H = start.state.cs[d] / om
    z0 = p.pos[d, 2]
    ts0 = (
        start.c.s_code
        * start.c.rho_int
        / (start.state.rho_gas_at[d] * start.state.cs[d])
        * np.exp(-0.5 * (z0 / H) ** 2)
    )
    z, v = settling_grain_stiff(z0, p.vel[d, 2], duration, ts0, H, om, n_steps)
    mu = 1.0 / (om * ts0 * np.exp(np.clip(0.5 * (z / H) ** 2, None, 700.0)))
    return z, v, mu, om


def drag_rate_z(sim, rows):
    """The vertical drag rate the code applies to each particle of ``rows``: sum_j c_ij (z_ij / r_ij)^2
    over its pairs (dustsph.drag; from the coefficients of the Simulation's last full evaluation), so that
    its terminal velocity relative to the gas is -Omega^2 z / rate. It differs from 1 / t_s with the gas
    density at the grain where the gas density varies across the drag kernel: the pairs use the gas
    particles' own densities (docs/physics.md, Garaud's settling)."""
    i, j, k, a = _pairs(sim, rows)
    sep = sim.p.pos[i] - sim.p.pos[j]
    r2 = np.sum(sep * sep, axis=1)
    w = np.divide(sim.coef[k] * sep[:, 2] ** 2, r2, out=np.zeros(len(k)), where=r2 > 0)
    return np.bincount(a, w, len(rows))
