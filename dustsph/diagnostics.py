"""Disc diagnostics shared by the run log, the run summary and the reductions: resolution per radius
(h/H), the equivalent Shakura-Sunyaev viscosity, the gas velocity dispersion, stopping times and Stokes
numbers, the drag regime, mu, and where two-fluid SPH overdamps the drag (h > c_s t_s).

References: BF05 section 3.5 (h > H: unresolved), eqs. (19) and (21); Lodato & Price 2010 (alpha_SS of
the SPH viscosity terms); Laibe & Price 2012 (overdamping where h > c_s t_s).
"""

from __future__ import annotations

import numpy as np

from .analysis import theory
from .drag import lambda_rho_code

N_RADIAL_BINS = 8  # log-spaced radial bins of the resolution profiles


def sph_densities(snap, with_partners: bool = False):
    """Gas and dust densities (code units) at EVERY particle of ``snap``, by SPH gather sums with the
    snapshot's h and the kernel of its run (:func:`dustsph.density.compute_densities`, BF05 eq. 8).

    A dust particle whose own kernel holds no gas can still lie inside gas kernels, and the pair drag acts
    there (the pairs reach max(h_d, h_g); their t_s takes the gas particle's density): its rho_gas is the
    scatter estimate sum_g m_g W(r, h_g) instead, so rho_gas at a dust particle is the gas density its drag
    sees. With ``with_partners`` also the number of gas particles within reach of each particle."""
    from .config import Physics
    from .density import compute_densities
    from .kernel import kernel_code, support
    from .neighbours import Tree, symmetric
    from .particles import GAS

    p = snap.particles
    if p.n == 0:
        return (np.zeros(0), np.zeros(0)) + ((np.zeros(0, np.int64),) if with_partners else ())
    ph = Physics.from_dict(snap.config.get("physics") or {})
    kk = kernel_code(ph.kernel)
    box = np.asarray(ph.box, dtype=np.float64)
    tree = Tree(p.pos, p.h, box)
    targets = np.arange(p.n, dtype=np.int64)
    offs, nbr = symmetric(tree, p.h, targets, support(kk))
    rho_g, rho_d, _, _ = compute_densities(p.pos, p.h, p.mass, p.species, box, targets, offs, nbr, kk)
    i = np.repeat(targets, np.diff(offs))
    gas_j = p.species[nbr] == GAS
    partners = np.bincount(i[gas_j & (i != nbr)], minlength=p.n)
    lone = np.nonzero((p.species != GAS) & (rho_g <= 0) & (partners > 0))[0]
    if len(lone):
        from .analysis.interpolate import _w_np

        sel = np.isin(i, lone) & gas_j
        a, b = i[sel], nbr[sel]
        d = p.pos[a] - p.pos[b]
        per = box > 0
        d[:, per] -= box[per] * np.round(d[:, per] / box[per])
        hb = p.h[b]
        w = p.mass[b] * _w_np(np.linalg.norm(d, axis=1) / hb, kk) / hb**3
        rho_g[lone] = np.bincount(a, w, p.n)[lone]
    return (rho_g, rho_d) + ((partners,) if with_partners else ())


def disc_geometry(pos, ph):
    """Cylindrical R, Keplerian Omega and c_s of the run's equation of state at ``pos`` (code units), or
    None where the run has no star (``ph``: a :class:`~dustsph.config.Physics`)."""
    from .eos import sound_speed

    if not ph.gravity:
        return None
    R = np.hypot(pos[:, 0], pos[:, 1])
    with np.errstate(divide="ignore"):
        omega = np.sqrt(float(ph.M_star) / np.maximum(R, 1e-300) ** 3)
    return R, omega, sound_speed(pos, ph.to_dict())


def radial_bins(R, nbins: int = N_RADIAL_BINS, min_count: int = 3):
    """Log-spaced radial bins over the extent of R: (R_lo, R_hi, selection) of each bin holding at least
    ``min_count`` of the R."""
    edges = np.geomspace(max(R.min(), 1e-6), R.max() * (1 + 1e-9), nbins + 1)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (R >= a) & (R < b)
        if sel.sum() >= min_count:
            out.append((a, b, sel))
    return out


