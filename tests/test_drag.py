"""Two-fluid drag (issue 3): DUSTYBOX in both schemes, kernels and backreaction modes; regime continuity.

DUSTYBOX runs use drag_mode constant-ts (K = rho_d / t_s per pair), so the exact rate involves no SPH density
estimate, and a small velocity difference (1e-3 c_s) so the two lattices stay aligned over 5 t_s (with
|dv| ~ c_s the dust lattice slides through the gas one and the anisotropic lattice sum changes the rate by
up to 4 %; measured, see test_large_velocity_difference). "t_s" below is the e-folding time of v_d - v_g:
t_s without backreaction, t_s / (1 + eps) with it. Resolution 6^3 gas + 6^3 dust particles.
"""

import numpy as np
import pytest

from dustsph import setups
from dustsph.drag import implicit_dust, lambda_rho_code, stopping_time
from dustsph.simulation import Simulation

TS = 0.1


def _box(
    eps,
    br,
    scheme,
    dt_over_ts,
    kernel="double-hump",
    normalise=True,
    vd0=1e-3,
    offset=0.5,
    ts=TS,
    attach=0.1,
    h_from="species",
    recon="mc",
):
    rate = (1 + eps) / ts if br else 1 / ts
    dt = dt_over_ts / rate
    snap = setups.make(
        "dustybox",
        [
            "n_x=6",
            f"vd0={vd0}",
            f"dt_fixed={dt}",
            f"drag_scheme={scheme}",
            "drag_mode=constant-ts",
            f"drag_ts={ts}",
            f"backreaction={br}",
            f"dust_to_gas={eps}",
            f"drag_kernel={kernel}",
            f"drag_normalise={normalise}",
            f"dust_offset={offset}",
            f"drag_attach={attach}",
            f"h_from={h_from}",
            f"drag_reconstruction={recon}",
        ],
    )
    return Simulation(snap), rate, dt


def _evolve(sim, rate, dt, t_end_over_ts=5.0):
    p = sim.p  # the simulation keeps particles in spatial order, which changes as they move: go by id
    g = p.species == 0
    d = ~g
    dv0 = p.vel[d, 0].mean() - p.vel[g, 0].mean()
    mom0 = (p.mass[:, None] * p.vel).sum(axis=0)
    vg0 = p.vel[g][np.argsort(p.ids[g])]
    rec = []
    nsteps = int(round(t_end_over_ts / rate / dt))
    for _ in range(nsteps):
        sim.advance(dt)
        p = sim.p
        g = p.species == 0
        d = ~g
        dv = p.vel[d, 0].mean() - p.vel[g, 0].mean()
        mom = (p.mass[:, None] * p.vel).sum(axis=0)
        rec.append(
            (
                sim.time,
                dv,
                np.abs(mom - mom0).max() / (p.mass.sum() * abs(dv0)),
                np.abs(p.vel[g][np.argsort(p.ids[g])] - vg0).max(),
            )
        )
    return np.array(rec), dv0


@pytest.mark.parametrize("kernel", ["double-hump", "W"])
@pytest.mark.parametrize("eps", [1.0, 0.01])
@pytest.mark.parametrize("br", [True, False])
def test_dustybox_explicit(kernel, eps, br):
    sim, rate, dt = _box(eps, br, "explicit", 0.05, kernel)
    rec, dv0 = _evolve(sim, rate, dt)
    t, dv = rec[:, 0], rec[:, 1]
    exact = dv0 * np.exp(-rate * t)
    assert np.max(np.abs(dv - exact)) / abs(dv0) < 1e-3
    if br:
        assert rec[:, 2].max() < 1e-12  # barycentric velocity constant
    else:
        assert rec[:, 3].max() < 1e-10 * abs(dv0)  # gas untouched (only round-off lattice pressure forces)


