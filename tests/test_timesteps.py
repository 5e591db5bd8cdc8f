"""Per-particle step limits (Simulation.particle_timesteps, one compiled pass) against the formulas written
out in numpy: Courant h / (c + 0.6 (zeta c + beta mu)), force sqrt(h / |a|), explicit drag 3 f / (fac trace),
the orbital limit dt_orbit / Omega for gas and for dust with drag partners, dt_max; and a limit that is NaN
(or not positive) stops the run naming the particle."""
import numpy as np
import pytest

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.integrate import Simulation, SimulationError
from dustsph.particles import GAS


def _reference(sim):
    ph, p = sim.phys, sim.p
    cs = sim.cs
    dt = ph["courant"] * (p.h / (cs + 0.6 * (ph["zeta"] * cs + ph["av_beta"] * sim.vsig)))
    amag = np.linalg.norm(sim.acc, axis=1)
    with np.errstate(divide="ignore"):
        dt = np.minimum(dt, ph["force_factor"] * np.sqrt(p.h / amag))
        if sim.has_drag and ph["drag_scheme"] == "explicit":
            fac = 2.0 if ph["backreaction"] else 1.0
            dt = np.minimum(dt, ph["explicit_drag_factor"] * 3.0 / (fac * sim.trace))
    if ph["gravity"] and ph["dt_orbit"] > 0:
        r = np.linalg.norm(p.pos, axis=1)
        perturbed = (p.species == GAS) | (sim.trace > 0)
        dt = np.where(perturbed, np.minimum(dt, ph["dt_orbit"] * np.sqrt(r**3 / ph["M_star"])), dt)
    if ph["dt_max"] > 0:
        dt = np.minimum(dt, ph["dt_max"])
    return dt


@pytest.mark.parametrize("physics", [
    {},
    {"drag_scheme": "explicit", "dt_orbit": 0.25, "dt_max": 5.0},
    {"drag_scheme": "explicit", "backreaction": True, "dt_orbit": 0.1, "drag_attach": 0.0},
])
def test_step_limits_match_the_formulas(physics):
    gas = setups.make("disc", ["N_gas=600", "R_in_au=5", "seed=3"])
    sim = Simulation(add_dust(gas, "1mm", dust_fraction=0.01), {"time_stepping": "block", **physics})
    if not physics:  # a state after a block cycle (the explicit-drag cases: the evaluated set-up)
        sim.advance(min(sim.timestep(), 0.5))
    ref = _reference(sim)
    got = sim.particle_timesteps()
    assert np.all(np.isfinite(got)) and np.all(got > 0)
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=0)
    idx = np.arange(3, sim.p.n, 7)
    np.testing.assert_array_equal(sim.particle_timesteps(idx), got[idx])
    if physics.get("dt_max"):
        assert got.max() <= physics["dt_max"]


def test_nan_step_limit_names_the_particle():
    gas = setups.make("disc", ["N_gas=500", "R_in_au=5", "seed=3"])
    sim = Simulation(gas, {"time_stepping": "block"})
    sim.advance(min(sim.timestep(), 0.5))
    sim.vsig[7] = np.nan  # a NaN signal speed, say; the finite checks do not look at it
    with pytest.raises(SimulationError, match=rf"step limit nan of particle id {int(sim.p.ids[7])}"):
        sim.particle_timesteps()
