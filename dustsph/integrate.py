"""The operators of the time integration (BF05 section 3.4): kicks with implicit or explicit drag, the
drift in the star's field with accretion and escape, and the global kick-drift-kick step
    K(dt/2) [hydro + drag]  D(dt) [star gravity]  K(dt/2) [hydro + drag]
(Strang splitting). Block steps (:mod:`dustsph.blocksteps`) use the same operators on the active particles.
Each function takes the :class:`~dustsph.simulation.Simulation` whose state it advances.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from .checks import find_outside, scan_drifted
from .density import int_max
from .drag import implicit_coupled_block, implicit_dust
from .errors import SimulationError
from .gravity import drift_free, drift_in_star_field, drift_kepler
from .particles import GAS
from .timestep import drag_substeps, ts_min

MAX_BIN = 30  # ticks per block-step cycle: 2^MAX_BIN


def kick(sim, tau: float) -> None:
    """Half kick of every particle by tau (global steps): hydro accelerations, and the implicit drag over
    its substeps (carried grains take their carrier's velocity after it)."""
    s = sim.state
    p = s.p
    ph = sim.phys
    if not sim.has_drag or ph.drag_scheme == "explicit":
        p.vel += tau * s.acc
        return
    t0 = _time.perf_counter()
    targets = sim.carriers.free_rows(sim.all_rows())
    nsub = int(ph.drag_substeps)
    if nsub <= 0:
        nsub = int(
            min(
                ph.drag_max_substeps,
                max(1, math.ceil(tau / (ph.drag_substep_factor * ts_min(s.trace, p.species, targets)))),
            )
        )
    sim.stats["drag_substeps"] = nsub
    recon, frec = _reconstruction(sim)
    if not ph.backreaction:
        m = len(targets)
        vout = np.empty_like(p.vel)
        implicit_dust(
            targets,
            targets,
            sim.offs,
            sim.nbr,
            p.pos,
            sim.c.box,
            sim.coef,
            p.vel,
            p.vel,
            np.zeros(m),
            s.acc,
            np.full(m, tau),
            np.full(m, nsub, np.int64),
            vout,
            recon,
            frec,
        )
        p.vel[targets] = vout[targets]
    else:
        d = tau / nsub
        for _ in range(nsub):
            vstar = p.vel + d * (s.acc + frec) if recon else p.vel + d * s.acc
            vnew, it = implicit_coupled_block(
                targets, sim.offs, sim.nbr, p.pos, sim.c.box, sim.coef, p.mass, vstar, vstar, np.full(p.n, d)
            )
            sim.stats["cg_iterations"] = it
            p.vel[:] = vnew
    sim.carriers.place()
    sim.timers["drag"] += _time.perf_counter() - t0


def _reconstruction(sim):
    """(on, forcing) of the drag reconstruction for the kicks: the forcing held over a kick (a dummy when
    off)."""
    if sim.c.recon > 0 and sim.state.drag_recon is not None:
        return True, sim.state.drag_recon
    return False, _NO_FORCING


_NO_FORCING = np.zeros((1, 3))


def _substeps(sim, targets, tau):
    n = drag_substeps(sim.phys, sim.state.trace, targets, tau)
    if int(sim.phys.drag_substeps) <= 0:
        sim.stats["drag_substeps"] = int_max(n)
    return n


def kick_block(sim, targets: np.ndarray, tau: np.ndarray, vT: np.ndarray, closing: bool) -> None:
    """Half kicks of the active ``targets`` (rows of the current lists) by tau[t] each. ``vT``: every
    particle's velocity at the current time (predicted for the inactive ones), which the drag partners
    take during the kick (see drag.implicit_dust)."""
    s = sim.state
    p = s.p
    ph = sim.phys
    t0 = _time.perf_counter()
    if not sim.has_drag or ph.drag_scheme == "explicit":
        p.vel[targets] += tau[:, None] * s.acc[targets]
    elif not ph.backreaction:
        recon, frec = _reconstruction(sim)
        rows = sim.carriers.free_slots(targets)  # carried grains take their carrier's velocity below
        free, tau_f = targets[rows], tau[rows]
        nsub = _substeps(sim, free, tau_f)
        # in place: each target reads its own velocity before writing it, its partners' from vT
        assert vT is not p.vel
        implicit_dust(
            free,
            rows,
            sim.offs,
            sim.nbr,
            p.pos,
            sim.c.box,
            sim.coef,
            p.vel,
            vT,
            tau_f if closing else np.zeros(len(free)),
            s.acc,
            tau_f,
            nsub,
            p.vel,
            recon,
            frec,
        )
        sim.carriers.place()
    else:
        recon, frec = _reconstruction(sim)
        nsub = int(_substeps(sim, targets, tau).max()) if len(targets) else 1
        d = tau / nsub
        for k in range(nsub):
            vstar = p.vel.copy()
            if recon:
                vstar[targets] += d[:, None] * (s.acc[targets] + frec[targets])
            else:
                vstar[targets] += d[:, None] * s.acc[targets]
            # inactive partners: their velocity at the current time, moving with their acceleration
            # (one common substep offset: the longest active tau, exact when all share one bin)
            shift = (k + 1 - (nsub if closing else 0)) * d.max()
            vfix = vT + shift * s.acc
            vnew, it = implicit_coupled_block(
                targets, sim.offs, sim.nbr, p.pos, sim.c.box, sim.coef, p.mass, vstar, vfix, d
            )
            sim.stats["cg_iterations"] = it
            p.vel[targets] = vnew[targets]
    sim.timers["drag"] += _time.perf_counter() - t0


def damp(sim, rows: np.ndarray | None, factor) -> None:
    """Relaxation damping v *= factor of ``rows`` (None: all; gas only with ``damping_gas_only``);
    ``factor`` a number or one per row."""
    p = sim.state.p
    gas_only = sim.phys.damping_gas_only
    if rows is None:
        if gas_only:
            p.vel[p.species == GAS] *= factor
        else:
            p.vel *= factor
    else:
        sel = p.species[rows] == GAS if gas_only else np.ones(len(rows), bool)
        p.vel[rows[sel]] *= factor[sel][:, None]
    sim.carriers.place()  # carried grains keep their carrier's (damped) velocity


def drift(sim, dt: float) -> None:
    """Drift every live particle by dt; grains carried by a gas particle are placed at their carrier
    afterwards, not drifted, and the accretion and finite checks see them there."""
    s = sim.state
    p = s.p
    ph = sim.phys
    t0 = _time.perf_counter()
    alive = sim.blocks.alive
    targets = alive if alive is not None else sim.all_rows()
    moved = sim.carriers.free_rows(targets)
    if ph.gravity and ph.gravity_integrator == "kepler":
        drift_kepler(moved, p.pos, p.vel, float(ph.M_star), dt)
        sim.stats["grav_substeps_max"] = 1
    elif ph.gravity:
        nsub = np.zeros(p.n, np.int64)
        drift_in_star_field(moved, p.pos, p.vel, p.h, float(ph.M_star), ph.grav_C, ph.grav_orbit, dt, nsub)
        sim.stats["grav_substeps_max"] = int(nsub.max()) if p.n else 0
        sim.stats["grav_substeps_mean"] = float(nsub.mean()) if p.n else 0.0
    else:
        drift_free(moved, p.pos, p.vel, dt, sim.c.box)
    sim.carriers.place(dt)
    sim.timers["gravity"] += _time.perf_counter() - t0
    drift_bad = remove_lost(sim, targets)
    if drift_bad:
        sim.check_finite("drift", state_only=True)


def remove_lost(sim, rows: np.ndarray) -> int:
    """Book the particles among ``rows`` that were accreted (r < r_acc) or escaped (r > r_escape), per
    species, and remove them (within a block-step cycle: mark them dead). Returns how many of ``rows`` have
    a non-finite position or velocity (counted in the same pass)."""
    s = sim.state
    p = s.p
    ph = sim.phys
    blocks = sim.blocks
    blocks.newly_lost = None
    r_acc = float(ph.r_acc) if ph.gravity else 0.0
    r_esc = float(ph.r_escape) if ph.gravity and ph.r_escape > 0 else np.inf
    n_out, n_bad = scan_drifted(p.pos, p.vel, rows, r_acc, r_esc)
    if not ph.gravity or n_out == 0:  # the usual case: one compiled pass
        return n_bad
    lost, inner = find_outside(p.pos, rows, r_acc, r_esc)  # few: book these alone
    sim.carriers.detach_from(lost)
    snap = sim.snap
    for k, i in enumerate(lost):
        code = int(p.species[i])
        if inner[k]:
            snap.accreted_mass[code] += p.mass[i]
            snap.accreted_count[code] += 1
        else:
            snap.escaped_mass[code] += p.mass[i]
            snap.escaped_count[code] += 1
    if blocks.dead is None:
        keep = np.ones(p.n, bool)
        keep[lost] = False
        compact(sim, keep)
    else:
        blocks.dead[lost] = True
        s.tick1[lost] = 1 << MAX_BIN  # never active again in this cycle
        blocks.alive = np.nonzero(~blocks.dead)[0]
        blocks.newly_lost = lost
        if not len(blocks.alive):
            raise SimulationError(f"t={sim.time:.6g}: every particle was accreted or escaped")
    return n_bad


def compact(sim, keep: np.ndarray) -> None:
    """Keep the rows where ``keep`` holds, in every per-particle array."""
    sim.take(np.nonzero(keep)[0])
    blocks = sim.blocks
    if blocks.dead is not None:
        blocks.dead = np.zeros(sim.state.n, bool)
        blocks.alive = None
    if sim.state.n == 0:
        raise SimulationError(f"t={sim.time:.6g}: every particle was accreted or escaped")


def advance_global(sim, dt: float) -> None:
    """One kick-drift-kick step of length dt for every particle (BF05's global step)."""
    from .evaluation import evaluate

    kick(sim, 0.5 * dt)
    drift(sim, dt)
    sim.check_finite("drift")
    vpred = sim.state.p.vel + 0.5 * dt * sim.state.acc
    sim.time += dt
    sim.nstep += 1
    evaluate(sim, vpred)
    sim.update_attachment(np.arange(sim.state.n, dtype=np.int64))
    kick(sim, 0.5 * dt)
    if sim.phys.damping > 0:
        damp(sim, None, math.exp(-sim.phys.damping * dt))
    sim.check_finite("step")