@pytest.mark.parametrize("recon,floor", [("none", 1e-12), ("mc", 1e-10)])
@pytest.mark.parametrize("br", [True, False])
def test_dustybox_implicit_first_order_and_stable(br, recon, floor):
    """Backward Euler: first order, and at dt = 10 t_s stable, monotonic, relaxed to the terminal state.
    ``floor``: the relative velocity below which round-off rules; with the reconstruction the dust follows the
    round-off gradients of the gas velocity (from the lattice's round-off pressure forces) within ~1e-12."""
    errs = []
    for f in (0.2, 0.1, 0.05):
        sim, rate, dt = _box(1.0, br, "implicit", f, recon=recon)
        rec, dv0 = _evolve(sim, rate, dt, 3.0)
        exact = dv0 * np.exp(-rate * rec[:, 0])
        errs.append(np.max(np.abs(rec[:, 1] - exact)) / abs(dv0))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), (errs, ratios)  # error halves when dt halves
    # dt = 10 t_s, with t_s small enough that the step still obeys the gas Courant limit (the implicit kick
    # itself: without backreaction such grains would otherwise be carried by a gas particle, see below)
    sim, rate, dt = _box(1.0, br, "implicit", 10.0, ts=1e-3, attach=0.0, recon=recon)
    rec, dv0 = _evolve(sim, rate, dt, 100.0)
    live = np.abs(rec[:, 1]) > floor * abs(dv0)  # above round-off
    assert live[:2].all()
    assert np.all(rec[live, 1] * dv0 > 0)  # never overshoots: v_d - v_g keeps its sign
    assert np.all(np.diff(np.abs(rec[live, 1])) <= 0)
    assert abs(rec[-1, 1]) < floor * abs(dv0)  # relaxed to the terminal state (dv = 0 here)
    if br:
        assert rec[:, 2].max() < 1e-12


def test_dustybox_carried_grains_take_the_gas_velocity():
    """t_s = dt / 20 without backreaction: from its first closing kick on each grain moves with its carrier
    (the nearest gas particle; dustsph.attach) plus t_s (a_d - a_gas): dv within 1e-7 dv0 (measured 8e-9, the
    lattice's round-off pressure forces), where the implicit kick alone leaves dv0 / 21 after the first
    step."""
    sim, rate, dt = _box(1.0, False, "implicit", 20.0, ts=1e-3)
    rec, dv0 = _evolve(sim, rate, dt, 200.0)
    assert sim.stats["attached"] == sim.p.count(1)
    assert np.all(np.abs(rec[:, 1]) < 1e-7 * abs(dv0)), np.abs(rec[:, 1]).max() / abs(
        dv0
    )  # implicit: dv0 / 21


@pytest.mark.parametrize(
    "kernel,offset,h_from,expected",
    [
        ("double-hump", 0.5, "all", 1.008),
        ("double-hump", 0.0, "all", 0.971),
        ("W", 0.5, "all", 0.995),
        ("W", 0.0, "all", 0.63),
        ("double-hump", 0.5, "species", 1.004),
        ("double-hump", 0.0, "species", 0.995),
        ("W", 0.5, "species", 1.003),
        ("W", 0.0, "species", 0.815),
    ],
)
def test_unnormalised_drag_rates(kernel, offset, h_from, expected):
    """Without the kernel-sum normalisation the lattice sum sets the rate (PHYSICS.md section 3): with h from
    gas and dust together (BF05 eq. 9) W loses a third of the drag when dust sits on top of gas (BF05's
    injection), the double hump 3 %; with h per species (each species' h from its own lattice, 1.26 times
    larger) W loses 19 %, the double hump 0.5 % (measured 1.0059, 0.9686, 0.9933, 0.6311 and 1.0037, 0.9951,
    1.0031, 0.8149)."""
    sim, rate, dt = _box(1.0, False, "explicit", 0.02, kernel, normalise=False, offset=offset, h_from=h_from)
    rec, dv0 = _evolve(sim, rate, dt, 1.0)
    measured = -np.log(rec[-1, 1] / dv0) / (rate * rec[-1, 0])
    assert measured == pytest.approx(expected, abs=0.01)


def test_large_velocity_difference():
    """dv = c_s: the dust lattice slides across the gas lattice; the rate stays within 5 %."""
    sim, rate, dt = _box(1.0, False, "explicit", 0.02, vd0=1.0)
    rec, dv0 = _evolve(sim, rate, dt, 2.0)
    exact = dv0 * np.exp(-rate * rec[:, 0])
    assert np.max(np.abs(rec[:, 1] / exact - 1)) < 0.05


def test_stopping_time_continuous_across_epstein_stokes():
    lam_rho = lambda_rho_code(2e-15)
    rho_g, cs, rho_int, dv = 3e-3, 0.05, 1.7e12, 1e-6
    lam = lam_rho / rho_g
    s_switch = 2.25 * lam
    ts_e, reg_e = stopping_time(s_switch * (1 - 1e-9), rho_int, rho_g, cs, dv, lam_rho)
    ts_s, reg_s = stopping_time(s_switch * (1 + 1e-9), rho_int, rho_g, cs, dv, lam_rho)
    assert (reg_e, reg_s) == (0, 1)
    assert abs(ts_s / ts_e - 1) < 0.01
    # Reynolds-number branches are continuous too (Re = 1 exactly; Re = 800 within BF05's rounding of 0.44)
    s = 10 * lam
    dv1 = lam * cs / (4 * s)
    a, _ = stopping_time(s, rho_int, rho_g, cs, dv1 * (1 - 1e-9), lam_rho)
    b, _ = stopping_time(s, rho_int, rho_g, cs, dv1 * (1 + 1e-9), lam_rho)
    assert abs(a / b - 1) < 1e-6
    a, _ = stopping_time(s, rho_int, rho_g, cs, 800 * dv1 * (1 - 1e-9), lam_rho)
    b, _ = stopping_time(s, rho_int, rho_g, cs, 800 * dv1 * (1 + 1e-9), lam_rho)
    assert abs(a / b - 1) < 0.02


