"""Tree neighbour search against scipy's cKDTree (brute force), open and periodic, uniform and disc-like h."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dustsph.neighbours import Tree, gather, symmetric


def _csr_sets(offs, nbr):
    return [set(nbr[offs[i] : offs[i + 1]].tolist()) for i in range(len(offs) - 1)]


def _disc_points(n, rng):
    # Sigma ~ R^-1.5 from 0.005 to 3 (0.5 to 300 au), thin Gaussian layer, h ~ local spacing
    a = 0.5
    R = (0.005**a + rng.random(n) * (3.0**a - 0.005**a)) ** (1 / a)
    phi = rng.uniform(0, 2 * np.pi, n)
    z = 0.05 * R * rng.standard_normal(n)
    pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], 1)
    h = 0.3 * (R / 3.0) ** 1.25 + 1e-4
    return pos, h


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("kind", ["box", "disc"])
def test_neighbours_match_ckdtree(periodic, kind):
    rng = np.random.default_rng(3)
    if kind == "box":
        n = 3000
        L = 1.0
        pos = rng.uniform(-0.5, 0.5, (n, 3))
        h = rng.uniform(0.03, 0.09, n)
        box = np.array([L, L, L]) if periodic else np.zeros(3)
    else:
        if periodic:
            pytest.skip("discs are not periodic")
        n = 4000
        pos, h = _disc_points(n, rng)
        box = np.zeros(3)
        assert h.max() / h.min() >= 500
    tree = Tree(pos, h, box)
    targets = np.arange(n)
    ref = cKDTree(pos + (0.5 if periodic else 0.0), boxsize=box if periodic else None)
    # gather with r < 2h
    offs, nbr = gather(tree, h, targets, 2 * h)
    got = _csr_sets(offs, nbr)
    for i in range(0, n, 7):
        exp = set(ref.query_ball_point(pos[i] + (0.5 if periodic else 0.0), 2 * h[i] * (1 - 1e-12)))
        extra = got[i] - exp
        d = np.linalg.norm(pos[list(extra)] - pos[i], axis=1) if extra else np.array([])
        assert exp <= got[i] and (len(extra) == 0 or np.all(np.abs(d - 2 * h[i]) < 1e-9))
    # symmetric: r < 2 max(h_i, h_j), checked against an all-pairs search within 2 h_max
    offs, nbr = symmetric(tree, h, targets)
    got = _csr_sets(offs, nbr)
    pairs = ref.query_pairs(2 * h.max(), output_type="ndarray")
    pi, pj = pairs[:, 0], pairs[:, 1]
    dvec = pos[pi] - pos[pj]
    if periodic:
        dvec -= box * np.round(dvec / box)
    r = np.linalg.norm(dvec, axis=1)
    keep = r < 2 * np.maximum(h[pi], h[pj])
    exp = [{i} for i in range(n)]
    for a, b in zip(pi[keep], pj[keep]):
        exp[a].add(b)
        exp[b].add(a)
    assert got == exp


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("kind", ["box", "disc"])
def test_grouped_queries_equal_per_particle_walks(periodic, kind):
    """The grouped walks (one per tree leaf) give the per-particle lists exactly, in the same order, for all
    particles and for a random active subset (block steps), and after the particles moved (tree.move)."""
    from dustsph.neighbours import grouped

    if kind == "disc" and periodic:
        pytest.skip("discs are not periodic")
    rng = np.random.default_rng(5)
    if kind == "box":
        n = 3000
        pos = rng.uniform(-0.5, 0.5, (n, 3))
        h = rng.uniform(0.03, 0.09, n)
        box = np.ones(3) if periodic else np.zeros(3)
    else:
        n = 4000
        pos, h = _disc_points(n, rng)
        box = np.zeros(3)
    tree = Tree(pos, h, box)
    for step in range(2):
        for targets in (np.arange(n), np.sort(rng.choice(n, 300, replace=False))[::-1].copy()):
            for mode in (0.0, 2.0):
                o1, n1 = grouped(tree, h, targets, 2 * h[targets], mode)
                o2, n2 = symmetric(tree, h, targets) if mode else gather(tree, h, targets, 2 * h[targets])
                assert np.array_equal(o1, o2) and np.array_equal(n1, n2)
        pos += rng.normal(0, 0.02, pos.shape)  # move in place, keep the topology
        if periodic:
            pos -= np.floor(pos + 0.5)
        tree.move()


def test_neighbours_and_h_matches_two_step_solve():
    """One-walk h solve + lists (density.neighbours_and_h) against solve_h followed by symmetric()."""
    from dustsph.density import neighbours_and_h, solve_h

    rng = np.random.default_rng(8)
    pos, h0 = _disc_points(3000, rng)
    box = np.zeros(3)
    some = np.random.default_rng(9).random(len(pos)) < 0.1
    for scale in (1.0, 1.3, 0.7, "some"):  # 0.7: every guess too small, h grows past the search factor;
        # "some": 10 % of the guesses too small (their lists are re-searched, their neighbours repaired)
        ha = h0 * np.where(some, 0.7, 1.0) if scale == "some" else h0 * scale
        hb = ha.copy()
        tree = Tree(pos, ha, box)
        targets = np.arange(len(pos))
        offs, nbr = neighbours_and_h(tree, pos, ha, box, targets, 1.2, 1e-10)
        t2 = solve_h(pos, hb, box, targets, 1.2, 1e-10)
        t2.refit(hb)
        o2, n2 = symmetric(t2, hb, targets)
        np.testing.assert_allclose(ha, hb, rtol=1e-8)
        assert _csr_sets(offs, nbr) == _csr_sets(o2, n2)


def test_tree_remove_keeps_queries_exact():
    """Accreted particles are dropped from the tree without a rebuild (block steps): queries on the shrunk
    tree find exactly the neighbours that cKDTree finds among the remaining particles."""
    from dustsph.neighbours import grouped

    rng = np.random.default_rng(11)
    pos, h = _disc_points(3000, rng)
    tree = Tree(pos, h, np.zeros(3))
    keep = rng.random(len(pos)) > 0.2
    keep[:50] = False  # also whole leaves' worth
    pos2, h2 = np.ascontiguousarray(pos[keep]), h[keep]
    tree.remove(keep, pos2)
    tree.refit(h2)
    tree.move()
    targets = np.arange(len(pos2))
    offs, nbr = grouped(tree, h2, targets, 2 * h2, 2.0)
    ref = Tree(pos2, h2, np.zeros(3))
    o2, n2 = symmetric(ref, h2, targets)
    assert _csr_sets(offs, nbr) == _csr_sets(o2, n2)


def test_tree_remove_in_place_keeps_indices():
    """Block steps mark accreted particles dead and drop them from the tree, keeping every index: queries find
    exactly cKDTree's neighbours among the live particles, under their original indices."""
    from dustsph.neighbours import grouped

    rng = np.random.default_rng(13)
    pos, h = _disc_points(3000, rng)
    tree = Tree(pos, h, np.zeros(3))
    keep = rng.random(len(pos)) > 0.1
    keep[100:140] = False
    tree.remove(keep)
    tree.refit(h)
    tree.move()
    live = np.nonzero(keep)[0]
    offs, nbr = grouped(tree, h, live, 2 * h[live], 2.0)
    assert not np.isin(nbr, np.nonzero(~keep)[0]).any()
    ref = cKDTree(pos[live])
    hl = h[live]
    for t in range(0, len(live), 7):
        i = live[t]
        cand = live[ref.query_ball_point(pos[i], 2 * max(hl.max(), h[i]))]
        want = {int(j) for j in cand if np.linalg.norm(pos[j] - pos[i]) < 2 * max(h[i], h[j])}
        assert set(nbr[offs[t] : offs[t + 1]].tolist()) == want


