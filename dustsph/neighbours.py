"""Neighbour finding with a kd-tree that adapts to h varying by orders of magnitude.

The tree (midpoint splits of tight bounding boxes, leaves of <= ``LEAF`` particles) stores per node its
bounding box and the largest h inside, so one structure answers both queries:

- gather: all j with r_ij < radius_i (used by the h-n solve, with a safety factor on 2 h_i);
- symmetric: all j with r_ij < 2 max(h_i, h_j) (used by force and drag loops, so that every pair is seen
  from both sides and pair terms are antisymmetric).

Results are compact CSR arrays (``offs`` of length N+1 and ``nbr``). The production path walks the tree once
per *group* of targets that share a leaf (:func:`group_candidates`), collecting the candidates of the group's
bounding box, and then tests each target against its group's candidates (:func:`select_pairs`): ~LEAF times
fewer walks than one per particle, and the same lists in the same order (tested). :func:`gather` and
:func:`symmetric` are the same walk with groups of one. The tree is built serially, each walk is serial and
groups run in parallel, so the lists and their order depend only on the positions and h, never on the number
of threads. Block time steps keep the tree between substeps: :meth:`Tree.move` marks the node boxes for a
refit to the moved particles (done with the next refit of the per-node h, subtree by subtree in parallel),
:meth:`Tree.remove` drops accreted ones. The lists hold int32 indices (half the memory traffic of every pair
loop that reads them). The simulation keeps the particles in Morton order (:func:`spatial_order`), so that the
neighbours of a particle sit close to it in memory. Periodic boxes: ``box[k] > 0`` makes axis k periodic with
that period (minimum image; requires 2h < box/2). Unlike BF05's single grid of small cells (section 3.2), the
tree's cost does not degrade when h spans a factor 1000 across the disc.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)

LEAF = 12
# the targets of a pair loop (densities, forces, drag) are split into this many chunks, each with its own
# buffers for the gathered pairs; their results do not depend on it
CHUNKS = 64
IDX = np.int32  # particle indices in the candidate and neighbour lists (half the memory traffic of int64)


@nb.njit(cache=True, inline="always")
def _extend(b, p, pos):
    """The box b = (x0, y0, z0, x1, y1, z1) grown to hold particle p (b = EMPTY_BOX to start). Kept in a
    tuple, the running bounds live in registers: kept in lo and hi, every particle costs six loads and
    stores (the compiler cannot rule out that lo, hi and pos overlap), 5x slower."""
    x = pos[p, 0]
    y = pos[p, 1]
    z = pos[p, 2]
    return min(b[0], x), min(b[1], y), min(b[2], z), max(b[3], x), max(b[4], y), max(b[5], z)


EMPTY_BOX = (np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf)


@nb.njit(cache=True, inline="always")
def _store(b, lo, hi, node):
    for k in range(3):
        lo[node, k] = b[k]
        hi[node, k] = b[k + 3]


@nb.njit(cache=True, inline="always")
def _bounds(idx, s, e, pos, lo, hi, node):
    """Tight bounding box of the particles idx[s:e] into lo[node], hi[node] (inverted when empty)."""
    b = EMPTY_BOX
    for t in range(s, e):
        b = _extend(b, idx[t], pos)
    _store(b, lo, hi, node)


@nb.njit(cache=True)
def _build(pos, leaf):
    n = pos.shape[0]
    idx = np.arange(n)
    maxn = 2 * n + 1
    start = np.empty(maxn, np.int64)
    end = np.empty(maxn, np.int64)
    left = np.full(maxn, -1, np.int64)
    right = np.full(maxn, -1, np.int64)
    lo = np.empty((maxn, 3))
    hi = np.empty((maxn, 3))
    stack = np.empty(256, np.int64)
    depth = np.empty(256, np.int64)
    nnode = 1
    start[0] = 0
    end[0] = n
    sp = 0
    stack[0] = 0
    depth[0] = 0
    sp = 1
    _bounds(idx, 0, n, pos, lo, hi, 0)  # every other node's box comes from its parent's partition
    while sp > 0:
        sp -= 1
        node = stack[sp]
        d = depth[sp]
        s = start[node]
        e = end[node]
        if e - s <= leaf or d >= 120:
            continue
        ax = 0
        ext = hi[node, 0] - lo[node, 0]
        for k in range(1, 3):
            if hi[node, k] - lo[node, k] > ext:
                ext = hi[node, k] - lo[node, k]
                ax = k
        mid = 0.5 * (lo[node, ax] + hi[node, ax])
        # partition idx[s:e] by pos[:, ax] < mid, with the boxes of both sides on the way
        lb = rb = EMPTY_BOX
        i = s
        j = e - 1
        while i <= j:
            p = idx[i]
            if pos[p, ax] < mid:
                lb = _extend(lb, p, pos)
                i += 1
            else:
                idx[i] = idx[j]
                idx[j] = p
                rb = _extend(rb, p, pos)
                j -= 1
        m = i
        lc = nnode
        rc = nnode + 1
        nnode += 2
        if m == s or m == e:  # all coincident along ax: split by count
            m = (s + e) // 2
            _bounds(idx, s, m, pos, lo, hi, lc)
            _bounds(idx, m, e, pos, lo, hi, rc)
        else:
            _store(lb, lo, hi, lc)
            _store(rb, lo, hi, rc)
        start[lc] = s
        end[lc] = m
        start[rc] = m
        end[rc] = e
        left[node] = lc
        right[node] = rc
        stack[sp] = lc
        depth[sp] = d + 1
        stack[sp + 1] = rc
        depth[sp + 1] = d + 1
        sp += 2
    return (
        idx,
        start[:nnode].copy(),
        end[:nnode].copy(),
        left[:nnode].copy(),
        right[:nnode].copy(),
        lo[:nnode].copy(),
        hi[:nnode].copy(),
    )


@nb.njit(cache=True)
def _subtrees(start, end, left, right, n_max):
    """A frontier of disjoint subtrees covering the tree, for the parallel refit: the nodes with at most
    n_max particles whose parent has more (leaves above that size included). Node numbering is depth
    first, so the descendants of a frontier node X are the contiguous range [left[X], span[X]). Returns
    (frontier, span, top): top holds the nodes above the frontier, children after parents."""
    nn = start.shape[0]
    last = np.arange(nn)  # largest descendant index (children have larger indices than parents)
    for node in range(nn - 1, -1, -1):
        if left[node] >= 0:
            last[node] = max(last[left[node]], last[right[node]])
    frontier = np.empty(nn, np.int64)
    span = np.empty(nn, np.int64)
    top = np.empty(nn, np.int64)
    nf = 0
    nt = 0
    stack = np.empty(256, np.int64)
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if left[node] < 0 or end[node] - start[node] <= n_max:
            frontier[nf] = node
            span[nf] = last[node] + 1
            nf += 1
        else:
            top[nt] = node
            nt += 1
            stack[sp] = left[node]
            stack[sp + 1] = right[node]
            sp += 2
    return frontier[:nf].copy(), span[:nf].copy(), np.sort(top[:nt])


@nb.njit(cache=True, inline="always")
def _refit_node(node, idx, start, end, left, right, pos, h, lo, hi, hmax, boxes, hs):
    if left[node] < 0:
        if boxes:
            _bounds(idx, start[node], end[node], pos, lo, hi, node)
        if hs:
            m = 0.0
            for t in range(start[node], end[node]):
                if h[idx[t]] > m:
                    m = h[idx[t]]
            hmax[node] = m
    else:
        a = left[node]
        b = right[node]
        if boxes:
            for k in range(3):
                lo[node, k] = min(lo[a, k], lo[b, k])
                hi[node, k] = max(hi[a, k], hi[b, k])
        if hs:
            hmax[node] = max(hmax[a], hmax[b])


@nb.njit(cache=True, parallel=True)
def _refit(idx, start, end, left, right, pos, h, lo, hi, hmax, frontier, span, top, boxes, hs):
    """Largest h in every node (with ``hs``) and the tight bounding boxes (with ``boxes``) for the current
    positions (same topology): every frontier subtree bottom-up in parallel (its descendants are a
    contiguous range of nodes, its particles a contiguous range of idx), then the few nodes above the
    frontier. The values are exact minima and maxima: the same however the work is split."""
    for f in nb.prange(frontier.shape[0]):
        x = frontier[f]
        if left[x] >= 0:  # the descendants of x, children first
            for node in range(span[f] - 1, left[x] - 1, -1):
                _refit_node(node, idx, start, end, left, right, pos, h, lo, hi, hmax, boxes, hs)
        _refit_node(x, idx, start, end, left, right, pos, h, lo, hi, hmax, boxes, hs)
    for k in range(top.shape[0] - 1, -1, -1):
        _refit_node(top[k], idx, start, end, left, right, pos, h, lo, hi, hmax, boxes, hs)


@nb.njit(cache=True)
def _drop_slots(idx, keep, start, end):
    """idx without the particles where keep is False (the others in their order), and every node's range
    start:end shrunk in place by the slots dropped before its ends: one pass over idx."""
    n = idx.shape[0]
    before = np.empty(n + 1, np.int64)
    out = np.empty(n, idx.dtype)
    m = 0
    for t in range(n):
        before[t] = t - m
        if keep[idx[t]]:
            out[m] = idx[t]
            m += 1
    before[n] = n - m
    for node in range(start.shape[0]):
        start[node] -= before[start[node]]
        end[node] -= before[end[node]]
    return out[:m].copy()


class Tree:
    """kd-tree over positions; ``refit(h)`` updates the per-node maximum h without rebuilding, and
    ``move()`` the node boxes after the positions changed in place (the queries stay exact; only the
    tree's balance degrades as particles move, so rebuild it from time to time). ``move()`` is lazy: the
    boxes are refitted with the next ``refit`` (one pass for both) or before the next query."""

    def __init__(self, pos: np.ndarray, h: np.ndarray, box: np.ndarray | None = None):
        self.pos = np.ascontiguousarray(pos, dtype=np.float64)
        self.box = np.zeros(3) if box is None else np.asarray(box, dtype=np.float64)
        (self.idx, self.start, self.end, self.left, self.right, self.lo, self.hi) = _build(self.pos, LEAF)
        # subtrees of at most N / 64 particles: enough for the threads to share, few jumps in memory
        self.frontier, self.span, self.top = _subtrees(
            self.start, self.end, self.left, self.right, max(len(self.pos) // 64, LEAF)
        )
        self.rank = self.leaf_of = None
        self.hmax = np.zeros(len(self.start))
        self._moved = False
        self.refit(h)

    def _update(self, h: np.ndarray | None, boxes: bool) -> None:
        hh = np.empty(0) if h is None else h  # not read where only the boxes are fitted
        _refit(
            self.idx,
            self.start,
            self.end,
            self.left,
            self.right,
            self.pos,
            hh,
            self.lo,
            self.hi,
            self.hmax,
            self.frontier,
            self.span,
            self.top,
            boxes,
            h is not None,
        )

    def refit(self, h: np.ndarray) -> None:
        """Per-node largest h from ``h`` (and the boxes, if the particles moved since they were fitted)."""
        self._update(h, self._moved)
        self._moved = False

    def move(self) -> None:
        """The positions changed in place (same particles): refit the boxes before the next query."""
        self._moved = True

    def remove(self, keep: np.ndarray, pos: np.ndarray | None = None) -> None:
        """Drop the particles where ``keep`` is False without rebuilding: node ranges shrink by the removed
        slots before them. With ``pos`` (the compacted position array) the caller has compacted the arrays,
        so index k becomes cumsum(keep)[k] - 1; without, the indices stay (the dropped rows stay in the
        caller's arrays, and no query finds them), and so do the leaf ranks of :func:`leaf_groups`: the
        slots left keep their order and their leaves. Call :meth:`refit` and :meth:`move` afterwards."""
        self.idx = _drop_slots(self.idx, np.ascontiguousarray(keep, dtype=np.bool_), self.start, self.end)
        if pos is not None:
            self.idx = (np.cumsum(keep) - 1)[self.idx]
            self.pos = pos
            self.rank = self.leaf_of = None
        empty = self.end <= self.start
        if np.any(empty):  # a node emptied: give it an inverted box so every walk skips it
            self.lo[empty] = np.inf
            self.hi[empty] = -np.inf

    def arrays(self):
        if self._moved:  # boxes only (the per-node h stays that of the last refit)
            self._update(None, True)
            self._moved = False
        return (
            self.pos,
            self.box,
            self.idx,
            self.start,
            self.end,
            self.left,
            self.right,
            self.lo,
            self.hi,
            self.hmax,
        )


@nb.njit(cache=True, inline="always")
def min_image(d, L):
    if L > 0.0:
        d -= L * np.floor(d / L + 0.5)
    return d


@nb.njit(cache=True, inline="always")
def separation(pos, i, j, box):
    """r_i - r_j (minimum image in periodic directions) and its squared length."""
    dx = min_image(pos[i, 0] - pos[j, 0], box[0])
    dy = min_image(pos[i, 1] - pos[j, 1], box[1])
    dz = min_image(pos[i, 2] - pos[j, 2], box[2])
    return dx, dy, dz, dx * dx + dy * dy + dz * dz


def _per_particle(tree: Tree, h: np.ndarray, targets: np.ndarray, radius: np.ndarray, mode: float):
    """One walk pair per target: the group walk with groups of one particle (a point box)."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    single = np.arange(len(targets) + 1, dtype=np.int64)
    return group_candidates(
        targets, single, np.ascontiguousarray(radius, dtype=np.float64), float(mode), *tree.arrays(), h
    )


def gather(tree: Tree, h: np.ndarray, targets: np.ndarray, radius: np.ndarray):
    """CSR lists of all particles within ``radius[t]`` of particle ``targets[t]`` (itself included)."""
    return _per_particle(tree, h, targets, radius, 0.0)


def symmetric(tree: Tree, h: np.ndarray, targets: np.ndarray, support: float = 2.0):
    """CSR lists of all j with r_ij < support * max(h_i, h_j) for each target i (itself included)."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    return _per_particle(tree, h, targets, support * h[targets], support)


@nb.njit(cache=True)
def serial_zeros(n, dtype):
    """np.zeros(n, dtype) inside a parallel function without its own parallel region (an array expression
    there would wake the threads: a barrier that costs more than the fill, and far more on shared cores)."""
    return np.zeros(n, dtype)


@nb.njit(cache=True, inline="always")
def _gap2(alo, ahi, blo, bhi, box):
    """Squared distance between two axis-aligned boxes (minimum image along periodic axes)."""
    d2 = 0.0
    for k in range(3):
        d = max(blo[k] - ahi[k], alo[k] - bhi[k], 0.0)
        L = box[k]
        if L > 0.0 and d > 0.0:
            d1 = max(blo[k] - (ahi[k] + L), (alo[k] + L) - bhi[k], 0.0)
            d3 = max(blo[k] - (ahi[k] - L), (alo[k] - L) - bhi[k], 0.0)
            d = min(d, d1, d3)
        d2 += d * d
    return d2


@nb.njit(cache=True, inline="always")
def _far2(alo, ahi, blo, bhi):
    """Squared distance from box a to the farthest point of box b (no periodic axes): per axis at least
    the gap between a and any point of b, so at least :func:`_gap2` of a and that point."""
    d2 = 0.0
    for k in range(3):
        d = max(bhi[k] - ahi[k], alo[k] - blo[k], 0.0)
        d2 += d * d
    return d2


@nb.njit(cache=True)
def _walk_group(glo, ghi, grad, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h, out, room):
    """Candidates of a group of targets in the box [glo, ghi] with largest radius grad: every j closer to
    the box than max(grad, mode h_j) (mode 0: grad). Returns the count; writes the first ``room`` of them
    into ``out``."""
    stack = np.empty(256, np.int64)
    stack[0] = 0
    sp = 1
    cnt = 0
    pt = np.empty(3)
    open_box = box[0] <= 0.0 and box[1] <= 0.0 and box[2] <= 0.0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        rr = grad
        if mode > 0:
            rr = max(grad, mode * hmax[node])
        if _gap2(glo, ghi, lo[node], hi[node], box) >= rr * rr:
            continue
        if left[node] < 0:
            if open_box and _far2(glo, ghi, lo[node], hi[node]) < grad * grad:
                # the whole leaf lies within grad (<= every particle's limit) of the box: each test below
                # would pass (the gaps grow with the distance, in floating point too), so all are taken
                for t in range(start[node], end[node]):
                    if cnt < room:
                        out[cnt] = idx[t]
                    cnt += 1
                continue
            for t in range(start[node], end[node]):
                j = idx[t]
                lim = grad
                if mode > 0:
                    lim = max(grad, mode * h[j])
                pt[0] = pos[j, 0]
                pt[1] = pos[j, 1]
                pt[2] = pos[j, 2]
                if cnt < room:  # written before the test, kept by advancing the count: no mispredicted
                    out[cnt] = j  # branch (a j not taken is overwritten or left beyond the count)
                cnt += _gap2(glo, ghi, pt, pt, box) < lim * lim
        else:
            stack[sp] = left[node]
            stack[sp + 1] = right[node]
            sp += 2
    return cnt


@nb.njit(cache=True, parallel=True)
def _group_candidates(
    targets, gstart, radius, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h, cap
):
    """See :func:`group_candidates`. One walk per group into a slot of ``cap`` entries; the few groups
    with more candidates walk again straight into the final array. Returns (coffs, cand, largest count)."""
    ng = gstart.shape[0] - 1
    glo = np.empty((ng, 3))
    ghi = np.empty((ng, 3))
    grad = serial_zeros(ng, np.float64)
    ccount = serial_zeros(ng + 1, np.int64)
    buf = np.empty(ng * cap, IDX)
    for g in nb.prange(ng):
        for k in range(3):
            glo[g, k] = np.inf
            ghi[g, k] = -np.inf
        for t in range(gstart[g], gstart[g + 1]):
            i = targets[t]
            for k in range(3):
                glo[g, k] = min(glo[g, k], pos[i, k])
                ghi[g, k] = max(ghi[g, k], pos[i, k])
            grad[g] = max(grad[g], radius[t])
        ccount[g + 1] = _walk_group(
            glo[g],
            ghi[g],
            grad[g],
            mode,
            pos,
            box,
            idx,
            start,
            end,
            left,
            right,
            lo,
            hi,
            hmax,
            h,
            buf[g * cap : (g + 1) * cap],
            cap,
        )
    coffs = np.cumsum(ccount)
    cmax = 0
    for g in range(ng + 1):  # a loop: ccount.max() would be a parallel region
        cmax = max(cmax, ccount[g])
    cand = np.empty(coffs[-1], IDX)
    for g in nb.prange(ng):
        s = coffs[g]
        n = coffs[g + 1] - s
        if n <= cap:
            for k in range(n):
                cand[s + k] = buf[g * cap + k]
        else:
            _walk_group(
                glo[g],
                ghi[g],
                grad[g],
                mode,
                pos,
                box,
                idx,
                start,
                end,
                left,
                right,
                lo,
                hi,
                hmax,
                h,
                cand[s : s + n],
                n,
            )
    return coffs, cand, cmax


_CAP: dict[
    bool, int
] = {}  # slot size per kind of call (groups of one or leaf groups): last largest count + 15 %
_SLOTS_MAX = 1 << 24  # at most this many slot entries (128 MB) in all: larger groups walk twice


def group_candidates(targets, gstart, radius, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h):
    """For ``targets`` sorted into groups gstart[g]:gstart[g+1] of particles close in space (one tree leaf
    each), one tree walk per group collects every j closer to the group's bounding box than
    max(R_g, mode h_j), R_g the largest radius in the group (mode 0: R_g). Returns CSR arrays (coffs over
    groups, cand). The walks are few, one per ~LEAF targets, and each runs once: into a slot sized from the
    previous call's largest count (+15 %; a group that overflows it walks again, straight into the final
    array), the slots of all groups together at most _SLOTS_MAX entries (one group of a few huge-h particles
    must not make the buffer groups x N). The result does not depend on the slot size."""
    ng = len(gstart) - 1
    single = ng == len(targets)
    cap = min(_CAP.get(single, 64 if single else 512), max(16, _SLOTS_MAX // max(ng, 1)))
    coffs, cand, cmax = _group_candidates(
        targets, gstart, radius, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h, cap
    )
    if ng:
        _CAP[single] = max(16, int(1.15 * cmax) + 1)
    return coffs, cand


@nb.njit(cache=True)
def group_coords(cand, s, e, pos, h, hscale, out):
    """Positions and hscale * h of the candidates cand[s:e] into out[:, 0:4], contiguous (so that the
    per-target distance loops over a group's candidates vectorise)."""
    for k in range(e - s):
        j = cand[s + k]
        out[k, 0] = pos[j, 0]
        out[k, 1] = pos[j, 1]
        out[k, 2] = pos[j, 2]
        out[k, 3] = hscale * h[j]


@nb.njit(cache=True, parallel=True)
def select_pairs(targets, gstart, coffs, cand, pos, box, h, radius, mode):
    """Per target t (sorted, in groups), the group candidates j with r_ij < max(radius[t], mode h_j), in
    candidate order: CSR (offs, nbr) in the sorted target order. Distances are computed once (a mask)."""
    ng = gstart.shape[0] - 1
    moffs = serial_zeros(ng + 1, np.int64)
    for g in range(ng):
        moffs[g + 1] = moffs[g] + (gstart[g + 1] - gstart[g]) * (coffs[g + 1] - coffs[g])
    mask = np.empty(moffs[-1], np.bool_)
    nt = targets.shape[0]
    counts = serial_zeros(nt + 1, np.int64)
    for g in nb.prange(ng):
        nc = coffs[g + 1] - coffs[g]
        c4 = np.empty((nc, 4))
        group_coords(cand, coffs[g], coffs[g + 1], pos, h, mode, c4)
        for t in range(gstart[g], gstart[g + 1]):
            i = targets[t]
            xi = pos[i, 0]
            yi = pos[i, 1]
            zi = pos[i, 2]
            ri = radius[t]
            base = moffs[g] + (t - gstart[g]) * nc
            c = 0
            for k in range(nc):
                dx = min_image(xi - c4[k, 0], box[0])
                dy = min_image(yi - c4[k, 1], box[1])
                dz = min_image(zi - c4[k, 2], box[2])
                lim = max(ri, c4[k, 3])
                ok = dx * dx + dy * dy + dz * dz < lim * lim
                mask[base + k] = ok
                c += ok
            counts[t + 1] = c
    offs = np.cumsum(counts)
    nbr = np.empty(offs[-1], IDX)
    for g in nb.prange(ng):
        nc = coffs[g + 1] - coffs[g]
        for t in range(gstart[g], gstart[g + 1]):
            base = moffs[g] + (t - gstart[g]) * nc
            d = offs[t]
            end = offs[t + 1]
            for k in range(nc):  # each candidate written, the slot advanced where the mask is set: no
                if d == end:  # mispredicted branch; the candidates after the last pair write nothing
                    break
                nbr[d] = cand[coffs[g] + k]
                d += mask[base + k]
    return offs, nbr


@nb.njit(cache=True)
def _leaf_rank(idx, start, end, left, n):
    """Slot of every particle in ``idx`` (leaves are contiguous runs of it) and its leaf node."""
    rank = np.empty(n, np.int64)
    leaf = np.empty(n, np.int64)
    for node in range(start.shape[0]):
        if left[node] < 0:
            for t in range(start[node], end[node]):
                rank[idx[t]] = t
                leaf[idx[t]] = node
    return rank, leaf


@nb.njit(cache=True)
def _leaf_groups(rank, leaf_of, targets, n):
    """See :func:`leaf_groups`: many targets are placed at their slots (O(N)), few sorted by them."""
    nt = targets.shape[0]
    if nt > n // 32:
        slot = np.full(n, -1, np.int64)
        for t in range(nt):
            slot[rank[targets[t]]] = t
        order = np.empty(nt, np.int64)
        m = 0
        for k in range(n):
            if slot[k] >= 0:
                order[m] = slot[k]
                m += 1
    else:
        r = np.empty(nt, np.int64)
        for t in range(nt):
            r[t] = rank[targets[t]]
        order = np.argsort(r)  # the slots are distinct: any sort gives this order
    st = np.empty(nt, np.int64)
    gstart = np.empty(nt + 1, np.int64)
    ng = 0
    for t in range(nt):
        st[t] = targets[order[t]]
        if t == 0 or leaf_of[st[t]] != leaf_of[st[t - 1]]:
            gstart[ng] = t
            ng += 1
    gstart[ng] = nt
    return order, st, gstart[: ng + 1].copy()


def leaf_groups(tree: Tree, targets: np.ndarray):
    """Sort ``targets`` by their slot in the tree and split them into groups, one per leaf. Returns
    (order, sorted targets, group starts): sorted = targets[order]. The ranks are computed once per tree:
    removals in place shift the slots but keep their order and leaves (:meth:`Tree.remove`)."""
    if tree.rank is None:
        tree.rank, tree.leaf_of = _leaf_rank(tree.idx, tree.start, tree.end, tree.left, len(tree.pos))
    return _leaf_groups(tree.rank, tree.leaf_of, np.ascontiguousarray(targets, dtype=np.int64), len(tree.pos))


@nb.njit(cache=True)
def _unsorted_offsets(order, offs_s):
    """inv (the slot of each target in the sorted order) and the CSR offsets of the lists in target order."""
    nt = order.shape[0]
    inv = np.empty(nt, np.int64)
    for t in range(nt):
        inv[order[t]] = t
    offs = np.empty(nt + 1, np.int64)
    offs[0] = 0
    for t in range(nt):
        offs[t + 1] = offs[t] + offs_s[inv[t] + 1] - offs_s[inv[t]]
    return inv, offs


def unsort_lists(order: np.ndarray, offs_s: np.ndarray, nbr_s: np.ndarray):
    """CSR lists computed for targets[order] back in the order of ``targets``."""
    inv, offs = _unsorted_offsets(order, offs_s)
    return offs, _reorder(offs_s, nbr_s, offs, inv)


def grouped(tree: Tree, h: np.ndarray, targets: np.ndarray, radius: np.ndarray, mode: float):
    """Neighbour lists of ``targets`` (in their given order) as :func:`symmetric` (mode > 0: r_ij <
    max(radius_i, mode h_j)) or :func:`gather` (mode 0: r_ij < radius_i), with one tree walk per group
    of targets that share a leaf. The order within each list is that of the tree walk (the same as the
    per-particle queries give), so the lists depend only on positions and h, never on the thread count."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    order, st, gstart = leaf_groups(tree, targets)
    rs = np.ascontiguousarray(radius[order])
    coffs, cand = group_candidates(st, gstart, rs, float(mode), *tree.arrays(), h)
    offs_s, nbr_s = select_pairs(st, gstart, coffs, cand, tree.pos, tree.box, h, rs, float(mode))
    return unsort_lists(order, offs_s, nbr_s)


@nb.njit(cache=True, parallel=True)
def _reorder(offs_s, nbr_s, offs, inv):
    out = np.empty(offs[-1], nbr_s.dtype)
    for t in nb.prange(inv.shape[0]):
        s = offs_s[inv[t]]
        d = offs[t]
        for k in range(offs[t + 1] - offs[t]):
            out[d + k] = nbr_s[s + k]
    return out


@nb.njit(cache=True)
def _spread3(v):
    """Spread the low 21 bits of v to every third bit (Morton interleave)."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@nb.njit(cache=True, parallel=True)
def _morton_keys(pos):
    n = pos.shape[0]
    lo = np.empty(3)
    scale = np.empty(3)
    for k in range(3):
        a = pos[:, k].min()
        b = pos[:, k].max()
        lo[k] = a
        scale[k] = (2.0**21 - 1.0) / (b - a) if b > a else 0.0
    keys = np.empty(n, np.int64)
    for i in nb.prange(n):
        kx = np.int64((pos[i, 0] - lo[0]) * scale[0])
        ky = np.int64((pos[i, 1] - lo[1]) * scale[1])
        kz = np.int64((pos[i, 2] - lo[2]) * scale[2])
        keys[i] = (_spread3(kx) << 2) | (_spread3(ky) << 1) | _spread3(kz)
    return keys


def spatial_order(pos: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The permutation that puts particles in Morton (Z-curve) order, ties broken by id: particles close in
    space become close in memory, so the pair loops read their neighbours from cache. It depends only on
    the set of (position, id), so sorting twice changes nothing (a resumed run sorts as the original)."""
    if len(ids) < 2:
        return np.arange(len(ids))
    return np.lexsort((ids, _morton_keys(np.ascontiguousarray(pos))))
