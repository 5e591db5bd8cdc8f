"""Gas-dust drag: regimes, stopping times, pairwise SPH drag, explicit and implicit updates.

References: BF05 eqs. (3)-(7), (13), (16), (19), Appendix A; Monaghan & Kocharyan (1995); Laibe & Price (2012,
MNRAS 420, 2345) for the drag kernel and the normalisation; Monaghan (1997) for pairwise implicit drag.

Regimes (BF05 section 2, chosen per pair from the mean free path lambda = m_H2 / (sigma_H2 rho_gas)):
Epstein if s < 9 lambda / 4:  t_s = s rho_int / (rho_g c_s)                       (eq. 7, 19)
Stokes, Re = 4 s v / (lambda c_s) (v = |v_d - v_g|):
  Re < 1:        F_D = 24 Re^-1 F  ->  t_s = 4 rho_int s^2 / (9 lambda rho_g c_s)   (continuous at s = 9
  lambda/4) 1 < Re < 800:  F_D = 24 Re^-0.6 F -> t_s = rho_int s Re^0.6 / (9 rho_g v)
  Re > 800:      F_D = 0.44 F       -> t_s = 8 rho_int s / (1.32 rho_g v)          (F = pi s^2 rho_g v^2 / 2)
The drag coefficient of a pair (dust d, gas g) is K = rho_d / t_s (rho_d, rho_g the particles' own-species
densities), or K constant, or rho_d / t_s with t_s constant (test modes).

Pairwise SPH drag (BF05 13, 16) with sigma = D = 3 (not BF05's 1/D; PHYSICS.md section 3):
  dv_i/dt = -sum_j c_ij (v_ij . rhat_ij) rhat_ij,
  c_ij = 3 m_j K_ij / (rho_i rho_j) Dbar_ij r^2 / (r^2 + eta^2 hbar^2),
with Dbar the average of the drag kernels with h_i and h_j (double hump by default, W as BF05 optional).
c_ij / m_j is symmetric, so with backreaction every pair exchanges equal and opposite momentum.

Normalisation (``drag_normalise``, default on; our addition): on a lattice the discrete sum gives a uniform
mixture the rate S / t_s with S = sum_j (m_j/rho_j) D_ij != 1 (measured: W 0.65 and double hump 0.97 with dust
on top of gas, 0.995 and 1.008 body-centred). Dividing each pair coefficient by (S_i + S_j) / 2 keeps the pair
symmetry (momentum conservation) and makes the rate exact for any isotropic arrangement. Without backreaction
only the dust rows are used and each is divided by its own S_i: the dust rate is then exact also where the
dust is sparse (tracers), where S_gas (a sum over few dust neighbours) is far from 1.

Reconstruction (``drag_reconstruction``, Price & Laibe 2020): the pair's relative velocity along r_ij is taken
between both velocities carried to the pair's barycentre with their species' velocity gradients (from the
density pass), (v_i* - v_j*).rhat = (v_i - v_j).rhat - s_ij, s_ij the van Leer MC limit of the projected
slopes rhat.(grad v_i) r_ij and rhat.(grad v_j) r_ij (:func:`reconstructed_slope`). Without it the pair drag
damps the shear across the ~h between the two particles as relative motion: overdamped where h > c_s t_s
(Laibe & Price 2012). The slopes are held over a kick, so the drag is the operator L below plus the forcing
+c_ij s_ij rhat (summed in :func:`pair_coefficients`), equal and opposite pair by pair (s_ji = s_ij).

Implicit scheme: backward Euler of this pairwise operator with the other accelerations a in the forcing,
(I + dt L) v1 = v0 + dt a. Without backreaction the gas velocities are given and each dust particle solves
its own 3x3 system exactly. With backreaction the coupled system, scaled to (m / dt + m L) v1 = (m / dt) v*
(symmetric positive definite), is solved by conjugate gradients, and the final update is applied pair by
pair, v_i = v*_i - dt (L v1)_i, so momentum is conserved to round-off whatever the solver tolerance (the
pair-by-pair form of BF05 A.14-A.15). Backward Euler is unconditionally stable, never overshoots (the relative
velocity keeps its sign), is first order in dt and gives the exact terminal velocity dv = t_s (a_d - a_g) for
t_s << dt, which the split scheme of BF05 A.16 (drag after the kick) does not. Substeps: ceil(dt / (f
t_s,min)) (config), as BF05 3.4.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import (
    jitcache,  # noqa: F401  (numba's cache saves locked)
    units,
)
from .kernel import drag_kernel_k, drag_kernel_select
from .neighbours import CHUNKS, separation
from .particles import DUST

DRAG_MODES = {"physical": 0, "constant-K": 1, "constant-ts": 2}
REGIME_NAMES = ("epstein", "stokes_re<1", "stokes_1<re<800", "stokes_re>800")
ETA2 = 1e-3


def drag_mode_code(name: str) -> int:
    try:
        return DRAG_MODES[name]
    except KeyError:
        raise ValueError(f"drag mode {name!r} unknown; allowed: {', '.join(DRAG_MODES)}") from None


def lambda_rho_code(sigma_h2_cm2: float) -> float:
    """lambda * rho_gas = m_H2 / sigma_H2 in code units (mass per area)."""
    return (units.M_H2_G / sigma_h2_cm2) / (units.UMASS_G / units.UDIST_CM**2)


@nb.njit(cache=True, inline="always")
def stopping_time(s, rho_int, rho_g, cs, dv, lam_rho):
    """Stopping time (code units) and regime code of a grain of radius s in gas of density rho_g."""
    lam = lam_rho / rho_g
    if s < 2.25 * lam:
        return s * rho_int / (rho_g * cs), 0
    re = 4.0 * s * dv / (lam * cs)
    if re < 1.0:
        return 4.0 * rho_int * s * s / (9.0 * lam * rho_g * cs), 1
    if re < 800.0:
        return rho_int * s * re**0.6 / (9.0 * rho_g * dv), 2
    return 8.0 * rho_int * s / (1.32 * rho_g * dv), 3


@nb.njit(cache=True, inline="always")
def drag_pair_shape(r, r2, hi, hj, kernel_kind, kk):
    """(Dbar_ij, r^2 + eta^2 hbar^2): the mean of the pair's drag kernels with h_i and h_j and the softened
    r^2 of :func:`drag_pair_weight`, computed once where a pair needs several weights."""
    hbar = 0.5 * (hi + hj)
    dbar = 0.5 * (drag_kernel_k(r, hi, kernel_kind, kk) + drag_kernel_k(r, hj, kernel_kind, kk))
    return dbar, r2 + ETA2 * hbar * hbar


@nb.njit(cache=True, inline="always")
def _shapes_loop(r2, hj, m, hi, kernel_kind, kk, out):
    for k in range(m):
        r = np.sqrt(r2[k])
        h = hj[k]
        hbar = 0.5 * (hi + h)
        out[0, k] = 0.5 * (
            drag_kernel_select(r, hi, kernel_kind, kk) + drag_kernel_select(r, h, kernel_kind, kk)
        )
        out[1, k] = r2[k] + ETA2 * hbar * hbar
        out[2, k] = r


@nb.njit(cache=True, inline="always")
def pair_shapes(r2, hj, m, hi, kernel_kind, kk, out):
    """:func:`drag_pair_shape` of the pairs k < m (distances sqrt(r2[k]), h_j = hj[k]) into out[0, k] and
    out[1, k], and r into out[2, k]: the same values, from a loop without branches, one per kernel family."""
    if kk == 0:
        _shapes_loop(r2, hj, m, hi, kernel_kind, 0, out)
    else:
        _shapes_loop(r2, hj, m, hi, kernel_kind, 1, out)


@nb.njit(cache=True, inline="always")
def drag_pair_weight(pref, r, r2, hi, hj, kernel_kind, kk):
    """pref x Dbar_ij r^2 / (r^2 + eta^2 hbar^2), Dbar the mean of the pair's drag kernels with h_i and h_j:
    the one weight of every drag sum (the pair coefficients and their normalisation); symmetric in i, j."""
    dbar, den = drag_pair_shape(r, r2, hi, hj, kernel_kind, kk)
    return pref * dbar * r2 / den


@nb.njit(cache=True, inline="always")
def pair_drag_coefficient(d, g, vel, rho_own, cs, mode, s, rho_int, lam_rho, k_const, ts_const):
    """The drag coefficient K = rho_d / t_s of the dust-gas pair (d, g) in the drag ``mode`` (0 physical:
    the regime of BF05 section 2 from the pair's relative speed and mean sound speed; 1 constant K; 2
    constant t_s), and the regime code (-1 in the test modes)."""
    if mode == 1:
        return k_const, -1
    if mode == 2:
        return rho_own[d] / ts_const, -1
    dvx = vel[d, 0] - vel[g, 0]
    dvy = vel[d, 1] - vel[g, 1]
    dvz = vel[d, 2] - vel[g, 2]
    dv = np.sqrt(dvx * dvx + dvy * dvy + dvz * dvz)
    ts, reg = stopping_time(s, rho_int, rho_own[g], 0.5 * (cs[d] + cs[g]), dv, lam_rho)
    return rho_own[d] / ts, reg


@nb.njit(cache=True, inline="always")
def drag_pair(
    i,
    j,
    r2,
    dbar,
    den,
    vel,
    mass,
    species,
    rho_own,
    cs,
    mode,
    s,
    rho_int,
    lam_rho,
    k_const,
    ts_const,
):
    """(c_ij, regime) of a pair of different species, (dbar, den) its :func:`drag_pair_shape`:
    c_ij = 3 m_j K_ij / (rho_d rho_g) Dbar_ij r^2 / (r^2 + eta^2 hbar^2) before any normalisation (c_ij / m_j
    is symmetric, so with backreaction the pair exchanges equal and opposite momentum)."""
    d = i if species[i] == DUST else j
    g = j if species[i] == DUST else i
    kcoef, reg = pair_drag_coefficient(d, g, vel, rho_own, cs, mode, s, rho_int, lam_rho, k_const, ts_const)
    return 3.0 * mass[j] * kcoef / (rho_own[d] * rho_own[g]) * dbar * r2 / den, reg


@nb.njit(cache=True, parallel=True)
def kernel_sums(targets, offs, nbr, pos, mass, h, species, box, rho_own, kernel_kind, kk, out):
    """S_i = sum_j (m_j / rho_j) Dbar_ij r^2 / (r^2 + eta^2 hbar^2) over the other species: the drag rate of a
    uniform isotropic mixture is S_i / t_s, so dividing c_ij by (S_i + S_j) / 2 makes it exact."""
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        si = species[i]
        acc = 0.0
        for k in range(offs[t], offs[t + 1]):
            j = nbr[k]
            if species[j] == si:
                continue
            dx, dy, dz, r2 = separation(pos, i, j, box)
            if r2 == 0.0:
                continue
            acc += drag_pair_weight(mass[j] / rho_own[j], np.sqrt(r2), r2, h[i], h[j], kernel_kind, kk)
        out[i] = acc


@nb.njit(cache=True, parallel=True)
def pair_coefficients(
    targets,
    offs,
    nbr,
    pos,
    vel,
    mass,
    h,
    species,
    box,
    rho_own,
    cs,
    mode,
    s,
    rho_int,
    lam_rho,
    k_const,
    ts_const,
    kernel_kind,
    kk,
    backreaction,
    norm,
    coef,
    regimes,
    trace,
    own_norm,
    dvdx,
    limiter,
    frec,
    uncovered,
):
    """Drag coefficients c_ij for every CSR entry; regime counts (dust side) and trace(M_i) = sum_j c_ij.

    ``norm`` holds the kernel sums S_i (:func:`kernel_sums`) to normalise by, or [-1] for none. With
    ``own_norm`` (no backreaction only: each dust row is divided by its own S_i) the sums are computed here,
    in the same loop and order as :func:`kernel_sums` (bitwise the same coefficients, one pass fewer), and
    written into ``norm`` at the dust targets.

    With ``limiter`` > 0 (:func:`reconstruction_code`) the same loop sums the forcing of the drag
    reconstruction into ``frec``: the pair drag with reconstructed velocities, -c_ij ((v_i - v_j).rhat - s_ij)
    rhat, is the operator L of the implicit scheme plus the forcing +c_ij s_ij rhat (evaluated once per step
    and held over the kicks). s_ji = s_ij and m_i c_ij = m_j c_ji, so with backreaction the forcing is equal
    and opposite pair by pair. ``uncovered``: the fraction of the target's drag pairs whose slopes differ in
    sign, left uncorrected by the limiter (0 without pairs)."""
    inline = own_norm and not backreaction
    nt = targets.shape[0]
    longest = 0
    for t in range(nt):
        longest = max(longest, offs[t + 1] - offs[t])
    nchunk = min(nt, CHUNKS)
    for ch in nb.prange(nchunk):
        # per chunk of targets: a target's drag pairs gathered, their kernel shapes in one loop without
        # branches, then each pair's coefficient and the sums in list order
        at = np.empty(longest, np.int64)  # list entry of each gathered pair
        d = np.empty((4, longest))
        hj = np.empty(longest)
        sh = np.empty((3, longest))  # Dbar, r^2 + eta^2 hbar^2, r
        for t in range(ch * nt // nchunk, (ch + 1) * nt // nchunk):
            i = targets[t]
            si = species[i]
            m = 0
            for k in range(offs[t], offs[t + 1]):
                coef[k] = 0.0
            if si == DUST or backreaction:
                for k in range(offs[t], offs[t + 1]):  # each pair written, kept by advancing m (no branch)
                    j = nbr[k]
                    dx, dy, dz, r2 = separation(pos, i, j, box)
                    at[m] = k
                    d[0, m] = dx
                    d[1, m] = dy
                    d[2, m] = dz
                    d[3, m] = r2
                    hj[m] = h[j]
                    m += (species[j] != si) & (r2 != 0.0)
            pair_shapes(d[3], hj, m, h[i], kernel_kind, kk, sh)
            tr = 0.0
            ssum = 0.0
            fx = 0.0
            fy = 0.0
            fz = 0.0
            npair = 0
            nun = 0
            for q in range(m):
                k = at[q]
                j = nbr[k]
                r2 = d[3, q]
                dbar = sh[0, q]
                den = sh[1, q]
                c, reg = drag_pair(
                    i,
                    j,
                    r2,
                    dbar,
                    den,
                    vel,
                    mass,
                    species,
                    rho_own,
                    cs,
                    mode,
                    s,
                    rho_int,
                    lam_rho,
                    k_const,
                    ts_const,
                )
                if si == DUST and reg >= 0:
                    regimes[t, reg] += 1
                if inline:  # the pair's weight in S_i, with the kernels evaluated once
                    ssum += mass[j] / rho_own[j] * dbar * r2 / den
                elif norm[0] >= 0.0:
                    # backreaction: the symmetric mean keeps momentum exact; else the dust's own sum
                    c /= 0.5 * (norm[i] + norm[j]) if backreaction else norm[i]
                coef[k] = c
                tr += c
                if limiter > 0 and c != 0.0:
                    dx = d[0, q]
                    dy = d[1, q]
                    dz = d[2, q]
                    r = sh[2, q]
                    sl, opposite = reconstructed_slope(dvdx, i, j, dx, dy, dz, r, limiter)
                    npair += 1
                    if opposite and limiter == 1:
                        nun += 1
                    f = c * sl / r
                    fx += f * dx
                    fy += f * dy
                    fz += f * dz
            if inline and si == DUST:
                norm[i] = ssum
                tr = 0.0
                for q in range(m):
                    k = at[q]
                    if coef[k] != 0.0:
                        coef[k] /= ssum
                        tr += coef[k]
                if npair:
                    fx /= ssum
                    fy /= ssum
                    fz /= ssum
            trace[i] = tr
            if limiter > 0:
                frec[i, 0] = fx
                frec[i, 1] = fy
                frec[i, 2] = fz
                uncovered[i] = nun / npair if npair else 0.0


RECONSTRUCTIONS = {"none": 0, "mc": 1, "unlimited": 2}


def reconstruction_code(name: str) -> int:
    """Integer code of a drag reconstruction by name; raises ValueError naming the choices."""
    try:
        return RECONSTRUCTIONS[name]
    except KeyError:
        raise ValueError(
            f"drag_reconstruction {name!r} unknown; allowed: {', '.join(RECONSTRUCTIONS)}"
        ) from None


@nb.njit(cache=True, inline="always")
def mc_slope(sl, sr):
    """van Leer's monotonised central limiter of two slopes: 0 where they differ in sign (or one is 0), else
    their mean, bounded by twice the smaller in size."""
    if sl * sr > 0.0:
        s = min(abs(0.5 * (sl + sr)), 2.0 * abs(sl), 2.0 * abs(sr))
        return s if sl > 0.0 else -s
    return 0.0


@nb.njit(cache=True, inline="always")
def projected_slope(dvdx, i, dx, dy, dz, ux, uy, uz):
    """u . (grad v_i) r: the change of particle i's velocity component along the unit vector u over the
    separation r = (dx, dy, dz) (dvdx[i, 3 a + b] = d v_a / d x_b)."""
    return (
        ux * (dvdx[i, 0] * dx + dvdx[i, 1] * dy + dvdx[i, 2] * dz)
        + uy * (dvdx[i, 3] * dx + dvdx[i, 4] * dy + dvdx[i, 5] * dz)
        + uz * (dvdx[i, 6] * dx + dvdx[i, 7] * dy + dvdx[i, 8] * dz)
    )


@nb.njit(cache=True, inline="always")
def reconstructed_slope(dvdx, i, j, dx, dy, dz, r, limiter):
    """The slope s_ij that the reconstruction of both velocities to the pair's barycentre removes from the
    projected relative velocity, (v_i* - v_j*).rhat = (v_i - v_j).rhat - s_ij (Price & Laibe 2020):
    limiter 1 van Leer MC of the two projected slopes, 2 their mean (no limiter; for tests). Returns
    (s_ij, whether the two slopes differ in sign). Symmetric in i and j."""
    ux = dx / r
    uy = dy / r
    uz = dz / r
    sl = projected_slope(dvdx, i, dx, dy, dz, ux, uy, uz)
    sr = projected_slope(dvdx, j, dx, dy, dz, ux, uy, uz)
    if limiter == 1:
        return mc_slope(sl, sr), sl * sr < 0.0
    return 0.5 * (sl + sr), sl * sr < 0.0


@nb.njit(cache=True, parallel=True)
def apply_operator(targets, offs, nbr, pos, box, coef, u, out):
    """out_i = (L u)_i = sum_j c_ij rhat rhat . (u_i - u_j)."""
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        ox = 0.0
        oy = 0.0
        oz = 0.0
        for k in range(offs[t], offs[t + 1]):
            c = coef[k]
            if c == 0.0:
                continue
            j = nbr[k]
            dx, dy, dz, r2 = separation(pos, i, j, box)
            proj = c * ((u[i, 0] - u[j, 0]) * dx + (u[i, 1] - u[j, 1]) * dy + (u[i, 2] - u[j, 2]) * dz) / r2
            ox += proj * dx
            oy += proj * dy
            oz += proj * dz
        out[i, 0] = ox
        out[i, 1] = oy
        out[i, 2] = oz


@nb.njit(cache=True, parallel=True)
def implicit_dust(
    targets, rows, offs, nbr, pos, box, coef, vel, vbase, shift, acc, tau, nsub, vout, recon, frec
):
    """Backward-Euler drag for the ``targets`` (dust; for gas, whose rows hold no drag without backreaction,
    a plain kick) with given gas velocities, over nsub[t] substeps of tau[t] / nsub[t]. ``rows[t]`` is the
    target's row in the CSR lists. With ``recon`` the target's forcing includes the reconstruction forcing
    ``frec`` (:func:`pair_coefficients`, fixed over the kick). During the kick a partner's velocity
    moves as
    vbase_j - shift[t] a_j + s a_j (s from 0 to tau[t]): vbase = vel, shift = 0 for a global step; with
    block steps vbase is the partners' predicted velocity at the current time and shift = tau for the
    closing half kick (the partner's velocity then reaches its value at the current time at the end)."""
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        row = rows[t]
        dt = tau[t] / nsub[t]
        m00 = 0.0
        m01 = 0.0
        m02 = 0.0
        m11 = 0.0
        m12 = 0.0
        m22 = 0.0
        b0x = b0y = b0z = 0.0  # scalars: no allocation per target
        bax = bay = baz = 0.0
        for k in range(offs[row], offs[row + 1]):
            c = coef[k]
            if c == 0.0:
                continue
            j = nbr[k]
            dx, dy, dz, r2 = separation(pos, i, j, box)
            cx = c * dx / r2
            cy = c * dy / r2
            cz = c * dz / r2
            m00 += cx * dx
            m01 += cx * dy
            m02 += cx * dz
            m11 += cy * dy
            m12 += cy * dz
            m22 += cz * dz
            sh = shift[t]
            pv = (
                (vbase[j, 0] - sh * acc[j, 0]) * dx
                + (vbase[j, 1] - sh * acc[j, 1]) * dy
                + (vbase[j, 2] - sh * acc[j, 2]) * dz
            )
            pa = acc[j, 0] * dx + acc[j, 1] * dy + acc[j, 2] * dz
            b0x += cx * pv
            b0y += cy * pv
            b0z += cz * pv
            bax += cx * pa
            bay += cy * pa
            baz += cz * pa
        v0 = vel[i, 0]
        v1 = vel[i, 1]
        v2 = vel[i, 2]
        # A = I + dt M (symmetric positive definite): inverse by cofactors
        a00 = 1.0 + dt * m00
        a11 = 1.0 + dt * m11
        a22 = 1.0 + dt * m22
        a01 = dt * m01
        a02 = dt * m02
        a12 = dt * m12
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        ax = acc[i, 0] + frec[i, 0] if recon else acc[i, 0]
        ay = acc[i, 1] + frec[i, 1] if recon else acc[i, 1]
        az = acc[i, 2] + frec[i, 2] if recon else acc[i, 2]
        for sub in range(nsub[t]):
            f = (sub + 1) * dt
            r0 = v0 + dt * ax + dt * (b0x + f * bax)
            r1 = v1 + dt * ay + dt * (b0y + f * bay)
            r2_ = v2 + dt * az + dt * (b0z + f * baz)
            v0 = (c00 * r0 + c01 * r1 + c02 * r2_) / det
            v1 = (c01 * r0 + c11 * r1 + c12 * r2_) / det
            v2 = (c02 * r0 + c12 * r1 + c22 * r2_) / det
        vout[i, 0] = v0
        vout[i, 1] = v1
        vout[i, 2] = v2


def implicit_coupled_block(
    targets, offs, nbr, pos, box, coef, mass, vstar, vfixed, tau, rtol=1e-12, maxiter=500
):
    """Backward-Euler drag with backreaction for the ``targets`` (all particles for a global step, the active
    ones with block steps), each over its own tau_t; the other partners are held at their velocities
    ``vfixed``. With D = diag(m / tau) the system (D + m L) v = D v* is symmetric positive definite in the
    active unknowns (m_i c_ij is symmetric), so conjugate gradients solve it; the result is applied as v_i =
    v*_i - tau_i (L v)_i. Returns the new velocities of all particles (only the targets change) and the CG
    iteration count."""
    n = len(mass)
    act = np.zeros(n, bool)
    act[targets] = True
    w = np.zeros(n)
    w[targets] = mass[targets] / tau
    mt = mass[targets][:, None]

    def op(u):  # (D + m L) u on the targets, u zero on inactive particles
        lv = np.zeros((n, 3))
        apply_operator(targets, offs, nbr, pos, box, coef, u, lv)
        return w[targets][:, None] * u[targets] + mt * lv[targets]

    fixed = np.where(act[:, None], 0.0, vfixed)
    lf = np.zeros((n, 3))
    apply_operator(targets, offs, nbr, pos, box, coef, fixed, lf)  # = -sum_j c rr . v_j over inactive j
    b = w[targets][:, None] * vstar[targets] - mt * lf[targets]
    x = np.zeros((n, 3))
    x[targets] = vstar[targets]
    r = b - op(x)
    pdir = np.zeros((n, 3))
    pdir[targets] = r
    rr = float(np.sum(r * r))
    ref = float(np.sum(b * b)) + 1e-300
    it = 0
    while rr > rtol * rtol * ref and it < maxiter:
        ap = op(pdir)
        alpha = rr / float(np.sum(pdir[targets] * ap))
        x[targets] += alpha * pdir[targets]
        r -= alpha * ap
        rr_new = float(np.sum(r * r))
        pdir[targets] = r + (rr_new / rr) * pdir[targets]
        rr = rr_new
        it += 1
    full = np.where(act[:, None], x, vfixed)
    lv = np.zeros((n, 3))
    apply_operator(targets, offs, nbr, pos, box, coef, full, lv)
    out = vstar.copy()
    out[targets] = vstar[targets] - tau[:, None] * lv[targets]
    return out, it
