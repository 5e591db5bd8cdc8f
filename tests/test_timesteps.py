"""Per-particle step limits (dustsph.timestep.particle_timesteps, one compiled pass) against the formulas
written out in numpy: Courant h / (c + 0.6 ((zeta + courant_noise av_noise) c + beta mu)) for gas and h / c
for dust (which feels no viscosity; the attachment criterion takes the gas's limit at the grain), force
sqrt(h / |a|), explicit drag 3 f / (fac trace), the orbital limit dt_orbit / Omega for gas and for dust
with drag partners, dt_max; and a limit that is NaN (or not positive) stops the run naming the particle."""

import numpy as np
import pytest

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.particles import GAS
from dustsph.simulation import Simulation, SimulationError
from dustsph.timestep import particle_timesteps


def _reference(sim, gas_courant_at_dust=False):
    ph, p = sim.phys, sim.p
    cs = sim.state.cs
    gas = p.species == GAS
    visc = 0.6 * (
        (ph.zeta + ph.courant_noise * ph.av_noise) * cs + ph.av_beta * np.where(gas, sim.state.vsig, 0.0)
    )
    dt = ph.courant * (p.h / (cs + np.where(gas | gas_courant_at_dust, visc, 0.0)))
    amag = np.linalg.norm(sim.state.acc, axis=1)
    with np.errstate(divide="ignore"):
        dt = np.minimum(dt, ph.force_factor * np.sqrt(p.h / amag))
        if sim.has_drag and ph.drag_scheme == "explicit":
            fac = 2.0 if ph.backreaction else 1.0
            dt = np.minimum(dt, ph.explicit_drag_factor * 3.0 / (fac * sim.state.trace))
    if ph.gravity and ph.dt_orbit > 0:
        r = np.linalg.norm(p.pos, axis=1)
        perturbed = (p.species == GAS) | (sim.state.trace > 0)
        dt = np.where(perturbed, np.minimum(dt, ph.dt_orbit * np.sqrt(r**3 / ph.M_star)), dt)
    if ph.dt_max > 0:
        dt = np.minimum(dt, ph.dt_max)
    return dt


@pytest.mark.parametrize(
    "physics",
    [
        {},
        {"drag_scheme": "explicit", "dt_orbit": 0.25, "dt_max": 5.0},
        {"drag_scheme": "explicit", "backreaction": True, "dt_orbit": 0.1, "drag_attach": 0.0},
        {"courant_noise": 0.25},
    ],
)
def test_step_limits_match_the_formulas(physics):
    gas = setups.make("disc", ["N_gas=600", "R_in_au=5", "H_over_R=0.05", "seed=3"])
    sim = Simulation(add_dust(gas, "1mm", dust_fraction=0.01), {"time_stepping": "block", **physics})
    if not physics or "courant_noise" in physics:  # after a block cycle (explicit drag: the set-up)
        sim.advance(min(sim.timestep(), 0.5))
    ref = _reference(sim)
    got = sim.particle_timesteps()
    assert np.all(np.isfinite(got)) and np.all(got > 0)
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=0)
    idx = np.arange(3, sim.p.n, 7)
    np.testing.assert_array_equal(sim.particle_timesteps(idx), got[idx])
    dust = sim.p.species != GAS
    if not physics:  # the two dust limits differ where the Courant limit binds
        assert np.any(ref[dust] > 1.5 * _reference(sim, True)[dust])
    lim = particle_timesteps(sim, np.arange(sim.p.n), gas_courant_at_dust=True)
    np.testing.assert_allclose(lim, _reference(sim, True), rtol=1e-14, atol=0)
    if physics.get("dt_max"):
        assert got.max() <= physics["dt_max"]
    if "courant_noise" in physics:  # the disc set-up's a_n = 5 with a quarter of its signal speed
        assert sim.phys.av_noise == 5.0
        ic = add_dust(gas, "1mm", dust_fraction=0.01)
        full, quarter = (Simulation(ic, {"time_stepping": "block", **x}) for x in ({}, physics))
        g = full.p.species == GAS
        ratio = np.median(quarter.particle_timesteps()[g] / full.particle_timesteps()[g])
        # (1 + 0.6 (0.1 + 5)) / (1 + 0.6 (0.1 + 1.25)) = 2.24 where the Courant limit binds
        assert 1.5 < ratio <= 2.25 * (1 + 1e-12), ratio


