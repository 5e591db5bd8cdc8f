"""Hydrodynamic accelerations of the two fluids (BF05 eqs. 10-16) in gather form.

Gas a (eq. 11-12):  -sum_b m_b (P_a theta_a / rho_a^2 + P_b theta_b / rho_b^2 + Pi_ab) grad W_ab
                    -sum_j m_j P_a theta_j / (rho_a rho_j) grad W_aj      (mixed pressure from dust j)
Dust i (eq. 15):    -theta_i sum_b m_b P_b / (rho_i rho_b) grad W_ib      (mixed pressure from gas b)
with theta_dust = rho_dust_hat / rho_int and theta_gas = 1 - theta_dust at the particle, so that the
mixed terms reduce to -m P / (rho_hat rho_int) grad W and the gas-dust pair forces are equal and opposite.
grad W_ab is the average of the gradients with h_a and h_b, which makes every pair term antisymmetric:
linear and angular momentum are conserved to round-off.

Artificial viscosity (Murray 1996; BF05's zeta is the usual alpha):
Pi_ab = (-zeta cbar mu_ab + beta mu_ab^2) / rhobar, mu_ab = hbar v_ab.r_ab / (r_ab^2 + eta^2 hbar^2),
applied to approaching pairs, and also to receding ones when ``av_all_pairs`` (Murray's disc viscosity,
whose shear viscosity gives alpha_SS ~ zeta h / (10 H)); beta acts on approaching pairs only, multiplied by
the pair's mean switch value (f_a + f_b) / 2: 1 without a switch, or Balsara's (1995)
f_a = |div v|_a / (|div v|_a + |curl v|_a + 1e-4 c_a / h_a) (``av_switch = balsara``), which is ~0 in a smooth
shear flow, so that the beta term damps particle noise and shocks while adding little to the disc's shear
viscosity (unswitched it adds alpha_SS ~ beta (h/H)^2 / 25, Lodato & Price 2010: 4-8 times BF05's zeta
term at h ~ H for beta = 1-2).
With ``av_switch = reconstructed`` the beta term acts instead on what is left of the pair's approach after
each particle's velocity is reconstructed linearly to the pair's midpoint,
v_ij.r_ij - Phi_ij (a_i + a_j) / 2 with a_i = r_ij.(grad v)_i r_ij (the gradient linearly exact,
:func:`dustsph.density.compute_densities`) and the van Leer limiter
Phi_ij = 4 a_i a_j / (a_i + a_j)^2 (0 where the two slopes disagree in sign), as in Frontiere, Raskin &
Owen (2017) and Rosswog (2020): zero in any linear flow (no shear viscosity from beta in a smooth disc), the
full term where the velocities of neighbours are uncorrelated (particle noise) and where the slopes of the
two sides differ (shocks). It never exceeds the unswitched term of the same pair and acts only on pairs that
approach.
Dust feels no pressure and no viscosity of its own (BF05 section 3.3). Drag lives in :mod:`dustsph.drag`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .kernel import kernel_fk
from .neighbours import separation
from .particles import DUST, GAS

SWITCHES = {"none": 0, "balsara": 1, "reconstructed": 2}  # av_switch codes of the compiled kernels

ETA2 = 1e-3  # eta^2 / hbar^2 guard in the viscosity and drag denominators


@nb.njit(cache=True, inline="always")
def hydro_pair(
    i,
    j,
    dx,
    dy,
    dz,
    r2,
    vel,
    mass,
    h,
    species,
    rho_own,
    pres,
    cs,
    theta,
    inv_rho_int,
    zeta,
    beta,
    all_pairs,
    gradh,
    omega,
    kk,
    fsw,
    recon,
    noise,
    dvdx,
):
    """The hydro interaction of particle i with j (not both dust; r_ij = (dx, dy, dz), r2 = |r_ij|^2):
    returns (c, s) with a_i += c r_ij and s the pair's viscous signal term f_ab |mu_ab| (0 unless the pair
    approaches). Gas-gas: pressure with void fractions (BF05 12) and viscosity; gas-dust: the mixed pressure
    on either side (BF05 12, 15). m_i c(i, j) = m_j c(j, i): the pair forces are equal and opposite.
    With ``recon`` the beta term takes the reconstructed approach (:func:`reconstructed_vdotr`, from the
    velocity gradients ``dvdx``, (n, 9) row-major) and f = 1; ``noise`` > 0 adds the linear term
    -noise cbar mu* on the reconstructed approach (on the pairs the zeta term acts on)."""
    r = np.sqrt(r2)
    hi = h[i]
    hj = h[j]
    fi = kernel_fk(r, hi, kk)
    fj = kernel_fk(r, hj, kk)
    fbar = 0.5 * (fi + fj)  # grad_i W_ij = fbar * r_ij
    sig = 0.0
    if species[i] == GAS and species[j] == GAS:
        ri = rho_own[i]
        rj = rho_own[j]
        if gradh:
            pterm = (
                pres[i] * theta[i] / (omega[i] * ri * ri) * fi
                + pres[j] * theta[j] / (omega[j] * rj * rj) * fj
            )
        else:
            pterm = (pres[i] * theta[i] / (ri * ri) + pres[j] * theta[j] / (rj * rj)) * fbar
        term = 0.0
        vdotr = (vel[i, 0] - vel[j, 0]) * dx + (vel[i, 1] - vel[j, 1]) * dy + (vel[i, 2] - vel[j, 2]) * dz
        if vdotr < 0.0 or all_pairs:
            hbar = 0.5 * (hi + hj)
            mu = hbar * vdotr / (r2 + ETA2 * hbar * hbar)
            cbar = 0.5 * (cs[i] + cs[j])
            visc = -zeta * cbar * mu
            mub = 0.0
            if recon or noise > 0.0:
                vrec = reconstructed_vdotr(i, j, dx, dy, dz, vdotr, dvdx)
                mub = hbar * vrec / (r2 + ETA2 * hbar * hbar)
                if noise > 0.0:
                    visc -= noise * cbar * mub
            if vdotr < 0.0:
                if recon:
                    visc += beta * mub * mub
                    sig = -mub
                else:
                    fab = 0.5 * (fsw[i] + fsw[j])
                    visc += beta * fab * mu * mu
                    sig = -fab * mu
            term += visc / (0.5 * (ri + rj))
        return -mass[j] * (term * fbar + pterm), sig
    if species[i] == GAS:  # gas i, dust j: mixed pressure on gas (eq. 12)
        return -mass[j] * pres[i] * inv_rho_int / rho_own[i] * fbar, sig
    return -mass[j] * pres[j] * inv_rho_int / rho_own[j] * fbar, sig  # dust i, gas j (eq. 15)


@nb.njit(cache=True, inline="always")
def _project(dvdx, i, dx, dy, dz):
    """r.(grad v)_i r for r = (dx, dy, dz): the velocity jump along r that particle i's gradient predicts."""
    gx = dvdx[i, 0] * dx + dvdx[i, 1] * dy + dvdx[i, 2] * dz
    gy = dvdx[i, 3] * dx + dvdx[i, 4] * dy + dvdx[i, 5] * dz
    gz = dvdx[i, 6] * dx + dvdx[i, 7] * dy + dvdx[i, 8] * dz
    return dx * gx + dy * gy + dz * gz