def alpha_ss(zeta: float, h_over_H):
    """Shakura-Sunyaev alpha of the linear (zeta) viscosity term on all pairs: zeta h / (10 H)."""
    return zeta * h_over_H / 10


def alpha_ss_beta(beta: float, switch_mean: float, h_over_H):
    """alpha_SS of the quadratic (beta) term behind a switch of mean value f: 9 / (70 pi) beta f (h/H)^2
    (Lodato & Price 2010)."""
    return 9 / (70 * np.pi) * beta * switch_mean * h_over_H * h_over_H


def stopping_times(ph, c, rho_g, rho_d, cs):
    """Stopping times of dust in gas of density rho_g (dust density rho_d) by the run's drag mode: Epstein
    (BF05 eq. 19) for 'physical' (inf without a grain size), the constant for 'constant-ts', and
    rho_d / K for 'constant-K' (``c``: the run's :class:`~dustsph.evaluation.Constants`)."""
    if ph.drag_mode == "physical" and c.s_code > 0:
        return theory.stopping_time_epstein(np.maximum(rho_g, 1e-300), cs, c.s_code, c.rho_int)
    if ph.drag_mode == "constant-ts":
        return np.full(len(rho_g), ph.drag_ts)
    return np.maximum(rho_d, 1e-300) / ph.drag_K


def stokes_regime(s_code: float, rho_g, sigma_h2_cm2: float):
    """Where a grain of radius s is in the Stokes regime, s >= 9 lambda / 4, lambda = m_H2 / (sigma_H2
    rho_g) (BF05 section 2; the drag's own criterion, :func:`dustsph.drag.stopping_time`)."""
    return s_code >= 2.25 * (lambda_rho_code(sigma_h2_cm2) / rho_g)


def overdamped(h, cs, ts):
    """Where two-fluid SPH overdamps the drag: h > c_s t_s (Laibe & Price 2012)."""
    return h > cs * ts


#: radial ranges of the noise table of issue 26 (au)
NOISE_RANGES_AU = ((10.0, 20.0), (20.0, 40.0), (40.0, 80.0), (80.0, 160.0))


def velocity_dispersion(pos, vel, cs, omega, ranges, cells_per_range: int = 16, z_cell: float = 0.5):
    """Dispersion of the gas v_R and v_z in units of the local c_s, per radial range (code lengths).

    Two estimators per range, each a root-mean-square of v / c_s minus a mean:
    ``range``: about the mean of the whole range (the run log's and issue 26's table);
    ``local``: about the mean of an axisymmetric cell of the (R, z) plane, ``cells_per_range`` log-spaced
    radial bins per range and bins of ``z_cell`` H in z (|z| > 2 H: one bin per side), with each cell's
    n / (n - 1) correction and cells of one particle left out. The local mean removes coherent flows
    (the breathing of a disc started out of vertical equilibrium: v_z ~ z), which the range mean keeps.

    Returns {(lo, hi): {"n", "sigma_R", "sigma_z", "sigma_R_local", "sigma_z_local"}}.
    """
    R = np.hypot(pos[:, 0], pos[:, 1])
    vr = (pos[:, 0] * vel[:, 0] + pos[:, 1] * vel[:, 1]) / np.maximum(R, 1e-300) / cs
    vz = vel[:, 2] / cs
    zh = pos[:, 2] * omega / cs
    out = {}
    for lo, hi in ranges:
        sel = (R >= lo) & (R < hi)
        n = int(sel.sum())
        row = {"n": n}
        if n < 2:
            out[(lo, hi)] = {**row, **dict.fromkeys(("sigma_R", "sigma_z", "sigma_R_local", "sigma_z_local"))}
            continue
        ir = np.minimum(
            (np.log(R[sel] / lo) / np.log(hi / lo) * cells_per_range).astype(np.int64), cells_per_range - 1
        )
        nz = int(round(2.0 / z_cell))
        iz = np.clip(np.floor(zh[sel] / z_cell).astype(np.int64), -nz - 1, nz) + nz + 1
        _, inv, cnt = np.unique(ir * (2 * nz + 3) + iz, return_inverse=True, return_counts=True)
        for name, v in (("R", vr[sel]), ("z", vz[sel])):
            row[f"sigma_{name}"] = float(np.std(v))
            mean = np.bincount(inv, v) / cnt
            k = cnt[inv]
            ok = k > 1
            # None where every cell of the range holds a single particle (no local mean to measure about)
            row[f"sigma_{name}_local"] = (
                float(np.sqrt(np.sum((v - mean[inv])[ok] ** 2 * (k[ok] / (k[ok] - 1.0))) / ok.sum()))
                if ok.any()
                else None
            )
        out[(lo, hi)] = row
    return out


