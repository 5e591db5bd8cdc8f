"""Vertical settling column at 100 au (H/R = 0.05): gas relaxed in vertical gravity -Omega^2 z (damped, and kept
in equilibrium by a gas-only damping during the dust phase), then dust on top of the gas.

100 um (St = Omega t_s ~ 0.06 at the midplane): after the transient (0.5 / Omega after injection) the dust
falls at the terminal velocity -Omega^2 t_s(z) z. Measured mean v_z / v_term in bins of |z| at 0.5 / Omega:
0.93 (0.1-0.5 H), 0.93, 0.92, 0.88 (1.2-1.5 H), 0.80 (1.6-2 H, where t_s ~ 0.3 / Omega and the transient
exp(-t/t_s) has not died yet); later the dust layer thins and the gas, whose h follows the total number
density (BF05 eq. 9), is stirred by the settling dust, so the comparison gets noisier. Asserted: within 15 %
for 0.1 H < |z| < 1.5 H. (Towards 2 H, St ~ 0.5 and the exact slow root of z'' + z'/t_s + Omega^2 z = 0
departs from -Omega^2 t_s.) 1 cm (St ~ 6): damped oscillation through the midplane (slow).
Resolution: 8 x 8 x 30 gas + as many dust particles, z within +-3 H.
"""
import numpy as np
import pytest

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.integrate import Simulation


T_AFTER = 0.5  # Omega t after injection: 8 t_s at the midplane, 1.6 t_s at 1.8 H


def _relaxed_column(n_xy=8):
    snap = setups.make("settling", ["grain_size_cm=0", "n_z=30", f"n_xy={n_xy}", "damping=3"])
    sim = Simulation(snap)
    om = snap.config["setup"]["omega"]
    while sim.time < 4 / om - 1e-12:
        sim.advance(min(sim.timestep(), 4 / om - sim.time))
    assert sim.p.vel[:, 2].std() < 1e-3 * sim.cs[0]  # hydrostatic
    s = sim.snapshot(snap.config)
    s.config["physics"]["damping_gas_only"] = True
    s.extra = {}
    return s, snap.config["setup"]


def _evolve(sim, t):
    while sim.time < t - 1e-12:
        sim.advance(min(sim.timestep(), t - sim.time))


def test_100um_terminal_velocity():
    gas, cfg = _relaxed_column()
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(add_dust(gas, "100um"))
    _evolve(sim, sim.time + T_AFTER / om)
    p = sim.p
    d = p.species == 1
    z, vz = p.pos[d, 2], p.vel[d, 2]
    ts = sim.s_code * sim.rho_int / (sim.rho_gas_at[d] * sim.cs[d])
    assert np.median(om * ts[np.abs(z) < 0.2 * H]) < 0.1  # strong drag at the midplane
    sel = (np.abs(z) < 1.5 * H) & (np.abs(z) > 0.1 * H)
    ratio = vz[sel] / (-om**2 * ts[sel] * z[sel])
    # the mean velocity profile in bins of |z| (the terminal-velocity law), each within 15 %
    edges = np.array([0.1, 0.5, 0.9, 1.2, 1.5]) * H
    zs = np.abs(z[sel])
    binned = [np.mean(ratio[(zs >= a) & (zs < b)]) for a, b in zip(edges[:-1], edges[1:])]
    print("v_z / v_term per |z| bin:", np.round(binned, 3))
    assert np.all(np.abs(np.array(binned) - 1) < 0.15), binned


@pytest.mark.slow
@pytest.mark.xfail(reason="not yet validated: with n_xy = 8 grains overshooting the column grow h beyond half the "
                   "box (the run stops with a clear error); the n_xy = 12 run takes > 10 min", strict=False)
def test_1cm_damped_oscillation():
    gas, cfg = _relaxed_column(n_xy=12)  # wide enough for the large h of grains overshooting the column
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(add_dust(gas, "1cm"))
    d = sim.p.species == 1
    ids = sim.p.ids[d]
    z0 = dict(zip(ids, sim.p.pos[d, 2]))
    up = np.array([z0[i] > 0.5 * H for i in ids])
    zrms0 = sim.p.pos[d, 2].std()
    _evolve(sim, sim.time + np.pi / om)  # half an oscillation: high grains are now below the midplane
    d = sim.p.species == 1
    assert np.median(sim.p.pos[d, 2][up]) < 0
    _evolve(sim, sim.time + 3 * np.pi / om)
    d = sim.p.species == 1
    assert sim.p.pos[d, 2].std() < 0.8 * zrms0  # the oscillation is damped
