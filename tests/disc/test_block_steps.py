"""Block time steps against the global step (issue 7) on a BF05 disc with dust: same IC (N_gas = N_dust =
8000,
R_in = 5 au, H/R = 0.1 so that the outer disc is resolved, 1 mm grains added on top of the gas at t = 0), one
orbit at 100 au. The azimuthally averaged surface densities of gas and dust (mass per annulus) agree within
5 % in every radial bin where the gas is resolved (median h < H), populated (>= 200 particles), and where the
comparison can resolve 5 % at all: the realisation noise of the bin, the RMS change of its Sigma over three
block-step runs from the same IC scaled by 1 +- 1e-12 and 1 + 2e-12, below half the tolerance. Slow: 4 min
on 2 threads per viscosity: BF05's (zeta = 0.1, beta = 0, no noise viscosity) and the disc's default (the
noise viscosity av_noise = 5; before issue 26 beta = 1 behind Balsara's switch, the numbers below).

Why the noise criterion (measured 2026-12-17, BF05's viscosity): the 1 mm grains clump at 40-90 au within the
orbit, chaotically: the 1e-12 rescalings alone change the block run's dust Sigma by up to 4.6, 3.2, 13.9,
12.2, 6.7, 3.0, 0.3, 0.1 % in the bins at 24-237 au (gas: up to 1.0, 1.2, 2.9, 3.4, 2.6, 0.7, 0.5, 0.4 %), so
a 5 % comparison in the bins at 45-88 au tests the noise, not the scheme; an earlier version of this test,
without the criterion, passed or failed with round-off changes of the code (it checked the 63 au bin once its
median h/H fell from 1.00 to 0.99). Measured then: block steps 1.84 million particle updates against 19.0
million for the global step; block / global - 1 in the checked bins: gas -1.2, +2.2, -0.4, +0.2 % (88-237 au;
at 63 au -0.3 % with a noise of 3.0 %, not checked); dust -0.9, +0.4, +0.1 % (123-237 au). Without carried
grains (drag_attach = 0): 1.70 and 13.7 million updates. The disc's default viscosity: 1.77 and 17.0 million
updates; gas +3.3, +0.4, -1.5, +0.3, 0.0 % (63-237 au), dust -2.2, +0.6, 0.0 % (123-237 au; at 88 au +5.2 %
with a noise of 2.9 %, not checked). (Before the criterion this case was an expected failure: its 63 au dust
bin, at median h/H = 0.98, differed by 5.7 %.)

(The mean SPH density of the particles in a bin is no use for this: with 4000 dust particles the dust
density, from dust neighbours only, follows the clumping of the 1 mm grains, and two global-step runs that
differ only in the step size differ by 30-100 % in it inside 60 au.)
"""

import numpy as np
import pytest

from dustsph import setups, units
from dustsph.dust import add_dust
from dustsph.simulation import Simulation

pytestmark = pytest.mark.slow


def _evolve(snap, mode, t_end, physics):
    sim = Simulation(
        snap.__class__(
            snap.particles.copy(),
            config=snap.config,
            grain_size_cm=snap.grain_size_cm,
            grain_density_gcc=snap.grain_density_gcc,
        ),
        {"time_stepping": mode, **physics},
    )
    while sim.time < t_end - 1e-12:
        sim.advance(min(sim.timestep(), t_end - sim.time))
    return sim


def _sigma(sim, edges):
    """Sigma per annulus for gas and dust, particle counts, and the median h/H of the gas per annulus."""
    p = sim.p
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    out = {}
    for code, name in ((0, "gas"), (1, "dust")):
        s = p.species == code
        m, _ = np.histogram(R[s], edges, weights=p.mass[s])
        n, _ = np.histogram(R[s], edges)
        out[name] = (m / area, n)
    g = p.species == 0
    hH = p.h[g] / (sim.state.cs[g] / np.sqrt(sim.phys.M_star / R[g] ** 3))
    idx = np.digitize(R[g], edges) - 1
    out["h_over_H"] = np.array(
        [np.median(hH[idx == k]) if np.any(idx == k) else np.inf for k in range(len(edges) - 1)]
    )
    return out


@pytest.mark.parametrize("viscosity", ["bf05", "disc-default"])
def test_block_steps_match_global_steps(viscosity):
    physics = {"av_beta": 0.0, "av_noise": 0.0} if viscosity == "bf05" else {}
    # h from both species (BF05 eq. 9), as when this test was written: with h per species 8 000 gas particles
    # leave only the outermost bin resolved (median h/H > 1 inside ~160 au), too few to compare
    physics["h_from"] = "all"
    snap = add_dust(
        setups.make("disc", ["N_gas=8000", "R_in_au=5", "r_acc_au=4", "H_over_R=0.1", "seed=7"]), "1mm"
    )
    t_end = 2 * np.pi  # one orbit at 100 au
    glob = _evolve(snap, "global", t_end, physics)
    block = _evolve(snap, "block", t_end, physics)
    print(f"particle updates: global {glob.updates}, block {block.updates}")
    edges = np.geomspace(units.au_to_code(20), units.au_to_code(280), 9)
    sg, sb = _sigma(glob, edges), _sigma(block, edges)
    # the realisation noise of each bin: block runs from the same IC rescaled at round-off level
    rel = {"gas": [], "dust": []}
    for eps in (1e-12, -1e-12, 2e-12):
        s = _sigma(_evolve(_scaled(snap, 1.0 + eps), "block", t_end, physics), edges)
        for name in rel:
            rel[name].append(s[name][0] / sb[name][0] - 1)
    Rc = units.code_to_au(np.sqrt(edges[1:] * edges[:-1]))
    resolved = sg["h_over_H"] < 1
    print("R [au]", np.round(Rc, 1), "\ngas median h/H", np.round(sg["h_over_H"], 2))
    for name in ("gas", "dust"):
        noise = np.sqrt(np.mean(np.square(rel[name]), axis=0))
        ok = resolved & (sg[name][1] >= 200) & (noise < 0.025)
        dev = sb[name][0] / sg[name][0] - 1
        print(
            f"{name}: Sigma block / global - 1 per bin {np.round(dev, 4)}; noise {np.round(noise, 4)}; "
            f"checked {ok.astype(int)}"
        )
        assert ok.sum() >= 3  # the comparison covers the resolved outer disc
        assert np.all(np.abs(dev[ok]) < 0.05), (name, dev[ok])
    assert block.updates < glob.updates  # and block steps did less work


def _scaled(snap, f):
    """The same snapshot with every position scaled by f."""
    s = snap.__class__(
        snap.particles.copy(),
        config=snap.config,
        grain_size_cm=snap.grain_size_cm,
        grain_density_gcc=snap.grain_density_gcc,
    )
    s.particles.pos *= f
    return s
