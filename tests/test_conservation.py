"""SPH forces conserve linear and angular momentum to round-off on a random gas-dust cloud, and match an
O(N^2) reference evaluation; with backreaction the drag conserves momentum too."""

import numpy as np
import pytest

from dustsph.density import compute_densities
from dustsph.forces import balsara
from dustsph.integrate import kick
from dustsph.io import Snapshot
from dustsph.kernel import kernel_dwdh, kernel_f
from dustsph.particles import Particles
from dustsph.simulation import Simulation


def _cloud(n=600, dust=True, seed=1):
    rng = np.random.default_rng(seed)
    pos = rng.standard_normal((n, 3))
    vel = 0.3 * rng.standard_normal((n, 3))
    species = (rng.random(n) < 0.4).astype(np.int8) if dust else np.zeros(n, np.int8)
    mass = np.where(species == 0, 1.0 / n, 0.2 / n) * rng.uniform(0.8, 1.2, n)
    parts = Particles(pos, vel, mass, np.full(n, 0.3), species, np.arange(n))
    phys = {
        "eos": "power-law",
        "cs0": 0.5,
        "q": 0.4,
        "R0": 1.0,
        "zeta": 0.7,
        "av_beta": 1.4,
        "grain_size_cm": 1e12,
        "grain_density_gcc": 1e-10,
    }
    return Snapshot(parts, config={"physics": phys}, grain_size_cm=1e12, grain_density_gcc=1e-10)


def test_momentum_and_angular_momentum_conserved():
    sim = Simulation(_cloud())
    p = sim.p
    f = p.mass[:, None] * sim.state.acc
    scale = np.abs(f).sum()
    assert np.abs(f.sum(axis=0)).max() / scale < 1e-12
    torque = np.cross(p.pos, f).sum(axis=0)
    assert np.abs(torque).max() / np.abs(np.cross(p.pos, f)).sum() < 1e-12


def _switch_reference(p, cs):
    """Balsara's f = |div v| / (|div v| + |curl v| + 1e-4 c / h), O(N^2), with the grad-h factor Omega."""
    n = p.n
    d = p.pos[:, None, :] - p.pos[None, :, :]
    r = np.linalg.norm(d, axis=2)
    hi = p.h[:, None]
    inside = (r < 2 * hi) & ~np.eye(n, dtype=bool)
    F = np.where(inside, np.vectorize(kernel_f)(r, np.broadcast_to(hi, r.shape)), 0.0)
    dwdh = np.where(r < 2 * hi, np.vectorize(kernel_dwdh)(r, np.broadcast_to(hi, r.shape)), 0.0)
    omega = 1.0 + p.h / (3.0 * p.rho) * (dwdh * p.mass[None, :]).sum(axis=1)
    v = p.vel[:, None, :] - p.vel[None, :, :]
    w = (p.mass[None, :] * F)[:, :, None] * d  # m_j grad_i W_ij(h_i)
    div = -np.einsum("ijk,ijk->i", v, w) / (omega * p.rho)
    curl = np.cross(v, w).sum(axis=1) / (omega * p.rho)[:, None]
    div, curl = np.abs(div), np.linalg.norm(curl, axis=1)
    return div / (div + curl + 1e-4 * cs / p.h)


def _gradient_reference(p):
    """The linearly exact velocity gradient G = D C^-1 of :func:`dustsph.density.compute_densities`, O(N^2)
    (all particles gas), as (n, 3, 3)."""
    d = p.pos[:, None, :] - p.pos[None, :, :]  # r_i - r_j
    r = np.linalg.norm(d, axis=2)
    hi = p.h[:, None]
    inside = (r < 2 * hi) & ~np.eye(p.n, dtype=bool)
    F = np.where(inside, np.vectorize(kernel_f)(r, np.broadcast_to(hi, r.shape)), 0.0)
    g = (p.mass[None, :] * F)[:, :, None] * d  # m_j grad_i W_ij(h_i)
    D = np.einsum("ija,ijb->iab", p.vel[None, :, :] - p.vel[:, None, :], g)
    C = np.einsum("ija,ijb->iab", -d, g)
    return D @ np.linalg.inv(C)


