"""Star gravity: a test particle on an e = 0.5 orbit keeps energy and angular momentum to 1e-4 over 100 orbits,
with the exact Kepler drift (default, any step) and BF05's sub-cycled leapfrog (a fixed step)."""
import numpy as np
import pytest

from dustsph.gravity import drift_in_star_field, drift_kepler


def _orbit(integrator, dt_frac):
    e, a, gm = 0.5, 1.0, 1.0
    rp = a * (1 - e)
    vp = np.sqrt(gm * (1 + e) / rp)
    pos = np.array([[rp, 0.0, 0.0]])
    vel = np.array([[0.0, vp, 0.3 * 0]])
    h = np.array([0.05])
    E0 = 0.5 * vp**2 - gm / rp
    L0 = rp * vp
    period = 2 * np.pi
    dt = dt_frac * period
    nsub = np.zeros(1, np.int64)
    emax = lmax = 0.0
    for _ in range(int(round(100 * period / dt))):
        if integrator == "kepler":
            drift_kepler(np.array([0]), pos, vel, gm, dt)
        else:
            drift_in_star_field(np.array([0]), pos, vel, h, gm, 1.0, 0.05, dt, nsub)
        r = np.linalg.norm(pos[0])
        emax = max(emax, abs((0.5 * vel[0] @ vel[0] - gm / r) / E0 - 1))
        lmax = max(lmax, abs(np.cross(pos[0], vel[0])[2] / L0 - 1))
    return emax, lmax, pos


@pytest.mark.parametrize("integrator,dt_frac", [("kepler", 0.0137), ("kepler", 0.61), ("leapfrog", 0.0005)])
def test_eccentric_orbit_conserves_energy_and_angular_momentum(integrator, dt_frac):
    emax, lmax, pos = _orbit(integrator, dt_frac)
    assert emax < 1e-4, emax
    assert lmax < 1e-4, lmax


def test_kepler_returns_after_whole_periods():
    _, _, pos = _orbit("kepler", 0.25)
    assert np.allclose(pos[0], [0.5, 0.0, 0.0], atol=1e-9)
