"""Vertical settling column at 100 au (H/R = 0.05; issue 3): gas relaxed in vertical gravity -Omega^2 z
(damped, and kept in equilibrium by a gas-only damping during the dust phase), then dust on top of the gas.
Cubic lattice, spacing 0.2 H, n_z = 30 layers within +-3 H, n_xy^2 particles per layer.

Reference: the exact test-particle solution of every grain (tests/exact.py, settling_grain),
z'' = -Omega^2 z - z'/t_s(z), t_s = t_s0 exp(z^2/2H^2), from rest at its injection height, with
Omega t_s0 = 0.0595 (100 um) or 5.95 (1 cm). It contains the start-up transient, the terminal velocity
v_term = -Omega^2 t_s(z) z (its strong-drag limit) and the finite-St departures from it, which matter towards
2 H for 100 um: St(2 H) = 0.44 and, since t_s grows along the path, the slow velocity is to first order
v_term / (1 - St^2 (1 + z^2/H^2)), i.e. 1.2 v_term at 1.6 H. In the exact solution the mean v/v_term of the
1.6-2 H bin rises monotonically from 0 through 1 (Omega t ~ 0.6) to > 1.15 by Omega t = 0.75 and stays there
while grains remain in the bin (all have left it by Omega t ~ 1.3; 3 t_s(2 H) = 1.3 / Omega): no time exists
when that bin is "after the transient" and at v_term within 15 %. Below 1.6 H the exact solution is at v_term
within 2 % from Omega t = 0.5 on. So v_term is asserted (15 %) where the exact solution says it holds (within
5 %: 0.1-1.6 H), and the velocity of every bin 0.1-2 H against the exact solution (15 %).

100 um, BF05 configuration (one dust particle per gas particle, n_xy = 8, drag normalisation on), at
Omega t = 0.5 after injection, mean per |z| bin 0.1-0.5-0.9-1.2-1.6-2.0 H (measured):
  v_z / v_exact 0.929 0.925 0.915 0.905 0.943;  v_z / v_term 0.928 0.926 0.917 0.890 and 0.801 at 1.6-2 H,
  where v_exact / v_term = 0.85. The 6-9 % deficit is not the drag (its rate is 0.99-1.00 / t_s there): the
  gas, whose h follows the number density of gas and dust together (BF05 eq. 9), is stirred by the dust moving
  through its lattice and rises at ~8 % of v_term where the dust falls. It grows later (v_z / v_exact
  0.82-0.91 at Omega t = 1, 0.63-0.80 at 1.5, when the grains from above 2 H have piled up at 1.2-1.6 H, the
  number density there has tripled and the gas density estimate, from the few gas particles left within h,
  is 40-60 % high).
100 um, tracer dust (one dust particle per 4 gas particles), every bin at Omega t = 0.5, 1 and 1.5, so each
bin is also seen after its transient (measured v_z / v_exact, block time steps, drag normalised by the dust's
own kernel sum):
  0.960 0.965 0.965 0.957 0.957 | 0.974 0.964 0.982 0.985 0.980 | 0.974 0.997 1.012 1.001 (1.6-2 H empty).
1 cm (slow): tracer dust (one per 16 gas particles, 480 grains) in an n_xy = 16 column relaxed for
12 / Omega: every grain follows its exact damped oscillation, max |z - z_exact| = 0.006, 0.014, 0.023,
0.033 H at Omega t = pi, 2 pi, 3 pi, 4 pi; the high grains (z0 > 0.5 H) are below the midplane after half a
period, median z -1.475 H (exact -1.471 H); rms z at those turning points 1.526, 1.276, 1.053, 0.858 H
(exact 1.525, 1.272, 1.045, 0.847; 1.801 H at injection): damped to 0.48 in two periods (a constant midplane
t_s would give exp(-2 pi / St0) = 0.35; the grains spend their time higher up, where t_s is longer). Gas
density within 0.3 H of the midplane while all grains cross it: 0.95-1.03 of the Gaussian.

Why tracer dust and a long relaxation for 1 cm (numerical limits found here, not fixed in this file):
- One dust particle per gas particle traps 1 cm grains at the first midplane crossing: in the harmonic
  potential all grains reach z = 0 together (Omega t = pi/2, rms z 0.06 H in the exact solution), the dust
  number density there rises ~100-fold, h (from the number density of gas and dust) shrinks far below the gas
  spacing, the gas density (a gas-only sum with that h) is dominated by the self term and overestimated
  150-300-fold (10^4 a little later), t_s collapses and the grains stay in the midplane
  (test_1cm_one_dust_per_gas_midplane_gas_density, strict xfail). With one dust particle per 16 gas
  particles the gas density at the crossing stays within 5 % of the Gaussian.
- The normalisation of the pair drag by (S_d + S_g) / 2 assumed both fluids sample space alike: with tracer
  dust the gas-side kernel sum S_g over dust neighbours is << 1 and the drag became up to 2x too strong
  (1 cm: rms z 1.03 H instead of 1.27 H at 2 pi / Omega). Without backreaction the dust rows are now
  divided by the dust's own S_d (dustsph.drag), which is exact for tracers too.
- The outermost gas layer of the relaxed lattice buckles: in-layer vertical displacements grow from round-off
  as exp(3.6 Omega t) despite the 3 Omega damping (M4 with hfact 1.0-1.2, with or without grad-h, simple-cubic
  or staggered layers alike) and saturate at Omega t ~ 7, ejecting surface particles whose h (0.6 H) exceeds
  half of an 8 x 8 box (the earlier "n_xy = 8: h beyond half the box" failure). In a 16 x 16 column the
  saturated state survives (gas rms v_z 0.0075 c_s at Omega t = 12), so the 1 cm column is relaxed to
  12 / Omega. The 100 um runs end by Omega t = 5.5, before the buckling matters.
Run times (1 thread, numba cache warm; a cold cache adds ~40 s of compilation): the three quick tests 9 s
together (relaxation 2 s, 100 um 1 s, tracers 2 s, the xfail 3 s); 1 cm (slow) 70 s.
"""

