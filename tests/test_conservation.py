"""SPH forces conserve linear and angular momentum to round-off on a random gas-dust cloud, and match an
O(N^2) reference evaluation; with backreaction the drag conserves momentum too."""
import numpy as np

from dustsph.io import Snapshot
from dustsph.integrate import Simulation
from dustsph.kernel import kernel_f
from dustsph.particles import Particles


def _cloud(n=600, dust=True, seed=1):
    rng = np.random.default_rng(seed)
    pos = rng.standard_normal((n, 3))
    vel = 0.3 * rng.standard_normal((n, 3))
    species = (rng.random(n) < 0.4).astype(np.int8) if dust else np.zeros(n, np.int8)
    mass = np.where(species == 0, 1.0 / n, 0.2 / n) * rng.uniform(0.8, 1.2, n)
    parts = Particles(pos, vel, mass, np.full(n, 0.3), species, np.arange(n))
    phys = {"eos": "power-law", "cs0": 0.5, "q": 0.4, "R0": 1.0, "zeta": 0.7, "av_beta": 1.4,
            "grain_size_cm": 1e12, "grain_density_gcc": 1e-10}
    return Snapshot(parts, config={"physics": phys}, grain_size_cm=1e12, grain_density_gcc=1e-10)


def test_momentum_and_angular_momentum_conserved():
    sim = Simulation(_cloud())
    p = sim.p
    f = p.mass[:, None] * sim.acc
    scale = np.abs(f).sum()
    assert np.abs(f.sum(axis=0)).max() / scale < 1e-12
    torque = np.cross(p.pos, f).sum(axis=0)
    assert np.abs(torque).max() / np.abs(np.cross(p.pos, f)).sum() < 1e-12


def test_forces_match_brute_force():
    sim = Simulation(_cloud(n=300, dust=False))
    p = sim.p
    ph = sim.phys
    cs = sim.cs
    P = cs**2 * p.rho
    ref = np.zeros_like(sim.acc)
    for i in range(p.n):
        for j in range(p.n):
            if i == j:
                continue
            d = p.pos[i] - p.pos[j]
            r = np.linalg.norm(d)
            if r >= 2 * max(p.h[i], p.h[j]):
                continue
            fbar = 0.5 * (kernel_f(r, p.h[i]) + kernel_f(r, p.h[j]))
            vr = (p.vel[i] - p.vel[j]) @ d
            term = P[i] / p.rho[i] ** 2 + P[j] / p.rho[j] ** 2
            hb = 0.5 * (p.h[i] + p.h[j])
            mu = hb * vr / (r * r + 1e-3 * hb * hb)
            visc = -ph["zeta"] * 0.5 * (cs[i] + cs[j]) * mu + (ph["av_beta"] * mu * mu if vr < 0 else 0.0)
            term += visc / (0.5 * (p.rho[i] + p.rho[j]))
            ref[i] -= p.mass[j] * term * fbar * d
    assert np.allclose(sim.acc, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_backreaction_drag_conserves_momentum_per_step():
    snap = _cloud(n=500)
    snap.config["physics"].update(backreaction=True, drag_mode="constant-ts", drag_ts=1e-3, zeta=0.0)
    sim = Simulation(snap)
    p = sim.p
    sim.acc[:] = 0.0  # isolate the drag
    mom0 = (p.mass[:, None] * p.vel).sum(axis=0)
    scale = (p.mass[:, None] * np.abs(p.vel)).sum()
    sim.kick(0.05)  # 50 t_s in one implicit kick
    mom1 = (p.mass[:, None] * p.vel).sum(axis=0)
    assert np.abs(mom1 - mom0).max() / scale < 1e-10