def _reconstructed_reference(vr, d, Gi, Gj):
    """The pair's approach after the limited linear reconstruction (forces.reconstructed_vdotr), in numpy."""
    ai, aj = d @ Gi @ d, d @ Gj @ d
    rec = 2 * ai * aj / (ai + aj) if ai * aj > 0 else 0.0
    return min(max(vr - rec, vr), 0.0)


@pytest.mark.parametrize("switch", ["none", "balsara", "reconstructed"])
def test_forces_match_brute_force(switch):
    snap = _cloud(n=300, dust=False)
    snap.config["physics"]["av_switch"] = switch
    sim = Simulation(snap)
    p = sim.p
    ph = sim.phys
    cs = sim.state.cs
    P = cs**2 * p.rho
    fsw = np.ones(p.n)
    if switch == "balsara":
        fsw = _switch_reference(p, cs)
        assert np.allclose(sim.state.fsw, fsw, rtol=1e-10, atol=1e-14)
        assert 0.05 < np.median(fsw) < 0.95  # a random velocity field: both div and curl
    if switch == "reconstructed":
        G = _gradient_reference(p)
        assert np.allclose(sim.state.dvdx.reshape(-1, 3, 3), G, rtol=1e-9, atol=1e-11 * np.abs(G).max())
    reduced = 0
    ref = np.zeros_like(sim.state.acc)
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
            fab = 0.5 * (fsw[i] + fsw[j])
            mub = mu
            if switch == "reconstructed" and vr < 0:
                vrec = _reconstructed_reference(vr, d, G[i], G[j])
                reduced += vrec > 0.99 * vr
                mub = hb * vrec / (r * r + 1e-3 * hb * hb)
            visc = -ph.zeta * 0.5 * (cs[i] + cs[j]) * mu + (ph.av_beta * fab * mub * mub if vr < 0 else 0.0)
            term += visc / (0.5 * (p.rho[i] + p.rho[j]))
            ref[i] -= p.mass[j] * term * fbar * d
    assert np.allclose(sim.state.acc, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    if switch == "reconstructed":
        assert reduced > 1000  # the reconstruction changed many pairs' beta term


def test_reconstructed_beta_vanishes_in_a_linear_flow():
    """The reconstructed beta term (av_switch = reconstructed) on a random cloud (no lattice) whose velocity
    is a linear field, shear plus compression: the gradients are exact, so the reconstruction leaves no
    approach and the forces are those with beta = 0 to round-off; with Balsara's switch the same beta adds
    a viscous force of the order of the pressure's."""
    rng = np.random.default_rng(3)
    n = 400
    pos = rng.standard_normal((n, 3))
    A = np.array([[-0.1, 0.3, 0.0], [-1.5, -0.1, 0.0], [0.0, 0.2, -0.2]])
    vel = pos @ A.T
    parts = Particles(pos, vel, np.full(n, 1.0 / n), np.full(n, 0.3), np.zeros(n, np.int8), np.arange(n))
    acc = {}
    for key, switch, beta in (("rec", "reconstructed", 2.0), ("bal", "balsara", 2.0), ("zero", "none", 0.0)):
        phys = {"cs0": 0.05, "zeta": 0.1, "av_beta": beta, "av_switch": switch}
        sim = Simulation(Snapshot(parts.select(np.arange(n)), config={"physics": phys}))
        order = np.argsort(sim.p.ids)
        acc[key] = sim.state.acc[order]
        if key == "rec":
            G = sim.state.dvdx[order].reshape(-1, 3, 3)
            assert np.allclose(G, A, atol=1e-12)
            assert sim.state.vsig.max() < 1e-12 * np.abs(A).max()  # no signal speed from beta (round-off)
    scale = np.abs(acc["zero"]).max()
    assert np.abs(acc["rec"] - acc["zero"]).max() < 1e-12 * scale
    assert np.abs(acc["bal"] - acc["zero"]).max() > 0.1 * scale


def test_backreaction_drag_conserves_momentum_per_step():
    snap = _cloud(n=500)
    snap.config["physics"].update(backreaction=True, drag_mode="constant-ts", drag_ts=1e-3, zeta=0.0)
    sim = Simulation(snap)
    p = sim.p
    sim.state.acc[:] = 0.0  # isolate the drag
    mom0 = (p.mass[:, None] * p.vel).sum(axis=0)
    scale = (p.mass[:, None] * np.abs(p.vel)).sum()
    kick(sim, 0.05)  # 50 t_s in one implicit kick
    mom1 = (p.mass[:, None] * p.vel).sum(axis=0)
    assert np.abs(mom1 - mom0).max() / scale < 1e-10


@pytest.mark.parametrize("field", ["rotation", "shear", "compression"])
def test_balsara_switch_on_linear_velocity_fields(field):
    """Inside a lattice the SPH div v and curl v of a linear field v = A r are exact to ~1 %, so Balsara's
    switch is ~0 for a rigid rotation and a Keplerian-like shear (curl only) and ~1 for a compression."""
    n1 = 14
    g = (np.arange(n1) - (n1 - 1) / 2) / n1
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    A = {
        "rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 0]],
        "shear": [[0, 0, 0], [-1.5, 0, 0], [0, 0, 0]],
        "compression": [[-1, 0, 0], [0, -1, 0], [0, 0, -1]],
    }[field]
    A = 0.1 * np.array(A, dtype=float)
    n = len(pos)
    parts = Particles(
        pos, pos @ A.T, np.full(n, 1.0 / n), np.full(n, 1.5 / n1), np.zeros(n, np.int8), np.arange(n)
    )
    phys = {"cs0": 1e-3, "zeta": 0.1, "av_beta": 2.0, "av_switch": "balsara"}
    sim = Simulation(Snapshot(parts, config={"physics": phys}))
    p = sim.p
    inner = np.all(np.abs(p.pos) < 0.5 - 2.2 * p.h.max(), axis=1)
    assert inner.sum() > 50
    div = np.zeros(n)
    curl = np.zeros(n)
    compute_densities(
        p.pos,
        p.h,
        p.mass,
        p.species,
        sim.c.box,
        np.arange(n),
        sim.offs,
        sim.nbr,
        sim.c.kk,
        vel=p.vel,
        vgrad=(div, curl),
    )
    f = balsara(div, curl, sim.state.cs, p.h)
    d_exact = np.trace(A)
    c_exact = np.linalg.norm([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    scale = max(abs(d_exact), c_exact)
    assert np.allclose(div[inner], d_exact, atol=0.01 * scale)
    assert np.allclose(curl[inner], c_exact, atol=0.01 * scale)
    if field == "compression":
        assert np.all(f[inner] > 0.99)
    else:
        assert np.all(f[inner] < 0.01)
    assert np.array_equal(sim.state.fsw[inner], f[inner])  # the Simulation's own


def test_switch_finite_for_a_gas_particle_among_dust_only():
    """h follows the number density of both species, so a gas particle can have no gas neighbour (decoupled
    grains left where the gas moved on): the grad-h factor of its gas density is then 0, to round-off or
    exactly (found as a NaN acceleration in a 10 m disc run). div v, curl v and the switch must stay finite
    there (0: no gas neighbour), for any h."""
    from dustsph.kernel import kernel_dwdh, kernel_w
    from dustsph.neighbours import Tree, symmetric

    rng = np.random.default_rng(2)
    n = 300
    hs = np.linspace(0.05, 0.5, 2001)
    exact = [h for h in hs if kernel_w(0.0, h) + h / 3.0 * kernel_dwdh(0.0, h) == 0.0]
    assert exact  # an h where the gas particle's Omega rho is exactly 0 (1/0 before the fix)
    for h0 in (exact[0], 0.1):
        pos = rng.uniform(-0.5, 0.5, (n, 3))
        pos[0] = 0.0
        pos[1:][np.linalg.norm(pos[1:], axis=1) < 2.5 * h0] *= 3.0  # no dust too close: a few dust neighbours
        species = np.ones(n, np.int8)
        species[0] = 0
        h = np.full(n, h0)
        vel = rng.standard_normal((n, 3))
        tree = Tree(pos, h, np.zeros(3))
        offs, nbr = symmetric(tree, h, np.arange(n))
        div = np.full(n, np.nan)
        curl = np.full(n, np.nan)
        compute_densities(
            pos, h, np.ones(n), species, np.zeros(3), np.arange(n), offs, nbr, 0, vel=vel, vgrad=(div, curl)
        )
        assert div[0] == 0.0 and curl[0] == 0.0
        assert balsara(div[:1], curl[:1], np.ones(1), h[:1])[0] == 0.0
