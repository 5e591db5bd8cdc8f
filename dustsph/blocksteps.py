"""Individual block time steps (as Phantom): each particle's step is DT / 2^bin within a cycle of length DT,
counted in integer ticks (2^MAX_BIN per cycle), with the Saitoh & Makino (2009) limiter: no particle is
more than one bin above a neighbour, and an inactive neighbour that would be is woken.

:class:`BlockScheduler` owns the bins and ticks (state arrays ``bins``, ``tick0``, ``tick1``, kept aligned by
the state) and the particles lost during a cycle; :meth:`BlockScheduler.advance` runs one cycle.
"""

from __future__ import annotations

import math
import time as _time

import numba as nb
import numpy as np

from . import (
    checks,
    jitcache,  # noqa: F401  (numba's cache saves locked)
)
from .errors import SimulationError
from .evaluation import evaluate
from .integrate import MAX_BIN, compact, damp, drift, kick_block
from .timestep import particle_timesteps

WAKE_PARTS = 4  # fixed parts of a large active set in wake_bins (any number gives the same result)
# below this many active particles the bin limiter and the wake-up run serially: a parallel region wakes
# the threads, which costs more than such a pass, and far more where other runs share the cores
PARALLEL_MIN_TARGETS = 2000


@nb.njit(cache=True, inline="always")
def _raise_bin(t, offs, nbr, prev, b):
    """One Jacobi update of target t: b[t] = max(b[t], max_j prev[j] - 1) over its neighbours; whether it
    changed. ``prev`` holds the bins of the sweep before (the targets' entries included)."""
    m = b[t]
    for k in range(offs[t], offs[t + 1]):
        bj = prev[nbr[k]] - 1
        if bj > m:
            m = bj
    changed = m != b[t]
    b[t] = m
    return changed


@nb.njit(cache=True, parallel=True)
def limit_bins(targets, offs, nbr, bins, b, maxit=64):
    """Saitoh & Makino: the new bin b[t] of each target is raised to at least max_j bins[j] - 1 over its
    neighbours (other targets with their new bins), by Jacobi sweeps until none changes (at most maxit):
    each sweep reads the bins of the one before and each target writes only its own, so the result does not
    depend on the thread count. The sweeps read ``bins`` itself, the targets' entries replaced by their
    bins of the sweep before and restored on return: no pass over all N particles (the small substeps of
    the inner disc would pay for it). One parallel region per sweep, none below PARALLEL_MIN_TARGETS
    targets (a region wakes the threads)."""
    nt = targets.shape[0]
    b = b.copy()
    saved = np.empty(nt, np.int64)
    for t in range(nt):
        saved[t] = bins[targets[t]]
        bins[targets[t]] = b[t]
    for it in range(maxit):
        changed = 0
        if nt >= PARALLEL_MIN_TARGETS:
            for t in nb.prange(nt):
                if _raise_bin(t, offs, nbr, bins, b):
                    changed += 1
        else:
            for t in range(nt):
                if _raise_bin(t, offs, nbr, bins, b):
                    changed += 1
        if changed == 0:
            break
        for t in range(nt):  # the next sweep reads this one's bins
            bins[targets[t]] = b[t]
    for t in range(nt):
        bins[targets[t]] = saved[t]
    return b