def test_nan_step_limit_names_the_particle():
    gas = setups.make("disc", ["N_gas=500", "R_in_au=5", "H_over_R=0.05", "seed=3"])
    sim = Simulation(gas, {"time_stepping": "block"})
    sim.advance(min(sim.timestep(), 0.5))
    sim.state.vsig[7] = np.nan  # a NaN signal speed, say; the finite checks do not look at it
    with pytest.raises(SimulationError, match=rf"step limit nan of particle id {int(sim.p.ids[7])}"):
        sim.particle_timesteps()


# serial over the list entries (fewer than the particles) or over all particles; in parts scattered in
# parallel, merged over the entries or over all particles
@pytest.mark.parametrize("n_active, n", [(30, 6000), (1000, 6000), (2500, 400_000), (4000, 6000)])
def test_wake_bins_against_brute_force(n_active, n):
    """Saitoh & Makino's wake-up: every j with max over its active neighbours i of (b_i - 1) above its bin,
    in ascending order."""
    from dustsph.blocksteps import wake_bins

    rng = np.random.default_rng(2)
    bins = rng.integers(0, 12, n)
    active = np.sort(rng.choice(n, n_active, replace=False))
    counts = rng.integers(1, 40, n_active)
    offs = np.concatenate(([0], np.cumsum(counts)))
    nbr = rng.integers(0, n, offs[-1]).astype(np.int32)
    nbr[1] = nbr[0]  # a j named twice in one list, and in two lists
    nbr[-1] = nbr[0]
    need = np.full(n, -1)
    for t, i in enumerate(active):
        np.maximum.at(need, nbr[offs[t] : offs[t + 1]], bins[i] - 1)
    rows, got = wake_bins(active, offs, nbr, bins, n)
    ref = np.nonzero(need > bins)[0]
    assert len(ref) > 10
    assert np.array_equal(rows, ref) and np.array_equal(got, need[ref])


@pytest.mark.parametrize("n_active", [300, 3000])  # serial sweeps, parallel sweeps
def test_limit_bins_against_brute_force(n_active):
    """Saitoh & Makino's limiter: the new bins b of the targets, raised by Jacobi sweeps until each is at
    least max_j (bin_j - 1) over its neighbours, the other targets with their new bins (brute force: the
    same sweeps on a copy of all bins); the bins passed in are left as they were."""
    from dustsph.blocksteps import limit_bins

    rng = np.random.default_rng(3)
    n = 8000
    bins = rng.integers(0, 14, n)
    targets = np.sort(rng.choice(n, n_active, replace=False))
    counts = rng.integers(1, 30, n_active)
    offs = np.concatenate(([0], np.cumsum(counts)))
    # neighbours mostly among the targets, so that raised bins propagate over several sweeps
    nbr = np.where(rng.random(offs[-1]) < 0.7, rng.choice(targets, offs[-1]), rng.integers(0, n, offs[-1]))
    b0 = rng.integers(0, 4, n_active)
    cur = bins.copy()
    cur[targets] = b0
    sweeps = 0
    while True:
        new = cur.copy()
        for t, i in enumerate(targets):
            new[i] = max(cur[i], cur[nbr[offs[t] : offs[t + 1]]].max() - 1)
        if np.array_equal(new, cur):
            break
        cur, sweeps = new, sweeps + 1
    before = bins.copy()
    got = limit_bins(targets, offs, nbr.astype(np.int32), bins, b0.astype(np.int64))
    assert sweeps >= 2 and np.any(got > b0)
    assert np.array_equal(got, cur[targets]) and np.array_equal(bins, before)