def viscous_alpha(sim, ranges, n_radii: int = 8) -> list:
    """The Shakura-Sunyaev alpha of the artificial viscosity as it acts in ``sim`` (right after a full
    evaluation), per radial range (code lengths): the viscous accelerations (those of
    :func:`dustsph.forces.hydro_accel` minus those with zeta = beta = av_noise = 0) of the gas inside R
    exert no net torque on each other (central, equal and opposite pair forces), so their torque T(R) is
    the one the disc outside exerts across R; in a Keplerian disc T = -3 pi R^2 nu Sigma Omega, so
    alpha = nu Omega / c_s^2 = -T / (3 pi R^2 Sigma c_s^2). Evaluated at ``n_radii`` log-spaced radii per
    range (Sigma from the gas mass within R (1 +- 0.1)) and averaged (None where the gas is too sparse):
    the zeta term, the beta term with its switch and the noise term together, with what the particle noise
    does to them. A measurement, unlike :func:`alpha_ss` and :func:`alpha_ss_beta`."""
    from .forces import hydro_accel
    from .particles import GAS

    s = sim.state
    p = s.p
    ph = sim.phys
    if sim.offs is None or len(sim.offs) != p.n + 1:
        raise ValueError("viscous_alpha needs the neighbour lists of a full evaluation")
    targets = sim.all_rows()
    vel = np.ascontiguousarray(p.vel)
    grads = s.dvdx is not None and (ph.av_switch == "reconstructed" or ph.av_noise > 0)
    acc = []
    for zeta, beta, noise in ((ph.zeta, ph.av_beta, ph.av_noise), (0.0, 0.0, 0.0)):
        a = np.zeros((p.n, 3))
        hydro_accel(
            targets, sim.offs, sim.nbr, p.pos, vel, p.mass, p.h, p.species, sim.c.box, p.rho, s.pres, s.cs,
            s.theta, 1.0 / sim.c.rho_int, zeta, beta, bool(ph.av_all_pairs), bool(ph.gradh), s.omega_h,
            sim.c.kk, a, np.zeros(p.n), s.fsw, grads and ph.av_switch == "reconstructed", noise,
            s.dvdx if grads else np.zeros((1, 9)),
        )  # fmt: skip
        acc.append(a)
    g = p.species == GAS
    av = (acc[0] - acc[1])[g]
    x, y = p.pos[g, 0], p.pos[g, 1]
    R = np.hypot(x, y)
    order = np.argsort(R)
    Rs = R[order]
    cum = np.cumsum((p.mass[g] * (x * av[:, 1] - y * av[:, 0]))[order])
    ms = np.cumsum(p.mass[g][order])
    out = []
    for lo, hi in ranges:
        vals = []
        for r in np.geomspace(lo, hi, n_radii + 2)[1:-1]:
            k = np.searchsorted(Rs, r)
            a_, b_ = np.searchsorted(Rs, [0.9 * r, 1.1 * r])
            if k == 0 or b_ - a_ < 10:
                continue
            sigma = (ms[b_ - 1] - ms[a_]) / (np.pi * ((1.1 * r) ** 2 - (0.9 * r) ** 2))
            cs = float(ph.cs0) * (r / float(ph.R0)) ** (-float(ph.q))
            vals.append(-cum[k - 1] / (3 * np.pi * r * r * sigma * cs * cs))
        out.append(float(np.mean(vals)) if vals else None)
    return out
