"""Smoothing lengths from the number density of all species, and the species densities (BF05 eqs. 8-9).

h_i = h_fact * n_i^(-1/3) with n_i = sum_j W(r_ij, h_i) over gas and dust neighbours (Ott & Schnetter 2003),
solved per particle by safeguarded Newton-Raphson (Price & Monaghan 2007) on
g(h) = sum_j w(r_ij / h) / pi - h_fact^3, which is monotonic in h and has a single root.
Then rho_gas_i = sum_{gas j} m_j W(r_ij, h_i) and rho_dust_i = sum_{dust j} m_j W(r_ij, h_i) at every particle
(gas density at dust particles is needed by the drag and the diagnostics; dust density at gas particles by
the void fractions). A particle whose h does not converge is reported, never hidden.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .kernel import dwk, kernel_dwdhk, kernel_wk, support, wk
from .neighbours import Tree, gather, separation

SEARCH_FACTOR = 1.1  # gather radius = support * h_guess * SEARCH_FACTOR


class HConvergenceError(RuntimeError):
    """The h-n iteration failed for some particles."""

    def __init__(self, msg, bad):
        super().__init__(msg)
        self.bad = bad


@nb.njit(cache=True, parallel=True)
def _solve_h(targets, offs, nbr, pos, box, hguess, radius, hfact, tol, maxit, kk, rsup, hout, status):
    """status: 0 ok, 1 needs a larger search radius, 2 not converged."""
    target = hfact * hfact * hfact
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        s = offs[t]
        e = offs[t + 1]
        rr = np.empty(e - s)  # candidate distances, computed once
        for k in range(s, e):
            j = nbr[k]
            dx, dy, dz, r2 = separation(pos, i, j, box)
            rr[k - s] = np.sqrt(r2)
        hmax = radius[t] / rsup
        # value at the largest h the search radius allows
        gmax = -target
        for k in range(e - s):
            gmax += wk(rr[k] / hmax, kk)
        if gmax < 0.0:
            status[t] = 1
            hout[t] = hmax
            continue
        a = 0.0
        b = hmax
        h = min(max(hguess[i], 1e-3 * hmax), hmax)
        ok = False
        for it in range(maxit):
            g = -target
            dg = 0.0
            inv = 1.0 / h
            for k in range(e - s):
                q = rr[k] * inv
                if q < rsup:
                    g += wk(q, kk)
                    dg -= q * dwk(q, kk) * inv
            if g < 0.0:
                a = h
            else:
                b = h
            hnew = h - g / dg if dg > 0.0 else 0.5 * (a + b)
            if not (hnew > a and hnew < b):
                hnew = 0.5 * (a + b)
            if abs(hnew - h) < tol * h:
                h = hnew
                ok = True
                break
            h = hnew
        hout[t] = h
        status[t] = 0 if ok else 2


@nb.njit(cache=True, parallel=True)
def _densities(targets, offs, nbr, pos, box, h, mass, species, kk, rho_g, rho_d, numden, drho_own_dh):
    for t in nb.prange(targets.shape[0]):
        i = targets[t]
        hi = h[i]
        sg = 0.0
        sd = 0.0
        sn = 0.0
        dh = 0.0
        for k in range(offs[t], offs[t + 1]):
            j = nbr[k]
            dx, dy, dz, r2 = separation(pos, i, j, box)
            r = np.sqrt(r2)
            w = kernel_wk(r, hi, kk)
            sn += w
            if species[j] == species[i]:
                dh += mass[j] * kernel_dwdhk(r, hi, kk)
            if species[j] == 0:
                sg += mass[j] * w
            else:
                sd += mass[j] * w
        rho_g[i] = sg
        rho_d[i] = sd
        numden[i] = sn
        drho_own_dh[i] = dh


def solve_h(pos, h, box, targets, hfact=1.2, tol=1e-8, maxit=100, tree=None, kk=0):
    """Solve h for ``targets`` in place; returns (tree, offs, nbr) of the final gather lists.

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
    radius = rsup * SEARCH_FACTOR * h[targets]
    todo = np.arange(len(targets))
    offs_all = nbr_all = None
    for attempt in range(60):
        tsub = targets[todo]
        offs, nbr = gather(tree, h, tsub, radius[todo])
        hout = np.empty(len(tsub))
        status = np.zeros(len(tsub), np.int8)
        _solve_h(tsub, offs, nbr, pos, box, h, radius[todo], hfact, tol, maxit, kk, rsup, hout, status)
        h[tsub] = hout
        if np.any(status == 2):
            bad = tsub[status == 2]
            raise HConvergenceError(f"smoothing length did not converge for {len(bad)} particle(s) "
                                    f"(first index {bad[0]})", bad)
        grow = status == 1
        if not np.any(grow):
            break
        radius[todo[grow]] *= 1.5
        todo = todo[grow]
    else:
        raise HConvergenceError(f"no neighbours found for {len(todo)} particle(s)", targets[todo])
    return tree


def compute_densities(pos, h, mass, species, box, targets, offs, nbr, kk=0):
    """rho_gas, rho_dust, number density and d(rho_own)/dh at ``targets`` from neighbour lists that contain
    every j with r_ij < 2 h_i (the symmetric lists do)."""
    n = len(mass)
    rho_g = np.zeros(n)
    rho_d = np.zeros(n)
    numden = np.zeros(n)
    drho_dh = np.zeros(n)
    _densities(np.ascontiguousarray(targets, dtype=np.int64), offs, nbr, pos, np.asarray(box, dtype=np.float64),
               h, mass, species, kk, rho_g, rho_d, numden, drho_dh)
    return rho_g, rho_d, numden, drho_dh