def test_parallel_prediction_is_the_serial_one():
    """The velocities predicted at a tick: the same on the threads as in one loop."""
    from dustsph.blocksteps import _predict, _predict_parallel

    rng = np.random.default_rng(5)
    n = 5000
    vel, acc = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    tick0 = rng.integers(0, 1 << 20, n)
    tick1 = tick0 + rng.integers(1, 1 << 10, n)
    a, b = np.empty_like(vel), np.empty_like(vel)
    _predict(vel, acc, tick0, tick1, float(1 << 20), 1e-6, a)
    _predict_parallel(vel, acc, tick0, tick1, float(1 << 20), 1e-6, b)
    assert np.array_equal(a, b) and not np.array_equal(a, vel)


def test_bins_grow_by_one_align_and_refuse_tiny_steps():
    """New bins: the smallest b with DT / 2^b <= dt, at least the old bin - 1 (a step grows by at most a
    factor 2), raised until the current tick is aligned with the step; a step below DT / 2^MAX_BIN stops
    the run naming it."""
    from dustsph.integrate import MAX_BIN

    gas = setups.make("disc", ["N_gas=300", "R_in_au=5", "H_over_R=0.05", "seed=3"])
    sim = Simulation(gas, {"time_stepping": "block"})
    DT, top = 8.0, 1 << MAX_BIN
    dt = np.array([8.0, 4.0, 3.9, 1.0, 0.1, np.inf, 8.0, 0.5])
    prev = np.array([0, 1, 2, 5, 0, 0, 4, 0])
    T = 3 * (top >> 3)  # aligned with bins >= 3 only
    with np.errstate(divide="ignore"):
        ref = np.maximum(np.ceil(np.log2(DT / dt) - 1e-12), 0).astype(int)
    ref = np.maximum(ref, prev - 1)
    while np.any(T % (top >> ref)):
        ref[T % (top >> ref) != 0] += 1
    got = sim.blocks.bins_for(dt, DT, prev, T)
    assert np.array_equal(got, ref) and np.array_equal(got, [3, 3, 3, 4, 7, 3, 3, 4])
    assert np.array_equal(sim.blocks.bins_for(dt[:6], DT), [0, 1, 2, 3, 7, 0])
    with pytest.raises(SimulationError, match=r"needs a step 1e-09 below DT / 2\^30"):
        sim.blocks.bins_for(np.array([1.0, 1e-9]), DT)


@pytest.mark.parametrize("n_x", [8, 18])  # 512 rows: serial check; 5832: parallel count first
@pytest.mark.parametrize("name", ["position", "velocity", "smoothing_length", "density", "acceleration"])
def test_finite_check_names_array_and_particle(n_x, name):
    sim = Simulation(setups.make("box", [f"n_x={n_x}"]), {})
    p = sim.p
    arr = {
        "position": p.pos,
        "velocity": p.vel,
        "smoothing_length": p.h,
        "density": p.rho,
        "acceleration": sim.state.acc,
    }[name]
    sim.check_finite("test")
    i = p.n - 3
    arr[i] = np.nan
    msg = rf"{name} of particle id {int(p.ids[i])} is not finite after test"
    with pytest.raises(SimulationError, match=msg):
        sim.check_finite("test")
    if name not in ("position", "velocity"):  # only the state is checked after a drift
        sim.check_finite("test", state_only=True)
    sim.check_finite("test", targets=np.arange(p.n - 3))  # not among the targets


def test_small_reductions_match_numpy():
    """The compiled reductions of the substep glue: regime counts per column, the first step limit that is
    not positive (NaN included)."""
    from dustsph.evaluation import _column_sums
    from dustsph.timestep import _first_not_positive

    a = np.random.default_rng(1).integers(0, 5, (777, 3))
    assert np.array_equal(_column_sums(a), a.sum(axis=0))
    assert np.array_equal(_column_sums(a[:0]), np.zeros(3, np.int64))
    x = np.array([1.0, 2.0, np.nan, -1.0])
    assert _first_not_positive(x) == 2 and _first_not_positive(x[:2]) == -1
    assert _first_not_positive(x[3:]) == 0