from itertools import pairwise

import numpy as np
import pytest
from exact import settling_grain, settling_grain_stiff

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.particles import DUST, GAS
from dustsph.simulation import Simulation

N_Z = 30
EDGES = np.array([0.1, 0.5, 0.9, 1.2, 1.6, 2.0])  # |z| bins [H]
TOL = 0.15  # issue 3


def _evolve(sim, t):
    while sim.time < t - 1e-12:
        sim.advance(min(sim.timestep(), t - sim.time))


def _relaxed_column(n_xy=8, t_relax=4.0, vz_rms_max=1e-3):
    snap = setups.make(  # the bare lattice, relaxed here with the damping of the measurements above
        "settling", ["grain_size_cm=0", "relax_omega_t=0", f"n_z={N_Z}", f"n_xy={n_xy}", "damping=3"]
    )
    sim = Simulation(snap)
    om = snap.config["setup"]["omega"]
    _evolve(sim, t_relax / om)
    assert sim.p.vel[:, 2].std() < vz_rms_max * sim.state.cs[0]  # hydrostatic
    s = sim.snapshot(snap.config)
    s.config["physics"]["damping_gas_only"] = True
    s.extra = {}
    return s, snap.config["setup"]


@pytest.fixture(scope="module")
def column8():
    return _relaxed_column()


def _with_dust(gas, size, every=1):
    """``gas`` with dust on top (add_dust); ``every`` > 1 keeps the dust twins of one gas particle in
    ``every`` (tracer dust): in layer iz the lattice sites s = ix n_xy + iy with (s - 37 iz) % every == 0
    (settling ids are s n_z + iz), a different set of sites in each layer."""
    snap = add_dust(gas, size)
    if every > 1:
        p = snap.particles
        gas_ids = p.ids[p.species == GAS]
        twin = np.where(p.species == DUST, gas_ids[np.clip(p.ids - gas_ids.max() - 1, 0, None)], p.ids)
        site, layer = twin // N_Z, twin % N_Z
        snap.particles = p.select((p.species == GAS) | ((site - 37 * layer) % every == 0))
    return snap


