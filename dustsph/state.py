"""The per-particle state of a run: the particles and every array derived from them, kept aligned.

:class:`State` holds the :class:`~dustsph.particles.Particles` and, in ``__slots__``, every other array with
one entry per particle (so none can be added without being listed: an unlisted attribute is an error).
:meth:`State.take` reorders or compacts all of them at once, for the spatial re-sort and for the removal
of accreted or escaped particles; arrays of row indices (``ROW_FIELDS``: a grain's carrier) are remapped to
the new rows. Arrays that are None (not used by the run, or not yet computed) stay None.
"""

from __future__ import annotations

import numpy as np

from .particles import Particles

#: per-particle arrays (float64 unless noted), by what writes them:
EVALUATION = (
    "acc",  # (n, 3) hydro (+ explicit drag) acceleration at the last evaluation
    "vsig",  # largest viscous signal term |f mu| over the particle's pairs (step limit)
    "fsw",  # Balsara switch value (1 without a switch)
    "trace",  # sum of the particle's pair drag coefficients (3 / t_s)
    "kernel_sum",  # drag kernel sum S_i of the normalisation
    "rho_gas_at",  # gas density at the particle (both species)
    "rho_dust_at",  # dust density at the particle (both species)
    "drho_dh",  # d rho_own / dh
    "numden",  # number density of all species
    "divv",  # div v (gas), for the switch
    "curlv",  # |curl v| (gas), for the switch
    "omega_h",  # grad-h factor 1 + h / (3 rho) d rho / dh
    "cs",  # sound speed
    "pres",  # gas pressure (0 for dust)
    "theta",  # void fraction (gas: 1 - rho_dust / rho_int; dust: 1)
    "h_factor",  # search widening of the particle's next evaluation
    "dvdx",  # (n, 9) velocity gradient of the particle's own species, d v_a / d x_b at [3 a + b]
    "drag_recon",  # (n, 3) drag forcing of the velocity reconstruction (held over the kicks)
    "drag_uncovered",  # fraction of the particle's drag pairs the reconstruction's limiter leaves uncorrected
    "h_guess",  # h at the last full evaluation (restart data)
    "vel_pred",  # (n, 3) the predicted velocities of the last full evaluation (restart data)
)
BLOCK = ("bins", "tick0", "tick1")  # int64 block-step bin and the ticks of the current step (blocksteps)
CARRIED = ("delta", "w")  # (n, 3) offset from the carrier and terminal drift of a carried grain (attach)
ROW_FIELDS = ("carrier_row",)  # int64 row of the grain's carrier, -1: free (attach); remapped by take
FIELDS = EVALUATION + BLOCK + CARRIED + ROW_FIELDS
if len(set(FIELDS)) != len(FIELDS):  # a field listed twice would be re-sorted twice by take
    _twice = sorted({f for f in FIELDS if FIELDS.count(f) > 1})
    raise ImportError(f"dustsph.state.FIELDS lists a field twice: {_twice}")


class State:
    """The particles ``p`` and every per-particle array of a run (``FIELDS``), aligned row by row.

    ``generation`` counts the calls of :meth:`take`: caches of row sets compare it to know that the rows
    changed."""

    __slots__ = ("p", "generation") + FIELDS

    def __init__(self, p: Particles):
        self.p = p
        self.generation = 0
        for name in FIELDS:
            setattr(self, name, None)

    @property
    def n(self) -> int:
        return self.p.n

    def take(self, rows: np.ndarray) -> None:
        """Keep the particles ``rows`` (an index array, in their new order) in every array: a
        permutation re-sorts, a subset compacts. Row-index arrays are remapped (-1 where the row is gone)."""
        n_old = self.p.n
        rows = np.asarray(rows, dtype=np.int64)
        self.p = self.p.select(rows)
        for name in EVALUATION + BLOCK + CARRIED:
            arr = getattr(self, name)
            if arr is not None:
                if len(arr) != n_old:
                    raise RuntimeError(f"state array {name!r} has {len(arr)} rows, the particles {n_old}")
                setattr(self, name, arr.take(rows, axis=0))
        if any(getattr(self, name) is not None for name in ROW_FIELDS):
            new = np.full(n_old + 1, -1, np.int64)  # old row -> new row (-1: gone; index -1 -> -1)
            new[rows] = np.arange(len(rows))
            for name in ROW_FIELDS:
                arr = getattr(self, name)
                if arr is not None:
                    setattr(self, name, new[arr[rows]])
        self.generation += 1