def test_neighbours_and_h_for_an_active_subset():
    """Block steps: h solved and lists built for a subset, the other particles keeping their h; some guesses
    too small (growers). Same h and the same neighbour sets as solve_h + symmetric() on that subset."""
    from dustsph.density import neighbours_and_h, solve_h

    rng = np.random.default_rng(12)
    pos, h0 = _disc_points(3000, rng)
    box = np.zeros(3)
    hb = h0.copy()
    solve_h(pos, hb, box, np.arange(len(pos)), 1.2, 1e-10)  # converged h for everybody
    targets = np.sort(rng.choice(len(pos), 700, replace=False))
    ha = hb.copy()
    ha[targets[::5]] *= 0.7  # growers
    hc = ha.copy()
    tree = Tree(pos, ha, box)
    offs, nbr = neighbours_and_h(tree, pos, ha, box, targets, 1.2, 1e-10)
    t2 = solve_h(pos, hc, box, targets, 1.2, 1e-10)
    t2.refit(hc)
    o2, n2 = symmetric(t2, hc, targets)
    np.testing.assert_allclose(ha, hc, rtol=1e-8)
    assert _csr_sets(offs, nbr) == _csr_sets(o2, n2)


@pytest.mark.parametrize("cap", [1, 7, 100000])
def test_group_walk_result_independent_of_slot_size(cap):
    """Each group walks once into a slot of the previous call's size; groups that overflow it walk again.
    The lists do not depend on the slot size (1: every group overflows; 100000: none does)."""
    from dustsph import neighbours
    from dustsph.neighbours import grouped

    rng = np.random.default_rng(8)
    n = 2000
    pos, h = _disc_points(n, rng)
    tree = Tree(pos, h, np.zeros(3))
    targets = np.arange(n)
    ref = [symmetric(tree, h, t) for t in (targets, targets[::3].copy())]
    saved = dict(neighbours._CAP)
    try:
        for i, t in enumerate((targets, targets[::3].copy())):
            neighbours._CAP.update({True: cap, False: cap})
            o, nb_ = grouped(tree, h, t, 2 * h[t], 2.0)
            assert np.array_equal(o, ref[i][0]) and np.array_equal(nb_, ref[i][1])
    finally:
        neighbours._CAP.clear()
        neighbours._CAP.update(saved)


