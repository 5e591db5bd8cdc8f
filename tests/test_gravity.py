"""Star gravity: a test particle on an e = 0.5 orbit keeps energy and angular momentum to 1e-4 over 100
orbits, with the exact Kepler drift (default, any step) and BF05's sub-cycled leapfrog (a fixed step)."""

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


def _population(rng, n):
    """Positions and velocities of n particles at r = 0.05-3 in random directions, with 0.6-1.3 times the
    circular speed (eccentric, inclined orbits)."""
    r = rng.uniform(0.05, 3.0, n)
    pos = rng.normal(size=(n, 3))
    pos *= (r / np.linalg.norm(pos, axis=1))[:, None]
    vel = rng.normal(size=(n, 3))
    vel *= (np.sqrt(1 / r) * rng.uniform(0.6, 1.3, n) / np.linalg.norm(vel, axis=1))[:, None]
    return pos, vel


@pytest.mark.parametrize("omega_dt", [1e-4, 0.003, 0.05])
def test_short_drifts_compose_exactly(omega_dt):
    """Block substeps drift by Omega dt < 1e-3, where the Lagrange f, g series replaces the universal-variable
    solve, or by Omega dt < 0.1, where the solve starts from the series inversion of Kepler's equation and
    stops one Newton step early: 1000 short drifts must equal one long (universal-variable) drift to
    round-off."""
    n = 200
    pos, vel = _population(np.random.default_rng(4), n)
    r = np.linalg.norm(pos, axis=1)
    dt = omega_dt * 0.05**1.5  # Omega dt <= omega_dt for every orbit here
    t = np.arange(n)
    a_pos, a_vel = pos.copy(), vel.copy()
    for _ in range(1000):
        drift_kepler(t, a_pos, a_vel, 1.0, dt)
    b_pos, b_vel = pos.copy(), vel.copy()
    drift_kepler(t, b_pos, b_vel, 1.0, 1000 * dt)
    assert np.abs(a_pos - b_pos).max() / r.min() < 1e-11, np.abs(a_pos - b_pos).max() / r.min()
    assert np.abs(a_vel - b_vel).max() < 1e-11 * np.sqrt(1 / r.min()), np.abs(a_vel - b_vel).max()


@pytest.mark.parametrize("n", [3000, 60_000])  # one loop; on the threads (>= PARALLEL_MIN_ROWS rows)
def test_drift_checks_count_outside_and_non_finite(n):
    """scan_drifted: the particles of ``rows`` inside r_in or beyond r_out and those with a non-finite
    position or velocity, as numpy counts them."""
    from dustsph.checks import scan_drifted

    rng = np.random.default_rng(4)
    pos = rng.normal(size=(n, 3)) * 10.0
    vel = rng.normal(size=(n, 3))
    vel[17, 1] = np.nan
    pos[40, 2] = np.inf
    rows = np.sort(rng.choice(n, n * 9 // 10, replace=False))
    rows = np.union1d(rows, [17, 40])
    r = np.linalg.norm(pos[rows], axis=1)
    out = np.sum((r < 3.0) | (r > 25.0))
    bad = np.sum(~np.isfinite(r) | ~np.all(np.isfinite(vel[rows]), axis=1))
    assert scan_drifted(pos, vel, rows, 3.0, 25.0) == (out, bad) and out > 100 and bad == 2


def test_serial_and_parallel_drifts_agree_bitwise():
    """Below PARALLEL_MIN_ROWS rows a drift runs serially: each particle's arithmetic is the same, so both
    loops must give bitwise the same positions, velocities and substep counts (here over 3 000 rows of an
    eccentric, inclined population, a periodic box for the free drift)."""
    from dustsph import gravity as g

    rng = np.random.default_rng(7)
    n = 3000
    pos, vel = _population(rng, n)
    h = rng.uniform(0.01, 0.1, n)
    t = rng.permutation(n)[: n - 100]  # a subset, out of order
    box = np.array([2.0, 0.0, 3.0])
    runs = {
        "kepler": lambda f, p, v, ns: f(t, p, v, 1.0, 0.3),
        "leapfrog": lambda f, p, v, ns: f(t, p, v, h, 1.0, 0.2, 0.05, 0.3, ns),
        "free": lambda f, p, v, ns: f(t, p, v, 0.7, box),
    }
    for name, call in runs.items():
        out = []
        for f in (getattr(g, f"_{name}_serial"), getattr(g, f"_{name}_parallel")):
            p, v, ns = pos.copy(), vel.copy(), np.zeros(len(t), np.int64)
            call(f, p, v, ns)
            out.append((p, v, ns))
        assert not np.array_equal(out[0][0], pos), name  # it moved them
        for a, b in zip(out[0], out[1]):
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert out[0][2].max() == 0  # the free drift has no substeps
    nsub = np.zeros(len(t), np.int64)
    g._leapfrog_serial(t, pos.copy(), vel.copy(), h, 1.0, 0.2, 0.05, 0.3, nsub)
    assert nsub.min() >= 1 and nsub.max() > 1
