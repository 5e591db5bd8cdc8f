"""A run in memory: :class:`Simulation` holds the state of the particles (:mod:`dustsph.state`), the physics
(:class:`dustsph.config.Physics`) and the counters of a run, and advances it by global kick-drift-kick steps
(:mod:`dustsph.integrate`) or by cycles of block steps (:mod:`dustsph.blocksteps`). The evaluation of
densities and forces is :mod:`dustsph.evaluation`; the carried grains are :class:`dustsph.attach.Carriers`.
"""

from __future__ import annotations

import math

import numpy as np

from . import checks, timestep
from .attach import Carriers
from .blocksteps import BlockScheduler
from .config import Physics
from .drag import REGIME_NAMES
from .errors import SimulationError
from .evaluation import Constants, evaluate
from .integrate import advance_global
from .io import Snapshot
from .memory import TrimPolicy
from .neighbours import Tree
from .particles import DUST
from .state import State

MAX_SPAN = 20  # a block-step cycle spans at most 2^MAX_SPAN of the smallest steps

__all__ = ["Simulation", "SimulationError"]


class Simulation:
    """State of a run in code units, advanced by :meth:`advance`.

    Parameters
    ----------
    snap : the snapshot to start from (its restart data, where present, make the continuation bitwise
        identical to an uninterrupted run).
    physics : physics parameters overriding those stored in the snapshot.
    """

    def __init__(self, snap: Snapshot, physics: dict | None = None):
        snap.particles.validate()
        values = {**(snap.config.get("physics") or {}), **(physics or {})}
        if snap.grain_size_cm is not None:
            values.update(grain_size_cm=snap.grain_size_cm, grain_density_gcc=snap.grain_density_gcc)
        self.phys = ph = Physics.from_dict(values)
        if snap.particles.count(DUST) and not ph.grain_size_cm > 0 and ph.drag_mode == "physical":
            raise ValueError("dust particles present but grain_size_cm is not set (> 0)")
        self.snap = snap
        self.c = Constants.of(ph)
        self.time = snap.time
        self.nstep = snap.step
        self.state = State(snap.particles)
        self.regime_counts = np.zeros(len(REGIME_NAMES), np.int64)  # drag pairs per regime, whole run
        self.last_regimes = np.zeros(len(REGIME_NAMES), np.int64)  # those of the last evaluation
        self.stats = {
            "drag_substeps": 0,
            "cg_iterations": 0,
            "grav_substeps_max": 0,
            "grav_substeps_mean": 0.0,
        }
        self.timers = {
            "neighbours+h": 0.0,
            "density": 0.0,
            "forces": 0.0,
            "drag": 0.0,
            "gravity": 0.0,
            "kicks+bins": 0.0,
        }
        self.updates = 0  # particle updates: particles receiving new densities and forces
        self.trim = TrimPolicy()
        self.offs = self.nbr = self.coef = None  # neighbour lists and pair drag coefficients of the targets
        self.has_drag = self.two_species = False
        self.species_seen = None  # the species array that two_species was computed for
        self._rows_cache = None  # see all_rows
        self.blocks = BlockScheduler(self)
        extra = snap.extra or {}
        p = self.state.p
        if "h_guess" in extra and len(extra["h_guess"]) == p.n:
            p.h[:] = extra["h_guess"]
            vpred = np.asarray(extra["vel_pred"])
        else:
            vpred = p.vel
        on = ph.drag_attach > 0 and not ph.backreaction and ph.drag_scheme == "implicit" and p.count(DUST) > 0
        self.carriers = Carriers(self.state, self.c.box, on, extra)
        evaluate(self, vpred)

    # ---------------------------------------------------------------------------------------- state
    @property
    def p(self):
        """The particles (the state's; replaced by every re-sort and compaction)."""
        return self.state.p

    def take(self, rows: np.ndarray) -> None:
        """Keep the particles ``rows`` in every per-particle array (re-sort or compaction)."""
        self.state.take(rows)
        self.snap.particles = self.state.p

    def all_rows(self) -> np.ndarray:
        """np.arange(n), cached: callers must not write into it (not flagged read-only, which would make
        numba compile every kernel it reaches once more)."""
        if self._rows_cache is None or len(self._rows_cache) != self.state.n:
            self._rows_cache = np.arange(self.state.n, dtype=np.int64)
        return self._rows_cache

    def new_tree(self) -> Tree:
        """A tree of the current positions (the heap trimmed first where due: :class:`TrimPolicy`)."""
        self.trim.before_build(self.updates, self.state.n)
        return Tree(self.state.p.pos, self.state.p.h, self.c.box)

    def check_finite(self, where: str, targets=None, state_only: bool = False) -> None:
        """Stop the run, naming the first particle (of ``targets``, default all) with a non-finite value."""
        rows = self.all_rows() if targets is None else np.asarray(targets, dtype=np.int64)
        checks.check_finite(self.state.p, self.state.acc, rows, where, self.time, self.nstep, state_only)

    def update_attachment(self, targets: np.ndarray) -> None:
        """The carried grains after an evaluation of ``targets``: :meth:`dustsph.attach.Carriers.update`,
        with the gas's Courant limit at each grain (the step of its gas partners) as the grain's step."""
        if not self.carriers.on:
            return
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        lim = timestep.particle_timesteps(self, targets, gas_courant_at_dust=True)
        self.carriers.update(targets, lim, self.phys.drag_attach, self.offs, self.nbr)
        self.stats["attached"] = int(len(self.carriers.attached()))

    # ---------------------------------------------------------------------------------------- steps
    def particle_timesteps(self, rows: np.ndarray | None = None) -> np.ndarray:
        """Step limits of the particles ``rows`` (default all):
        :func:`dustsph.timestep.particle_timesteps`."""
        rows = np.arange(self.state.n, dtype=np.int64) if rows is None else np.asarray(rows, dtype=np.int64)
        return timestep.particle_timesteps(self, rows)

    def timestep(self) -> float:
        """The global step (BF05): the smallest particle limit; with block steps the cycle length, the
        largest dt_min 2^k not above the largest limit (at most 2^MAX_SPAN dt_min), anchored at the
        smallest step so that the particles with the smallest limit get exactly that step."""
        ph = self.phys
        if ph.dt_fixed > 0:
            return float(ph.dt_fixed)
        dt = self.particle_timesteps()
        if ph.time_stepping == "block":
            lo, hi = float(dt.min()), float(dt.max())
            k = min(int(math.floor(math.log2(hi / lo) + 1e-12)), MAX_SPAN) if hi > lo else 0
            return lo * 2.0**k
        return float(dt.min())

    def advance(self, dt: float) -> None:
        """One step of length dt: a global kick-drift-kick step, or with time_stepping = block a cycle of
        individual block steps that ends with every particle synchronised at t + dt."""
        if self.phys.time_stepping == "block":
            self.blocks.advance(dt)
        else:
            advance_global(self, dt)

    def ts_min(self) -> float:
        """Smallest effective stopping time 3 / trace over the dust particles."""
        return timestep.ts_min(self.state.trace, self.state.p.species)

    # ---------------------------------------------------------------------------------------- output
    def snapshot(self, config: dict) -> Snapshot:
        """The snapshot of the current state with ``config``, with the restart data (the h guesses,
        predicted velocities and carriers of the last full evaluation)."""
        s = self.snap
        p = self.state.p
        s.particles = p
        s.time = self.time
        s.step = self.nstep
        s.config = config
        # the file holds gas, then dust (io.write_snapshot): restart arrays in that order
        order = np.argsort(p.species, kind="stable")
        s.extra = {"h_guess": self.state.h_guess[order], "vel_pred": self.state.vel_pred[order]}
        s.extra.update(self.carriers.restart_data(order))
        if self.state.drag_uncovered is not None and len(self.state.drag_uncovered) == p.n:
            # for the run summary: the drag pairs the reconstruction's limiter leaves uncorrected
            s.extra["drag_uncovered"] = self.state.drag_uncovered[order]
        return s

    def diagnostics(self) -> dict:
        """Total momentum, angular momentum and the mass per species on particles."""
        p = self.state.p
        mom = (p.mass[:, None] * p.vel).sum(axis=0)
        ang = (p.mass[:, None] * np.cross(p.pos, p.vel)).sum(axis=0)
        return {"momentum": mom, "angular_momentum": ang, "mass": self.snap.species_mass()}