@nb.njit(cache=True, inline="always")
def _scatter_bins(c, npart, targets, offs, nbr, bins, part):
    """Part c of npart of the active targets: part[c, j] = max over them of (their bin - 1)."""
    nt = targets.shape[0]
    for t in range(c * nt // npart, (c + 1) * nt // npart):
        bi = bins[targets[t]] - 1
        for k in range(offs[t], offs[t + 1]):
            j = nbr[k]
            if bi > part[c, j]:
                part[c, j] = bi


@nb.njit(cache=True)
def _merge_entries(nbr, m_entries, part, bins):
    """wake_bins' merge over the list entries nbr[:m_entries] (each j once: its parts are reset when first
    met), the rows in ascending order. Serial, in a function of its own outside the parallel one."""
    rows = np.empty(m_entries, np.int64)
    need = np.empty(m_entries, np.int64)
    m = 0
    for k in range(m_entries):
        j = nbr[k]
        b = part[0, j]
        for c in range(part.shape[0]):
            b = max(b, part[c, j])
            part[c, j] = -1
        if b > bins[j]:
            rows[m] = j
            need[m] = b
            m += 1
    order = np.argsort(rows[:m])
    out_rows = np.empty(m, np.int64)
    out_need = np.empty(m, np.int64)
    for k in range(m):
        out_rows[k] = rows[order[k]]
        out_need[k] = need[order[k]]
    return out_rows, out_need


@nb.njit(cache=True, parallel=True)
def wake_bins(targets, offs, nbr, bins, n):
    """The particles j that must wake, and their bins: Saitoh & Makino require bin_j >= max_i(b_i) - 1 over
    the active neighbours i (with their new bins b_i). Returns (rows j with need_j > bins[j], need_j).
    A large active set is split into WAKE_PARTS fixed parts, each scattering its maxima into its own int8
    array in parallel; the merge takes the maximum, so the result does not depend on the thread count. The
    merge runs over the list entries where they are fewer than a quarter of the particles (the small
    substeps), else over all particles; both give the rows in ascending order."""
    nt = targets.shape[0]
    npart = WAKE_PARTS if nt >= PARALLEL_MIN_TARGETS else 1
    part = np.full((npart, n), -1, np.int8)  # bins <= MAX_BIN = 30
    if npart > 1:
        for c in nb.prange(npart):
            _scatter_bins(c, npart, targets, offs, nbr, bins, part)
    else:  # serial: no thread wake-up
        _scatter_bins(0, 1, targets, offs, nbr, bins, part)
    if 4 * offs[nt] < n:  # few entries: merge over them, not over all N particles
        return _merge_entries(nbr, offs[nt], part, bins)
    rows = np.empty(n, np.int64)
    need = np.empty(n, np.int64)
    m = 0
    for j in range(n):
        b = part[0, j]
        for c in range(1, npart):
            b = max(b, part[c, j])
        if b > bins[j]:
            rows[m] = j
            need[m] = b
            m += 1
    return rows[:m].copy(), need[:m].copy()


@nb.njit(cache=True)
def _active_rows(tick1, T):
    """The rows whose step ends at tick T (np.nonzero(tick1 == T)[0] in one pass and one allocation)."""
    out = np.empty(tick1.shape[0], np.int64)
    n = 0
    for i in range(tick1.shape[0]):
        if tick1[i] == T:
            out[n] = i
            n += 1
    return out[:n].copy()


@nb.njit(cache=True)
def _bins_of(dt, DT, prev, T, top, max_bin):
    """Bins b = ceil(log2(DT / dt)) >= 0 of the step limits dt, at least prev - 1 (a step grows by at most a
    factor 2; prev = -1: no bound), raised until the tick T is aligned with the step top >> b. Returns
    (b, t): t >= 0 is the first entry that needs a bin above max_bin (b is then not complete)."""
    b = np.empty(dt.shape[0], np.int64)
    for t in range(dt.shape[0]):
        x = math.log2(DT / dt[t]) - 1e-12  # -inf for dt = inf: bin 0
        if x > max_bin:
            return b, t
        k = max(int(math.ceil(x)) if x > 0.0 else 0, prev[t] - 1)
        while T % (top >> k) != 0:
            k += 1
        b[t] = k
    return b, -1


@nb.njit(cache=True)
def _closing_state(active, tick0, tick1, dtick, vel, acc, tau, vT):
    """Per active particle at the end of its step: the closing half kick tau = (tick1 - tick0) dtick / 2
    and its velocity after the hydro part of that kick, vT = v + tau a (the drag partners' view)."""
    for t in range(active.shape[0]):
        i = active[t]
        tau[t] = 0.5 * (tick1[i] - tick0[i]) * dtick
        for k in range(3):
            vT[i, k] = vel[i, k] + tau[t] * acc[i, k]


@nb.njit(cache=True)
def _copy_rows(rows, src, dst):
    """dst[rows] = src[rows] for (n, 3) arrays."""
    for t in range(rows.shape[0]):
        i = rows[t]
        for k in range(3):
            dst[i, k] = src[i, k]


@nb.njit(cache=True, inline="always")
def _predict_row(i, vel, acc, tick0, tick1, T, dtick, out):
    f = (T - 0.5 * (tick0[i] + tick1[i])) * dtick
    for k in range(3):
        out[i, k] = vel[i, k] + acc[i, k] * f


@nb.njit(cache=True)
def _predict(vel, acc, tick0, tick1, T, dtick, out):
    """out = vel + acc (T - (tick0 + tick1) / 2) dtick, per particle."""
    for i in range(vel.shape[0]):
        _predict_row(i, vel, acc, tick0, tick1, T, dtick, out)


@nb.njit(cache=True, parallel=True)
def _predict_parallel(vel, acc, tick0, tick1, T, dtick, out):
    """:func:`_predict` on the threads (each row on its own: the same values)."""
    for i in nb.prange(vel.shape[0]):
        _predict_row(i, vel, acc, tick0, tick1, T, dtick, out)


class BlockScheduler:
    """Bins and ticks of the block steps of a simulation, and the particles lost during a cycle: those are
    marked ``dead`` (never active again, no longer drifted, dropped from the tree) and leave the arrays
    where the tree is rebuilt anyway (a compaction per substep would cost O(N)). Outside a cycle ``dead``
    and ``alive`` are None (lost particles are removed at once)."""

    def __init__(self, sim):
        self.sim = sim
        self.dead = None  # bool per particle during a cycle
        self.alive = None  # rows of the live particles while some are dead, else None (all)
        self.newly_lost = None  # rows marked dead by the last drift
        self.substeps = 0  # substeps of the last cycle

    def bins_for(self, dt: np.ndarray, DT: float, prev: np.ndarray | None = None, T: int = 0) -> np.ndarray:
        """Smallest bin b with DT / 2^b <= dt; with ``prev`` (the particles' bins so far) at least prev - 1,
        and raised until the tick T is aligned with the step (a larger step must start on a tick aligned
        with it)."""
        dt = np.ascontiguousarray(dt, dtype=np.float64)
        prev = np.full(len(dt), -1, np.int64) if prev is None else np.ascontiguousarray(prev, dtype=np.int64)
        b, bad = _bins_of(dt, float(DT), prev, int(T), 1 << MAX_BIN, MAX_BIN)
        if bad >= 0:
            raise SimulationError(
                f"t={self.sim.time:.6g}: particle needs a step {dt[bad]:.3g} below "
                f"DT / 2^{MAX_BIN} (DT = {DT:.3g}); set dt_max to shorten the cycle"
            )
        return b

    def limit(self, active: np.ndarray, bins: np.ndarray, b: np.ndarray) -> np.ndarray:
        """New bins b of the active particles raised until none is more than one bin above a neighbour
        (among the active ones with their new bins; inactive ones are woken instead)."""
        return limit_bins(active, self.sim.offs, self.sim.nbr, bins, np.ascontiguousarray(b, dtype=np.int64))

    def wake(self, active: np.ndarray, T: int, top: int, dtick: float) -> None:
        """Saitoh & Makino: an inactive neighbour j of an active particle in bin b must be in bin >= b - 1;
        its step is cut to end at the next tick aligned with that bin, and the hydro part of its opening
        half kick (by half its old step) is corrected to half the new one (the implicit drag part is not
        redone: for t_s << dt it had already brought the grain to its terminal velocity; in general the
        closing kick's drag relaxes it again)."""
        sim = self.sim
        s = sim.state
        j, need = wake_bins(active, sim.offs, sim.nbr, s.bins, s.n)
        if not len(j):
            return
        step = top >> need
        tnew = (T // step + 1) * step
        cut = tnew < s.tick1[j]
        j = j[cut]
        need = need[cut]
        tnew = tnew[cut]
        if not len(j):
            return
        delta = 0.5 * (tnew - s.tick1[j]) * dtick
        s.p.vel[j] += delta[:, None] * s.acc[j]
        s.tick1[j] = tnew
        s.bins[j] = need
        sim.stats["woken"] = sim.stats.get("woken", 0) + len(j)

    def predicted(self, T: int, dtick: float) -> np.ndarray:
        """Velocities at tick T: v + a (T - t_mid) for particles in the middle of their step."""
        s = self.sim.state
        out = np.empty_like(s.p.vel)
        f = _predict_parallel if s.n >= checks.PARALLEL_MIN_ROWS else _predict
        f(s.p.vel, s.acc, s.tick0, s.tick1, float(T), dtick, out)
        return out

    def advance(self, DT: float) -> None:
        """One cycle of length DT with individual block steps DT / 2^bin.

        At the cycle start every particle is synchronised; each gets the bin of its own limits
        (:func:`dustsph.timestep.particle_timesteps`), raised so that no particle is more than one bin above
        a neighbour, and an opening half kick. Then, repeatedly: everyone drifts to the next step end; the
        particles ending a step there (the active ones) get new h, densities and forces from neighbour lists
        built for them alone (the others enter with their last h, densities and accelerations and their
        predicted velocities); their closing half kick; their new bins (a bin may only fall where the tick
        is aligned with the larger step); a neighbour more than one bin below an active particle is woken;
        and their opening half kick. Drag is implicit in the kicks, so it never limits a step. The tree is
        moved in place on every substep and rebuilt after N particle updates, and at the cycle end, where
        the last evaluation is a full one (as in a global step, so a run resumes bitwise at a snapshot).
        """
        sim = self.sim
        s = sim.state
        top = 1 << MAX_BIN
        dtick = DT / top
        t_start = sim.time
        tk0 = _time.perf_counter()
        dt = particle_timesteps(sim, sim.all_rows())
        bins = self.bins_for(dt, DT)
        bins = self.limit(np.arange(s.n, dtype=np.int64), np.zeros(s.n, np.int64), bins)
        s.bins = bins
        s.tick0 = np.zeros(s.n, np.int64)
        s.tick1 = top >> bins
        active = np.arange(s.n, dtype=np.int64)
        kick_block(sim, active, 0.5 * (s.tick1 - s.tick0) * dtick, s.p.vel.copy(), closing=False)
        sim.timers["kicks+bins"] += _time.perf_counter() - tk0
        self.substeps = 0
        self.dead = np.zeros(s.n, bool)
        self.alive = None
        try:
            self._cycle(DT, t_start, top, dtick)
        finally:
            if self.dead is not None and self.dead.any():
                compact(sim, ~self.dead)
            self.dead = self.alive = self.newly_lost = None
        sim.nstep += 1

    def _cycle(self, DT: float, t_start: float, top: int, dtick: float) -> None:
        """The substeps of :meth:`advance` after the opening kick."""
        sim = self.sim
        s = sim.state
        ph = sim.phys
        T = 0
        tree = None
        since_build = 0
        while True:
            Tn = int(s.tick1.min())
            drift(sim, (Tn - T) * dtick)
            if self.newly_lost is not None and tree is not None:
                tree.remove(~self.dead)  # the earlier dead are out of the tree already
            T = Tn
            sim.time = t_start + DT if T == top else t_start + T * dtick
            self.substeps += 1
            rebuild = T == top or tree is None or since_build > s.n
            if rebuild and self.dead.any():
                compact(sim, ~self.dead)
            vpred = self.predicted(T, dtick)
            if T == top:
                evaluate(sim, vpred)  # full evaluation (rebuilds the tree, restores the spatial order)
                active = np.arange(s.n, dtype=np.int64)
            else:
                active = _active_rows(s.tick1, T)
                if rebuild:
                    tree = sim.new_tree()
                    since_build = 0
                else:
                    tree.move()
                evaluate(sim, vpred, targets=active, tree=tree)
                since_build += len(active)
            tk0 = _time.perf_counter()
            p = s.p
            dt_act = particle_timesteps(sim, active)  # the kicks below change none of its inputs
            sim.update_attachment(active)
            # predicted velocities at T: unchanged for the inactive particles since vpred (a full evaluation
            # re-sorts the particles: predict again), the new accelerations for the active ones
            vT = self.predicted(T, dtick) if T == top else vpred
            tau_c = np.empty(len(active))
            _closing_state(active, s.tick0, s.tick1, dtick, p.vel, s.acc, tau_c, vT)
            kick_block(sim, active, tau_c, vT, closing=True)
            if ph.damping > 0:
                damp(sim, active, np.exp(-ph.damping * 2.0 * tau_c))
            sim.check_finite("kick", active)
            if T == top:
                sim.timers["kicks+bins"] += _time.perf_counter() - tk0
                break
            # new bins of the active particles
            b = self.bins_for(dt_act, DT, s.bins[active], T)  # a step grows by at most a factor 2 at a time
            b = self.limit(active, s.bins, b)
            s.bins[active] = b
            s.tick0[active] = T
            s.tick1[active] = T + (top >> b)
            self.wake(active, T, top, dtick)
            _copy_rows(active, p.vel, vT)
            kick_block(sim, active, 0.5 * (s.tick1[active] - T) * dtick, vT, closing=False)
            sim.timers["kicks+bins"] += _time.perf_counter() - tk0
