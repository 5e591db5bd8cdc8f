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
term at h ~ H for beta = 1-2). Dust feels no pressure and no viscosity of its own (BF05 section 3.3). Drag
lives in :mod:`dustsph.drag`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .kernel import kernel_fk
from .neighbours import separation
from .particles import DUST, GAS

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
):
    """The hydro interaction of particle i with j (not both dust; r_ij = (dx, dy, dz), r2 = |r_ij|^2):
    returns (c, s) with a_i += c r_ij and s the pair's viscous signal term f_ab |mu_ab| (0 unless the pair
    approaches). Gas-gas: pressure with void fractions (BF05 12) and viscosity; gas-dust: the mixed pressure
    on either side (BF05 12, 15). m_i c(i, j) = m_j c(j, i): the pair forces are equal and opposite."""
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
            if vdotr < 0.0:
                fab = 0.5 * (fsw[i] + fsw[j])
                visc += beta * fab * mu * mu
                sig = -fab * mu
            term += visc / (0.5 * (ri + rj))
        return -mass[j] * (term * fbar + pterm), sig
    if species[i] == GAS:  # gas i, dust j: mixed pressure on gas (eq. 12)
        return -mass[j] * pres[i] * inv_rho_int / rho_own[i] * fbar, sig
    return -mass[j] * pres[j] * inv_rho_int / rho_own[j] * fbar, sig  # dust i, gas j (eq. 15)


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
):
    """Accelerations of ``targets`` into ``acc``; also the largest viscous signal term per particle
    (:func:`hydro_pair` over each target's list, dust-dust pairs skipped).

    ``rho_own`` is each particle's own-species density, ``pres`` the gas pressure (0 for dust),
    ``theta`` the gas void fraction at gas particles, ``fsw`` the switch value of the beta term per particle.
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