@nb.njit(cache=True, inline="always")
def reconstructed_vdotr(i, j, dx, dy, dz, vdotr, dvdx):
    """The v_ij.r_ij of a pair left after a linear reconstruction of both velocities to the midpoint:
    vdotr - Phi (a_i + a_j) / 2 with a = r_ij.(grad v) r_ij and the van Leer limiter
    Phi = 4 a_i a_j / (a_i + a_j)^2 (0 for slopes of opposite sign), clipped to lie between 0 and vdotr:
    in a linear flow exactly 0, never more than the pair's own, of its sign (so every term on it
    dissipates), symmetric in i and j."""
    ai = _project(dvdx, i, dx, dy, dz)
    aj = _project(dvdx, j, dx, dy, dz)
    s = ai + aj
    p = ai * aj
    rec = 2.0 * p / s if p > 0.0 else 0.0  # Phi (a_i + a_j) / 2
    v = vdotr - rec
    if vdotr < 0.0:
        return 0.0 if v > 0.0 else (v if v > vdotr else vdotr)
    return 0.0 if v < 0.0 else (v if v < vdotr else vdotr)


@nb.njit(cache=True, parallel=True)
def hydro_accel(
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
    pres,
    cs,
    theta,
    inv_rho_int,
    zeta,
    beta,
    all_pairs,
    gradh,
    omega,
    kk,
    acc,
    vsig_max,
    fsw,
    recon,
    noise,
    dvdx,
):
    """Accelerations of ``targets`` into ``acc``; also the largest viscous signal term per particle
    (:func:`hydro_pair` over each target's list, dust-dust pairs skipped).

    ``rho_own`` is each particle's own-species density, ``pres`` the gas pressure (0 for dust),
    ``theta`` the gas void fraction at gas particles, ``fsw`` the switch value of the beta term per particle;
    with ``recon`` the beta term is reconstructed from the velocity gradients ``dvdx`` instead, and
    ``noise`` > 0 adds the linear noise term (:func:`hydro_pair`).
    """
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        ax = 0.0
        ay = 0.0
        az = 0.0
        vmax = 0.0
        si = species[i]
        for k in range(offs[t], offs[t + 1]):
            j = nbr[k]
            if j == i or (si == DUST and species[j] == DUST):
                continue
            dx, dy, dz, r2 = separation(pos, i, j, box)
            c, sig = hydro_pair(
                i,
                j,
                dx,
                dy,
                dz,
                r2,
                vel,
                mass,
                h,
                species,
                rho_own,
                pres,
                cs,
                theta,
                inv_rho_int,
                zeta,
                beta,
                all_pairs,
                gradh,
                omega,
                kk,
                fsw,
                recon,
                noise,
                dvdx,
            )
            if sig > vmax:
                vmax = sig
            ax += c * dx
            ay += c * dy
            az += c * dz
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az
        vsig_max[i] = vmax


@nb.njit(cache=True, inline="always")
def balsara_value(divv, curlv, cs, h):
    """Balsara's (1995) switch f = |div v| / (|div v| + |curl v| + 1e-4 c / h) of one particle (div v and
    |curl v| from :func:`dustsph.density.compute_densities`)."""
    d = abs(divv)
    return d / (d + curlv + 1e-4 * cs / h)


@nb.njit(cache=True)
def _balsara_all(divv, curlv, cs, h, out):
    for i in range(out.shape[0]):
        out[i] = balsara_value(divv[i], curlv[i], cs[i], h[i])


def balsara(divv, curlv, cs, h):
    """:func:`balsara_value` of arrays of equal length."""
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (divv, curlv, cs, h)]
    out = np.empty(len(arrays[0]))
    _balsara_all(*arrays, out)
    return out
