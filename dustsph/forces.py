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

from . import jitcache  # noqa: F401  (numba's cache saves locked)
from .kernel import pair_gradients
from .neighbours import CHUNKS, separation
from .particles import GAS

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
    fi,
    fj,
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
    fsw,
    recon,
    noise,
    dvdx,
):
    """The hydro interaction of particle i with j (not both dust; r_ij = (dx, dy, dz), r2 = |r_ij|^2,
    fi and fj the kernel's (1/r) dW/dr with h_i and h_j, :func:`dustsph.kernel.kernel_fk`): returns (c, s)
    with a_i += c r_ij and s the pair's viscous signal term f_ab |mu_ab| (0 unless the pair approaches).
    Gas-gas: :func:`gas_pair`; gas-dust: :func:`mixed_pair`. m_i c(i, j) = m_j c(j, i): the pair forces are
    equal and opposite. :func:`hydro_accel` sums exactly these terms."""
    if species[i] == GAS and species[j] == GAS:
        return gas_pair(
            i,
            j,
            dx,
            dy,
            dz,
            r2,
            fi,
            fj,
            vel,
            mass,
            h,
            rho_own,
            pres,
            cs,
            theta,
            zeta,
            beta,
            all_pairs,
            gradh,
            omega,
            fsw,
            recon,
            noise,
            dvdx,
        )
    return mixed_pair(i, j, 0.5 * (fi + fj), mass, species, rho_own, pres, inv_rho_int), 0.0


@nb.njit(cache=True, inline="always")
def mixed_pair(i, j, fbar, mass, species, rho_own, pres, inv_rho_int):
    """c of a gas-dust pair (a_i += c r_ij, fbar the mean (1/r) dW/dr): the mixed pressure of the gas on
    either side, BF05 eq. 12 (gas i) and eq. 15 (dust i), selected without a branch."""
    g = i if species[i] == GAS else j
    return -mass[j] * pres[g] * inv_rho_int / rho_own[g] * fbar


@nb.njit(cache=True, inline="always")
def gas_pair(
    i,
    j,
    dx,
    dy,
    dz,
    r2,
    fi,
    fj,
    vel,
    mass,
    h,
    rho_own,
    pres,
    cs,
    theta,
    zeta,
    beta,
    all_pairs,
    gradh,
    omega,
    fsw,
    recon,
    noise,
    dvdx,
):
    """(c, s) of two gas particles: pressure with void fractions (BF05 12) and viscosity. Every term is
    computed and the pair's case selected (no branch on the pair's values, so that a loop over pairs does
    not mispredict); the values are those of evaluating the approaching or receding case alone. With
    ``recon`` the beta term takes the reconstructed approach (:func:`reconstructed_vdotr`, from the velocity
    gradients ``dvdx``, (n, 9) row-major) and f = 1; ``noise`` > 0 adds the linear term -noise cbar mu* on
    the reconstructed approach (on the pairs the zeta term acts on)."""
    hi = h[i]
    hj = h[j]
    fbar = 0.5 * (fi + fj)  # grad_i W_ij = fbar * r_ij
    ri = rho_own[i]
    rj = rho_own[j]
    if gradh:
        pterm = (
            pres[i] * theta[i] / (omega[i] * ri * ri) * fi + pres[j] * theta[j] / (omega[j] * rj * rj) * fj
        )
    else:
        pterm = (pres[i] * theta[i] / (ri * ri) + pres[j] * theta[j] / (rj * rj)) * fbar
    vdotr = (vel[i, 0] - vel[j, 0]) * dx + (vel[i, 1] - vel[j, 1]) * dy + (vel[i, 2] - vel[j, 2]) * dz
    hbar = 0.5 * (hi + hj)
    den = r2 + ETA2 * hbar * hbar
    mu = hbar * vdotr / den
    cbar = 0.5 * (cs[i] + cs[j])
    visc = -zeta * cbar * mu
    mub = 0.0
    if recon or noise > 0.0:
        vrec = reconstructed_vdotr(i, j, dx, dy, dz, vdotr, dvdx)
        mub = hbar * vrec / den
        if noise > 0.0:
            visc -= noise * cbar * mub
    if recon:
        vapp = visc + beta * mub * mub
        sapp = -mub
    else:
        fab = 0.5 * (fsw[i] + fsw[j])
        vapp = visc + beta * fab * mu * mu
        sapp = -fab * mu
    approach = vdotr < 0.0
    visc = vapp if approach else visc
    term = 0.0 + visc / (0.5 * (ri + rj)) if approach or all_pairs else 0.0
    return -mass[j] * (term * fbar + pterm), sapp if approach else 0.0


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
    nt = targets.shape[0]
    longest = 0
    for t in range(nt):
        longest = max(longest, offs[t + 1] - offs[t])
    nchunk = min(nt, CHUNKS)
    for c in nb.prange(nchunk):
        # per chunk of targets: the pairs of a target gathered (the self pair and dust-dust pairs dropped),
        # their kernel gradients and terms in loops without branches on the pairs' values, then the sums in
        # list order, as pair by pair
        jj = np.empty(longest, np.int64)
        d = np.empty((4, longest))
        f = np.empty((2, longest))
        cs_ = np.empty((2, longest))  # c and s of each pair
        gg = np.empty(longest, np.int64)  # the gas-gas pairs among them
        hj = np.empty(longest)
        for t in range(c * nt // nchunk, (c + 1) * nt // nchunk):
            i = targets[t]
            si = species[i]
            m = 0
            ng = 0
            for k in range(offs[t], offs[t + 1]):  # each pair written, kept by advancing m (no branch)
                j = nbr[k]
                sj = species[j]
                dx, dy, dz, r2 = separation(pos, i, j, box)
                jj[m] = j
                d[0, m] = dx
                d[1, m] = dy
                d[2, m] = dz
                d[3, m] = r2
                hj[m] = h[j]
                gg[ng] = m
                keep = (j != i) & ((si == GAS) | (sj == GAS))
                ng += keep & (si == GAS) & (sj == GAS)
                m += keep
            pair_gradients(d[3], hj, m, h[i], kk, f)
            for k in range(m):
                cs_[0, k] = mixed_pair(
                    i, jj[k], 0.5 * (f[0, k] + f[1, k]), mass, species, rho_own, pres, inv_rho_int
                )
                cs_[1, k] = 0.0
            for q in range(ng):
                k = gg[q]
                cs_[0, k], cs_[1, k] = gas_pair(
                    i,
                    jj[k],
                    d[0, k],
                    d[1, k],
                    d[2, k],
                    d[3, k],
                    f[0, k],
                    f[1, k],
                    vel,
                    mass,
                    h,
                    rho_own,
                    pres,
                    cs,
                    theta,
                    zeta,
                    beta,
                    all_pairs,
                    gradh,
                    omega,
                    fsw,
                    recon,
                    noise,
                    dvdx,
                )
            ax = 0.0
            ay = 0.0
            az = 0.0
            vmax = 0.0
            for k in range(m):
                cf = cs_[0, k]
                if cs_[1, k] > vmax:
                    vmax = cs_[1, k]
                ax += cf * d[0, k]
                ay += cf * d[1, k]
                az += cf * d[2, k]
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
