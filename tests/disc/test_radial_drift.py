"""Radial drift in a resolved disc (issue 21; slow): 1 mm and 1 cm grains on the relaxed gas of a disc with
H/R = 0.1 at 100 au, 20 000 gas particles, R_in = 20 au, the reconstructed pair drag (the default).

Over the second orbit (at 100 au) after injection, the column mass-weighted mean dust v_R per radius against
Takeuchi & Lin (2002) computed from the run's own gas at that radius: v_R,d = (v_R,g - 2 (v_K - v_phi,g) St)
/ (1 + St^2) with the midplane Stokes number St (the midplane gas density of the reduction), the measured
midplane rotation deficit v_K - v_phi,g (TL's eta v_K = 2 (v_K - v_phi,g)) and the gas's mean v_R; time
means over 11 snapshots (the particle noise of one snapshot is ~10 % of the drift). Where 0.1 < St < 3 and
the gas is resolved (median h/H < 1), every radius within 10 % (issue 21).
"""

import numpy as np
import pytest
from disc_states import ORBIT, evolve, relaxed_disc

from dustsph import units
from dustsph.analysis.reduce import reduce_snapshots
from dustsph.dust import add_dust
from dustsph.io import write_snapshot
from dustsph.particles import GAS
from dustsph.simulation import Simulation

pytestmark = pytest.mark.slow
TOL = 0.10


@pytest.fixture(scope="module")
def relaxed_drift():
    return relaxed_disc(["N_gas=20000", "H_over_R=0.1", "R_in_au=20", "r_acc_au=16", "seed=3"])


def _resolved(snap, R_grid):
    """Median h/H of the gas near each radius of R_grid (log bins between the grid's midpoints)."""
    p = snap.particles
    g = p.species == GAS
    R = np.hypot(p.pos[g, 0], p.pos[g, 1])
    phys = snap.config["physics"]
    cs = phys["cs0"] * (R / phys["R0"]) ** (-phys["q"])
    H = cs / np.sqrt(phys["M_star"] / R**3)
    edges = np.sqrt(R_grid[1:] * R_grid[:-1])
    edges = np.concatenate([[R_grid[0] ** 2 / edges[0]], edges, [R_grid[-1] ** 2 / edges[-1]]])
    return np.array([np.median((p.h[g] / H)[(R >= a) & (R < b)]) for a, b in zip(edges[:-1], edges[1:])])


@pytest.mark.parametrize("grain", ["1mm", "1cm"])
def test_radial_drift_follows_takeuchi_lin(relaxed_drift, grain, tmp_path):
    sim = Simulation(add_dust(relaxed_drift, grain, dust_fraction=0.01))
    cfg = sim.snap.config
    evolve(sim, ORBIT)
    paths = []
    for k in range(11):
        if k:
            evolve(sim, 0.1 * ORBIT)
        paths.append(write_snapshot(tmp_path / f"snap_{k:05d}.h5", sim.snapshot(cfg)))
    ds = reduce_snapshots(paths, nR=14, nz=8, nxy=8, nz_edge=4, nz_vprof=5, r_min_au=30.0, r_max_au=250.0)
    m = ds.mean("time")
    st = m["stokes_mid"].values
    vk = m["v_K"].values
    tl = (m["vR_gas_mean"].values - 2.0 * (vk - m["vphi_gas_mid"].values) * st) / (1.0 + st**2)
    got = m["vR_dust_mean"].values
    hH = _resolved(sim.snapshot(cfg), units.au_to_code(ds["R"].values))
    sel = (st > 0.1) & (st < 3.0) & (hH < 1.0)
    rows = [
        f"{R:.0f} au: St {s:.2f}, h/H {h:.2f}, v_R dust {v:.4g}, TL {t:.4g} cm/s, ratio {v / t:.3f}"
        for R, s, h, v, t in zip(ds["R"].values, st, hH, got, tl)
    ]
    print(f"{grain}:\n  " + "\n  ".join(rows))
    assert sel.sum() >= 3, "fewer than three radii with 0.1 < St < 3 where the disc is resolved"
    ratio = got[sel] / tl[sel]
    assert np.all(np.abs(ratio - 1) < TOL), ratio
