"""The compiled pair loops (gathered pairs, branch-free kernel passes, sums in list order) against the same
terms summed pair by pair in Python in list order, over random gas-dust clouds with unequal h, for both
kernel families and every switch of the terms: equal to the last bit. Also the branch-free kernel shapes
against the branching ones, bitwise."""

import numpy as np
import pytest

from dustsph.density import compute_densities
from dustsph.drag import drag_pair, drag_pair_shape, implicit_dust, pair_coefficients, reconstructed_slope
from dustsph.forces import hydro_accel, hydro_pair, reconstructed_vdotr
from dustsph.kernel import (
    dwk,
    dwk_select,
    kernel_code,
    kernel_dwdhk,
    kernel_fk,
    kernel_fk_select,
    kernel_wk,
    own_kernel_values,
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
        kv = np.zeros((3, 300))
        own_kernel_values(r2, 250, 0.9, kk, True, kv)
        want = [[fn(np.sqrt(x), 0.9, kk) for x in r2[:250]] for fn in (kernel_wk, kernel_dwdhk, kernel_fk)]
        assert np.array_equal(kv[:, :250], np.array(want)) and not kv[:, 250:].any()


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
        a["cs"], a["theta"], inv_rho_int, zeta, beta, all_pairs, gradh, a["omega"], a["fsw"], recon,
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


def _densities_reference(a, targets, kk):
    """rho_g, rho_d, n, d rho_own / dh, div v, |curl v| and the velocity gradients of compute_densities,
    pair by pair with branches on the species, summed in list order."""
    from dustsph.density import _velocity_gradient

    n = len(a["h"])
    out = np.zeros((6, n))
    dvdx = np.zeros((n, 9))
    pos, h, sp, mass, vel = a["pos"], a["h"], a["species"], a["mass"], a["vel"]
    rs = support(kk)
    for t, i in enumerate(targets):
        hi = h[i]
        far2 = rs * rs * hi * hi * (1.0 + 1e-12)
        sg = sd = sn = dh = dv = cx = cy = cz = 0.0
        g = [0.0] * 9
        m = [0.0] * 6
        for k in range(a["offs"][t], a["offs"][t + 1]):
            j = int(a["nbr"][k])
            dx, dy, dz = pos[i] - pos[j]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 > far2:
                continue
            r = np.sqrt(r2)
            w = kernel_wk(r, hi, kk)
            sn += w
            if sp[j] == sp[i]:
                dh += mass[j] * kernel_dwdhk(r, hi, kk)
                if j != i:
                    c = mass[j] * kernel_fk(r, hi, kk)
                    u = [c * (vel[i, b] - vel[j, b]) for b in range(3)]
                    for ab, (ua, x) in enumerate((ua, x) for ua in u for x in (dx, dy, dz)):
                        g[ab] -= ua * x
                    for e, (x, y) in enumerate(((dx, dx), (dx, dy), (dx, dz), (dy, dy), (dy, dz), (dz, dz))):
                        m[e] -= c * x * y
            if sp[j] == GAS:
                sg += mass[j] * w
                if sp[i] == GAS and j != i:
                    c = mass[j] * kernel_fk(r, hi, kk)
                    vx, vy, vz = vel[i] - vel[j]
                    dv -= c * (vx * dx + vy * dy + vz * dz)
                    cx += c * (vy * dz - vz * dy)
                    cy += c * (vz * dx - vx * dz)
                    cz += c * (vx * dy - vy * dx)
            else:
                sd += mass[j] * w
        out[:4, i] = sg, sd, sn, dh
        if sp[i] == GAS:
            orho = sg + hi / 3.0 * dh
            norm = 1.0 / orho if orho > 0.1 * sg else 1.0 / sg
            out[4, i] = dv * norm
            out[5, i] = np.sqrt(cx * cx + cy * cy + cz * cz) * norm
        _velocity_gradient(dvdx, i, *g, *m, sg if sp[i] == GAS else sd, hi / 3.0 * dh)
    return out, dvdx


@pytest.mark.parametrize("kernel", ["M4", "M6"])
def test_densities_are_the_pair_terms_summed_in_list_order(kernel):
    kk = kernel_code(kernel)
    a = _cloud(9, kk=kk)
    n = len(a["h"])
    targets = np.arange(n)[1::2].copy()
    offs = np.concatenate([[0], np.cumsum(np.diff(a["offs"])[targets])]).astype(np.int64)
    nbr = np.concatenate([a["nbr"][a["offs"][t] : a["offs"][t + 1]] for t in targets])
    sub = a | {"offs": offs, "nbr": nbr}
    out = tuple(np.full(n, 7.0) for _ in range(4))
    vgrad = (np.full(n, 7.0), np.full(n, 7.0))
    dvdx = np.full((n, 9), 7.0)
    compute_densities(
        a["pos"], a["h"], a["mass"], a["species"], np.zeros(3), targets, offs, nbr, kk=kk, vel=a["vel"],
        vgrad=vgrad, out=out, dvdx=dvdx,
    )  # fmt: skip
    ref, ref_dvdx = _densities_reference(sub, targets, kk)
    got = np.array([*out, *vgrad])
    assert np.array_equal(got[:, targets], ref[:, targets])
    assert np.array_equal(dvdx[targets], ref_dvdx[targets])
    others = np.setdiff1d(np.arange(n), targets)
    assert (got[:, others] == 7.0).all() and (dvdx[others] == 7.0).all()
    gas = targets[a["species"][targets] == GAS]
    assert np.abs(ref[4, gas]).min() > 0 and (ref[1, targets] > 0).mean() > 0.9  # div v, both species
    # without the velocity terms: the same densities
    plain = compute_densities(
        a["pos"], a["h"], a["mass"], a["species"], np.zeros(3), targets, offs, nbr, kk=kk
    )
    assert np.array_equal(np.array(plain)[:, targets], ref[:4, targets])


def _coefficients_reference(a, targets, kk, kind, mode, backreaction, norm, own_norm, limiter):
    """pair_coefficients entry by entry with branches (the drag kernels through drag_pair_shape)."""
    sp, h, pos, mass, rho = a["species"], a["h"], a["pos"], a["mass"], a["rho_own"]
    n = len(h)
    coef = np.zeros(len(a["nbr"]))
    regimes = np.zeros((len(targets), 4), np.int64)
    trace = np.zeros(n)
    frec = np.zeros((n, 3))
    unc = np.zeros(n)
    norm = norm.copy()
    inline = own_norm and not backreaction
    for t, i in enumerate(targets):
        tr = ssum = 0.0
        fx = fy = fz = 0.0
        npair = nun = 0
        for k in range(a["offs"][t], a["offs"][t + 1]):
            j = int(a["nbr"][k])
            if sp[j] == sp[i] or (sp[i] == GAS and not backreaction):
                continue
            dx, dy, dz = pos[i] - pos[j]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 == 0.0:
                continue
            r = np.sqrt(r2)
            dbar, den = drag_pair_shape(r, r2, h[i], h[j], kind, kk)
            c, reg = drag_pair(
                i, j, r2, dbar, den, a["vel"], mass, sp, rho, a["cs"], mode, 2e-3, 1.0, 0.5, 1.3, 0.4
            )
            if sp[i] == DUST and reg >= 0:
                regimes[t, reg] += 1
            if inline:
                ssum += mass[j] / rho[j] * dbar * r2 / den
            elif norm[0] >= 0.0:
                c /= 0.5 * (norm[i] + norm[j]) if backreaction else norm[i]
            coef[k] = c
            tr += c
            if limiter > 0 and c != 0.0:
                sl, opposite = reconstructed_slope(a["dvdx"], i, j, dx, dy, dz, r, limiter)
                npair += 1
                nun += opposite and limiter == 1
                f = c * sl / r
                fx += f * dx
                fy += f * dy
                fz += f * dz
        if inline and sp[i] == DUST:
            norm[i] = ssum
            tr = 0.0
            for k in range(a["offs"][t], a["offs"][t + 1]):
                if coef[k] != 0.0:
                    coef[k] /= ssum
                    tr += coef[k]
            if npair:
                fx, fy, fz = fx / ssum, fy / ssum, fz / ssum
        trace[i] = tr
        if limiter > 0:
            frec[i] = fx, fy, fz
            unc[i] = nun / npair if npair else 0.0
    return coef, regimes, trace, frec, unc, norm


@pytest.mark.parametrize(
    "kernel, kind, mode, backreaction, own_norm, limiter",
    [
        ("M4", 0, 0, False, True, 1),  # the disc default: physical drag, dust rows normalised, MC slopes
        ("M6", 1, 0, False, False, 0),
        ("M4", 0, 2, True, False, 2),  # backreaction with the symmetric normalisation
        ("M6", 0, 1, True, False, 1),
    ],
)
def test_drag_coefficients_are_the_pair_terms_in_list_order(
    kernel, kind, mode, backreaction, own_norm, limiter
):
    kk = kernel_code(kernel)
    a = _cloud(13, kk=kk)
    n = len(a["h"])
    targets = np.arange(n)[::2].copy()
    offs = np.concatenate([[0], np.cumsum(np.diff(a["offs"])[targets])]).astype(np.int64)
    nbr = np.concatenate([a["nbr"][a["offs"][t] : a["offs"][t + 1]] for t in targets])
    sub = a | {"offs": offs, "nbr": nbr}
    rng = np.random.default_rng(2)
    norm = rng.uniform(0.8, 1.2, n) if (backreaction or not own_norm) and mode != 1 else np.zeros(n)
    if mode == 1:
        norm = np.array([-1.0])  # no normalisation
    ref = _coefficients_reference(sub, targets, kk, kind, mode, backreaction, norm, own_norm, limiter)
    coef = np.full(len(nbr), 7.0)
    regimes = np.zeros((len(targets), 4), np.int64)
    trace = np.full(n, 7.0)
    frec = np.zeros((n, 3))
    unc = np.zeros(n)
    got_norm = norm.copy()
    pair_coefficients(
        targets, offs, nbr, a["pos"], a["vel"], a["mass"], a["h"], a["species"], np.zeros(3), a["rho_own"],
        a["cs"], mode, 2e-3, 1.0, 0.5, 1.3, 0.4, kind, kk, backreaction, got_norm, coef, regimes, trace,
        own_norm, a["dvdx"], limiter, frec, unc,
    )  # fmt: skip
    assert np.array_equal(coef, ref[0])
    assert np.array_equal(regimes, ref[1])
    assert np.array_equal(trace[targets], ref[2][targets])
    assert np.array_equal(frec, ref[3]) and np.array_equal(unc, ref[4])
    assert np.array_equal(got_norm, ref[5])
    assert (coef != 0).sum() > 100


def test_implicit_drag_is_the_pair_sums_in_list_order():
    """implicit_dust against its loop written in Python with the zero coefficients skipped by a branch:
    the same velocities to the last bit (with substeps, a closing-kick shift and the forcing)."""
    a = _cloud(17)
    n = len(a["h"])
    rng = np.random.default_rng(4)
    targets = np.flatnonzero(a["species"] == DUST)[::2].copy()
    rows = targets.copy()  # rows of the full lists
    offs, nbr, pos = a["offs"], a["nbr"], a["pos"]
    coef = np.where(a["species"][nbr] == GAS, rng.uniform(0.5, 2.0, len(nbr)), 0.0)
    vbase = rng.normal(size=(n, 3))
    acc = rng.normal(size=(n, 3))
    frec = rng.normal(size=(n, 3))
    shift = rng.uniform(0.0, 0.1, len(targets))
    tau = rng.uniform(0.05, 0.1, len(targets))
    nsub = rng.integers(1, 4, len(targets))
    vout = np.full((n, 3), 7.0)
    args = (coef, a["vel"], vbase, shift, acc, tau, nsub, vout, True, frec)
    implicit_dust(targets, rows, offs, nbr, pos, np.zeros(3), *args)
    for t, i in enumerate(targets):
        dt = tau[t] / nsub[t]
        m = np.zeros(6)
        b0 = np.zeros(3)
        ba = np.zeros(3)
        for k in range(offs[i], offs[i + 1]):
            c = coef[k]
            if c == 0.0:
                continue
            j = nbr[k]
            d = pos[i] - pos[j]
            r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            cv = [c * d[0] / r2, c * d[1] / r2, c * d[2] / r2]
            for e, (x, y) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
                m[e] += cv[x] * d[y]
            sh = shift[t]
            pv = (vbase[j, 0] - sh * acc[j, 0]) * d[0] + (vbase[j, 1] - sh * acc[j, 1]) * d[1]
            pv = pv + (vbase[j, 2] - sh * acc[j, 2]) * d[2]
            pa = acc[j, 0] * d[0] + acc[j, 1] * d[1] + acc[j, 2] * d[2]
            for x in range(3):
                b0[x] += cv[x] * pv
                ba[x] += cv[x] * pa
        a00, a01, a02, a11, a12, a22 = (
            1.0 + dt * m[0],
            dt * m[1],
            dt * m[2],
            1.0 + dt * m[3],
            dt * m[4],
            1.0 + dt * m[5],
        )
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        ax = acc[i] + frec[i]
        v = a["vel"][i].copy()
        for sub in range(nsub[t]):
            f = (sub + 1) * dt
            r = [v[x] + dt * ax[x] + dt * (b0[x] + f * ba[x]) for x in range(3)]
            v = [
                (c00 * r[0] + c01 * r[1] + c02 * r[2]) / det,
                (c01 * r[0] + c11 * r[1] + c12 * r[2]) / det,
                (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det,
            ]
        assert np.array_equal(vout[i], np.array(v)), i
    others = np.setdiff1d(np.arange(n), targets)
    assert (vout[others] == 7.0).all()
