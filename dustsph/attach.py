"""Strongly coupled grains carried by a gas particle: the terminal-velocity approximation (TVA) inside the
two-fluid scheme, for grains whose stopping time is far below their step (docs/physics.md, Drag).

For t_s << dt the implicit pair drag brings a grain, at every half kick, to the kernel-weighted mean of its
gas partners' half-kicked velocities. That mean leans toward the denser side, so the grain receives only
part of the pressure acceleration that holds the gas at its own height, and falls through the gas by
~(1 - f) a_P dt^2 / 2 per step: a numerical stopping time ~ (1 - f) dt / 2 that, for 1 um grains in the
BF05 disc (Omega dt ~ 0.2, f ~ 0.6, Omega t_s ~ 1e-3), is tens of times the physical one (measured:
docs/physics.md). Here such a grain instead moves with one gas particle, its carrier (the nearest gas
neighbour when it is attached), plus the terminal drift of the TVA (Youdin & Goodman 2005; Price & Laibe
2015):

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

from . import jitcache  # noqa: F401  (numba's cache saves locked)
from .neighbours import separation
from .particles import DUST, GAS

REATTACH_DELTA_H = 1.0  # a new carrier once |delta| > this x h of the grain (the nearest gas lies within ~h)


@nb.njit(cache=True)
def nearest_gas(targets, rows, offs, nbr, pos, box, species, out):
    """Row of the nearest gas neighbour of each target (rows[t]: its row in the CSR lists), -1 if none;
    ties go to the earlier list entry (the lists depend only on positions and h)."""
    for t in range(targets.shape[0]):
        i = targets[t]
        row = rows[t]
        best = -1
        bd = np.inf
        for k in range(offs[row], offs[row + 1]):
            j = nbr[k]
            if species[j] != GAS:
                continue
            dx, dy, dz, r2 = separation(pos, i, j, box)
            if r2 < bd:
                bd = r2
                best = j
        out[t] = best


@nb.njit(cache=True)
def place(grains, carriers, pos, vel, delta, w, box, dt, positions):
    """v_d = v_c + w for every attached grain (carriers[d]: the row of grain d's carrier); with ``positions``
    (after a drift by dt) first delta += w dt, then x_d = x_c + delta (wrapped into periodic axes)."""
    for t in range(grains.shape[0]):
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


@nb.njit(cache=True)
def select(targets, species, trace, dt_limit, factor, carriers, delta, h, acc, w, flag):
    """The attachment decisions for the dust among ``targets`` (dt_limit[t]: target t's step limit), with
    t_s = 3 / trace: a carried grain with t_s > 2 factor x its limit is dropped (carriers[d] = -1, flag 2);
    flag 3 marks a grain that needs a (new) carrier: a free one with t_s < factor x its limit, a carried one
    whose |delta| exceeds REATTACH_DELTA_H h; flag 1 any other grain, 0 gas. Every grain that keeps its
    carrier gets its terminal drift w = t_s (a_d - a_c). Returns (dropped, to attach)."""
    ndrop = 0
    nnew = 0
    for t in range(targets.shape[0]):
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


@nb.njit(cache=True)
def uncarried_slots(rows, carrier_row):
    """The slots t of ``rows`` whose particle is not carried by a gas particle (carrier_row < 0)."""
    out = np.empty(rows.shape[0], np.int64)
    n = 0
    for t in range(rows.shape[0]):
        if carrier_row[rows[t]] < 0:
            out[n] = t
            n += 1
    return out[:n]


class Carriers:
    """The bookkeeping of the carried grains of a run: which gas particle carries which grain (the state's
    ``carrier_row``), their offsets ``delta`` and drifts ``w`` (state arrays, kept aligned by
    :meth:`dustsph.state.State.take`), the attachment decisions after each evaluation, the placement after
    drifts and kicks, and the restart data (carriers by particle id).

    ``on``: the run uses carried grains (``drag_attach`` > 0, implicit drag without backreaction, dust
    present).
    """

    def __init__(self, state, box, on: bool, extra: dict | None = None):
        self.state = state
        self.box = box
        self.on = on
        n = state.n
        extra = extra or {}
        state.carrier_row = np.full(n, -1, np.int64)
        if on and "carrier_id" in extra and len(extra["carrier_id"]) == n:
            ids = state.p.ids
            cid = np.asarray(extra["carrier_id"], dtype=np.int64)
            order = np.argsort(ids, kind="stable")
            att = np.nonzero(cid >= 0)[0]
            k = np.minimum(np.searchsorted(ids, cid[att], sorter=order), n - 1)
            rows = order[k]
            ok = ids[rows] == cid[att]
            state.carrier_row[att[ok]] = rows[ok]
            state.delta = np.array(extra["carrier_delta"], dtype=np.float64).reshape(n, 3)
            state.w = np.array(extra["carrier_w"], dtype=np.float64).reshape(n, 3)
        else:
            state.delta = np.zeros((n, 3))
            state.w = np.zeros((n, 3))
        self._grains = None  # rows of the attached grains, for the state generation _grains_gen
        self._grains_gen = -1
        self._free_key = self._free_cache = None

    def attached(self) -> np.ndarray:
        """Rows of the attached grains (cached until an attachment changes or the rows do)."""
        if self._grains is None or self._grains_gen != self.state.generation:
            self._grains = np.nonzero(self.state.carrier_row >= 0)[0]
            self._grains_gen = self.state.generation
        return self._grains

    def free_rows(self, rows: np.ndarray) -> np.ndarray:
        """The particles of ``rows`` not carried by a gas particle: those that drift and kick on their own
        (cached while the attachments and ``rows`` stay the same objects)."""
        if not self.on or not len(self.attached()):
            return rows
        key = (self.attached(), rows)
        if self._free_key is None or any(a is not b for a, b in zip(key, self._free_key)):
            self._free_cache = rows[uncarried_slots(rows, self.state.carrier_row)]
            self._free_key = key
        return self._free_cache

    def free_slots(self, targets: np.ndarray) -> np.ndarray:
        """Slots of ``targets`` that are not carried (all of them when nothing is)."""
        if self.on and len(self.attached()):
            return uncarried_slots(targets, self.state.carrier_row)
        return np.arange(len(targets), dtype=np.int64)

    @property
    def carrier_id(self) -> np.ndarray:
        """Id of each particle's carrier (-1: none)."""
        cr = self.state.carrier_row
        return np.where(cr >= 0, self.state.p.ids[np.maximum(cr, 0)], -1)

    def update(self, targets, dt_limit, drag_attach: float, offs, nbr) -> None:
        """After an evaluation of ``targets`` (rows of the current lists ``offs``/``nbr``) with step limits
        ``dt_limit``: attach the dust targets with t_s < drag_attach x their limit to their nearest gas
        neighbour, detach those with t_s > 2 drag_attach x the limit (between the two a grain keeps its
        state: no flapping), give a new carrier where |delta| > REATTACH_DELTA_H h, and set each attached
        grain's terminal drift w = t_s (a_d - a_c) from the new accelerations (see :func:`select`)."""
        if not self.on:
            return
        s = self.state
        p = s.p
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        dt_lim = np.ascontiguousarray(dt_limit, dtype=np.float64)
        flag = np.empty(len(targets), np.int8)
        cr = s.carrier_row
        ndrop, nnew = select(
            targets, p.species, s.trace, dt_lim, float(drag_attach), cr, s.delta, p.h, s.acc, s.w, flag
        )
        if nnew:
            rows = np.nonzero(flag == 3)[0]  # rows of the CSR lists: the lists are in the order of targets
            d = targets[rows]
            c = np.empty(len(d), np.int64)
            nearest_gas(d, rows, offs, nbr, p.pos, self.box, p.species, c)
            cr[d] = c  # -1 where no gas neighbour: the grain stays free
            ok = c >= 0
            offsets(d[ok], c[ok], p.pos, self.box, s.delta)
            drifts(d, cr, s.trace, s.acc, s.w)
        if ndrop or nnew:
            self._grains = None

    def place(self, dt: float | None = None) -> None:
        """v_d = v_c + w for every attached grain; after a drift by ``dt`` also delta += w dt and
        x_d = x_c + delta (w from the grain's last evaluation)."""
        if not self.on:
            return
        grains = self.attached()
        if len(grains):
            s = self.state
            place(
                grains,
                s.carrier_row,
                s.p.pos,
                s.p.vel,
                s.delta,
                s.w,
                self.box,
                0.0 if dt is None else float(dt),
                dt is not None,
            )

    def detach_from(self, lost: np.ndarray) -> None:
        """The grains carried by the particles of rows ``lost`` (accreted or escaped) continue free, and lost
        grains are carried no more (within a block-step cycle their rows stay until the compaction)."""
        if not self.on or not len(lost):
            return
        g = self.attached()
        cr = self.state.carrier_row
        hit = g[np.isin(cr[g], lost) | np.isin(g, lost)]
        if len(hit):
            cr[hit] = -1
            self._grains = None

    def restart_data(self, order: np.ndarray) -> dict:
        """The restart arrays in the file's row ``order`` (carriers by id): empty when not in use."""
        if not self.on:
            return {}
        s = self.state
        return {
            "carrier_id": self.carrier_id[order],
            "carrier_delta": s.delta[order],
            "carrier_w": s.w[order],
        }