class Grains:
    """The dust of ``sim`` and each grain's exact test-particle solution at the same times."""

    def __init__(self, sim, cfg):
        self.sim, self.om, self.H = sim, cfg["omega"], cfg["H"]
        self.ts0 = sim.c.s_code * sim.c.rho_int / (cfg["rho0"] * cfg["H"] * cfg["omega"])  # Epstein, midplane
        self.t0 = sim.time
        d = sim.p.species == DUST
        self.ids = np.sort(sim.p.ids[d])
        self.z0 = self._by_id(sim.p.pos[d, 2])

    def _by_id(self, a):
        p = self.sim.p
        d = p.species == DUST
        return a[np.argsort(p.ids[d])]

    def at(self, t_after):
        """Advance to Omega t = t_after after injection; (z, v_z, t_s, z_exact, v_exact), sorted by id."""
        sim = self.sim
        _evolve(sim, self.t0 + t_after / self.om)
        p = sim.p
        d = p.species == DUST
        assert np.array_equal(np.sort(p.ids[d]), self.ids)
        ts = sim.c.s_code * sim.c.rho_int / (sim.state.rho_gas_at[d] * sim.state.cs[d])
        ((ze, ve),) = settling_grain(self.z0, [t_after / self.om], self.ts0, self.H, self.om)
        return self._by_id(p.pos[d, 2]), self._by_id(p.vel[d, 2]), self._by_id(ts), ze, ve


def _bins(H, z, *ratios, min_count=1):
    """Mean of each ratio in the |z| bins EDGES (nan where fewer than min_count grains)."""
    za = np.abs(z) / H
    out = []
    for r in ratios:
        out.append(
            np.array(
                [
                    np.mean(r[s]) if (s := (za >= a) & (za < b)).sum() >= min_count else np.nan
                    for a, b in pairwise(EDGES)
                ]
            )
        )
    return out


def _check_settling(H, om, z, vz, ts, ve, label, min_count=1):
    """v_z against the exact solution in every populated bin; against v_term where the exact solution is at
    v_term within 5 % (there the transient has died and the finite-St corrections are small)."""
    v_term = -(om**2) * ts * z
    to_exact, to_term, exact_term = _bins(H, z, vz / ve, vz / v_term, ve / v_term, min_count=min_count)
    print(
        f"{label}: v_z/v_exact {np.round(to_exact, 3)}  v_z/v_term {np.round(to_term, 3)}  "
        f"v_exact/v_term {np.round(exact_term, 3)}"
    )
    ok = ~np.isnan(to_exact)
    assert np.all(np.abs(to_exact[ok] - 1) < TOL), (label, to_exact)
    terminal = ok & (np.abs(exact_term - 1) < 0.05)
    assert np.all(np.abs(to_term[terminal] - 1) < TOL), (label, to_term, terminal)
    return terminal


def test_100um_terminal_velocity(column8):
    gas, cfg = column8
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "100um"))
    g = Grains(sim, cfg)
    z, vz, ts, _, ve = g.at(0.5)  # 8 t_s at the midplane, 2.3 t_s at 1.6 H
    assert np.median(om * ts[np.abs(z) < 0.2 * H]) < 0.1  # strong drag at the midplane
    assert sim.regime_counts[1:].sum() == 0  # Epstein everywhere, as t_s assumes
    terminal = _check_settling(H, om, z, vz, ts, ve, "100um, Omega t = 0.5")
    assert np.all(terminal[:4])  # the exact solution is at v_term for 0.1 H < |z| < 1.6 H


