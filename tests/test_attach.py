"""Grains carried by a gas particle (dustsph.attach, the terminal-velocity approximation for t_s << dt).

- Settling column (relaxed lattice at 100 au, BF05's midplane density), 10 um grains on top of the gas with
  drag_attach = 1 (attached where t_s < their step limit, i.e. |z| < ~1.3 H; St = 0.018 at the midplane): each
  attached grain sits exactly at its carrier plus delta and moves at its carrier's velocity plus w, and w is
  the physical terminal velocity -Omega^2 t_s z: measured 1.022, 1.022 of it (mean over 0.2-0.7 H and 0.7-1.2
  H; tolerance 10 %) after Omega t = 1; the grains' displacement relative to their carriers is the integral of
  it: 1.023, 1.018 (tolerance 15 %).
- Disc (5000 + 5000 particles, R_in = 5 au, accretion radius 4.5 au so that carriers are lost, 1 um, from
  the unrelaxed set-up, h/H ~ 2): the pair drag's kick lets stiffly coupled grains fall through the gas
  (docs/physics.md, Drag); carried, the dust-to-gas ratio within 1 H stays within 10 % of 0.01 at 10-100 au
  after 30 yr (measured 0.96-0.99 x 0.01; without carriers 0.41-1.05), every carrier is a live gas
  particle and every offset is within h. The rest is the terminal drift w of the TVA in a gas that is far
  from equilibrium (most grains keep their gas twin as carrier).
- 1 cm grains (t_s >> dt) are never attached; a resumed run with attached grains is bitwise the same; a
  negative drag_attach is refused.
"""

import numpy as np
import pytest
from test_settling import _evolve, _relaxed_column, _with_dust

from dustsph import attach, setups, units
from dustsph.dust import add_dust
from dustsph.io import read_snapshot, write_snapshot
from dustsph.particles import DUST, GAS
from dustsph.simulation import Simulation


@pytest.fixture(scope="module")
def column():
    return _relaxed_column()


def _carriers(sim):
    p = sim.p
    d = np.nonzero((p.species == DUST) & (sim.carriers.carrier_id >= 0))[0]
    row_of = {int(i): k for k, i in enumerate(p.ids)}
    c = np.array([row_of[int(i)] for i in sim.carriers.carrier_id[d]], dtype=np.int64)
    return d, c


def test_carried_grains_move_with_their_carrier_at_the_terminal_velocity(column):
    gas, cfg = column
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "10um"), {"drag_attach": 1.0})
    z_inj = {int(i): z for i, z in zip(sim.p.ids, sim.p.pos[:, 2])}
    t0 = sim.time
    _evolve(sim, t0 + 1.0 / om)
    p = sim.p
    d, c = _carriers(sim)
    assert len(d) > 0.4 * p.count(DUST), (len(d), p.count(DUST))
    assert np.all(p.species[c] == GAS)
    assert np.array_equal(p.pos[d], p.pos[c] + sim.state.delta[d])  # no periodic wrap in z; x, y well inside
    assert np.array_equal(p.vel[d], p.vel[c] + sim.state.w[d])
    z = p.pos[d, 2]
    ts = sim.c.s_code * sim.c.rho_int / (sim.state.rho_gas_at[d] * sim.state.cs[d])  # Epstein at the grain
    v_term = -(om**2) * ts * z
    # displacement relative to the carrier since injection: both sat on one lattice site
    dz0 = np.array([z_inj[int(i)] for i in p.ids[d]]) - np.array([z_inj[int(i)] for i in p.ids[c]])
    shift = sim.state.delta[d, 2] - dz0
    for lo, hi in ((0.2, 0.7), (0.7, 1.2)):
        m = (np.abs(z) > lo * H) & (np.abs(z) < hi * H)
        assert m.sum() > 50
        r_w = np.sum(sim.state.w[d, 2][m] * v_term[m]) / np.sum(v_term[m] ** 2)
        r_s = np.sum(shift[m] * v_term[m]) / np.sum((v_term[m] * (sim.time - t0)) ** 2)
        print(
            f"|z| {lo}-{hi} H: w / terminal {r_w:.3f}, displacement / integral {r_s:.3f} ({m.sum()} grains)"
        )
        assert abs(r_w - 1) < 0.10
        assert abs(r_s - 1) < 0.15


def test_weakly_coupled_grains_are_never_carried(column):
    gas, cfg = column
    sim = Simulation(_with_dust(gas, "1cm"))
    _evolve(sim, sim.time + 0.3 / cfg["omega"])
    assert not np.any(sim.carriers.carrier_id >= 0)


