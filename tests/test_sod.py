"""Isothermal shock tube in a 3D periodic tube against the exact Riemann solution (tests/exact.py).

Resolution: 100 particles along the left half (dx = 0.01), 8 x 8 across; rho_L = 1, rho_R = 0.25, c_s = 1;
zeta = 1, beta = 2. Measured: L1(rho) = 2.3 % of rho_L at t = 0.2 over |x| < 0.5 (limit 5 %) with the global
step and with block steps, 2.0 % with block steps and the grad-h pressure force. The step limits across this
tube differ by less than 2x, and block cycles are anchored at the smallest step, so here all particles share
one bin and block steps reproduce the global step (560 000 updates each); several bins are exercised by the
disc tests.
"""

import numpy as np
import pytest
from exact import isothermal_riemann

from dustsph import setups
from dustsph.simulation import Simulation


@pytest.mark.parametrize("stepping,gradh", [("global", False), ("block", False), ("block", True)])
def test_isothermal_shock_tube(stepping, gradh):
    rho_r = 0.25
    snap = setups.make(
        "sod", ["n_x=100", "n_yz=8", f"time_stepping={stepping}", f"gradh={gradh}", f"rho_R={rho_r}"]
    )
    sim = Simulation(snap)
    bins = set()
    while sim.time < 0.2 - 1e-12:
        sim.advance(min(sim.timestep(), 0.2 - sim.time))
        if stepping == "block":
            bins.update(np.unique(sim.state.bins).tolist())
    x = sim.p.pos[:, 0]
    sel = np.abs(x) < 0.5
    rho_ex, u_ex = isothermal_riemann(x[sel], sim.time, 1.0, rho_r)
    l1 = np.mean(np.abs(sim.p.rho[sel] - rho_ex)) / 1.0
    l1u = np.mean(np.abs(sim.p.vel[sel, 0] - u_ex))
    print(
        f"{stepping} (grad-h {gradh}): L1(rho) = {l1:.4f}, L1(u) = {l1u:.4f}, bins used {sorted(bins)}, "
        f"updates {sim.updates}"
    )
    assert l1 < 0.05, l1
    assert l1u < 0.08, l1u


def test_shock_tube_with_the_noise_viscosity_and_a_quarter_of_its_signal_speed():
    """The disc's viscosity (zeta = 0.1, no beta, a_n = 5, which acts as the shock viscosity) with
    courant_noise = 0.25: the same L1 as with its full signal speed in the Courant limit (measured 2.26 %
    against 2.24 %, 616 000 updates against 1 376 000); without it (courant_noise = 0) 5.2 %."""
    snap = setups.make(
        "sod",
        ["n_x=100", "n_yz=8", "rho_R=0.25", "zeta=0.1", "av_beta=0", "av_noise=5", "courant_noise=0.25"],
    )
    sim = Simulation(snap)
    while sim.time < 0.2 - 1e-12:
        sim.advance(min(sim.timestep(), 0.2 - sim.time))
    x = sim.p.pos[:, 0]
    sel = np.abs(x) < 0.5
    rho_ex, u_ex = isothermal_riemann(x[sel], sim.time, 1.0, 0.25)
    l1 = np.mean(np.abs(sim.p.rho[sel] - rho_ex))
    l1u = np.mean(np.abs(sim.p.vel[sel, 0] - u_ex))
    print(f"L1(rho) = {l1:.4f}, L1(u) = {l1u:.4f}, updates {sim.updates}")
    assert l1 < 0.03, l1
    assert l1u < 0.05, l1u
