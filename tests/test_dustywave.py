"""DUSTYWAVE (Laibe & Price 2011): gas and dust velocity after one wave period against the exact solution
(tests/exact.py, the 4x4 linear system whose eigenvalues are the roots of the dispersion cubic).

3D periodic slab, dust-to-gas 1, c_s = 1, amplitude 1e-4, 8 x 8 particles across, M6 kernel, hfact 1.3,
implicit drag with backreaction. Measured L1 errors / amplitude at 64 per wavelength (gas, dust):
K = 0.01: 0.05 %, 0.02 %; K = 1: 0.18 %, 0.03 %; K = 10: 1.2 %, 1.5 %; K = 100: 14 % (falls with resolution).
"""

import numpy as np
import pytest
from exact import dustywave

from dustsph import setups
from dustsph.simulation import Simulation

A = 1e-4


def _l1(K, nx, t_end=1.0, extra=()):
    snap = setups.make("dustywave", [f"n_x={nx}", f"K={K}", *extra])
    sim = Simulation(snap)
    while sim.time < t_end - 1e-12:
        sim.advance(min(sim.timestep(), t_end - sim.time))
    p = sim.p
    g = p.species == 0
    vg, vd, _, _ = dustywave(p.pos[:, 0], sim.time, 1.0, 1.0, K, 1.0, A, 1.0)
    return np.mean(np.abs(p.vel[g, 0] - vg[g])) / A, np.mean(np.abs(p.vel[~g, 0] - vd[~g])) / A


def test_dustywave_k1_32_per_wavelength():
    """Fast default-suite check at 32 per wavelength (measured: gas 0.4 %, dust 0.2 %)."""
    eg, ed = _l1(1.0, 32)
    assert eg < 0.02 and ed < 0.02, (eg, ed)


@pytest.mark.slow
@pytest.mark.parametrize("K", [0.01, 1.0, 10.0])
def test_dustywave_64_per_wavelength(K):
    eg, ed = _l1(K, 64)
    assert eg < 0.02 and ed < 0.02, (eg, ed)


@pytest.mark.slow
def test_dustywave_strong_drag_converges():
    errs = [sum(_l1(100.0, nx)) for nx in (32, 64, 128)]
    assert errs[0] > errs[1] > errs[2], errs
