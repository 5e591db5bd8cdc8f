"""Step limits (BF05 section 3.4; PHYSICS.md section 4), per particle, in one compiled pass:

- Courant with viscosity: courant h / (c + 0.6 ((zeta + courant_noise a_n) c + beta mu_max)) (BF05:
  courant = 0.4, no a_n) for gas; for dust, which feels no viscosity, the same without the viscous terms,
  courant h / c;
- force: force_factor sqrt(h / |a|);
- explicit drag only: explicit_drag_factor t_s (t_s = 3 / trace of the pair coefficients; half of that
  with backreaction); the implicit drag sets no limit;
- orbit (``dt_orbit`` > 0): dt_orbit / Omega(r) where hydro or drag kicks perturb the orbit (gas, or
  dust with drag partners: a free grain follows its exact Kepler orbit);
- ``dt_max``.

A NaN input gives a NaN limit (min propagates NaN as np.minimum), and a limit that is NaN or not positive
stops the run naming the particle. The implicit drag substeps of a kick follow from the same t_s.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)
from .errors import SimulationError
from .particles import DUST, GAS


@nb.njit(cache=True, error_model="numpy")
def _step_limits(
    rows,
    cs,
    vsig,
    h,
    acc,
    trace,
    pos,
    species,
    courant,
    zeta,
    beta,
    force_factor,
    drag3,
    drag_fac,
    dt_orbit,
    m_star,
    dt_max,
    dust_courant,
    out,
):
    """Step limit of each of ``rows`` (module docstring): drag3 = 3 explicit_drag_factor (0: no drag
    limit), drag_fac 2 with backreaction; dt_orbit > 0 and dt_max > 0 switch those limits on; without
    ``dust_courant`` a grain's Courant limit is the gas's at its place, viscous terms included (the
    attachment criterion)."""
    for t in range(rows.shape[0]):
        i = rows[t]
        c = cs[i]
        if species[i] == GAS:
            dt = courant * (h[i] / (c + 0.6 * (zeta * c + beta * vsig[i])))
        elif not dust_courant:  # the gas's limit at the grain (without its own beta term)
            dt = courant * (h[i] / (c + 0.6 * (zeta * c)))
        else:  # dust: BF05's limit without the viscous term, which dust does not feel
            dt = courant * (h[i] / c)
        a = np.sqrt(acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1] + acc[i, 2] * acc[i, 2])
        if a > 0.0 or a != a:
            x = force_factor * np.sqrt(h[i] / a)
            if x < dt or x != x:  # min, NaN-propagating as np.minimum
                dt = x
        tr = trace[i]
        if drag3 > 0.0 and (tr > 0.0 or tr != tr):
            x = drag3 / (drag_fac * tr)
            if x < dt or x != x:  # min, NaN-propagating as np.minimum
                dt = x
        if dt_orbit > 0.0 and (species[i] == GAS or tr > 0.0):
            r = np.sqrt(pos[i, 0] * pos[i, 0] + pos[i, 1] * pos[i, 1] + pos[i, 2] * pos[i, 2])
            x = dt_orbit * np.sqrt(r * r * r / m_star)
            if x < dt or x != x:  # min, NaN-propagating as np.minimum
                dt = x
        if dt_max > 0.0 and dt_max < dt:
            dt = dt_max
        out[t] = dt


@nb.njit(cache=True)
def _first_not_positive(a):
    """Index of the first entry that is not > 0 (NaN included), -1 if none."""
    for i in range(a.shape[0]):
        if not a[i] > 0:
            return i
    return -1


def particle_timesteps(sim, rows: np.ndarray, gas_courant_at_dust: bool = False) -> np.ndarray:
    """Step limits of the particles ``rows`` of a :class:`~dustsph.simulation.Simulation` (module
    docstring); stops the run where a limit is not a finite positive number. With
    ``gas_courant_at_dust`` a grain's Courant limit is the gas's at its place: the step its gas partners
    take, which the attachment of strongly coupled grains compares t_s with."""
    ph = sim.phys
    s = sim.state
    p = s.p
    if ph.dt_fixed > 0:
        return np.full(len(rows), float(ph.dt_fixed))
    explicit = sim.has_drag and ph.drag_scheme == "explicit"
    orbit = float(ph.dt_orbit) if ph.gravity and ph.dt_orbit > 0 else 0.0
    out = np.empty(len(rows))
    _step_limits(
        rows,
        s.cs,
        s.vsig,
        p.h,
        s.acc,
        s.trace,
        p.pos,
        p.species,
        float(ph.courant),
        float(ph.zeta) + float(ph.courant_noise) * float(ph.av_noise),  # the noise term's linear signal speed
        float(ph.av_beta),
        float(ph.force_factor),
        float(ph.explicit_drag_factor) * 3.0 if explicit else 0.0,
        2.0 if ph.backreaction else 1.0,
        orbit,
        float(ph.M_star),
        float(ph.dt_max),
        not gas_courant_at_dust,
        out,
    )
    b = _first_not_positive(out)  # NaN or not positive: no bin could hold it
    if b >= 0:
        i = rows[b]
        raise SimulationError(
            f"t={sim.time:.6g}: step limit {out[b]:.6g} of particle id "
            f"{int(p.ids[i])} (h {p.h[i]:.6g}, c_s {s.cs[i]:.6g}, |a| "
            f"{np.linalg.norm(s.acc[i]):.6g}); {int(np.sum(~(out > 0)))} particle(s) without "
            f"a finite positive step"
        )
    return out


@nb.njit(cache=True, error_model="numpy")
def _drag_substep_counts(targets, trace, tau, factor, nmax, out):
    """Implicit drag substeps of each target: ceil(tau / (factor t_s)), t_s = 3 / trace, within [1, nmax]
    (1 without drag partners). A ratio within 1e-9 above an integer counts as that integer, so that grains
    whose t_s differ by round-off (a lattice) take the same number of substeps."""
    for t in range(targets.shape[0]):
        tr = trace[targets[t]]
        n = 1.0
        if tr > 0.0:
            n = np.ceil(tau[t] / (factor * (3.0 / tr)) * (1.0 - 1e-9))  # a ratio at an integer stays there
            if n != n:
                n = 1.0
            n = min(max(n, 1.0), nmax)
        out[t] = int(n)


def drag_substeps(ph, trace, targets: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Implicit drag substeps of each target over its kick tau[t] (``drag_substeps`` > 0: that number)."""
    if int(ph.drag_substeps) > 0:
        return np.full(len(targets), int(ph.drag_substeps), np.int64)
    n = np.empty(len(targets), np.int64)
    _drag_substep_counts(
        targets,
        trace,
        np.ascontiguousarray(tau, dtype=np.float64),
        float(ph.drag_substep_factor),
        float(ph.drag_max_substeps),
        n,
    )
    return n


def ts_min(trace, species, rows: np.ndarray | None = None) -> float:
    """Smallest effective stopping time 3 / trace over the dust particles (among ``rows``)."""
    tr = trace if rows is None else trace[rows]
    tr = tr[(species if rows is None else species[rows]) == DUST]
    tr = tr[tr > 0]
    return 3.0 / float(tr.max()) if len(tr) else float("inf")
