"""Neighbour finding with a kd-tree that adapts to h varying by orders of magnitude.

The tree (midpoint splits of tight bounding boxes, leaves of <= ``LEAF`` particles) stores per node its
bounding box and the largest h inside, so one structure answers both queries:

- gather: all j with r_ij < radius_i (used by the h-n solve, with a safety factor on 2 h_i);
- symmetric: all j with r_ij < 2 max(h_i, h_j) (used by force and drag loops, so that every pair is seen
  from both sides and pair terms are antisymmetric).

Results are compact CSR arrays (``start`` of length N+1 and ``nbr``), built in two passes (count, fill), each
parallel over the queried particles in gather form; the tree is built serially and each walk is serial, so the
lists and their order depend only on the positions, never on the number of threads.
Periodic boxes: ``box[k] > 0`` makes axis k periodic with that period (minimum image; requires 2h < box/2).
Unlike BF05's single grid of small cells (section 3.2), the tree's cost does not degrade when h spans a
factor 1000 across the disc.
"""
from __future__ import annotations

import numba as nb
import numpy as np

LEAF = 12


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
    while sp > 0:
        sp -= 1
        node = stack[sp]
        d = depth[sp]
        s = start[node]
        e = end[node]
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        for t in range(s, e):
            p = idx[t]
            for k in range(3):
                x = pos[p, k]
                if x < lo[node, k]:
                    lo[node, k] = x
                if x > hi[node, k]:
                    hi[node, k] = x
        if e - s <= leaf or d >= 120:
            continue
        ax = 0
        ext = hi[node, 0] - lo[node, 0]
        for k in range(1, 3):
            if hi[node, k] - lo[node, k] > ext:
                ext = hi[node, k] - lo[node, k]
                ax = k
        mid = 0.5 * (lo[node, ax] + hi[node, ax])
        # partition idx[s:e] by pos[:, ax] < mid
        i = s
        j = e - 1
        while i <= j:
            if pos[idx[i], ax] < mid:
                i += 1
            else:
                tmp = idx[i]
                idx[i] = idx[j]
                idx[j] = tmp
                j -= 1
        m = i
        if m == s or m == e:  # all coincident along ax: split by count
            m = (s + e) // 2
        l = nnode
        r = nnode + 1
        nnode += 2
        start[l] = s
        end[l] = m
        start[r] = m
        end[r] = e
        left[node] = l
        right[node] = r
        stack[sp] = l
        depth[sp] = d + 1
        stack[sp + 1] = r
        depth[sp + 1] = d + 1
        sp += 2
    return idx, start[:nnode].copy(), end[:nnode].copy(), left[:nnode].copy(), right[:nnode].copy(), \
        lo[:nnode].copy(), hi[:nnode].copy()


@nb.njit(cache=True)
def _node_hmax(idx, start, end, left, right, h):
    nn = start.shape[0]
    hmax = np.zeros(nn)
    for node in range(nn - 1, -1, -1):  # children have larger indices than parents
        if left[node] < 0:
            m = 0.0
            for t in range(start[node], end[node]):
                if h[idx[t]] > m:
                    m = h[idx[t]]
            hmax[node] = m
        else:
            hmax[node] = max(hmax[left[node]], hmax[right[node]])
    return hmax


class Tree:
    """kd-tree over positions; ``refit(h)`` updates the per-node maximum h without rebuilding."""

    def __init__(self, pos: np.ndarray, h: np.ndarray, box: np.ndarray | None = None):
        self.pos = np.ascontiguousarray(pos, dtype=np.float64)
        self.box = np.zeros(3) if box is None else np.asarray(box, dtype=np.float64)
        (self.idx, self.start, self.end, self.left, self.right, self.lo, self.hi) = _build(self.pos, LEAF)
        self.refit(h)

    def refit(self, h: np.ndarray) -> None:
        self.hmax = _node_hmax(self.idx, self.start, self.end, self.left, self.right, h)

    def arrays(self):
        return (self.pos, self.box, self.idx, self.start, self.end, self.left, self.right, self.lo, self.hi,
                self.hmax)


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


@nb.njit(cache=True, inline="always")
def _box_dist2(x, lo, hi, box):
    d2 = 0.0
    for k in range(3):
        a = lo[k] - x[k]
        b = x[k] - hi[k]
        d = max(a, b, 0.0)
        L = box[k]
        if L > 0.0 and d > 0.0:
            # distance to the interval on a circle of circumference L
            d1 = max(lo[k] - (x[k] + L), (x[k] + L) - hi[k], 0.0)
            d3 = max(lo[k] - (x[k] - L), (x[k] - L) - hi[k], 0.0)
            d = min(d, d1, d3)
        d2 += d * d
    return d2


@nb.njit(cache=True)
def _walk(i, xi, rad_i, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h, out, fill):
    """Count (fill=False) or write into ``out`` the neighbours of point xi.

    mode 0: r < rad_i; mode m > 0: r < max(rad_i, m h_j) (m = kernel support in units of h).
    """
    stack = np.empty(256, np.int64)
    stack[0] = 0
    sp = 1
    cnt = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        rr = rad_i
        if mode > 0:
            rr = max(rad_i, mode * hmax[node])
        if _box_dist2(xi, lo[node], hi[node], box) >= rr * rr:
            continue
        if left[node] < 0:
            for t in range(start[node], end[node]):
                j = idx[t]
                dx = min_image(xi[0] - pos[j, 0], box[0])
                dy = min_image(xi[1] - pos[j, 1], box[1])
                dz = min_image(xi[2] - pos[j, 2], box[2])
                r2 = dx * dx + dy * dy + dz * dz
                lim = rad_i
                if mode > 0:
                    lim = max(rad_i, mode * h[j])
                if r2 < lim * lim:
                    if fill:
                        out[cnt] = j
                    cnt += 1
        else:
            stack[sp] = left[node]
            stack[sp + 1] = right[node]
            sp += 2
    return cnt


@nb.njit(cache=True, parallel=True)
def _query(targets, xq, radius, mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h):
    nt = targets.shape[0]
    counts = np.zeros(nt + 1, np.int64)
    dummy = np.empty(0, np.int64)
    for t in nb.prange(nt):
        counts[t + 1] = _walk(targets[t], xq[t], radius[t], mode, pos, box, idx, start, end, left, right, lo,
                              hi, hmax, h, dummy, False)
    offs = np.cumsum(counts)
    nbr = np.empty(offs[-1], np.int64)
    for t in nb.prange(nt):
        _walk(targets[t], xq[t], radius[t], mode, pos, box, idx, start, end, left, right, lo, hi, hmax, h,
              nbr[offs[t]:offs[t + 1]], True)
    return offs, nbr


def gather(tree: Tree, h: np.ndarray, targets: np.ndarray, radius: np.ndarray):
    """CSR lists of all particles within ``radius[t]`` of particle ``targets[t]`` (itself included)."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    return _query(targets, tree.pos[targets], np.ascontiguousarray(radius, dtype=np.float64), 0, *tree.arrays(),
                  h)


def symmetric(tree: Tree, h: np.ndarray, targets: np.ndarray, support: float = 2.0):
    """CSR lists of all j with r_ij < support * max(h_i, h_j) for each target i (itself included)."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    return _query(targets, tree.pos[targets], support * h[targets], float(support), *tree.arrays(), h)
