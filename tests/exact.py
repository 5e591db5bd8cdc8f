"""Exact reference solutions written for the tests (PHYSICS.md section 7)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq


def isothermal_riemann(x, t, rho_l, rho_r, u_l=0.0, u_r=0.0, cs=1.0, x0=0.0):
    """Exact solution of the isothermal Riemann problem: (rho, u) at positions x and time t > 0."""

    def f(rho, rho_k):  # velocity change across a wave connecting rho_k to rho
        if rho > rho_k:
            return cs * (rho - rho_k) / np.sqrt(rho * rho_k)  # shock
        return cs * np.log(rho / rho_k)  # rarefaction

    def g(rho):
        return f(rho, rho_l) + f(rho, rho_r) + (u_r - u_l)

    rho_s = brentq(g, 1e-10 * min(rho_l, rho_r), 1e3 * max(rho_l, rho_r))
    u_s = 0.5 * (u_l + u_r) + 0.5 * (f(rho_s, rho_r) - f(rho_s, rho_l))
    xi = (np.asarray(x, dtype=float) - x0) / t
    rho = np.empty_like(xi)
    u = np.empty_like(xi)
    # left wave
    if rho_s > rho_l:
        s_l = u_l - cs * np.sqrt(rho_s / rho_l)
        left = xi < s_l
        rho[left], u[left] = rho_l, u_l
        mid = (xi >= s_l) & (xi < u_s)
    else:
        head, tail = u_l - cs, u_s - cs
        left = xi < head
        rho[left], u[left] = rho_l, u_l
        fan = (xi >= head) & (xi < tail)
        u[fan] = xi[fan] + cs
        rho[fan] = rho_l * np.exp(-(u[fan] - u_l) / cs)
        mid = (xi >= tail) & (xi < u_s)
    rho[mid], u[mid] = rho_s, u_s
    # right wave
    if rho_s > rho_r:
        s_r = u_r + cs * np.sqrt(rho_s / rho_r)
        mid2 = (xi >= u_s) & (xi < s_r)
        right = xi >= s_r
        rho[mid2], u[mid2] = rho_s, u_s
    else:
        tail, head = u_s + cs, u_r + cs
        mid2 = (xi >= u_s) & (xi < tail)
        rho[mid2], u[mid2] = rho_s, u_s
        fan = (xi >= tail) & (xi < head)
        u[fan] = xi[fan] - cs
        rho[fan] = rho_r * np.exp((u[fan] - u_r) / cs)
        right = xi >= head
    rho[right], u[right] = rho_r, u_r
    return rho, u


def dustywave(x, t, rho_g, rho_d, K, cs, amplitude, wavelength):
    """Exact linear DUSTYWAVE (Laibe & Price 2011): both fluids start with rho = rho0 (1 + A sin kx),
    v = A cs sin kx. Returns (v_gas, v_dust, rho_gas, rho_dust) at x, t from the 4x4 linear system
    (its eigenvalues are the roots of the dispersion cubic of PHYSICS.md section 7)."""
    k = 2 * np.pi / wavelength
    A = np.array(
        [
            [0, 0, -1j * k * rho_g, 0],
            [0, 0, 0, -1j * k * rho_d],
            [-1j * k * cs**2 / rho_g, 0, -K / rho_g, K / rho_g],
            [0, 0, K / rho_d, -K / rho_d],
        ],
        dtype=complex,
    )
    y0 = np.array([rho_g * amplitude, rho_d * amplitude, amplitude * cs, amplitude * cs], dtype=complex)
    y = expm(A * t) @ y0
    phase = np.exp(1j * k * np.asarray(x))
    drg, drd, vg, vd = (np.imag(c * phase) for c in y)
    return vg, vd, rho_g + drg, rho_d + drd


def settling_grain(z0, times, ts0, H, omega, dt=1e-3):
    """Test particle in a static Gaussian gas column (PHYSICS.md section 7): z'' = -omega^2 z - z' / t_s(z)
    with the Epstein t_s(z) = ts0 exp(z^2 / 2H^2) (t_s ∝ 1 / rho_gas), from rest at heights z0.

    Contains the whole solution: the start-up transient, the strong-drag limit z' -> -omega^2 t_s(z) z and
    its finite-St corrections (to first order z' = -omega^2 t_s z / (1 - St^2 (1 + z^2/H^2)), St = omega t_s:
    t_s grows along the path), the damped oscillation of weak drag. Classical RK4 with steps of at most
    dt / omega (1/60 of the smallest t_s for ts0 omega >= 0.06; halving it changes z and v by < 1e-10
    relative). Returns [(z, v)] at the given (increasing) times."""
    y = np.array([np.asarray(z0, dtype=float), np.zeros(len(z0))])

    def f(y):
        return np.array([y[1], -(omega**2) * y[0] - y[1] / (ts0 * np.exp(0.5 * (y[0] / H) ** 2))])

    out, t = [], 0.0
    for T in times:
        n = int(np.ceil((T - t) * omega / dt))
        h = (T - t) / n if n else 0.0
        for _ in range(n):
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = T
        out.append((y[0].copy(), y[1].copy()))
    return out


def settling_grain_stiff(z0, v0, duration, ts0, H, omega, n_steps=4000):
    """The ODE of :func:`settling_grain`, z'' = -omega^2 z - z' / t_s(z), t_s(z) = ts0 exp(z^2 / 2H^2), from
    heights z0 and velocities v0, for arrays of grains each with its own ts0, H and omega (a disc), after
    ``duration``. Semi-implicit Euler: drag backward, gravity explicit, so it is stable for any t_s and its
    stiff limit is the terminal velocity -omega^2 t_s z (RK4 would need steps below the shortest t_s). First
    order: steps of omega dt <= 1e-3 agree with settling_grain to ~1e-3 (tests/test_settling.py).
    Returns (z, v)."""
    z = np.array(z0, dtype=float)
    v = np.array(v0, dtype=float) * np.ones_like(z)
    dt = duration / n_steps
    for _ in range(n_steps):
        ts = ts0 * np.exp(np.clip(0.5 * (z / H) ** 2, None, 700.0))
        v = (v - dt * omega**2 * z) / (1.0 + dt / ts)
        z = z + dt * v
    return z, v
