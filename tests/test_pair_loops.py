"""The compiled pair loops (gathered pairs, branch-free kernel passes, sums in list order) against the same
terms summed pair by pair in Python in list order, over random gas-dust clouds with unequal h, for both
kernel families and every switch of the terms: equal to the last bit. Also the branch-free kernel shapes
against the branching ones, bitwise."""

import numpy as np
import pytest

from dustsph.forces import hydro_accel, hydro_pair, reconstructed_vdotr
from dustsph.kernel import (
    dwk,
    dwk_select,
    kernel_code,
    kernel_fk,
    kernel_fk_select,
    pair_gradients,
    support,
    wk,
    wk_select,
)
from dustsph.particles import DUST, GAS


def _cloud(seed, n=160, kk=0):
    """A random cloud of gas and dust with h varying by 2x and symmetric lists (r < support max(h_i, h_j),
    each in a shuffled order), and random state arrays."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1.0, 1.0, (n, 3))
    h = rng.uniform(0.2, 0.4, n)
    species = np.where(rng.random(n) < 0.5, GAS, DUST).astype(np.int8)
    rs = support(kk)
    d = pos[:, None, :] - pos[None, :, :]
    r = np.sqrt((d**2).sum(-1))
    offs = [0]
    nbr = []
    for i in range(n):
        js = np.flatnonzero(r[i] < rs * np.maximum(h[i], h))
        nbr.extend(rng.permutation(js))
        offs.append(len(nbr))
    gas = species == GAS
    a = {
        "offs": np.array(offs, np.int64),
        "nbr": np.array(nbr, np.int32),
        "pos": pos,
        "vel": rng.normal(size=(n, 3)),
        "mass": rng.uniform(0.5, 2.0, n),
        "h": h,
        "species": species,
        "rho_own": rng.uniform(0.5, 2.0, n),
        "pres": np.where(gas, rng.uniform(0.1, 1.0, n), 0.0),
        "cs": rng.uniform(0.5, 1.5, n),
        "theta": np.where(gas, rng.uniform(0.9, 1.0, n), 1.0),
        "omega": rng.uniform(0.8, 1.2, n),
        "fsw": rng.uniform(0.0, 1.0, n),
        "dvdx": rng.normal(size=(n, 9)),
    }
    return a


def test_branch_free_kernel_shapes_are_bitwise_the_branching_ones():
    q = np.concatenate([np.linspace(0.0, 3.5, 7001), [1e-7, 1e-6, 1.0, 2.0, 3.0, np.nextafter(1.0, 0.0)]])
    for kk in (0, 1):
        for x in q:
            assert wk_select(x, kk) == wk(x, kk)
            assert dwk_select(x, kk) == dwk(x, kk)
            for h in (0.3, 1.7):
                r = x * h
                assert kernel_fk_select(r, h, h * h * h * h * h, kk) == kernel_fk(r, h, kk)
        rng = np.random.default_rng(kk)
        r2 = rng.uniform(0.0, 9.0, 300)
        hj = rng.uniform(0.5, 1.5, 300)
        f = np.zeros((2, 300))
        pair_gradients(r2, hj, 250, 1.1, kk, f)
        want = [
            [kernel_fk(np.sqrt(x), h, kk) for x, h in zip(r2[:250], hs)] for hs in (np.full(250, 1.1), hj)
        ]
        assert np.array_equal(f[:, :250], np.array(want))
        assert not f[:, 250:].any()  # nothing written beyond m


def _pair_reference(i, j, dx, dy, dz, r2, fi, fj, a, zeta, beta, all_pairs, gradh, recon, noise, inv_rho_int):
    """One pair's (c, s) written with branches, case by case (docs of :func:`dustsph.forces.gas_pair`)."""
    sp, h, rho, pres, cs, th, om = (a[k] for k in ("species", "h", "rho_own", "pres", "cs", "theta", "omega"))
    fbar = 0.5 * (fi + fj)
    if sp[i] == GAS and sp[j] == GAS:
        ri, rj = rho[i], rho[j]
        if gradh:
            pterm = pres[i] * th[i] / (om[i] * ri * ri) * fi + pres[j] * th[j] / (om[j] * rj * rj) * fj
        else:
            pterm = (pres[i] * th[i] / (ri * ri) + pres[j] * th[j] / (rj * rj)) * fbar
        v = a["vel"]
        vdotr = (v[i, 0] - v[j, 0]) * dx + (v[i, 1] - v[j, 1]) * dy + (v[i, 2] - v[j, 2]) * dz
        term, sig = 0.0, 0.0
        if vdotr < 0.0 or all_pairs:
            hbar = 0.5 * (h[i] + h[j])
            mu = hbar * vdotr / (r2 + 1e-3 * hbar * hbar)
            cbar = 0.5 * (cs[i] + cs[j])
            visc = -zeta * cbar * mu
            mub = 0.0
            if recon or noise > 0.0:
                vrec = reconstructed_vdotr(i, j, dx, dy, dz, vdotr, a["dvdx"])
                mub = hbar * vrec / (r2 + 1e-3 * hbar * hbar)
                if noise > 0.0:
                    visc -= noise * cbar * mub
            if vdotr < 0.0:
                if recon:
                    visc += beta * mub * mub
                    sig = -mub
                else:
                    fab = 0.5 * (a["fsw"][i] + a["fsw"][j])
                    visc += beta * fab * mu * mu
                    sig = -fab * mu
            term += visc / (0.5 * (ri + rj))
        return -a["mass"][j] * (term * fbar + pterm), sig
    g = i if sp[i] == GAS else j
    return -a["mass"][j] * pres[g] * inv_rho_int / rho[g] * fbar, 0.0


