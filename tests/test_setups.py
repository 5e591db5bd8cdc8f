"""Every set-up's defaults run: `dustsph setup PROBLEM` with no --set, then `dustsph run` for a few of its
smallest steps, as a new user would; the settling column's defaults are a column in equilibrium that runs
for 10 / Omega (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from dustsph import cli, setups
from dustsph.io import list_snapshots, read_snapshot
from dustsph.particles import DUST, GAS
from dustsph.simulation import Simulation


@pytest.fixture(scope="module")
def default_ics(tmp_path_factory):
    """The initial conditions of every set-up with its defaults, made through the command line (cached)."""
    d = tmp_path_factory.mktemp("defaults")
    made = {}

    def make(problem):
        if problem not in made:
            path = d / f"{problem}.h5"
            assert cli.main(["setup", problem, "-o", str(path)]) == 0
            made[problem] = path
        return made[problem]

    return make


@pytest.mark.parametrize("problem", setups.PROBLEMS)
def test_defaults_run(problem, default_ics, tmp_path):
    """Two of the smallest particle steps from the defaults, through `dustsph run`: exit 0, finite (two, not
    more: DUSTYSHOCK's steps are costly, benchmarks/README.md)."""
    ic = default_ics(problem)
    sim = Simulation(read_snapshot(ic, restart=True))
    duration = 2 * float(sim.particle_timesteps().min())
    rundir = tmp_path / "r"
    args = ["run", str(ic), "--duration", repr(duration), "--dt-out", repr(duration), "-o", str(rundir)]
    assert cli.main([*args, "--quiet"]) == 0
    final = read_snapshot(list_snapshots(tmp_path / "r")[-1])
    assert final.time == pytest.approx(sim.time + duration, rel=1e-12)
    final.particles.validate()
    assert final.particles.n > 0


def _column(snap, p=None):
    """Gas density over the Gaussian within 2 H, gas rms v_z / c_s, dust rms z / H of a settling snapshot
    (or of its particles ``p``)."""
    s = snap.config["setup"]
    H, rho0, cs = s["H"], s["rho0"], snap.config["physics"]["cs0"]
    p = snap.particles if p is None else p
    g = p.species == GAS
    z = p.pos[g, 2]
    ratio = p.rho[g] / (rho0 * np.exp(-0.5 * (z / H) ** 2))
    return ratio[np.abs(z) < 2 * H], p.vel[g, 2].std() / cs, p.pos[p.species == DUST, 2].std() / H


def test_settling_defaults_are_in_equilibrium(default_ics):
    """The default column is relaxed in the set-up: the gas density is the Gaussian within a few per cent and
    the gas nearly at rest; the run keeps the gas damped (gas only); the dust sits on the gas, moving with
    it."""
    snap = read_snapshot(default_ics("settling"))
    ph = snap.config["physics"]
    assert ph["damping_gas_only"] and ph["damping"] == pytest.approx(3 * snap.config["setup"]["omega"])
    ratio, vz, _ = _column(snap)  # the gas density of the relaxation
    assert np.all(np.abs(ratio - 1) < 0.05), (ratio.min(), ratio.max())
    assert vz < 0.02
    ratio, _, _ = _column(snap, Simulation(snap).p)  # and as the run sees it, with the dust on top
    assert np.all(np.abs(ratio - 1) < 0.05), (ratio.min(), ratio.max())
    p = snap.particles
    gas, dust = p.species == GAS, p.species == DUST
    assert np.array_equal(p.ids[dust], p.ids[gas] + gas.sum())  # dust particle N + k sits on gas particle k
    assert np.array_equal(p.pos[dust], p.pos[gas]) and np.array_equal(p.vel[dust], p.vel[gas])
    box = snap.config["physics"]["box"][0]
    support = 2 * p.h.max()  # M4
    assert support < 0.5 * box  # with room for the surface layer's buckling


@pytest.mark.slow
def test_settling_defaults_run_for_ten_orbital_times(default_ics, tmp_path):
    """`dustsph run` of the default column for 10 / Omega (it stopped at Omega t = 0.65 before): it ends,
    the gas stays nearly at rest, and the dust settles all the way (rms height falling at every output)."""
    ic = default_ics("settling")
    omega = read_snapshot(ic).config["setup"]["omega"]
    rundir = tmp_path / "r"
    args = ["run", str(ic), "--duration", repr(10 / omega), "--dt-out", repr(1 / omega), "-o", str(rundir)]
    assert cli.main([*args, "--quiet"]) == 0
    snaps = [read_snapshot(p) for p in list_snapshots(rundir)]
    assert len(snaps) == 11 and snaps[-1].time == pytest.approx(10 / omega)
    heights = []
    for s in snaps:
        _, vz, zd = _column(s)
        assert vz < 0.05, (s.time * omega, vz)
        heights.append(zd)
    print("dust rms z / H at Omega t = 0..10:", np.round(heights, 3))
    assert np.all(np.diff(heights) < 0) and heights[-1] < 0.5 * heights[0]
