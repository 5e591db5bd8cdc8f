"""The velocity reconstruction of the pair drag (Price & Laibe 2020; dustsph.drag.pair_coefficients):
the velocity gradients of both fluids are exact for a linear field (lattice or not), the reconstructed drag of
a pair in one linear velocity field vanishes (shear is not damped as relative motion), the forcing matches an
O(N^2) numpy evaluation on a random cloud, it is equal and opposite pair by pair (momentum to round-off with
backreaction), and with drag_reconstruction = none nothing changes. Tolerances: round-off (1e-10 relative)
unless stated."""

import numpy as np
import pytest

from dustsph import setups
from dustsph.drag import apply_operator
from dustsph.integrate import kick
from dustsph.io import Snapshot
from dustsph.kernel import kernel_code, support
from dustsph.particles import DUST, GAS, Particles
from dustsph.simulation import Simulation

G = np.array([[0.3, -0.7, 0.2], [0.5, 0.1, -0.4], [-0.2, 0.6, 0.25]])  # d v_a / d x_b


def _linear_box(kernel="M4", offset=0.5, n_x=8):
    """DUSTYBOX lattices (gas, and dust shifted by ``offset`` of a spacing) in one linear velocity field
    v = G x (x about the box centre), constant-K drag, no pressure gradient."""
    snap = setups.make("dustybox", [f"n_x={n_x}", "vd0=0.0", f"dust_offset={offset}", f"kernel={kernel}"])
    p = snap.particles
    p.vel[:] = p.pos @ G.T
    return snap


@pytest.mark.parametrize("kernel", ["M4", "M6"])
def test_gradients_exact_for_a_linear_field(kernel):
    sim = Simulation(_linear_box(kernel, n_x=14), {"drag_reconstruction": "mc"})
    s = sim.state
    p = s.p
    L = 1.0
    # particles whose kernel (with half a smoothing length to spare) stays away from the periodic seam see
    # the field as linear
    reach = support(kernel_code(kernel)) + 0.5
    inner = np.all(np.abs(p.pos) < 0.5 * L - reach * p.h[:, None], axis=1)
    assert inner[p.species == GAS].sum() > 10 and inner[p.species == DUST].sum() > 10
    np.testing.assert_allclose(
        s.dvdx[inner].reshape(-1, 3, 3), np.broadcast_to(G, (inner.sum(), 3, 3)), rtol=0, atol=1e-10
    )


def test_reconstructed_drag_of_a_linear_field_vanishes():
    """Both fluids in the same linear velocity field have no relative velocity. On jittered lattices the
    plain pair drag reads the shear between the two ends of each pair as relative motion and leaves a net
    drag (L v != 0; on a perfect lattice it cancels by symmetry); the reconstructed pair drag,
    L v - forcing, has none (the gradients are exact for a linear field, so every pair's reconstructed
    relative velocity vanishes)."""
    snap = _linear_box(n_x=16)
    p = snap.particles
    rng = np.random.default_rng(3)
    p.pos += 0.15 * (1.0 / 16) * rng.uniform(-1, 1, p.pos.shape)
    p.vel[:] = p.pos @ G.T
    sim = Simulation(snap, {"drag_reconstruction": "mc"})
    s = sim.state
    p = s.p
    lv = np.zeros((p.n, 3))
    apply_operator(sim.all_rows(), sim.offs, sim.nbr, p.pos, sim.c.box, sim.coef, p.vel, lv)
    # pairs whose ends both see the field as linear (no kernel reaching the periodic seam)
    inner = np.all(np.abs(p.pos) < 0.5 - 4.5 * p.h[:, None], axis=1) & (p.species == DUST)
    assert inner.sum() > 50
    plain = np.sqrt(np.mean(np.sum(lv[inner] ** 2, axis=1)))
    left = np.sqrt(np.mean(np.sum((lv[inner] - s.drag_recon[inner]) ** 2, axis=1)))
    print(f"net drag of a linear shear, rms: plain {plain:.3g}, reconstructed {left:.3g}")
    assert plain > 1e-3 * np.abs(G).max()  # far above round-off
    assert left < 1e-10 * plain
    assert s.drag_uncovered[inner].max() == 0.0  # the slopes of a linear field agree: every pair covered


def _cloud(n=300, seed=4, backreaction=True, limiter="mc"):
    rng = np.random.default_rng(seed)
    pos = rng.standard_normal((n, 3))
    vel = 0.3 * rng.standard_normal((n, 3)) + pos @ G.T
    species = (rng.random(n) < 0.5).astype(np.int8)
    mass = np.where(species == GAS, 1.0 / n, 0.5 / n) * rng.uniform(0.8, 1.2, n)
    parts = Particles(pos, vel, mass, np.full(n, 0.3), species, np.arange(n))
    phys = {
        "eos": "isothermal",
        "cs0": 0.5,
        "zeta": 0.0,
        "drag_mode": "constant-ts",
        "drag_ts": 0.05,
        "backreaction": backreaction,
        "drag_reconstruction": limiter,
        "drag_attach": 0.0,
    }
    return Simulation(Snapshot(parts, config={"physics": phys}, grain_size_cm=0.0, grain_density_gcc=1.0))


