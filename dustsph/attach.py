"""Strongly coupled grains carried by a gas particle: the terminal-velocity approximation (TVA) inside the
two-fluid scheme, for grains whose stopping time is far below their step (docs/physics.md, Drag).

For t_s << dt the implicit pair drag brings a grain, at every half kick, to the kernel-weighted mean of its
gas partners' half-kicked velocities. That mean leans toward the denser side, so the grain receives only
part of the pressure acceleration that holds the gas at its own height, and falls through the gas by
~(1 - f) a_P dt^2 / 2 per step: a numerical stopping time ~ (1 - f) dt / 2 that, for 1 um grains in the
BF05 disc (Omega dt ~ 0.2, f ~ 0.6, Omega t_s ~ 1e-3), is tens of times the physical one (measured:
docs/physics.md). Here such a grain instead moves with one
gas particle, its carrier (the nearest gas neighbour when it is attached), plus the terminal drift of the
TVA (Youdin & Goodman 2005; Price & Laibe 2015):

    x_d = x_c + delta,    d delta / dt = w,    v_d = v_c + w,    w = t_s (a_d - a_c),

with a_d and a_c the non-gravitational (hydro and mixed-pressure) accelerations of the grain and its
carrier, so that w = t_s grad P / rho_g in a hydrostatic disc: the grain settles at its physical terminal
velocity, never at a numerical one, and a grain can never leave the gas by the tracer diffusion that a
velocity field interpolated from noisy particles gives. delta advances in every drift with the w of the
grain's last evaluation. A grain is attached where t_s < drag_attach x its step limit; it detaches (and
continues as a free two-fluid grain with its current velocity) where t_s > 2 drag_attach x the limit, and
changes carrier when |delta| exceeds its h or its carrier is accreted or escapes.
Only without backreaction (BF05): the grains are then passive and the gas does not see the scheme.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .neighbours import separation
from .particles import DUST

REATTACH_DELTA_H = 1.0  # a new carrier once |delta| > this x h of the grain (the nearest gas lies within ~h)


@nb.njit(cache=True, parallel=True)
def nearest_gas(targets, rows, offs, nbr, pos, box, species, out):
    """Row of the nearest gas neighbour of each target (rows[t]: its row in the CSR lists), -1 if none;
    ties go to the earlier list entry (the lists depend only on positions and h)."""
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        row = rows[t]
        best = -1
        bd = np.inf
        for k in range(offs[row], offs[row + 1]):
            j = nbr[k]
            if species[j] != 0:
                continue
            dx, dy, dz, r2 = separation(pos, i, j, box)
            if r2 < bd:
                bd = r2
                best = j
        out[t] = best


@nb.njit(cache=True, parallel=True)
def place(grains, carriers, pos, vel, delta, w, box, dt, positions):
    """v_d = v_c + w for every attached grain (carriers[d]: the row of grain d's carrier); with ``positions``
    (after a drift by dt) first delta += w dt, then x_d = x_c + delta (wrapped into periodic axes)."""
    for t in nb.prange(grains.shape[0]):
        d = grains[t]
        c = carriers[d]
        for k in range(3):
            if positions:
                delta[d, k] += w[d, k] * dt
                x = pos[c, k] + delta[d, k]
                L = box[k]
                if L > 0.0:
                    x -= L * np.floor(x / L + 0.5)
                pos[d, k] = x
            vel[d, k] = vel[c, k] + w[d, k]


@nb.njit(cache=True)
def offsets(grains, carriers, pos, box, delta):
    """delta = x_d - x_c (minimum image) for newly attached grains."""
    for t in range(grains.shape[0]):
        d = grains[t]
        c = carriers[t]
        for k in range(3):
            dk = pos[d, k] - pos[c, k]
            L = box[k]
            if L > 0.0:
                dk -= L * np.floor(dk / L + 0.5)
            delta[d, k] = dk


@nb.njit(cache=True, inline="always")
def _stopping_time(trace, d):
    """t_s = 3 / trace of grain d (trace: the summed pair drag rates), inf without gas neighbours."""
    tr = trace[d]
    return 3.0 / tr if tr > 0 else np.inf


@nb.njit(cache=True, inline="always")
def _drift(d, c, ts, acc, w):
    """The terminal drift of grain d against its carrier c: w = t_s (a_d - a_c)."""
    for k in range(3):
        w[d, k] = ts * (acc[d, k] - acc[c, k])


@nb.njit(cache=True, parallel=True)
def select(targets, species, trace, dt_limit, factor, carriers, delta, h, acc, w, flag):
    """The attachment decisions for the dust among ``targets`` (dt_limit[t]: target t's step limit), with
    t_s = 3 / trace: a carried grain with t_s > 2 factor x its limit is dropped (carriers[d] = -1, flag 2);
    flag 3 marks a grain that needs a (new) carrier: a free one with t_s < factor x its limit, a carried one
    whose |delta| exceeds REATTACH_DELTA_H h; flag 1 any other grain, 0 gas. Every grain that keeps its
    carrier gets its terminal drift w = t_s (a_d - a_c). Returns (dropped, to attach)."""
    ndrop = 0
    nnew = 0
    for t in nb.prange(targets.shape[0]):
        d = targets[t]
        if species[d] != DUST:
            flag[t] = 0
            continue
        ts = _stopping_time(trace, d)
        lim = factor * dt_limit[t]
        f = 1
        c = carriers[d]
        if c >= 0 and ts > 2.0 * lim:
            carriers[d] = -1
            c = -1
            f = 2
            ndrop += 1
        if c >= 0:
            dmag = np.sqrt(delta[d, 0] * delta[d, 0] + delta[d, 1] * delta[d, 1] + delta[d, 2] * delta[d, 2])
            if dmag > REATTACH_DELTA_H * h[d]:
                f = 3
            else:
                _drift(d, c, ts, acc, w)
        elif f == 1 and ts < lim:
            f = 3
        if f == 3:
            nnew += 1
        flag[t] = f
    return ndrop, nnew


@nb.njit(cache=True)
def drifts(grains, carriers, trace, acc, w):
    """w = t_s (a_d - a_c) for the ``grains`` that have a carrier (t_s = 3 / trace)."""
    for t in range(grains.shape[0]):
        d = grains[t]
        c = carriers[d]
        if c >= 0:
            _drift(d, c, _stopping_time(trace, d), acc, w)