def _stratified_pairs(seed=0, n_gas=3000, n_dust=60, H=0.05, h=0.03):
    """Gas in a slab at R = 1 around the midplane with the Gaussian density of a disc of scale height H,
    grains at 0.5-1.5 H; a CSR list of each grain's gas partners within 2h with stiff, positive pair
    coefficients (kernel-shaped: the test is about the target velocity the drag relaxes to, not the rate)."""
    rng = np.random.default_rng(seed)
    gas = np.column_stack(
        [1.0 + rng.uniform(-0.1, 0.1, n_gas), rng.uniform(-0.1, 0.1, n_gas), rng.normal(0.0, H, n_gas)]
    )
    dust = np.column_stack(
        [
            1.0 + rng.uniform(-0.02, 0.02, n_dust),
            rng.uniform(-0.02, 0.02, n_dust),
            rng.uniform(0.5, 1.5, n_dust) * H * rng.choice([-1.0, 1.0], n_dust),
        ]
    )
    pos = np.vstack([gas, dust])
    offs, nbr, coef = [0] * (n_gas + 1), [], []
    for i in range(n_gas, n_gas + n_dust):
        r = np.linalg.norm(pos[:n_gas] - pos[i], axis=1)
        js = np.nonzero((r < 2 * h) & (r > 0))[0]
        q = r[js] / h
        nbr.extend(js.tolist())
        coef.extend((1e6 * q**2 * np.clip(2 - q, 0, None) ** 3).tolist())
        offs.append(len(nbr))
    return (
        pos,
        np.arange(n_gas, n_gas + n_dust, dtype=np.int64),
        np.array(offs, np.int64),
        np.array(nbr, np.int64),
        np.array(coef),
    )


@pytest.mark.xfail(
    strict=True,
    reason="limit of the pair drag (docs/physics.md, Drag), why such grains are carried "
    "by a gas particle instead (drag_attach, tests/test_attach.py): the pair sum gives a stiffly "
    "coupled grain 66-91 % of the gas's hold here (h = 0.6 H), -19 to 83 % in the 25 000-particle disc",
)
def test_implicit_drag_keeps_grains_with_gas_held_against_vertical_gravity():
    """Where the star's gravity acts in the drift (the disc), the gas particles' hydro accelerations hold them
    against its vertical part, a = (0, 0, M z / r^3) at each particle. A stiffly coupled grain's opening half
    kick should then give it the velocity the gas has at the grain, tau M z_i / r_i^3, or the drift that
    follows moves it relative to the gas. The pair sum projects the partners' accelerations, which in a
    stratified disc come mostly from the denser side, nearer the midplane: the grain gets less (measured
    0.66-0.91 of it here) and falls relative to the gas by ~(Omega dt)^2 / 2 times the shortfall per step."""
    pos, dust, offs, nbr, coef = _stratified_pairs()
    n = len(pos)
    hold = pos[:, 2] / np.linalg.norm(pos, axis=1) ** 3  # M = 1
    acc = np.zeros((n, 3))
    acc[:, 2] = hold  # gas in equilibrium
    acc[dust] = 0.0  # the grains' own (non-drag) acceleration
    vel = np.zeros((n, 3))
    tau = np.full(len(dust), 0.05)
    vout = np.zeros((n, 3))
    implicit_dust(
        dust,
        dust,
        offs,
        nbr,
        pos,
        np.zeros(3),
        coef,
        vel,
        vel,
        np.zeros(len(dust)),
        acc,
        tau,
        np.ones(len(dust), np.int64),
        vout,
        False,
        np.zeros((1, 3)),
    )
    ratio = vout[dust, 2] / (tau * hold[dust])
    print(f"grain's kick / the gas's hold at the grain: {ratio.min():.3f}-{ratio.max():.3f}")
    assert np.allclose(ratio, 1.0, atol=0.02)
