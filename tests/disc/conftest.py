"""Shared, expensive states of the BF05 disc checks (issue 4; slow tests): gas discs relaxed for 8 orbits at
100 au (BF05 section 4), built once per test session (or kept with DUSTSPH_TEST_CACHE, see disc_states.py).

M_gas = 0.0099 M_sun, R_out = 300 au, accretion radius 0.4 au, Sigma ~ R^-1.5, c_s ~ R^-0.375, the disc
set-up's defaults (zeta = 0.1 on all pairs and issue 26's noise viscosity av_noise = 5, h per species, the
hydrostatic quasi-random start):

- ``relaxed_thick``: N_gas = 25 000 (BF05's low resolution), BF05's R_in = 0.5 au, H/R = 0.1 at 100 au, so
  that part of the disc is resolved (h < H outside ~30 au): the relaxation checks and the 1 um grains;
- ``relaxed_hires``: N_gas = 80 000 (BF05's high resolution, 160 000 particles with the dust), H/R = 0.1,
  R_in = 5 au (the relaxation costs ~5x the 25 000 disc's at 0.5 au): the settling velocities of 1 mm and
  100 um, which need h well below H at |z| ~ H;
- ``relaxed_bf05``: N_gas = 25 000, R_in = 0.5 au and BF05's H/R = 0.05, for the 10 m grains: decoupled
  grains injected with the gas velocities keep the gas's sub-Keplerian deficit eps = (p + q + 3/2) (H/R)^2 / 2
  as an epicycle of relative amplitude 2 eps, i.e. a median |Delta R|/R of ~2 eps: 0.9 % at H/R = 0.05 but
  3.8 % at H/R = 0.1.
"""

import pytest
from disc_states import relaxed_disc

BASE = ["seed=3"]


@pytest.fixture(scope="session")
def relaxed_thick():
    return relaxed_disc(["N_gas=25000", "H_over_R=0.1", "R_in_au=0.5"] + BASE)


@pytest.fixture(scope="session")
def relaxed_hires():
    return relaxed_disc(["N_gas=80000", "H_over_R=0.1", "R_in_au=5"] + BASE)


@pytest.fixture(scope="session")
def relaxed_bf05():
    return relaxed_disc(["N_gas=25000", "H_over_R=0.05", "R_in_au=0.5"] + BASE)
