"""Density and h of a uniform lattice; h-n convergence for random and disc-like sets."""

import numpy as np

from dustsph import setups
from dustsph.density import compute_densities, solve_h
from dustsph.kernel import kernel_w
from dustsph.neighbours import symmetric
from dustsph.simulation import Simulation


def test_lattice_density_within_half_percent():
    snap = setups.make("box", ["n_x=16", "rho=2.5"])
    sim = Simulation(snap)
    assert np.all(np.abs(sim.p.rho / 2.5 - 1) < 5e-3)
    # converged: h = hfact n^-1/3 with n the kernel-summed number density
    n = 16**3
    assert np.allclose(sim.p.h, 1.2 * (n / 1.0) ** (-1 / 3), rtol=2e-2)


def test_h_converged_random_cloud():
    rng = np.random.default_rng(0)
    n = 2000
    pos = rng.standard_normal((n, 3)) * np.array([1.0, 1.0, 0.2])
    mass = rng.uniform(0.5, 2.0, n)
    species = (rng.random(n) < 0.5).astype(np.int8)
    h = np.full(n, 0.05)  # poor guess on purpose
    box = np.zeros(3)
    targets = np.arange(n)
    tree = solve_h(pos, h, box, targets, 1.2, 1e-10)
    tree.refit(h)
    offs, nbr = symmetric(tree, h, targets)
    _, _, numden, _ = compute_densities(pos, h, mass, species, box, targets, offs, nbr)
    assert np.allclose(h, 1.2 * numden ** (-1 / 3), rtol=1e-8)
    # brute-force number density for a few particles
    for i in range(0, n, 97):
        r = np.linalg.norm(pos - pos[i], axis=1)
        ref = sum(kernel_w(x, h[i]) for x in r)
        assert abs(ref / numden[i] - 1) < 1e-12


def _numpy_h(pos, rows, hfact):
    """h of a particle with sum_j w(r_j / h) = hfact^3 over the points ``rows`` (distances from it), by
    bisection in numpy (the M4 shape)."""

    def g(h, r):
        q = r / h
        w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0)) / np.pi
        return w.sum() - hfact**3

    out = []
    for r in rows:
        lo, hi = 1e-6, 10.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g(mid, r) < 0 else (lo, mid)
        out.append(0.5 * (lo + hi))
    return np.array(out)


def test_h_per_species_against_numpy():
    """h_from = species: each particle's h from the number density of its own species only (Laibe &
    Price 2012), against a bisection in numpy over the brute-force distances; the gas and the dust
    clouds differ in extent (dust twice as concentrated, a third as many), so the two species' h differ
    by ~1.4-2x, and the symmetric lists then hold every pair within 2 max(h_i, h_j). h_from = all gives
    the number density of both species together (BF05 eq. 9), smaller than either species' own."""
    from dustsph.density import neighbours_and_h
    from dustsph.neighbours import Tree

    rng = np.random.default_rng(5)
    ng, nd = 1500, 500
    pos = np.concatenate([rng.standard_normal((ng, 3)), 0.5 * rng.standard_normal((nd, 3))])
    species = np.concatenate([np.zeros(ng, np.int8), np.ones(nd, np.int8)])
    box = np.zeros(3)
    targets = np.arange(ng + nd)
    h_own = np.full(ng + nd, 0.3)
    tree = Tree(pos, h_own, box)
    offs, nbr = neighbours_and_h(tree, pos, h_own, box, targets, 1.2, 1e-10, species=species)
    h_all = np.full(ng + nd, 0.3)
    solve_h(pos, h_all, box, targets, 1.2, 1e-10)
    check = np.arange(0, ng + nd, 37)
    dist = [np.linalg.norm(pos - pos[i], axis=1) for i in check]
    want_own = _numpy_h(pos, [d[species == species[i]] for d, i in zip(dist, check)], 1.2)
    want_all = _numpy_h(pos, dist, 1.2)
    assert np.allclose(h_own[check], want_own, rtol=1e-7)
    assert np.allclose(h_all[check], want_all, rtol=1e-7)
    ratio = np.median(h_own[ng:]) / np.median(h_own[:ng])
    assert 0.4 < ratio < 0.8  # dust: a third as many in an eighth of the volume
    assert np.all(h_all[check] <= h_own[check] * (1 + 1e-9))  # equal where no dust is near
    dust_rows = check[check >= ng]
    assert np.median(h_all[dust_rows] / h_own[dust_rows]) < 0.85  # the gas around the dust counts in 'all'
    for t, i in enumerate(check):  # symmetric lists: every j within 2 max(h_i, h_j), nothing else
        want = np.nonzero(dist[t] < 2 * np.maximum(h_own[i], h_own))[0]
        assert np.array_equal(np.sort(nbr[offs[i] : offs[i + 1]]), want)


def test_search_radius_helpers_match_numpy():
    """The compiled glue of neighbours_and_h and Simulation.evaluate against numpy: hs = h with the
    targets' h widened (per target or by SEARCH_FACTOR), the next widening clip(h / h_before, 1, 1.5)
    x SEARCH_FACTOR, and the largest status (0 for none)."""
    from dustsph.density import SEARCH_FACTOR, _search_h, int_max, next_search_factor

    rng = np.random.default_rng(2)
    h = rng.uniform(0.5, 2.0, 1000)
    targets = np.sort(rng.choice(1000, 300, replace=False)).astype(np.int64)
    factor = rng.uniform(1.0, 1.5, 300)
    for f, scale in ((factor, factor), (np.empty(0), SEARCH_FACTOR)):
        hs = np.empty_like(h)
        _search_h(h, targets, f, SEARCH_FACTOR, hs)
        want = h.copy()
        want[targets] *= scale
        assert np.array_equal(hs, want)
    h_before = h[targets] * rng.uniform(0.5, 1.2, 300) ** 2
    out = np.full(1000, -1.0)
    next_search_factor(targets, h, h_before, out, SEARCH_FACTOR)
    want = np.full(1000, -1.0)
    want[targets] = SEARCH_FACTOR * np.clip(h[targets] / h_before, 1.0, 1.5)
    assert np.array_equal(out, want)
    assert (out[targets] == SEARCH_FACTOR).any() and (out[targets] == 1.5 * SEARCH_FACTOR).any()
    for a in (np.array([0, 2, 1], np.int8), np.array([-3, -1], np.int64), np.zeros(0, np.int8)):
        assert int_max(a) == (int(a.max()) if len(a) else 0)