def _reference_forcing(sim, limiter):
    """Velocity gradients, slopes and forcing written out with numpy over all pairs (O(N^2))."""
    p = sim.state.p
    n = p.n
    d = p.pos[:, None, :] - p.pos[None, :, :]  # r_ij
    r = np.linalg.norm(d, axis=2)
    hi = p.h[:, None]
    same = (p.species[:, None] == p.species[None, :]) & ~np.eye(n, dtype=bool)
    q = r / hi
    # M4: w = 1 - 1.5 q^2 + 0.75 q^3 (q < 1), 0.25 (2 - q)^3 (q < 2); W = w / (pi h^3)
    w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
    dw = np.where(q < 1, -3 * q + 2.25 * q**2, np.where(q < 2, -0.75 * (2 - q) ** 2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        F = np.where(same, dw / (np.pi * hi**4 * np.where(r > 0, r, 1.0)), 0.0)  # (1/r) dW/dr
    dwdh = np.where(p.species[:, None] == p.species[None, :], -(3 * w + q * dw) / (np.pi * hi**4), 0.0)
    vij = p.vel[:, None, :] - p.vel[None, :, :]
    g = -np.einsum("ij,ija,ijb->iab", p.mass[None, :] * F, vij, d)
    M = -np.einsum("ij,ijb,ijc->ibc", p.mass[None, :] * F, d, d)
    det, tr = np.linalg.det(M), np.trace(M, axis1=1, axis2=2) / 3
    corrected = (tr > 0) & (det > 1e-3 * tr**3)
    orho = p.rho + p.h / 3.0 * (dwdh * p.mass[None, :]).sum(axis=1)
    grad = g / orho[:, None, None]
    grad[corrected] = g[corrected] @ np.linalg.inv(M[corrected])
    assert corrected.mean() > 0.5  # both branches are exercised on a random cloud
    np.testing.assert_allclose(sim.state.dvdx.reshape(n, 3, 3), grad, rtol=1e-9, atol=1e-12)
    # the forcing from the code's own pair coefficients
    out = np.zeros((n, 3))
    offs, nbr, coef = sim.offs, sim.nbr, sim.coef
    for i in range(n):
        for k in range(offs[i], offs[i + 1]):
            c = coef[k]
            if c == 0.0:
                continue
            j = nbr[k]
            rij = p.pos[i] - p.pos[j]
            u = rij / np.linalg.norm(rij)
            sl = u @ grad[i] @ rij
            sr = u @ grad[j] @ rij
            if limiter == "mc":
                s = np.sign(sl) * min(abs(0.5 * (sl + sr)), 2 * abs(sl), 2 * abs(sr)) if sl * sr > 0 else 0.0
            else:
                s = 0.5 * (sl + sr)
            out[i] += c * s * u
    return out


@pytest.mark.parametrize("limiter", ["mc", "unlimited"])
def test_forcing_matches_brute_force(limiter):
    sim = _cloud(limiter=limiter)
    ref = _reference_forcing(sim, limiter)
    got = sim.state.drag_recon
    assert np.abs(ref).max() > 0
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    if limiter == "mc":
        assert 0.0 < sim.state.drag_uncovered.mean() < 1.0  # random velocities: some slopes disagree


def test_forcing_is_equal_and_opposite_and_kicks_conserve_momentum():
    sim = _cloud(backreaction=True)
    p = sim.state.p
    f = p.mass[:, None] * sim.state.drag_recon
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * np.abs(f).sum()
    sim.state.acc[:] = 0.0  # isolate the drag
    mom0 = (p.mass[:, None] * p.vel).sum(axis=0)
    scale = (p.mass[:, None] * np.abs(p.vel)).sum()
    kick(sim, 0.5)  # 10 t_s in one implicit kick, with the reconstruction forcing
    mom1 = (p.mass[:, None] * p.vel).sum(axis=0)
    assert np.abs(mom1 - mom0).max() / scale < 1e-10


def test_none_is_the_plain_pair_drag():
    """drag_reconstruction = none computes no gradients and no forcing: the runs are those of the scheme
    without reconstruction (benchmarks/bitwise.py shows it bitwise on four reference runs)."""
    sim = _cloud(limiter="none")
    assert sim.state.dvdx is None and sim.state.drag_recon is None
