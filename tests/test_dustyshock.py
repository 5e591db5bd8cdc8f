"""DUSTYSHOCK (Laibe & Price 2012; slow): a dusty isothermal shock tube, dust-to-gas 1, K = 1000 (t_s = 5e-4,
strongly coupled), backreaction, rho_L = 1, rho_R = 0.25 per fluid, c_s = 1, 60 particles per fluid along
the left half, 10 x 10 across, to t = 0.3, against the exact solution of the isothermal Riemann problem of
the mixture (density rho_g + rho_d, sound speed c_s / sqrt(2)) over |x| < 0.5 (the waves from the periodic
seam at x = +-1 stay outside). Tolerances (issue 21): with the MC limiter no velocity of either fluid
overshoots the exact post-shock velocity or undershoots the left state by more than 5 % of the jump; the
reconstructed drag is closer to the exact solution than the overdamped plain one (L1 of v); without the
limiter ('unlimited') the undershoot at the rarefaction's head is larger than with it: why the limiter is
needed. Global steps and one implicit drag substep (the coupled solve of backreaction dominates the cost).
"""

import numpy as np
import pytest
from exact import isothermal_riemann

from dustsph import setups
from dustsph.particles import DUST, GAS
from dustsph.simulation import Simulation

pytestmark = pytest.mark.slow
T_END = 0.3
TOL = 0.05


def _run(recon):
    snap = setups.make(
        "dustyshock",
        [
            f"drag_reconstruction={recon}",
            "n_x=60",
            "n_yz=10",
            "rho_R=0.25",
            "drag_substeps=1",
            "time_stepping=global",
        ],
    )
    sim = Simulation(snap)
    while sim.time < T_END - 1e-12:
        sim.advance(min(sim.timestep(), T_END - sim.time))
    p = sim.p
    x = p.pos[:, 0]
    _, u = isothermal_riemann(x, sim.time, 2.0, 0.5, cs=1 / np.sqrt(2))
    out = {}
    for sp in (GAS, DUST):
        m = (np.abs(x) < 0.5) & (p.species == sp)
        jump = u[m].max() - u[m].min()
        out[sp] = dict(
            over=(p.vel[m, 0].max() - u[m].max()) / jump,
            under=(u[m].min() - p.vel[m, 0].min()) / jump,
            l1=float(np.mean(np.abs(p.vel[m, 0] - u[m]))) / jump,
        )
    print(
        f"{recon}: "
        + "; ".join(
            f"{'gas' if sp == GAS else 'dust'} overshoot {r['over']:.4f}, undershoot {r['under']:.4f}, "
            f"L1 {r['l1']:.4f}"
            for sp, r in out.items()
        )
    )
    return out


@pytest.fixture(scope="module")
def runs():
    return {recon: _run(recon) for recon in ("mc", "unlimited", "none")}


def test_limited_reconstruction_has_no_over_or_undershoots(runs):
    for r in runs["mc"].values():
        assert r["over"] < TOL and r["under"] < TOL, r


def test_reconstruction_is_closer_to_the_mixture_than_the_plain_pair_drag(runs):
    for sp in (GAS, DUST):
        assert runs["mc"][sp]["l1"] < 0.75 * runs["none"][sp]["l1"], (runs["mc"][sp], runs["none"][sp])


def test_without_the_limiter_the_rarefaction_head_undershoots(runs):
    for sp in (GAS, DUST):
        assert runs["unlimited"][sp]["under"] > max(5 * runs["mc"][sp]["under"], 0.005), runs
