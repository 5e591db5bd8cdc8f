"""Block time steps against the global step (issue 7) on a BF05 disc with dust: same IC (N_gas = N_dust = 4000,
R_in = 5 au, H/R = 0.1 so that part of the disc is resolved, 1 mm grains added on top of the gas at t = 0), one
orbit at 100 au. The azimuthally averaged gas and dust densities (mean SPH density of the particles in radial
bins) agree within 5 % where resolved (h < H) and populated. Slow: minutes.
"""
import numpy as np
import pytest

from dustsph import setups, units
from dustsph.dust import add_dust
from dustsph.integrate import Simulation

pytestmark = pytest.mark.slow


def _evolve(snap, mode, t_end):
    sim = Simulation(snap.__class__(snap.particles.copy(), config=snap.config, grain_size_cm=snap.grain_size_cm,
                                    grain_density_gcc=snap.grain_density_gcc), {"time_stepping": mode})
    while sim.time < t_end - 1e-12:
        sim.advance(min(sim.timestep(), t_end - sim.time))
    return sim


def _profiles(sim, edges):
    p = sim.p
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    H = sim.cs / np.sqrt(sim.phys["M_star"] / R**3)
    out = {}
    for code, name in ((0, "gas"), (1, "dust")):
        s = p.species == code
        n, _ = np.histogram(R[s], edges)
        rho, _ = np.histogram(R[s], edges, weights=p.rho[s])
        res, _ = np.histogram(R[s], edges, weights=(p.h[s] < H[s]).astype(float))
        out[name] = (rho / np.maximum(n, 1), n, res / np.maximum(n, 1))
    return out


def test_block_steps_match_global_steps():
    snap = add_dust(setups.make("disc", ["N_gas=4000", "R_in_au=5", "r_acc_au=4", "H_over_R=0.1", "seed=7"]),
                    "1mm")
    t_end = 2 * np.pi  # one orbit at 100 au
    glob = _evolve(snap, "global", t_end)
    block = _evolve(snap, "block", t_end)
    print(f"particle updates: global {glob.updates}, block {block.updates}")
    edges = np.geomspace(units.au_to_code(10), units.au_to_code(250), 11)
    pg, pb = _profiles(glob, edges), _profiles(block, edges)
    checked = 0
    for name in ("gas", "dust"):
        rg, n, resolved = pg[name]
        rb = pb[name][0]
        ok = (n >= 100) & (resolved > 0.5)
        dev = rb[ok] / rg[ok] - 1
        print(name, "resolved bins R/au", np.round(units.code_to_au(np.sqrt(edges[1:] * edges[:-1])[ok]), 1),
              "block / global - 1:", np.round(dev, 4))
        assert np.all(np.abs(dev) < 0.05), (name, dev)
        checked += ok.sum()
    assert checked >= 6  # the comparison covers a good part of the disc
    assert block.updates < glob.updates  # and block steps did less work