def _hydro_reference(a, targets, kk, pair, **terms):
    n = len(a["h"])
    acc = np.zeros((n, 3))
    vsig = np.zeros(n)
    pos, h, sp = a["pos"], a["h"], a["species"]
    for t, i in enumerate(targets):
        ax = ay = az = vmax = 0.0
        for k in range(a["offs"][t], a["offs"][t + 1]):
            j = int(a["nbr"][k])
            if j == i or (sp[i] == DUST and sp[j] == DUST):
                continue
            dx, dy, dz = pos[i] - pos[j]
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            c, s = pair(i, j, dx, dy, dz, r2, kernel_fk(r, h[i], kk), kernel_fk(r, h[j], kk), a, kk, **terms)
            if s > vmax:
                vmax = s
            ax += c * dx
            ay += c * dy
            az += c * dz
        acc[i] = ax, ay, az
        vsig[i] = vmax
    return acc, vsig


def _compiled_pair(
    i, j, dx, dy, dz, r2, fi, fj, a, kk, zeta, beta, all_pairs, gradh, recon, noise, inv_rho_int
):
    return hydro_pair(
        i, j, dx, dy, dz, r2, fi, fj, a["vel"], a["mass"], a["h"], a["species"], a["rho_own"], a["pres"],
        a["cs"], a["theta"], inv_rho_int, zeta, beta, all_pairs, gradh, a["omega"], kk, a["fsw"], recon,
        noise, a["dvdx"],
    )  # fmt: skip


def _python_pair(i, j, dx, dy, dz, r2, fi, fj, a, kk, **terms):
    return _pair_reference(i, j, dx, dy, dz, r2, fi, fj, a, **terms)


@pytest.mark.parametrize("kernel", ["M4", "M6"])
@pytest.mark.parametrize(
    "terms",
    [
        dict(zeta=0.1, beta=0.0, all_pairs=True, gradh=False, recon=False, noise=5.0),  # the disc default
        dict(zeta=0.7, beta=1.4, all_pairs=False, gradh=True, recon=False, noise=0.0),
        dict(zeta=0.7, beta=2.0, all_pairs=True, gradh=False, recon=True, noise=1.0),
    ],
)
def test_hydro_accel_is_the_pair_terms_summed_in_list_order(kernel, terms):
    kk = kernel_code(kernel)
    a = _cloud(7, kk=kk)
    n = len(a["h"])
    targets = np.arange(n)[::3].copy()  # a block step's subset; the lists are those of the targets
    offs = np.concatenate([[0], np.cumsum(np.diff(a["offs"])[targets])]).astype(np.int64)
    nbr = np.concatenate([a["nbr"][a["offs"][t] : a["offs"][t + 1]] for t in targets])
    sub = a | {"offs": offs, "nbr": nbr}
    acc = np.full((n, 3), 7.0)
    vsig = np.full(n, 7.0)
    hydro_accel(
        targets, offs, nbr, a["pos"], a["vel"], a["mass"], a["h"], a["species"], np.zeros(3), a["rho_own"],
        a["pres"], a["cs"], a["theta"], 0.3, terms["zeta"], terms["beta"], terms["all_pairs"], terms["gradh"],
        a["omega"], kk, acc, vsig, a["fsw"], terms["recon"], terms["noise"], a["dvdx"],
    )  # fmt: skip
    for pair in (_compiled_pair, _python_pair):  # the loop's sums, then the select forms' values
        ref_acc, ref_vsig = _hydro_reference(sub, targets, kk, pair, inv_rho_int=0.3, **terms)
        assert np.array_equal(acc[targets], ref_acc[targets]), pair.__name__
        assert np.array_equal(vsig[targets], ref_vsig[targets]), pair.__name__
    others = np.setdiff1d(np.arange(n), targets)
    assert (acc[others] == 7.0).all() and (vsig[others] == 7.0).all()  # only the targets are written
    assert (ref_vsig[targets] > 0).sum() > 10 and np.abs(ref_acc[targets]).min() > 0