def _disc(attach):
    gas = setups.make("disc", ["N_gas=5000", "R_in_au=5", "r_acc_au=4.5", "H_over_R=0.05", "seed=7"])
    sim = Simulation(add_dust(gas, "1um", dust_fraction=0.01), {"drag_attach": attach})
    t_end = sim.time + 30.0 / units.UTIME_YR
    while sim.time < t_end * (1 - 1e-12):
        sim.advance(min(sim.timestep(), t_end - sim.time))
    return sim


def _eps_within_1H(sim, edges):
    """Dust-to-gas mass ratio / 0.01 within one scale height c_s / Omega of the midplane, per radial bin."""
    p = sim.p
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    H = sim.state.cs * np.sqrt(R**3)  # G M = 1
    Rau = units.code_to_au(R)
    d = p.species == DUST
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (Rau >= lo) & (Rau < hi) & (np.abs(p.pos[:, 2]) < H)
        out.append(p.mass[m & d].sum() / p.mass[m & ~d].sum() * 0.99 / 0.01)  # injected: 0.01 / 0.99
    return np.array(out)


def test_carried_1um_grains_stay_in_the_gas_of_a_disc():
    edges = [10, 20, 35, 60, 100]
    sim = _disc(0.1)
    eps = _eps_within_1H(sim, edges)
    free = _eps_within_1H(_disc(0.0), edges)
    print(
        "dust-to-gas / 0.01 within 1 H at", edges, "au: carried", np.round(eps, 3), "free", np.round(free, 3)
    )
    assert np.all(np.abs(eps - 1) < 0.10), eps
    d, c = _carriers(sim)  # every carrier is a live gas particle of the arrays
    assert len(d) > 0.9 * sim.p.count(DUST)
    assert np.all(sim.p.species[c] == GAS)
    assert sim.snap.accreted_count[GAS] > 0  # carriers were lost on the way: their grains went on free
    assert np.all(
        np.linalg.norm(sim.state.delta[d], axis=1) <= sim.p.h[d] * 1.01 + 1e-12
    )  # re-attached beyond h


def test_resume_with_carried_grains_is_bitwise(column, tmp_path):
    gas, cfg = column
    om = cfg["omega"]
    sim = Simulation(_with_dust(gas, "1um"))
    _evolve(sim, sim.time + 0.2 / om)
    assert np.any(sim.carriers.carrier_id >= 0)
    path = tmp_path / "snap_00001.h5"
    write_snapshot(path, sim.snapshot(sim.snap.config))
    resumed = Simulation(read_snapshot(path, restart=True))
    t1 = sim.time + 0.2 / om
    _evolve(sim, t1)
    _evolve(resumed, t1)
    a = np.argsort(sim.p.ids)
    b = np.argsort(resumed.p.ids)
    assert np.array_equal(sim.p.pos[a], resumed.p.pos[b])
    assert np.array_equal(sim.p.vel[a], resumed.p.vel[b])


def test_negative_drag_attach_is_refused(column):
    gas, _ = column
    with pytest.raises(ValueError, match="drag_attach"):
        Simulation(_with_dust(gas, "1um"), {"drag_attach": -0.5})


def _decisions_reference(targets, species, trace, dt_limit, factor, carriers, delta, h, acc, w):
    """The attachment decisions of attach.select written out in numpy (the former glue of
    Simulation._update_attachment): returns (flag, carriers, w) without touching the inputs."""
    carriers, w = carriers.copy(), w.copy()
    flag = np.zeros(len(targets), np.int8)
    rows = np.nonzero(species[targets] == DUST)[0]
    d = targets[rows]
    with np.errstate(divide="ignore"):
        ts = np.where(trace[d] > 0, 3.0 / trace[d], np.inf)
    lim = factor * dt_limit[rows]
    drop = (carriers[d] >= 0) & (ts > 2.0 * lim)
    carriers[d[drop]] = -1
    att = carriers[d] >= 0
    dmag = np.sqrt(np.einsum("ij,ij->i", delta[d], delta[d]))
    new = (~att & (ts < lim)) | (att & (dmag > attach.REATTACH_DELTA_H * h[d]))
    flag[rows] = np.where(new, 3, np.where(drop, 2, 1))
    keep = att & ~new
    w[d[keep]] = ts[keep][:, None] * (acc[d[keep]] - acc[carriers[d[keep]]])
    return flag, carriers, w