def test_group_walk_slots_bounded_with_one_huge_group(monkeypatch):
    """One particle whose h spans the whole cloud (an escaped particle, say) has all N as candidates; sized by
    it, the slots of all groups would take groups x N entries. Their total is capped (here at 40 per group,
    below the typical count, so that most groups take the second walk) and the lists stay exact."""
    from dustsph import neighbours
    from dustsph.neighbours import grouped, leaf_groups

    rng = np.random.default_rng(9)
    n = 3000
    pos, h = _disc_points(n, rng)
    h[0] = 100.0 * np.abs(pos).max()
    tree = Tree(pos, h, np.zeros(3))
    targets = np.arange(n)
    ref = symmetric(tree, h, targets)
    ng = len(leaf_groups(tree, targets)[2]) - 1
    saved = dict(neighbours._CAP)
    try:
        grouped(tree, h, targets, 2 * h, 2.0)
        assert neighbours._CAP[False] > n  # sized by the huge group
        monkeypatch.setattr(neighbours, "_SLOTS_MAX", 40 * ng)
        o, nb_ = grouped(tree, h, targets, 2 * h, 2.0)
        assert np.array_equal(o, ref[0]) and np.array_equal(nb_, ref[1])
        assert np.diff(o).max() == n  # particle 0 sees everyone
    finally:
        neighbours._CAP.clear()
        neighbours._CAP.update(saved)


