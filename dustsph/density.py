"""Smoothing lengths from a number density, and the species densities (BF05 eqs. 8-9).

h_i = h_fact * n_i^(-1/3) with n_i = sum_j W(r_ij, h_i) over gas and dust neighbours (BF05 eq. 9, Ott &
Schnetter 2003: ``own = False``) or over the neighbours of particle i's own species only (Laibe & Price 2012,
as Phantom's two-fluid dust: ``own = True``, gas h from the gas, dust h from the dust), solved per particle
by safeguarded Newton-Raphson (Price & Monaghan 2007) on g(h) = sum_j w(r_ij / h) / pi - h_fact^3, which is
monotonic in h and has a single root. The neighbour lists stay symmetric (every j with r_ij < support
max(h_i, h_j)), so the pairs of two species with different h are found either way.
Then rho_gas_i = sum_{gas j} m_j W(r_ij, h_i) and rho_dust_i = sum_{dust j} m_j W(r_ij, h_i) at every particle
(gas density at dust particles is needed by the drag and the diagnostics; dust density at gas particles by
the void fractions). A particle whose h does not converge is reported, never hidden.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)
from .kernel import dwk_select, own_kernel_values, support, wk_select
from .neighbours import (
    CHUNKS,
    Tree,
    gather,
    group_candidates,
    group_coords,
    grouped,
    leaf_groups,
    min_image,
    select_pairs,
    separation,
    unsort_lists,
)
from .particles import GAS

SEARCH_FACTOR = 1.1  # gather radius = support * h_guess * SEARCH_FACTOR


class HConvergenceError(RuntimeError):
    """The h-n iteration failed for some particles."""

    def __init__(self, msg, bad):
        super().__init__(msg)
        self.bad = bad


@nb.njit(cache=True, inline="always")
def _g_at_least_zero(rr, nc, hmax, target, kk):
    """sum_j w(r_j / hmax) >= target: a root of the h-n relation lies at or below hmax."""
    g = -target
    if kk == 0:
        for k in range(nc):
            g += wk_select(rr[k] / hmax, 0)
    else:
        for k in range(nc):
            g += wk_select(rr[k] / hmax, 1)
    return g >= 0.0


@nb.njit(cache=True, inline="always")
def _g_dg_loop(rr, nc, inv, target, kk):
    g = -target
    dg = 0.0
    for k in range(nc):
        q = rr[k] * inv
        g += wk_select(q, kk)
        dg -= q * dwk_select(q, kk) * inv
    return g, dg


@nb.njit(cache=True, inline="always")
def _g_dg(rr, nc, inv, target, kk):
    """g(h) = sum_j w(r_j / h) - target and dg/dh at 1 / h = inv, in one loop without branches per kernel
    family (the terms beyond the support are +0.0, and adding +0.0 leaves these sums as they are: they
    start away from -0.0 and never reach it)."""
    if kk == 0:
        return _g_dg_loop(rr, nc, inv, target, 0)
    return _g_dg_loop(rr, nc, inv, target, 1)


@nb.njit(cache=True, inline="always")
def _newton_h(rr, nc, hguess, radius, target, tol, maxit, kk, rsup):
    """h with sum_j w(r_j / h) = hfact^3 (``target``) from the nc distances rr within ``radius``.
    Returns (h, status): status 0 ok, 1 the root lies beyond radius / rsup (search wider), 2 not converged.

    The bracket's upper end hmax = radius / rsup is confirmed (g(hmax) >= 0, else status 1) only where the
    iterates have not shown it already (an iterate with g >= 0 lies at or above the root): g grows like
    the neighbour count ~ h^3, so Newton from below overshoots and the usual path never needs the pass over
    the neighbours at hmax. Every exit that has not seen g >= 0 checks it, so the iterates and the result
    are those of checking first."""
    hmax = radius / rsup
    checked = False  # g(hmax) >= 0 established
    a = 0.0
    b = hmax
    h = min(max(hguess, 1e-3 * hmax), hmax)
    if h == hmax:
        if not _g_at_least_zero(rr, nc, hmax, target, kk):
            return hmax, 1
        checked = True
    for it in range(maxit):
        inv = 1.0 / h
        g, dg = _g_dg(rr, nc, inv, target, kk)
        if g < 0.0:
            a = h
        else:
            b = h
            checked = True  # a root lies at or below h <= hmax
        if dg > 0.0:
            hnew = h - g / dg
            if abs(hnew - h) < tol * h:  # before the bracket test: at the root hnew may equal a or b
                if not checked and not _g_at_least_zero(rr, nc, hmax, target, kk):
                    return hmax, 1
                return hnew, 0
        else:
            hnew = 0.5 * (a + b)
        if not (hnew > a and hnew < b):
            if not checked:
                if not _g_at_least_zero(rr, nc, hmax, target, kk):
                    return hmax, 1
                checked = True
            hnew = 0.5 * (a + b)
            if abs(hnew - h) < tol * h:
                return hnew, 0
        h = hnew
    if not checked and not _g_at_least_zero(rr, nc, hmax, target, kk):
        return hmax, 1
    return h, 2


@nb.njit(cache=True, inline="always")
def _distances(i, cand, s, e, pos, box, radius, rr, species, own):
    """Distances from particle i to the candidates cand[s:e] closer than radius (with ``own``: of i's
    species only), into rr; their count."""
    nc = 0
    rad2 = radius * radius
    for k in range(s, e):
        if own and species[cand[k]] != species[i]:
            continue
        dx, dy, dz, r2 = separation(pos, i, cand[k], box)
        if r2 < rad2:
            rr[nc] = np.sqrt(r2)
            nc += 1
    return nc


@nb.njit(cache=True, parallel=True)
def _solve_h(
    targets, offs, nbr, pos, box, hguess, radius, hfact, tol, maxit, kk, rsup, hout, status, species, own
):
    """h of each target from its own candidate list offs[t]:offs[t+1] (with ``own``: the candidates of
    the target's species only)."""
    target = hfact * hfact * hfact
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        rr = np.empty(offs[t + 1] - offs[t])
        nc = _distances(i, nbr, offs[t], offs[t + 1], pos, box, radius[t], rr, species, own)
        hout[t], status[t] = _newton_h(rr, nc, hguess[i], radius[t], target, tol, maxit, kk, rsup)


@nb.njit(cache=True, parallel=True)
def _solve_h_groups(
    targets,
    gstart,
    coffs,
    cand,
    pos,
    box,
    hguess,
    radius,
    hfact,
    tol,
    maxit,
    kk,
    rsup,
    hout,
    status,
    species,
    own,
):
    """h of each target from the candidates of its group (see neighbours.group_candidates); with ``own``
    from those of the target's species only. With ``own`` the group's candidates are laid out gas first,
    then dust, each in candidate order, so that a target's distance loop runs over its own species alone
    without a per-candidate test; the distances keep their order, so h is as without the split."""
    target = hfact * hfact * hfact
    for g in nb.prange(gstart.shape[0] - 1):
        ncand = coffs[g + 1] - coffs[g]
        rr = np.empty(ncand)
        c4 = np.empty((ncand, 4))
        if own:
            ngas = _coords_by_species(cand, coffs[g], coffs[g + 1], pos, species, c4)
        else:
            group_coords(cand, coffs[g], coffs[g + 1], pos, hguess, 0.0, c4)
            ngas = ncand
        for t in range(gstart[g], gstart[g + 1]):
            i = targets[t]
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            rad2 = radius[t] * radius[t]
            k0 = 0
            k1 = ncand
            if own:
                if species[i] == GAS:
                    k1 = ngas
                else:
                    k0 = ngas
            nc = 0
            for k in range(k0, k1):  # every r2 written, the count advanced for those inside: no branch
                dx = min_image(xi - c4[k, 0], box[0])
                dy = min_image(yi - c4[k, 1], box[1])
                dz = min_image(zi - c4[k, 2], box[2])
                r2 = dx * dx + dy * dy + dz * dz
                rr[nc] = r2
                nc += r2 < rad2
            for k in range(nc):
                rr[k] = np.sqrt(rr[k])
            hout[t], status[t] = _newton_h(rr, nc, hguess[i], radius[t], target, tol, maxit, kk, rsup)


@nb.njit(cache=True)
def _coords_by_species(cand, s, e, pos, species, out):
    """Positions of the candidates cand[s:e] into out[:, 0:3], the gas first and then the rest, each in
    candidate order; returns the number of gas candidates."""
    ngas = 0
    for k in range(s, e):
        if species[cand[k]] == GAS:
            ngas += 1
    a = 0
    b = ngas
    for k in range(s, e):
        j = cand[k]
        if species[j] == GAS:
            d = a
            a += 1
        else:
            d = b
            b += 1
        out[d, 0] = pos[j, 0]
        out[d, 1] = pos[j, 1]
        out[d, 2] = pos[j, 2]
    return ngas


@nb.njit(cache=True, inline="always")
def _velocity_gradient(
    dvdx, i, g00, g01, g02, g10, g11, g12, g20, g21, g22, m00, m01, m02, m11, m12, m22, own, hdh3
):
    """dvdx[i] = g M^-1 (exact for a linear field on any arrangement of neighbours), or g / (Omega rho) where
    M is near singular (few neighbours of the species, or all on one side: det M < 1e-3 (tr M / 3)^3; exact
    there only on lattices). ``own``: the particle's own-species density, ``hdh3``: h / 3 d rho_own / dh."""
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    tr = (m00 + m11 + m22) / 3.0
    if tr > 0.0 and det > 1e-3 * tr * tr * tr:
        inv = 1.0 / det  # M^-1 = cofactors / det (M symmetric)
        dvdx[i, 0] = (g00 * c00 + g01 * c01 + g02 * c02) * inv
        dvdx[i, 1] = (g00 * c01 + g01 * c11 + g02 * c12) * inv
        dvdx[i, 2] = (g00 * c02 + g01 * c12 + g02 * c22) * inv
        dvdx[i, 3] = (g10 * c00 + g11 * c01 + g12 * c02) * inv
        dvdx[i, 4] = (g10 * c01 + g11 * c11 + g12 * c12) * inv
        dvdx[i, 5] = (g10 * c02 + g11 * c12 + g12 * c22) * inv
        dvdx[i, 6] = (g20 * c00 + g21 * c01 + g22 * c02) * inv
        dvdx[i, 7] = (g20 * c01 + g21 * c11 + g22 * c12) * inv
        dvdx[i, 8] = (g20 * c02 + g21 * c12 + g22 * c22) * inv
        return
    orho = own + hdh3
    norm = 1.0 / orho if orho > 0.1 * own else (1.0 / own if own > 0.0 else 0.0)
    dvdx[i, 0] = g00 * norm
    dvdx[i, 1] = g01 * norm
    dvdx[i, 2] = g02 * norm
    dvdx[i, 3] = g10 * norm
    dvdx[i, 4] = g11 * norm
    dvdx[i, 5] = g12 * norm
    dvdx[i, 6] = g20 * norm
    dvdx[i, 7] = g21 * norm
    dvdx[i, 8] = g22 * norm


@nb.njit(cache=True, parallel=True)
def _densities(
    targets,
    offs,
    nbr,
    pos,
    box,
    h,
    mass,
    species,
    kk,
    rsup,
    rho_g,
    rho_d,
    numden,
    drho_own_dh,
    vgrad,
    vel,
    divv,
    curlv,
    tgrad,
    dvdx,
):
    # a symmetric list also holds the j that reach i only with their own larger h: beyond i's support
    # (rsup h_i) every term below is zero, so those j are skipped (the bound a hair wider than q < rsup).
    # Per chunk of targets: a target's pairs gathered (each species' in its own index list), the kernel
    # values in one loop without branches, then each sum over its pairs in list order: the sums of a loop
    # that tested each pair's species, without its mispredictions
    nt = targets.shape[0]
    longest = 0
    for t in range(nt):
        longest = max(longest, offs[t + 1] - offs[t])
    nchunk = min(nt, CHUNKS)
    grad = vgrad or tgrad
    for c in nb.prange(nchunk):
        jj = np.empty(longest, np.int64)
        d = np.empty((4, longest))
        kv = np.empty((3, longest))  # W, dW/dh and (1/r) dW/dr with h_i
        idx = np.empty((2, longest), np.int64)  # the gas pairs, then the dust pairs
        sums = np.empty((2, 21))
        for t in range(c * nt // nchunk, (c + 1) * nt // nchunk):
            i = targets[t]
            hi = h[i]
            far2 = rsup * rsup * hi * hi * (1.0 + 1e-12)
            m = 0
            ng = 0
            nd = 0
            for k in range(offs[t], offs[t + 1]):  # each pair written, kept by advancing m (no branch)
                j = nbr[k]
                dx, dy, dz, r2 = separation(pos, i, j, box)
                jj[m] = j
                d[0, m] = dx
                d[1, m] = dy
                d[2, m] = dz
                d[3, m] = r2
                keep = r2 <= far2
                gas = species[j] == GAS
                idx[0, ng] = m
                idx[1, nd] = m
                ng += keep & gas
                nd += keep & (not gas)
                m += keep
            own_kernel_values(d[3], m, hi, kk, grad, kv)
            sn = 0.0
            for k in range(m):
                sn += kv[0, k]
            gas_i = species[i] == GAS
            # gas sums into sums[0], dust sums into sums[1]: m W, m dW/dh, div v, curl v (3), g (9), M (6)
            _species_sums(
                i, idx[0], ng, jj, d, kv, mass, vel, vgrad and gas_i, tgrad and gas_i, gas_i, sums[0]
            )
            _species_sums(i, idx[1], nd, jj, d, kv, mass, vel, False, tgrad and not gas_i, not gas_i, sums[1])
            sg = sums[0, 0]
            sd = sums[1, 0]
            own = sums[0] if gas_i else sums[1]
            dh = own[1]
            rho_g[i] = sg
            rho_d[i] = sd
            numden[i] = sn
            drho_own_dh[i] = dh
            if vgrad:
                if gas_i:
                    # 1 / (Omega_i rho_i), Omega = 1 + h / (3 rho) d rho / dh; h follows the number density
                    # of both species, so a gas particle among dust alone has Omega -> 0 (its own term
                    # only): then 1 / rho_i (and div v = curl v = 0 without gas neighbours)
                    orho = sg + hi / 3.0 * dh
                    norm = 1.0 / orho if orho > 0.1 * sg else 1.0 / sg
                    divv[i] = own[2] * norm
                    curlv[i] = np.sqrt(own[3] * own[3] + own[4] * own[4] + own[5] * own[5]) * norm
                else:
                    divv[i] = 0.0
                    curlv[i] = 0.0
            if tgrad:
                _velocity_gradient(
                    dvdx,
                    i,
                    own[6],
                    own[7],
                    own[8],
                    own[9],
                    own[10],
                    own[11],
                    own[12],
                    own[13],
                    own[14],
                    own[15],
                    own[16],
                    own[17],
                    own[18],
                    own[19],
                    own[20],
                    sg if gas_i else sd,
                    hi / 3.0 * dh,
                )


@nb.njit(cache=True)
def _species_sums(i, idx, n, jj, d, kv, mass, vel, vgrad, tgrad, own, out):
    """The sums of :func:`_densities` over the pairs idx[:n] of one species, in list order, into out:
    sum m_j W, and where that species is i's own (``own``) sum m_j dW/dh; with ``vgrad`` the div v and curl v
    sums, with ``tgrad`` the velocity gradient's g and M (the self pair left out of both; zeros where not
    summed)."""
    s = 0.0
    dh = 0.0
    dv = 0.0
    cx = 0.0
    cy = 0.0
    cz = 0.0
    # g_ab = -sum_j m_j (v_i - v_j)_a (grad_i W_ij)_b over own-species j (scalars: no allocation)
    g00 = g01 = g02 = g10 = g11 = g12 = g20 = g21 = g22 = 0.0
    # M_bc = -sum_j m_j (r_ij)_b (grad_i W_ij)_c over the same j: g M^-1 is exact for any linear field
    m00 = m01 = m02 = m11 = m12 = m22 = 0.0
    for q in range(n):
        k = idx[q]
        j = jj[k]
        mj = mass[j]
        s += mj * kv[0, k]
        if own:
            dh += mj * kv[1, k]
        if (vgrad or tgrad) and j != i:
            dx = d[0, k]
            dy = d[1, k]
            dz = d[2, k]
            c = mj * kv[2, k]
            vx = vel[i, 0] - vel[j, 0]
            vy = vel[i, 1] - vel[j, 1]
            vz = vel[i, 2] - vel[j, 2]
            if tgrad:
                ux = c * vx
                uy = c * vy
                uz = c * vz
                g00 -= ux * dx
                g01 -= ux * dy
                g02 -= ux * dz
                g10 -= uy * dx
                g11 -= uy * dy
                g12 -= uy * dz
                g20 -= uz * dx
                g21 -= uz * dy
                g22 -= uz * dz
                m00 -= c * dx * dx
                m01 -= c * dx * dy
                m02 -= c * dx * dz
                m11 -= c * dy * dy
                m12 -= c * dy * dz
                m22 -= c * dz * dz
            if vgrad:  # m_j v_ij x / . grad_i W_ij(h_i)
                dv -= c * (vx * dx + vy * dy + vz * dz)
                cx += c * (vy * dz - vz * dy)
                cy += c * (vz * dx - vx * dz)
                cz += c * (vx * dy - vy * dx)
    out[0] = s
    out[1] = dh
    out[2] = dv
    out[3] = cx
    out[4] = cy
    out[5] = cz
    out[6:15] = (g00, g01, g02, g10, g11, g12, g20, g21, g22)
    out[15:21] = (m00, m01, m02, m11, m12, m22)


def _own(species):
    """The (species, own) arguments of the compiled h solves: h from the own species' number density
    where ``species`` (per particle) is given, else from all particles (BF05 eq. 9)."""
    if species is None:
        return np.zeros(1, np.int8), False
    return np.ascontiguousarray(species, dtype=np.int8), True


def solve_h(pos, h, box, targets, hfact=1.2, tol=1e-8, maxit=100, tree=None, kk=0, species=None):
    """Solve h for ``targets`` in place; returns the tree (built here unless given). ``species`` (per
    particle): h from the number density of the particle's own species; None: of all (BF05 eq. 9).

    Raises
    ------
    HConvergenceError
        if the Newton-Raphson iteration fails for any particle (listing how many and which).
    """
    box = np.zeros(3) if box is None else np.asarray(box, dtype=np.float64)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    if tree is None:
        tree = Tree(pos, h, box)
    rsup = support(kk)
    spec, own = _own(species)
    radius = rsup * SEARCH_FACTOR * h[targets]
    todo = np.arange(len(targets))
    for attempt in range(60):
        tsub = targets[todo]
        offs, nbr = gather(tree, h, tsub, radius[todo])
        hout = np.empty(len(tsub))
        status = np.zeros(len(tsub), np.int8)
        _solve_h(
            tsub, offs, nbr, pos, box, h, radius[todo], hfact, tol, maxit, kk, rsup, hout, status, spec, own
        )
        h[tsub] = hout
        if np.any(status == 2):
            bad = tsub[status == 2]
            raise HConvergenceError(
                f"smoothing length did not converge for {len(bad)} particle(s) (first index {bad[0]})", bad
            )
        grow = status == 1
        if not np.any(grow):
            break
        radius[todo[grow]] *= 1.5
        todo = todo[grow]
    else:
        raise HConvergenceError(f"no neighbours found for {len(todo)} particle(s)", targets[todo])
    return tree


def compute_densities(
    pos, h, mass, species, box, targets, offs, nbr, kk=0, vel=None, vgrad=None, out=None, dvdx=None
):
    """rho_gas, rho_dust, number density and d(rho_own)/dh at ``targets`` from neighbour lists that contain
    every j with r_ij < 2 h_i (the symmetric lists do).

    With ``vel`` and ``vgrad = (divv, curlv)`` (arrays of length N), also div v and |curl v| at the gas
    targets from their gas neighbours, with the particle's own h and grad-h factor (Price 2012, eqs. 103-104):
    div v_a = -sum_b m_b v_ab . grad_a W_ab(h_a) / (Omega_a rho_a), curl v_a = sum_b m_b v_ab x grad_a
    W_ab(h_a) / (Omega_a rho_a), exact for a linear velocity field on a lattice (0 at dust targets). For
    Balsara's switch.

    With ``vel`` and ``dvdx`` (an (N, 9) array), also the velocity gradient of each target's own species,
    dvdx[i, 3 a + b] = d v_a / d x_b, from its own-species neighbours j: g M^-1 with g_ab = -sum_j m_j
    (v_i - v_j)_a (grad_i W_ij)_b and M_bc = -sum_j m_j (r_ij)_b (grad_i W_ij)_c, exact for a linear field on
    any arrangement (the usual g / (Omega_i rho_i) where M is near singular), for the drag reconstruction
    (:func:`dustsph.drag.pair_coefficients`).

    ``out``: four arrays of length N to write the results into at the targets (the other entries are left
    as they are); by default new arrays, zero at the other particles.
    """
    n = len(mass)
    if out is None:
        out = tuple(np.zeros(n) for _ in range(4))
    rho_g, rho_d, numden, drho_dh = out
    do = vel is not None and vgrad is not None
    tgrad = vel is not None and dvdx is not None
    divv, curlv = vgrad if do else (np.zeros(1), np.zeros(1))
    if vel is None:
        vel = np.zeros((1, 3))
    if dvdx is None:
        dvdx = np.zeros((1, 9))
    _densities(
        np.ascontiguousarray(targets, dtype=np.int64),
        offs,
        nbr,
        pos,
        np.asarray(box, dtype=np.float64),
        h,
        mass,
        species,
        kk,
        support(kk),
        rho_g,
        rho_d,
        numden,
        drho_dh,
        do,
        vel,
        divv,
        curlv,
        tgrad,
        dvdx,
    )
    return rho_g, rho_d, numden, drho_dh


@nb.njit(cache=True)
def int_max(a):
    """The largest entry of an integer array, 0 if it is empty (one pass; no numpy call overhead)."""
    m = 0
    for i in range(a.shape[0]):
        if a[i] > m or i == 0:
            m = a[i]
    return int(m)


@nb.njit(cache=True)
def _search_h(h, targets, factor, scalar, hs):
    """hs = h, then hs[targets] *= factor (per target; ``scalar`` where factor is empty)."""
    for i in range(h.shape[0]):
        hs[i] = h[i]
    for t in range(targets.shape[0]):
        hs[targets[t]] *= factor[t] if factor.shape[0] else scalar


@nb.njit(cache=True)
def next_search_factor(targets, h, h_before, out, base):
    """out[targets] = base * clip(h / h_before, 1, 1.5): the search widening for the targets' next
    evaluation, from the growth of h over this step (h_before: per target)."""
    for t in range(targets.shape[0]):
        i = targets[t]
        g = h[i] / h_before[t]
        if g < 1.0:
            g = 1.0
        elif g > 1.5:
            g = 1.5
        out[i] = base * g


def neighbours_and_h(
    tree, pos, h, box, targets, hfact=1.2, tol=1e-8, maxit=100, kk=0, factor=None, species=None
):
    """Solve h for ``targets`` in place and return their symmetric lists (every j with r_ij < support
    max(h_i, h_j), in tree-walk order), from one pair of tree walks per group of targets sharing a tree
    leaf: the walks collect every j within support * SEARCH_FACTOR * max(h_i, h_j) of the group at the
    current h (the guesses), which holds every pair of the final lists as long as no h grows by more
    than SEARCH_FACTOR; the h-n solve runs on those candidates, then each target keeps the pairs within
    the final supports. Particles whose h grows more (rare) go through :func:`solve_h`, and the lists are
    then searched again.

    ``factor`` (per target, default SEARCH_FACTOR) widens the search of each target: h may grow by that
    much before the slower path is needed (block steps pass the growth of the particle's last step). Only
    the targets' h can change, so the other particles enter with their own support. ``tree`` must hold
    the current positions (its ``hmax`` is refitted here). ``species`` (per particle): h from the number
    density of each target's own species (Laibe & Price 2012); None: of all particles (BF05 eq. 9); the
    lists are symmetric either way. Returns (offs, nbr) in the order of ``targets``.
    """
    box = np.asarray(box, dtype=np.float64)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    rsup = support(kk)
    hs = np.empty_like(h)  # the largest h each particle may reach here
    _search_h(
        h,
        targets,
        np.empty(0) if factor is None else np.ascontiguousarray(factor, dtype=np.float64),
        SEARCH_FACTOR,
        hs,
    )
    tree.refit(hs)
    order, st, gstart = leaf_groups(tree, targets)
    radius = rsup * hs[st]
    coffs, cand = group_candidates(st, gstart, radius, rsup, *tree.arrays(), hs)
    hout = np.empty(len(st))
    status = np.zeros(len(st), np.int8)
    spec, own = _own(species)
    _solve_h_groups(
        st, gstart, coffs, cand, pos, box, h, radius, hfact, tol, maxit, kk, rsup, hout, status, spec, own
    )
    worst = int_max(status)
    if worst == 2:
        bad = st[status == 2]
        raise HConvergenceError(
            f"smoothing length did not converge for {len(bad)} particle(s) (first index {bad[0]})", bad
        )
    h[st] = hout
    grow = st[status == 1] if worst == 1 else st[:0]
    if len(grow):  # h grew beyond the search radius: solve these with wider searches
        solve_h(pos, h, box, grow, hfact, tol, maxit, tree=tree, kk=kk, species=species)
        tree.refit(h)
    offs_s, nbr_s = select_pairs(st, gstart, coffs, cand, pos, box, h, rsup * h[st], rsup)
    offs, nbr = unsort_lists(order, offs_s, nbr_s)
    if len(grow):
        # only the growers and the targets within their (new) support can miss pairs, and those only
        # pairs with a grower: the growers' symmetric lists name exactly these. The growers take their
        # new lists; every other target gets the growers it lacks appended.
        go, gn = grouped(tree, h, grow, rsup * h[grow], rsup)
        where = np.full(len(h), -1, np.int64)
        where[targets] = np.arange(len(targets))
        offs, nbr = _repair(offs, nbr, where, grow, go, gn)
    return offs, nbr


@nb.njit(cache=True, parallel=True)
def _repair(offs, nbr, where, grow, go, gn):
    """Lists of the targets after some h grew past their search radius: grower k (row where[grow[k]])
    takes its list go/gn; every target t = where[j] in a grower's list that lacks the grower gets it
    appended. The growers' part is serial, the copy of every target's list parallel (each target writes
    its own rows), so the result does not depend on the thread count."""
    nt = offs.shape[0] - 1
    slot = np.full(nt, -1, np.int64)
    for k in range(grow.shape[0]):
        slot[where[grow[k]]] = k
    extra = np.zeros(nt, np.int64)
    add = np.zeros(gn.shape[0], np.bool_)  # entry (g -> j) of the growers' lists to append to j's list
    for k in range(grow.shape[0]):
        g = grow[k]
        for e in range(go[k], go[k + 1]):
            t = where[gn[e]]
            if t < 0 or slot[t] >= 0:  # not a target, or a grower itself (its list is replaced)
                continue
            found = False
            for q in range(offs[t], offs[t + 1]):
                if nbr[q] == g:
                    found = True
                    break
            if not found:
                add[e] = True
                extra[t] += 1
    new = np.zeros(nt + 1, np.int64)
    for t in range(nt):
        b = slot[t]
        n_own = go[b + 1] - go[b] if b >= 0 else offs[t + 1] - offs[t]
        new[t + 1] = new[t] + n_own + extra[t]
    out = np.empty(new[-1], nbr.dtype)
    fill = np.zeros(nt, np.int64)
    for t in nb.prange(nt):
        b = slot[t]
        if b >= 0:
            m = go[b + 1] - go[b]
            out[new[t] : new[t] + m] = gn[go[b] : go[b + 1]]
        else:
            m = offs[t + 1] - offs[t]
            out[new[t] : new[t] + m] = nbr[offs[t] : offs[t + 1]]
        fill[t] = new[t] + m
    for k in range(grow.shape[0]):
        for e in range(go[k], go[k + 1]):
            if add[e]:
                t = where[gn[e]]
                out[fill[t]] = grow[k]
                fill[t] += 1
    return new, out
