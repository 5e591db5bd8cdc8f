"""The evaluation pipeline of a step: neighbours and h -> densities -> per-particle state -> forces -> drag.

For every particle (a full evaluation: the particles are first put in spatial order) or for the active
``targets`` of a block step (the other particles keep their h, densities and accelerations and enter the
sums with those values and their predicted velocities). Writes the state's arrays (:mod:`dustsph.state`),
the neighbour lists and the pair drag coefficients of the simulation, and counts the particle updates.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numba as nb
import numpy as np

from . import (
    jitcache,  # noqa: F401  (numba's cache saves locked)
    units,
)
from .checks import check_finite
from .density import SEARCH_FACTOR, HConvergenceError, compute_densities, neighbours_and_h, next_search_factor
from .drag import (
    REGIME_NAMES,
    apply_operator,
    drag_mode_code,
    kernel_sums,
    lambda_rho_code,
    pair_coefficients,
    reconstruction_code,
)
from .eos import eos_code, sound_speed_at
from .errors import SimulationError
from .forces import balsara_value, hydro_accel
from .kernel import drag_kernel_code, kernel_code, support
from .neighbours import spatial_order
from .particles import GAS

_NO_GRADIENTS = np.zeros((1, 9))  # the velocity gradients argument where the beta term is not reconstructed
_NO_FORCING = np.zeros((1, 3))  # the reconstruction forcing's arguments where the drag is not reconstructed
_NO_UNCOVERED = np.zeros(1)


@dataclass(frozen=True)
class Constants:
    """Derived constants of a run, in code units and integer codes for the compiled kernels."""

    box: np.ndarray  # periodic lengths (0: open axis)
    rho_int: float  # intrinsic grain density
    s_code: float  # grain radius (0: not set)
    lam_rho: float  # mean free path x gas density
    drag_mode: int
    drag_kernel: int
    kk: int  # SPH kernel family
    eos: int
    recon: int  # drag reconstruction: 0 none, 1 MC limiter, 2 unlimited

    @classmethod
    def of(cls, ph) -> "Constants":
        return cls(
            box=np.asarray(ph.box, dtype=np.float64),
            rho_int=units.gcc_to_code(ph.grain_density_gcc),
            s_code=units.cm_to_code(ph.grain_size_cm) if ph.grain_size_cm > 0 else 0.0,
            lam_rho=lambda_rho_code(ph.sigma_H2_cm2),
            drag_mode=drag_mode_code(ph.drag_mode),
            drag_kernel=drag_kernel_code(ph.drag_kernel),
            kk=kernel_code(ph.kernel),
            eos=eos_code(ph.eos),
            recon=reconstruction_code(ph.drag_reconstruction),
        )


@nb.njit(cache=True)
def _column_sums(a):
    """a.sum(axis=0) of an (n, m) integer array in one row-major pass (numpy's is strided)."""
    out = np.zeros(a.shape[1], np.int64)
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            out[k] += a[i, k]
    return out


@nb.njit(cache=True)
def _target_state(
    targets,
    species,
    h,
    pos,
    rho_gas,
    rho_dust,
    drho_dh,
    divv,
    curlv,
    gradh,
    switch,
    eos_kind,
    cs0,
    q,
    r0,
    rho_int,
    rho,
    omega,
    cs,
    pres,
    theta,
    fsw,
):
    """After the densities, per target in one pass: its own species' density, the grad-h factor
    Omega = 1 + h / (3 rho) d rho / dh (1 without grad-h terms), c_s, the gas pressure (0 for dust), the void
    fraction theta (gas: 1 - rho_dust / rho_int; dust: 1) and, with Balsara's switch,
    f = |div v| / (|div v| + |curl v| + 1e-4 c_s / h)."""
    for t in range(targets.shape[0]):
        i = targets[t]
        gas = species[i] == GAS
        rg = rho_gas[i]
        r = rg if gas else rho_dust[i]
        rho[i] = r
        omega[i] = 1.0 + h[i] / (3.0 * r) * drho_dh[i] if gradh else 1.0
        c = sound_speed_at(pos[i, 0], pos[i, 1], eos_kind, cs0, q, r0)
        cs[i] = c
        pres[i] = c * c * rg if gas else 0.0
        theta[i] = 1.0 - rho_dust[i] / rho_int if gas else 1.0
        if switch:
            fsw[i] = balsara_value(divv[i], curlv[i], c, h[i])


def _sort(sim, vpred: np.ndarray) -> np.ndarray:
    """Put the particles in spatial (Morton) order; returns vpred in the new order. Only at full
    evaluations, where every per-particle quantity but the state is recomputed."""
    p = sim.state.p
    perm = spatial_order(p.pos, p.ids)
    if np.array_equal(perm, np.arange(p.n)):
        return vpred
    sim.take(perm)
    return np.ascontiguousarray(vpred[perm])


def evaluate(sim, vpred: np.ndarray, targets: np.ndarray | None = None, tree=None) -> None:
    """Neighbours, h, densities, hydro accelerations (and explicit drag) at the current positions, for
    every particle (``targets`` None) or for the active ``targets`` only, the others entering with their
    last values and the predicted velocities ``vpred``; ``tree`` holds the current positions (a new one
    by default)."""
    s = sim.state
    ph = sim.phys
    c = sim.c
    full = targets is None
    if full:
        vpred = _sort(sim, vpred)
        n = s.n
        targets = np.arange(n, dtype=np.int64)
        s.h_guess = s.p.h.copy()
        s.vel_pred = np.array(vpred, dtype=np.float64, copy=True)
        s.acc = np.zeros((n, 3))
        s.vsig = np.zeros(n)
        s.fsw = np.ones(n)
        s.trace = np.zeros(n)
        s.kernel_sum = np.zeros(n)
        s.rho_gas_at = np.zeros(n)
        s.rho_dust_at = np.zeros(n)
    p = s.p
    n = p.n
    t0 = _time.perf_counter()
    if tree is None:
        tree = sim.new_tree()
    if full or s.h_factor is None or len(s.h_factor) != n:
        s.h_factor = np.full(n, SEARCH_FACTOR)
    h_before = p.h[targets]
    factor = s.h_factor[targets]
    try:
        sim.offs, sim.nbr = neighbours_and_h(
            tree,
            p.pos,
            p.h,
            c.box,
            targets,
            ph.hfact,
            ph.h_tol,
            kk=c.kk,
            factor=factor,
            species=p.species if ph.h_from == "species" else None,
        )
    except HConvergenceError as e:
        raise SimulationError(f"t={sim.time:.6g}: {e}") from None
    # next search: allow the growth of this step again (block steps: h changes more over long steps)
    next_search_factor(targets, p.h, h_before, s.h_factor, SEARCH_FACTOR)
    t1 = _time.perf_counter()
    per = c.box > 0
    if per.any():
        reach = support(c.kk) * float(p.h.max())
        if np.any(reach >= 0.5 * c.box[per]):
            raise SimulationError(
                f"t={sim.time:.6g}: kernel support {reach:.4g} reaches half the periodic box "
                f"{c.box.tolist()}: use a larger box (more particles across) or a smaller hfact"
            )
    switch = ph.av_switch == "balsara" and ph.av_beta > 0
    if s.drho_dh is None or len(s.drho_dh) != n:
        s.drho_dh, s.numden, s.divv, s.curlv = np.empty((4, n))
    if sim.species_seen is not p.species:  # the species change only where the arrays do
        sim.species_seen = p.species
        sim.two_species = bool(np.any(p.species != GAS)) and bool(np.any(p.species == GAS))
    # linearly exact velocity gradients (one per species, from the density pass) for the reconstructions:
    # the drag's (both fluids), the reconstructed beta term's and the noise viscosity's (the gas's)
    av_recon = ph.av_switch == "reconstructed" and ph.av_beta > 0
    grad = (c.recon > 0 and sim.two_species) or av_recon or ph.av_noise > 0
    if grad and (s.dvdx is None or len(s.dvdx) != n):
        s.dvdx = np.zeros((n, 9))
    compute_densities(
        p.pos,
        p.h,
        p.mass,
        p.species,
        c.box,
        targets,
        sim.offs,
        sim.nbr,
        c.kk,
        vel=vpred if switch or grad else None,
        vgrad=(s.divv, s.curlv) if switch else None,
        out=(s.rho_gas_at, s.rho_dust_at, s.numden, s.drho_dh),
        dvdx=s.dvdx if grad else None,
    )
    if full:  # every particle is a target: fresh arrays (the inactive ones keep theirs otherwise)
        s.omega_h, s.cs, s.pres, s.theta = (np.empty(n) for _ in range(4))
    _target_state(
        targets,
        p.species,
        p.h,
        p.pos,
        s.rho_gas_at,
        s.rho_dust_at,
        s.drho_dh,
        s.divv,
        s.curlv,
        bool(ph.gradh),
        switch,
        c.eos,
        float(ph.cs0),
        float(ph.q),
        float(ph.R0),
        c.rho_int,
        p.rho,
        s.omega_h,
        s.cs,
        s.pres,
        s.theta,
        s.fsw,
    )
    t3 = _time.perf_counter()
    hydro_accel(
        targets,
        sim.offs,
        sim.nbr,
        p.pos,
        vpred,
        p.mass,
        p.h,
        p.species,
        c.box,
        p.rho,
        s.pres,
        s.cs,
        s.theta,
        1.0 / c.rho_int,
        ph.zeta,
        ph.av_beta,
        bool(ph.av_all_pairs),
        bool(ph.gradh),
        s.omega_h,
        c.kk,
        s.acc,
        s.vsig,
        s.fsw,
        av_recon,
        float(ph.av_noise),
        s.dvdx if av_recon or ph.av_noise > 0 else _NO_GRADIENTS,
    )
    if ph.omega_z > 0:
        s.acc[targets, 2] -= ph.omega_z**2 * p.pos[targets, 2]
    t4 = _time.perf_counter()
    _drag_coefficients(sim, vpred, targets)
    t5 = _time.perf_counter()
    sim.updates += len(targets)
    sim.timers["neighbours+h"] += t1 - t0
    sim.timers["density"] += t3 - t1
    sim.timers["forces"] += t4 - t3
    sim.timers["drag"] += t5 - t4
    check_finite(p, s.acc, targets, "evaluation", sim.time, sim.nstep)


def _drag_coefficients(sim, vpred, targets) -> None:
    """The pair drag coefficients of the targets' lists (and the explicit drag acceleration), the drag
    regimes counted on the dust side; nothing where only one species is present."""
    s = sim.state
    p = s.p
    ph = sim.phys
    c = sim.c
    sim.has_drag = sim.two_species
    sim.coef = None
    if not sim.has_drag:
        return
    sim.coef = np.empty(len(sim.nbr))  # pair_coefficients writes every entry
    if c.recon > 0 and (s.drag_recon is None or len(s.drag_recon) != p.n):
        s.drag_recon = np.zeros((p.n, 3))  # the reconstruction forcing, summed by pair_coefficients
        s.drag_uncovered = np.zeros(p.n)
    regimes = np.zeros((len(targets), len(REGIME_NAMES)), np.int64)
    norm = np.full(1, -1.0)
    if ph.drag_normalise:
        if ph.backreaction:  # the pairs need both sides' sums: a pass of their own first
            kernel_sums(
                targets,
                sim.offs,
                sim.nbr,
                p.pos,
                p.mass,
                p.h,
                p.species,
                c.box,
                p.rho,
                c.drag_kernel,
                c.kk,
                s.kernel_sum,
            )
        norm = s.kernel_sum
    pair_coefficients(
        targets,
        sim.offs,
        sim.nbr,
        p.pos,
        vpred,
        p.mass,
        p.h,
        p.species,
        c.box,
        p.rho,
        s.cs,
        c.drag_mode,
        c.s_code,
        c.rho_int,
        c.lam_rho,
        ph.drag_K,
        ph.drag_ts,
        c.drag_kernel,
        c.kk,
        bool(ph.backreaction),
        norm,
        sim.coef,
        regimes,
        s.trace,
        bool(ph.drag_normalise) and not ph.backreaction,
        s.dvdx if c.recon > 0 else _NO_GRADIENTS,
        c.recon,
        s.drag_recon if c.recon > 0 else _NO_FORCING,
        s.drag_uncovered if c.recon > 0 else _NO_UNCOVERED,
    )
    sim.last_regimes = _column_sums(regimes)
    sim.regime_counts += sim.last_regimes
    if ph.drag_scheme == "explicit":
        lv = np.zeros((p.n, 3))
        apply_operator(targets, sim.offs, sim.nbr, p.pos, c.box, sim.coef, vpred, lv)
        s.acc[targets] -= lv[targets]
        if c.recon > 0:
            s.acc[targets] += s.drag_recon[targets]