@pytest.mark.parametrize("n_targets", [40, 2500])  # sorted by their slots / placed at their slots (> N / 32)
def test_leaf_groups_and_unsorting_against_numpy(n_targets):
    """The compiled leaf grouping against argsort by slot and splits where the leaf changes, and the list
    unsorting against per-target slices."""
    from dustsph.neighbours import leaf_groups, unsort_lists

    rng = np.random.default_rng(4)
    n = 3000
    pos, h = _disc_points(n, rng)
    tree = Tree(pos, h, np.zeros(3))
    targets = rng.choice(n, n_targets, replace=False)
    order, st, gstart = leaf_groups(tree, targets)
    ref = np.argsort(tree.rank[targets])
    assert np.array_equal(order, ref) and np.array_equal(st, targets[ref])
    leaf = tree.leaf_of[st]
    assert gstart[0] == 0 and gstart[-1] == n_targets and np.all(np.diff(gstart) > 0)
    for g in range(len(gstart) - 1):  # one leaf per group, a new leaf at every group start
        assert np.all(leaf[gstart[g] : gstart[g + 1]] == leaf[gstart[g]])
        assert g == 0 or leaf[gstart[g]] != leaf[gstart[g] - 1]
    counts = rng.integers(0, 9, n_targets)  # lists of the sorted targets
    offs_s = np.concatenate(([0], np.cumsum(counts)))
    nbr_s = rng.integers(0, n, offs_s[-1]).astype(np.int32)
    offs, nbr = unsort_lists(order, offs_s, nbr_s)
    inv = np.argsort(order)
    for t in range(n_targets):
        assert np.array_equal(nbr[offs[t] : offs[t + 1]], nbr_s[offs_s[inv[t]] : offs_s[inv[t] + 1]])


def test_refit_gives_the_exact_node_boxes_and_h():
    """The subtree-parallel refit (lazy after move) against the bounds and largest h of every node's
    particles, computed directly; after a move, after a refit, and after a removal."""
    rng = np.random.default_rng(11)
    n = 5000
    pos, h = _disc_points(n, rng)
    tree = Tree(pos, h, np.zeros(3))
    assert len(tree.frontier) > 8 and len(tree.top) > 0
    # the frontier subtrees (each node x and its descendants left[x]..span-1) and the nodes above them
    # cover every node exactly once: the parallel refit writes each node from one thread only
    seen = np.zeros(len(tree.start), int)
    for x, e in zip(tree.frontier, tree.span):
        seen[x] += 1
        if tree.left[x] >= 0:
            seen[tree.left[x] : e] += 1
    seen[tree.top] += 1
    assert np.all(seen == 1)

    def check(hh):
        p, _, idx, start, end, left, right, lo, hi, hmax = tree.arrays()
        for node in range(len(start)):
            sel = idx[start[node] : end[node]]
            if len(sel):
                assert np.array_equal(lo[node], p[sel].min(axis=0))
                assert np.array_equal(hi[node], p[sel].max(axis=0))
                assert hmax[node] == hh[sel].max()

    check(h)
    pos += rng.normal(0, 0.05, pos.shape)
    tree.move()
    check(h)  # boxes refitted before the query, h kept
    h2 = h * rng.uniform(0.5, 2.0, n)
    pos += rng.normal(0, 0.05, pos.shape)
    tree.move()
    tree.refit(h2)  # both in one pass
    check(h2)
    keep = rng.random(n) > 0.3
    tree.remove(keep)
    tree.refit(h2)
    tree.move()
    check(h2)


def test_built_boxes_are_tight_with_coincident_particles():
    """The build takes each child's box from its parent's partition; where particles coincide along the
    split axis it splits by count and fits both boxes directly. Either way every node's box is the exact
    bounds of its particles, and the lists still match brute force."""
    rng = np.random.default_rng(4)
    pos = np.concatenate(
        [
            rng.normal(size=(700, 3)),
            np.tile([[0.3, -0.2, 0.1]], (300, 1)),
            np.column_stack([np.full(100, 0.5), rng.normal(size=(100, 2))]),
        ]
    )
    h = np.full(len(pos), 0.2)
    tree = Tree(pos, h, np.zeros(3))
    p, _, idx, start, end, left, right, lo, hi, hmax = tree.arrays()
    assert np.array_equal(np.sort(idx), np.arange(len(pos)))
    for node in range(len(start)):
        sel = idx[start[node] : end[node]]
        assert len(sel)
        assert np.array_equal(lo[node], p[sel].min(axis=0)) and np.array_equal(hi[node], p[sel].max(axis=0))
        if left[node] >= 0:
            assert start[left[node]] == start[node] and end[right[node]] == end[node]
    offs, nbr = symmetric(tree, h, np.arange(len(pos)))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    want = [set(np.nonzero(row < 2 * 0.2)[0].tolist()) for row in d]
    assert _csr_sets(offs, nbr) == want