def test_100um_tracers_follow_exact_solution(column8):
    """Tracer dust (one per 4 gas particles): without the dust-stirred gas of the BF05 configuration, the drag
    and gravity give each bin the exact velocity at all times, also after its transient. BF05's h (from gas
    and dust together): the tracers' own h (1.6 gas spacings) would reach half of this 8-wide column."""
    gas, cfg = column8
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "100um", every=4), {"h_from": "all"})
    assert sim.p.count(DUST) == sim.p.count(GAS) // 4
    g = Grains(sim, cfg)
    for t in (0.5, 1.0, 1.5):
        z, vz, ts, ze, ve = g.at(t)
        _check_settling(H, om, z, vz, ts, ve, f"100um tracers, Omega t = {t}", min_count=16)
        assert np.max(np.abs(z - ze)) < 0.05 * H


@pytest.mark.parametrize(
    "h_from",
    [
        "species",
        pytest.param(
            "all",
            marks=pytest.mark.xfail(
                strict=True,
                reason="h from the number density of gas and dust together (BF05 eq. 9): "
                "when the 1 cm grains of a one-dust-per-gas column cross the midplane together, h "
                "collapses and the gas density (a gas-only sum) is overestimated ~200-fold, trapping them",
            ),
        ),
    ],
)
def test_1cm_one_dust_per_gas_midplane_gas_density(column8, h_from):
    """The 1 cm grains of a one-dust-per-gas column all cross the midplane at Omega t = pi / 2: with h per
    species (the gas's from the gas) the gas density there stays the Gaussian's (measured 0.999-0.999) and
    the grains pass through (rms z 0.063 H, the exact solution's 0.06 H); with BF05's h from gas and dust
    together it is 1.25-198 times the Gaussian (measured) and the grains are trapped."""
    gas, cfg = column8
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "1cm"), {"h_from": h_from})
    _evolve(sim, sim.time + 0.5 * np.pi / om)  # all grains near the midplane
    p = sim.p
    mid = (p.species == GAS) & (np.abs(p.pos[:, 2]) < 0.3 * H)
    rho = sim.state.rho_gas_at[mid] / (cfg["rho0"] * np.exp(-0.5 * (p.pos[mid, 2] / H) ** 2))
    print("gas density / Gaussian at the midplane crossing: max", rho.max())
    assert np.all(np.abs(rho - 1) < 0.1)
    d = p.species == DUST
    assert p.pos[d, 2].std() < 0.1 * H  # all grains near the midplane together (exact: 0.06 H)


@pytest.mark.slow
def test_1cm_damped_oscillation():
    gas, cfg = _relaxed_column(n_xy=16, t_relax=12.0, vz_rms_max=0.02)  # buckled surface saturated
    om, H = cfg["omega"], cfg["H"]
    # h from both species (BF05 eq. 9): with one grain per 16 gas particles a dust h from the dust alone would
    # be 16^(1/3) times the gas's and reach half the periodic box
    sim = Simulation(_with_dust(gas, "1cm", every=16), {"h_from": "all"})
    g = Grains(sim, cfg)
    assert om * g.ts0 > 5  # weak drag: St ~ 6 at the midplane
    up = g.z0 > 0.5 * H
    rms0 = g.z0.std()
    print(f"{len(g.z0)} grains, rms z = {rms0 / H:.3f} H at injection")
    # the crossing: every grain near the midplane; the gas density there must not feel the dust
    _evolve(sim, g.t0 + 0.5 * np.pi / om)
    p = sim.p
    mid = (p.species == GAS) & (np.abs(p.pos[:, 2]) < 0.3 * H)
    rho = sim.state.rho_gas_at[mid] / (cfg["rho0"] * np.exp(-0.5 * (p.pos[mid, 2] / H) ** 2))
    print(
        f"gas density / Gaussian within 0.3 H of the midplane at the crossing: "
        f"{rho.min():.3f}-{rho.max():.3f}"
    )
    assert np.all(np.abs(rho - 1) < 0.1), rho.max()
    rms, rms_exact = [], []
    for k in (1, 2, 3, 4):  # turning points
        z, _, _, ze, _ = g.at(k * np.pi)
        dev = np.max(np.abs(z - ze))
        rms.append(z.std())
        rms_exact.append(ze.std())
        print(
            f"Omega t = {k} pi: median z(z0 > 0.5 H) = {np.median(z[up]) / H:+.3f} H "
            f"(exact {np.median(ze[up]) / H:+.3f}), rms z = {z.std() / H:.3f} H "
            f"(exact {ze.std() / H:.3f}), "
            f"max |z - z_exact| = {dev / H:.3f} H"
        )
        assert dev < 0.1 * H  # each grain follows its damped oscillation
        if k == 1:  # half an oscillation: the high grains are now below the midplane
            assert np.median(z[up]) < -0.5 * H
    rms, rms_exact = np.array(rms), np.array(rms_exact)
    assert np.all(np.diff(rms) < 0)  # the oscillation is damped...
    assert np.all(np.abs(rms / rms_exact - 1) < 0.1)  # ...at the rate of the exact solution
    assert rms[-1] < 0.8 * rms0