@pytest.mark.parametrize("n_targets", [40, 3000])
def test_attachment_decisions_match_numpy(n_targets):
    """attach.select (one compiled pass, parallel) against the same decisions in numpy: drop where
    t_s > 2 f dt, attach a free grain where t_s < f dt, a new carrier where |delta| > h, w = t_s (a_d - a_c)
    for every grain that keeps its carrier; no trace (t_s infinite) never attaches."""
    rng = np.random.default_rng(5)
    n = 4000
    species = np.where(rng.random(n) < 0.5, DUST, GAS).astype(np.int8)
    trace = rng.uniform(0.0, 4.0, n)
    trace[rng.random(n) < 0.05] = 0.0
    h = rng.uniform(0.5, 1.5, n)
    delta = rng.normal(0.0, 0.6, (n, 3))
    acc = rng.normal(size=(n, 3))
    gas = np.nonzero(species == GAS)[0]
    carriers = np.where((species == DUST) & (rng.random(n) < 0.6), rng.choice(gas, n), -1).astype(np.int64)
    w0 = rng.normal(size=(n, 3))
    targets = np.sort(rng.choice(n, n_targets, replace=False)).astype(np.int64)
    dt_limit = rng.uniform(0.1, 10.0, n_targets)
    want_flag, want_cr, want_w = _decisions_reference(
        targets, species, trace, dt_limit, 0.5, carriers, delta, h, acc, w0
    )
    flag = np.full(n_targets, -1, np.int8)
    cr, w = carriers.copy(), w0.copy()
    ndrop, nnew = attach.select(targets, species, trace, dt_limit, 0.5, cr, delta, h, acc, w, flag)
    assert np.array_equal(flag, want_flag)
    assert np.array_equal(cr, want_cr)
    assert np.array_equal(w, want_w)
    assert (ndrop, nnew) == (int((flag == 2).sum()), int((flag == 3).sum()))
    assert ndrop > 0 and nnew > 0 and (flag == 1).any()  # every branch is exercised
    grains = targets[flag == 3]
    cr[grains] = rng.choice(gas, len(grains))
    cr[grains[::4]] = -1  # no gas neighbour found: stays free, w untouched
    attach.drifts(grains, cr, trace, acc, w)
    ok = grains[cr[grains] >= 0]
    with np.errstate(divide="ignore"):
        ts = np.where(trace[ok] > 0, 3.0 / trace[ok], np.inf)
    assert np.array_equal(w[ok], ts[:, None] * (acc[ok] - acc[cr[ok]]))
    assert np.array_equal(w[grains[::4]], want_w[grains[::4]])


def _gas_velocity_at(sim, rows):
    """SPH mean gas velocity sum_b m_b v_b W(r_ab, h_a) / sum_b m_b W(r_ab, h_a) at the particles ``rows`` of
    the simulation's last full evaluation (its lists; M4)."""
    p = sim.p
    out = np.empty((len(rows), 3))
    for t, i in enumerate(rows):
        j = sim.nbr[sim.offs[i] : sim.offs[i + 1]]
        j = j[p.species[j] == GAS]
        q = np.linalg.norm(p.pos[j] - p.pos[i], axis=1) / p.h[i]
        w = p.mass[j] * np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0))
        out[t] = (w[:, None] * p.vel[j]).sum(axis=0) / w.sum()
    return out


def test_drift_continuous_when_grains_are_released(column):
    """The switch between the two drag treatments keeps a grain's drift through its gas: 10 um grains carried
    for 1 / Omega (drift w = t_s (a_d - a_c)), then all released (drag_attach = 0) to the reconstructed pair
    drag: after 0.1 / Omega (~5 stopping times) their vertical velocity relative to the gas at them agrees
    with the drift they had while carried, bin by bin within 10 % (issue 21)."""
    gas, cfg = column
    om, H = cfg["omega"], cfg["H"]
    sim = Simulation(_with_dust(gas, "10um"), {"drag_attach": 1.0})
    _evolve(sim, sim.time + 1.0 / om)
    d, _ = _carriers(sim)
    carried = {int(i): w for i, w in zip(sim.p.ids[d], sim.state.w[d, 2])}
    free = Simulation(sim.snapshot(sim.snap.config), {"drag_attach": 0.0, "drag_reconstruction": "mc"})
    assert not free.carriers.on
    _evolve(free, free.time + 0.1 / om)
    p = free.p
    rows = np.nonzero((p.species == DUST) & np.isin(p.ids, list(carried)))[0]
    rel = p.vel[rows, 2] - _gas_velocity_at(free, rows)[:, 2]
    w = np.array([carried[int(i)] for i in p.ids[rows]])
    z = np.abs(p.pos[rows, 2])
    for lo, hi in ((0.2, 0.7), (0.7, 1.2)):
        m = (z > lo * H) & (z < hi * H)
        assert m.sum() > 50
        ratio = np.sum(rel[m] * w[m]) / np.sum(w[m] ** 2)
        print(f"|z| {lo}-{hi} H: drift after release / drift carried {ratio:.3f} ({m.sum()} grains)")
        assert abs(ratio - 1) < 0.10