def _walk_order(tree):
    """The particles in the order of the tree walks (depth first, the right child first, each leaf's
    particles in their slot order), from the tree's arrays."""
    order, stack = [], [0]
    while stack:
        node = stack.pop()
        if tree.left[node] < 0:
            order.extend(tree.idx[tree.start[node] : tree.end[node]].tolist())
        else:
            stack += [tree.left[node], tree.right[node]]
    return np.array(order)


def test_walks_take_whole_leaves_in_walk_order():
    """Where a whole leaf lies within the search radius of a group's box the walk takes its particles
    without testing each: the lists must still be exactly the particles within reach, in walk order. With
    h large against the leaves many leaves lie wholly within reach (more than 5 per particle, checked, so
    that the path is exercised); the reference filters the walk order by distance directly."""
    from dustsph.neighbours import grouped

    rng = np.random.default_rng(11)
    n = 2000
    pos = rng.uniform(-0.5, 0.5, (n, 3))
    h = rng.uniform(0.1, 0.2, n)
    tree = Tree(pos, h, np.zeros(3))
    walk = _walk_order(tree)
    leaves = np.nonzero(tree.left < 0)[0]
    lo, hi = tree.lo[leaves], tree.hi[leaves]
    whole = 0
    for i in range(0, n, 50):  # leaves wholly within 2 h_i of particle i: the farthest corner inside
        far = np.maximum(hi - pos[i], pos[i] - lo)
        whole += np.count_nonzero(np.sum(far**2, axis=1) < (2 * h[i]) ** 2)
    assert whole > 5 * (n // 50)  # > 5 whole leaves per query on average
    for targets in (np.arange(n), np.sort(rng.choice(n, 150, replace=False))):
        for mode in (0.0, 2.0):
            offs, nbr = grouped(tree, h, targets, 2 * h[targets], mode)
            for t in range(0, len(targets), 7):
                i = targets[t]
                r2 = np.sum((pos[walk] - pos[i]) ** 2, axis=1)
                lim = np.maximum(2 * h[i], mode * h[walk])
                assert np.array_equal(nbr[offs[t] : offs[t + 1]], walk[r2 < lim**2])


def test_tree_removal_in_place_keeps_the_leaf_groups():
    """Dropping particles in place (block steps) shrinks the node ranges as a recount would, and the leaf
    groups of later targets, from the ranks computed before the removal, are those of ranks computed after."""
    from dustsph.neighbours import _leaf_groups, _leaf_rank, leaf_groups

    rng = np.random.default_rng(17)
    pos, h = _disc_points(4000, rng)
    tree = Tree(pos, h, np.zeros(3))
    leaf_groups(tree, np.arange(10))  # ranks computed now, before the removals
    idx0, start0, end0 = tree.idx.copy(), tree.start.copy(), tree.end.copy()
    for k in range(3):
        keep = rng.random(len(pos)) > 0.05 * (k + 1)
        keep[200 * k : 200 * k + 30] = False
        alive = keep[idx0]
        before = np.concatenate(([0], np.cumsum(~alive)))
        start0, end0, idx0 = start0 - before[start0], end0 - before[end0], idx0[alive]
        tree.remove(keep)
        assert np.array_equal(tree.idx, idx0)
        assert np.array_equal(tree.start, start0) and np.array_equal(tree.end, end0)
        live = np.nonzero(np.isin(np.arange(len(pos)), tree.idx))[0]
        for n_t in (40, len(live)):  # sorted by rank, and placed at their slots
            targets = rng.permutation(live)[:n_t]
            got = leaf_groups(tree, targets)
            rank, leaf_of = _leaf_rank(tree.idx, tree.start, tree.end, tree.left, len(pos))
            ref = _leaf_groups(rank, leaf_of, targets.astype(np.int64), len(pos))
            assert all(np.array_equal(a, b) for a, b in zip(got, ref))