@pytest.mark.parametrize("ts0", [0.0595, 5.95])  # Omega t_s0 of 100 um and 1 cm here
def test_stiff_settling_reference_matches_rk4(ts0):
    """The semi-implicit single-grain solution used for the disc's grains (tests/disc, any t_s) against the
    RK4 one of the column tests: heights within 1e-3 H and velocities within 1e-3 of the largest, 0.1-2 H,
    at Omega t = 0.5 and 3 (measured: 1.4e-4 / 4.4e-4 and 4.7e-4 / 3.5e-4 at most)."""
    H, om = 0.05, 1.0
    z0 = np.linspace(0.1, 2.0, 20) * H
    for t in (0.5, 3.0):
        ((ze, ve),) = settling_grain(z0, [t], ts0, H, om)
        zs, vs = settling_grain_stiff(z0, 0.0, t, ts0, H, om, n_steps=int(np.ceil(t / 1e-3)))
        assert np.max(np.abs(zs - ze)) < 1e-3 * H
        assert np.max(np.abs(vs - ve)) < 1e-3 * np.max(np.abs(ve))


@pytest.mark.slow
@pytest.mark.parametrize("recon", ["mc", "none"])
def test_100um_heights_follow_exact_trajectories_over_six_orbital_times(recon):
    """100 um in a column 16 particles wide, one dust particle per gas particle, h > 3 c_s t_s at the midplane
    (the pair drag's overdamped regime, Laibe & Price 2012): with the velocity reconstruction every grain's
    height follows its exact trajectory in the column's gas, the median of z / z_exact within 10 % at
    Omega t = 1 ... 6 after injection (issue 21; grains injected above 0.3 H). Without it (recon = none) the
    heights are only printed; they come out the same (benchmarks/README.md): the terminal settling velocity
    is a force balance, t_s times the gravity, which the pair drag gets right overdamped or not; the
    overdamping shows in the decay of relative velocities (DUSTYWAVE)."""
    gas, cfg = _relaxed_column(n_xy=16)
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "100um"), {"drag_reconstruction": recon})
    g = Grains(sim, cfg)
    d = sim.p.species == DUST
    h_d = g._by_id(sim.p.h[d])
    mid = np.abs(g.z0) < 0.2 * H
    cs_ts = H * om * g.ts0  # c_s t_s at the midplane
    assert np.median(h_d[mid]) > 3 * cs_ts, (np.median(h_d[mid]), cs_ts)
    high = np.abs(g.z0) > 0.3 * H
    medians = []
    for t in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0):
        z, _, _, ze, _ = g.at(t)
        medians.append(float(np.median(z[high] / ze[high])))
    print(f"100 um, drag_reconstruction = {recon}: median z / z_exact, Omega t = 1-6: {np.round(medians, 3)}")
    if recon == "mc":
        assert np.all(np.abs(np.array(medians) - 1) < 0.10), medians
