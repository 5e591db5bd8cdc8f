"""Point-mass star gravity, operator-split from the hydrodynamics (BF05 section 3.4), and accretion.

Two integrators of the drift in the star's field (``gravity_integrator``):

- ``kepler`` (default): each particle follows its exact two-body orbit over the step (universal-variable
  Kepler propagation, e.g. Danby 1988 section 6.9; Vallado's KEPLER algorithm), so the split
  K(dt/2) D_kepler(dt) K(dt/2) is the Wisdom-Holman map: no gravity substeps, energy and angular momentum of
  a test particle conserved to round-off for any dt.
- ``leapfrog`` (BF05): the sub-cycled leapfrog below.

The star (mass M_star, G = 1) is fixed at the origin; there is no self-gravity. Within a step of length dt
each particle integrates its own motion in the star's field with a kick-drift-kick leapfrog over
n_i = ceil(dt / dt_g,i) substeps, dt_g,i = min(C_g sqrt(h_i / |f_i|), C_orb sqrt(r_i^3 / (G M_star)))
(BF05's criterion sqrt(h/|f|), plus an orbital cap). Since the star's field acts on each particle alone, this
per-particle sub-cycling is the same operator split as BF05's global n_g = ceil(dt / min dt_g) at a fraction
of the cost. Particles that come within the accretion radius of the star are removed by the integrator and
their mass is added to the accreted record; those beyond the escape radius are counted as escaped.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)


@nb.njit(cache=True, inline="always")
def _grav(x, y, z, gm):
    r2 = x * x + y * y + z * z
    f = -gm / (r2 * np.sqrt(r2))
    return f * x, f * y, f * z


@nb.njit(cache=True)
def substep_count(x, y, z, h, gm, c_g, c_orb, dt):
    r2 = x * x + y * y + z * z
    r = np.sqrt(r2)
    f = gm / r2
    dtg = min(c_g * np.sqrt(h / f), c_orb * np.sqrt(r2 * r / gm))
    n = int(np.ceil(dt / dtg))
    return max(n, 1)


# below this many rows a drift runs serially: alone the crossover lies near 1 000 rows, and a parallel region
# on cores shared with other runs waits for its threads (benchmarks/README.md)
PARALLEL_MIN_ROWS = 2000


@nb.njit(cache=True, inline="always")
def _store(i, pos, vel, x, y, z, vx, vy, vz):
    pos[i, 0] = x
    pos[i, 1] = y
    pos[i, 2] = z
    vel[i, 0] = vx
    vel[i, 1] = vy
    vel[i, 2] = vz


@nb.njit(cache=True, inline="always")
def _leapfrog_row(i, pos, vel, h, gm, c_g, c_orb, dt):
    """Sub-cycled kick-drift-kick leapfrog of particle i over dt; returns its substep count."""
    x = pos[i, 0]
    y = pos[i, 1]
    z = pos[i, 2]
    vx = vel[i, 0]
    vy = vel[i, 1]
    vz = vel[i, 2]
    n = substep_count(x, y, z, h[i], gm, c_g, c_orb, dt)
    d = dt / n
    gx, gy, gz = _grav(x, y, z, gm)
    for s in range(n):
        vx += 0.5 * d * gx
        vy += 0.5 * d * gy
        vz += 0.5 * d * gz
        x += d * vx
        y += d * vy
        z += d * vz
        gx, gy, gz = _grav(x, y, z, gm)
        vx += 0.5 * d * gx
        vy += 0.5 * d * gy
        vz += 0.5 * d * gz
    _store(i, pos, vel, x, y, z, vx, vy, vz)
    return n


@nb.njit(cache=True)
def _leapfrog_serial(targets, pos, vel, h, gm, c_g, c_orb, dt, nsub_out):
    for t in range(targets.shape[0]):
        nsub_out[t] = _leapfrog_row(targets[t], pos, vel, h, gm, c_g, c_orb, dt)


@nb.njit(cache=True, parallel=True)
def _leapfrog_parallel(targets, pos, vel, h, gm, c_g, c_orb, dt, nsub_out):
    for t in nb.prange(targets.shape[0]):
        nsub_out[t] = _leapfrog_row(targets[t], pos, vel, h, gm, c_g, c_orb, dt)


def drift_in_star_field(targets, pos, vel, h, gm, c_g, c_orb, dt, nsub_out):
    """Advance positions and velocities of ``targets`` by dt under star gravity (per-particle leapfrog);
    ``nsub_out[t]``: the substeps of targets[t]."""
    f = _leapfrog_parallel if len(targets) >= PARALLEL_MIN_ROWS else _leapfrog_serial
    f(targets, pos, vel, h, gm, c_g, c_orb, dt, nsub_out)


@nb.njit(cache=True, inline="always")
def _free_row(i, pos, vel, dt, box):
    for k in range(3):
        x = pos[i, k] + dt * vel[i, k]
        L = box[k]
        if L > 0.0:
            x -= L * np.floor(x / L + 0.5)
        pos[i, k] = x


@nb.njit(cache=True)
def _free_serial(targets, pos, vel, dt, box):
    for t in range(targets.shape[0]):
        _free_row(targets[t], pos, vel, dt, box)


@nb.njit(cache=True, parallel=True)
def _free_parallel(targets, pos, vel, dt, box):
    for t in nb.prange(targets.shape[0]):
        _free_row(targets[t], pos, vel, dt, box)


def drift_free(targets, pos, vel, dt, box):
    """Straight drift (no gravity), wrapping into periodic boxes [-L/2, L/2)."""
    f = _free_parallel if len(targets) >= PARALLEL_MIN_ROWS else _free_serial
    f(targets, pos, vel, dt, box)


@nb.njit(cache=True, inline="always")
def _stumpff(psi):
    if abs(psi) < 0.1:  # Taylor series; the first term left out is psi^6 / 14! < 1.2e-17
        return (
            0.5
            + psi
            * (
                -1.0 / 24.0
                + psi
                * (
                    1.0 / 720.0
                    + psi * (-1.0 / 40320.0 + psi * (1.0 / 3628800.0 + psi * (-1.0 / 479001600.0)))
                )
            )
        ), (
            1.0 / 6.0
            + psi
            * (
                -1.0 / 120.0
                + psi
                * (
                    1.0 / 5040.0
                    + psi * (-1.0 / 362880.0 + psi * (1.0 / 39916800.0 + psi * (-1.0 / 6227020800.0)))
                )
            )
        )
    if psi > 1e-6:
        sp = np.sqrt(psi)
        return (1.0 - np.cos(sp)) / psi, (sp - np.sin(sp)) / (sp * psi)
    if psi < -1e-6:
        sp = np.sqrt(-psi)
        return (1.0 - np.cosh(sp)) / psi, (np.sinh(sp) - sp) / (sp * -psi)
    return 0.5 - psi / 24.0 + psi * psi / 720.0, 1.0 / 6.0 - psi / 120.0 + psi * psi / 5040.0


@nb.njit(cache=True, inline="always")
def _kepler(x0, y0, z0, vx0, vy0, vz0, gm, dt):
    """Exact two-body propagation of (r0, v0) by dt around a mass gm at the origin (universal variables);
    scalars in and out (no allocation: this runs for every particle on every block substep)."""
    sqmu = np.sqrt(gm)
    r02 = x0 * x0 + y0 * y0 + z0 * z0
    r0 = np.sqrt(r02)
    v02 = vx0 * vx0 + vy0 * vy0 + vz0 * vz0
    rv = x0 * vx0 + y0 * vy0 + z0 * vz0
    u = gm / (r02 * r0)
    if u * dt * dt < 1e-6:
        # Omega dt < 1e-3 (most particles on a short block substep): the Lagrange f, g series to dt^5,
        # truncation error ~ (Omega dt)^6 (measured 4e-15 at Omega dt = 1e-3, 2e-16 at 1e-4)
        p = rv / r02
        q = v02 / r02 - u
        a4 = u * (u - 15.0 * p * p + 3.0 * q)
        a5 = u * p * (7.0 * p * p - u - 3.0 * q)
        b5 = u * (u - 45.0 * p * p + 9.0 * q)
        t2 = dt * dt
        f = 1.0 - 0.5 * u * t2 + 0.5 * u * p * t2 * dt + a4 * t2 * t2 / 24.0 + a5 * t2 * t2 * dt / 8.0
        g = dt - u * t2 * dt / 6.0 + 0.25 * u * p * t2 * t2 + b5 * t2 * t2 * dt / 120.0
        fd = -u * dt + 1.5 * u * p * t2 + a4 * t2 * dt / 6.0 + 0.625 * a5 * t2 * t2
        gd = 1.0 - 0.5 * u * t2 + u * p * t2 * dt + b5 * t2 * t2 / 24.0
        return (
            f * x0 + g * vx0,
            f * y0 + g * vy0,
            f * z0 + g * vz0,
            fd * x0 + gd * vx0,
            fd * y0 + gd * vy0,
            fd * z0 + gd * vz0,
        )
    alpha = 2.0 / r0 - v02 / gm
    if alpha > 0.0:  # bound orbit: whole periods change nothing
        if gm * alpha * alpha * alpha * dt * dt >= 4.0 * np.pi * np.pi:  # dt >= one period
            period = 2.0 * np.pi / (sqmu * alpha**1.5)
            dt = dt - period * np.floor(dt / period)
        chi = sqmu * dt * alpha
    else:
        chi = sqmu * dt / r0
    sig = rv / sqmu
    sq = sqmu * dt
    tol = 1e-15
    if u * dt * dt < 0.01:
        # Omega dt < 0.1: start from the series inversion of Kepler's equation to sq^3 (relative error
        # ~(Omega dt)^3 / 24), so that two Newton steps reach round-off
        ir0 = 1.0 / r0
        chi = (
            sq
            * ir0
            * (
                1.0
                + sq
                * ir0
                * (-0.5 * sig * ir0 + sq * ir0 * ir0 * (0.5 * sig * sig * ir0 - (1.0 - alpha * r0) / 6.0))
            )
        )
        # Newton converges quadratically: here, after a correction below 1e-9 chi, the error left is
        # ~(Omega dt) 1e-18 chi, and the next correction, which the test below waits for otherwise, changes
        # nothing
        tol = 1e-9
    r = r0
    for it in range(100):
        psi = chi * chi * alpha
        c2, c3 = _stumpff(psi)
        tt = chi * chi * chi * c3 + sig * chi * chi * c2 + r0 * chi * (1.0 - psi * c3)
        r = chi * chi * c2 + sig * chi * (1.0 - psi * c3) + r0 * (1.0 - psi * c2)
        dchi = (sq - tt) / r
        chi += dchi
        if abs(dchi) <= tol * max(abs(chi), 1e-300):
            break
    psi = chi * chi * alpha
    c2, c3 = _stumpff(psi)
    f = 1.0 - chi * chi * c2 / r0
    g = dt - chi**3 * c3 / sqmu
    x = f * x0 + g * vx0
    y = f * y0 + g * vy0
    z = f * z0 + g * vz0
    rn = np.sqrt(x * x + y * y + z * z)
    fd = sqmu * chi * (psi * c3 - 1.0) / (rn * r0)
    gd = 1.0 - chi * chi * c2 / rn
    return x, y, z, fd * x0 + gd * vx0, fd * y0 + gd * vy0, fd * z0 + gd * vz0


@nb.njit(cache=True, inline="always")
def _kepler_row(i, pos, vel, gm, dt):
    x, y, z, vx, vy, vz = _kepler(pos[i, 0], pos[i, 1], pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2], gm, dt)
    _store(i, pos, vel, x, y, z, vx, vy, vz)


@nb.njit(cache=True)
def _kepler_serial(targets, pos, vel, gm, dt):
    for t in range(targets.shape[0]):
        _kepler_row(targets[t], pos, vel, gm, dt)


@nb.njit(cache=True, parallel=True)
def _kepler_parallel(targets, pos, vel, gm, dt):
    for t in nb.prange(targets.shape[0]):
        _kepler_row(targets[t], pos, vel, gm, dt)


def drift_kepler(targets, pos, vel, gm, dt):
    """Advance ``targets`` by dt along their exact orbits around the star."""
    f = _kepler_parallel if len(targets) >= PARALLEL_MIN_ROWS else _kepler_serial
    f(targets, pos, vel, gm, dt)


def star_acceleration(pos: np.ndarray, gm: float) -> np.ndarray:
    """-G M x / |x|^3 (numpy; diagnostics and tests)."""
    r = np.linalg.norm(pos, axis=1)
    return -gm * pos / r[:, None] ** 3
