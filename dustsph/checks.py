"""Finite-value checks: a run stops, naming the particle, as soon as a position, velocity, h, density or
acceleration is NaN or infinite (never let NaN pass silently).

The usual case (everything finite) costs one compiled pass over all the arrays, parallel for many rows and
serial for few (a thread wake-up costs more than a short pass); the per-array search runs only to name a
particle that failed.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)
from .errors import SimulationError

# below this many rows a serial pass: alone the crossover lies near 5 000 rows, but every parallel region
# wakes the threads, which on cores shared with other runs costs milliseconds (benchmarks/README.md)
PARALLEL_MIN_ROWS = 50_000


@nb.njit(cache=True, inline="always")
def _row_finite(a, i):
    for k in range(a.shape[1]):
        if not np.isfinite(a[i, k]):
            return False
    return True


@nb.njit(cache=True, parallel=True)
def _count_nonfinite_state(rows, pos, vel, h, rho, acc, state_only):
    """How many of ``rows`` have a non-finite position, velocity or (unless state_only) h, density or
    acceleration: one parallel pass over the five arrays."""
    n = 0
    for t in nb.prange(rows.shape[0]):
        i = rows[t]
        ok = _row_finite(pos, i) and _row_finite(vel, i)
        if ok and not state_only:
            ok = np.isfinite(h[i]) and np.isfinite(rho[i]) and _row_finite(acc, i)
        if not ok:
            n += 1
    return n


@nb.njit(cache=True)
def _any_nonfinite_state(rows, pos, vel, h, rho, acc, state_only):
    """:func:`_count_nonfinite_state` > 0, serially (few rows: no thread wake-up), stopping at the first."""
    for t in range(rows.shape[0]):
        i = rows[t]
        ok = _row_finite(pos, i) and _row_finite(vel, i)
        if ok and not state_only:
            ok = np.isfinite(h[i]) and np.isfinite(rho[i]) and _row_finite(acc, i)
        if not ok:
            return True
    return False


@nb.njit(cache=True, parallel=True)
def _count_nonfinite(a, rows):
    n = 0
    for t in nb.prange(rows.shape[0]):
        i = rows[t]
        for k in range(a.shape[1]):
            if not np.isfinite(a[i, k]):
                n += 1
    return n


@nb.njit(cache=True)
def _first_nonfinite_serial(a, rows):
    for t in range(rows.shape[0]):
        i = rows[t]
        for k in range(a.shape[1]):
            if not np.isfinite(a[i, k]):
                return i
    return -1


def first_nonfinite(a, rows):
    """Index of the first of ``rows`` with a non-finite entry in a (n, k) array, or -1 (for many rows a
    parallel count first: the usual case, all finite, costs one parallel pass)."""
    if len(rows) >= PARALLEL_MIN_ROWS and _count_nonfinite(a, rows) == 0:
        return -1
    return _first_nonfinite_serial(a, rows)


def check_finite(p, acc, rows, where: str, time: float, nstep: int, state_only: bool = False) -> None:
    """Stop the run (SimulationError), naming the first particle of ``rows`` with a non-finite position,
    velocity or (unless ``state_only``) h, density or acceleration ``acc`` (None: not yet computed)."""
    acc_ = acc if acc is not None and len(acc) == p.n else p.vel
    check = _count_nonfinite_state if len(rows) >= PARALLEL_MIN_ROWS else _any_nonfinite_state
    if not check(rows, p.pos, p.vel, p.h, p.rho, acc_, state_only):
        return
    arrays = (("position", p.pos), ("velocity", p.vel))
    if not state_only:
        arrays += (("smoothing_length", p.h), ("density", p.rho), ("acceleration", acc))
    for name, arr in arrays:
        i = first_nonfinite(arr.reshape(len(arr), -1), rows)
        if i >= 0:
            raise SimulationError(
                f"t={time:.6g} step {nstep}: {name} of particle id "
                f"{int(p.ids[i])} is not finite after {where}"
            )


@nb.njit(cache=True, inline="always")
def _drift_flags(pos, vel, i, r_in2, r_out2):
    """(outside the shell r_in < r < r_out, a non-finite position or velocity) of particle i."""
    x = pos[i, 0]
    y = pos[i, 1]
    z = pos[i, 2]
    r2 = x * x + y * y + z * z
    fin = np.isfinite(r2) and np.isfinite(vel[i, 0]) and np.isfinite(vel[i, 1]) and np.isfinite(vel[i, 2])
    bad = not fin
    return r2 < r_in2 or r2 > r_out2, bad


@nb.njit(cache=True)
def _scan_drifted_serial(pos, vel, rows, r_in, r_out):
    n_out = 0
    n_bad = 0
    for t in range(rows.shape[0]):
        out, bad = _drift_flags(pos, vel, rows[t], r_in * r_in, r_out * r_out)
        n_out += out
        n_bad += bad
    return n_out, n_bad


@nb.njit(cache=True, parallel=True)
def _scan_drifted_parallel(pos, vel, rows, r_in, r_out):
    n_out = 0
    n_bad = 0
    for t in nb.prange(rows.shape[0]):
        out, bad = _drift_flags(pos, vel, rows[t], r_in * r_in, r_out * r_out)
        n_out += out
        n_bad += bad
    return n_out, n_bad


def scan_drifted(pos, vel, rows, r_in, r_out):
    """One pass over the drifted ``rows``: how many lie closer to the star than r_in or farther than r_out,
    and how many have a non-finite position or velocity (the drift's checks, fused: three passes cost as
    much as a third of a Kepler drift). On the threads from PARALLEL_MIN_ROWS rows (integer counts: the
    same however they are split)."""
    f = _scan_drifted_parallel if len(rows) >= PARALLEL_MIN_ROWS else _scan_drifted_serial
    return f(pos, vel, rows, float(r_in), float(r_out))


@nb.njit(cache=True)
def find_outside(pos, rows, r_in, r_out):
    """The rows closer to the star than r_in or farther than r_out, and whether each is inside r_in."""
    out = np.empty(rows.shape[0], np.int64)
    inner = np.empty(rows.shape[0], np.bool_)
    n = 0
    for t in range(rows.shape[0]):
        i = rows[t]
        r2 = pos[i, 0] * pos[i, 0] + pos[i, 1] * pos[i, 1] + pos[i, 2] * pos[i, 2]
        if r2 < r_in * r_in or r2 > r_out * r_out:
            out[n] = i
            inner[n] = r2 < r_in * r_in
            n += 1
    return out[:n].copy(), inner[:n].copy()
