"""BF05 disc relaxation checks (issue 4; slow). The H/R = 0.1 low-resolution disc of conftest.py (N_gas = 25
000, R_in = 0.5 au, the disc's default viscosity: zeta = 0.1, beta = 1 behind Balsara's switch) relaxed for 8
orbits at 100 au as BF05.

Checks: Sigma(R) within 15 % of the initial power law for 20 au < R < 250 au; the vertical profile Gaussian
with H within 10 % of c_s / Omega where h < H; the gas rotation sub-Keplerian by the pressure-supported amount
(Takeuchi & Lin 2002) within 25 %.

Measured (2026-12-16): Sigma / power law - 1 = -0.133, -0.007, +0.027, +0.021, -0.004, -0.012, -0.038, -0.118
in log bins 20-250 au (14 % of the gas accreted: the unresolved inner disc drains); vertical profile
H_measured / (c_s / Omega) = 0.972, 0.996, 1.005, 0.993, 1.009, 1.026 at 30-50, 50-80, 80-110, 110-150,
150-200, 200-250 au (h/H 0.99-0.67), fractions within 1 and 2 H 0.651-0.674 and 0.951-0.977 (Gaussian: 0.683,
0.954); rotation deficit 0.01923 against the pressure-supported 0.01757 at 60-200 au (ratio 1.095).
Rerun 2026-12-18 (2b1196e, one thread): Sigma -0.124 ... -0.111 (largest |dev| 12.4 %), H ratio
0.977-1.016, rotation 1.104.
With BF05's beta = 0 the same disc gives Sigma -9.9 % in the first bin but a rotation ratio of 1.32: its
particles keep a velocity dispersion of 0.6-0.8 c_s, whose asymmetric drift adds to the pressure support
(docs/physics.md). The relaxation takes ~10 min on one thread.
"""

import copy

import numpy as np
import pytest
from disc_states import radius_au

from dustsph import units
from dustsph.setups.disc import sigma0
from dustsph.simulation import Simulation

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def relaxed(relaxed_thick):
    snap = copy.deepcopy(relaxed_thick)
    return snap.config, Simulation(snap)


def test_surface_density_keeps_power_law(relaxed):
    cfg, sim = relaxed
    cfg = cfg["setup"]
    p = sim.p
    R = radius_au(p.pos)
    edges = np.geomspace(20.0, 250.0, 9)
    m, _ = np.histogram(R, edges, weights=p.mass)
    sigma = m / (np.pi * units.au_to_code(1.0) ** 2 * (edges[1:] ** 2 - edges[:-1] ** 2))
    Rc = np.sqrt(edges[1:] * edges[:-1])
    s0 = sigma0(
        cfg["M_gas"],
        units.au_to_code(cfg["R_in_au"]),
        units.au_to_code(cfg["R_out_au"]),
        units.au_to_code(cfg["R0_au"]),
        cfg["p"],
    )
    expected = s0 * (Rc / cfg["R0_au"]) ** (-cfg["p"])
    dev = sigma / expected - 1
    print("Sigma / initial power law - 1 in log bins 20-250 au:", np.round(dev, 3))
    assert np.all(np.abs(dev) < 0.15)


def test_vertical_profile_gaussian_where_resolved(relaxed):
    _, sim = relaxed
    p = sim.p
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    H = sim.state.cs / np.sqrt(sim.phys.M_star / R**3)
    checked = 0
    for a, b in [(30, 50), (50, 80), (80, 110), (110, 150), (150, 200), (200, 250)]:
        sel = (R > units.au_to_code(a)) & (R < units.au_to_code(b))
        hH = np.median(p.h[sel] / H[sel])
        if hH >= 1:
            continue
        z = p.pos[sel, 2] / H[sel]
        ratio = np.sqrt(np.mean(z**2))  # rms z / (c_s / Omega); 1 for a Gaussian of scale height H
        # Gaussian shape: the fraction within one and two scale heights (0.683, 0.954)
        f1, f2 = np.mean(np.abs(z) < 1), np.mean(np.abs(z) < 2)
        print(
            f"{a}-{b} au: h/H {hH:.2f}, H_measured / (c_s/Omega) = {ratio:.3f}, within 1 H {f1:.3f}, "
            f"2 H {f2:.3f}"
        )
        assert abs(ratio - 1) < 0.10
        assert abs(f1 - 0.683) < 0.05 and abs(f2 - 0.954) < 0.03
        checked += 1
    assert checked >= 3


def test_rotation_sub_keplerian_by_pressure_support(relaxed):
    cfg, sim = relaxed
    cfg = cfg["setup"]
    p = sim.p
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    vphi = (p.pos[:, 0] * p.vel[:, 1] - p.pos[:, 1] * p.vel[:, 0]) / R
    vk = np.sqrt(sim.phys.M_star / R)
    sel = (
        (R > units.au_to_code(60))
        & (R < units.au_to_code(200))
        & (np.abs(p.pos[:, 2]) < 0.5 * sim.state.cs / (vk / R))
    )
    deficit = 1 - np.mean(vphi[sel] / vk[sel])
    # midplane: v_phi^2 = v_K^2 + (R / rho) dP/dR = v_K^2 (1 - (p + q + 3/2) (H/R)^2) for rho ~ R^-(p + 3/2 -
    # q)
    # (c_s ~ R^-q, H/R ~ R^(1/2 - q))
    HR2 = np.mean((sim.state.cs[sel] / vk[sel]) ** 2)
    expected = 0.5 * (cfg["p"] + cfg["q"] + 1.5) * HR2
    print(
        f"sub-Keplerian deficit {deficit:.4g}, pressure-supported {expected:.4g}, "
        f"ratio {deficit / expected:.3f}"
    )
    assert abs(deficit / expected - 1) < 0.25
