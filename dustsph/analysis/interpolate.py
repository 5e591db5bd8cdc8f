"""SPH kernel interpolation of particle data onto grids (as SPLASH and sarracen do, not particle counting).

References: Price 2007, PASA 24, 159 (SPLASH: slices, column maps, the column-integrated kernel);
Harris & Tricco 2023, JOSS 8, 5263 (sarracen: ``interpolate_3d_cross``, ``interpolate_3d``).
The kernel is that of the run (``kernel``: 'M4' cubic spline, support 2h, the default, or 'M6' quintic,
support 3h; :mod:`dustsph.kernel`): a reduction interpolates with the kernel the run used.

Every routine returns ``sum_b w_b K_b(target)`` for per-particle weights ``w_b`` (one or more columns):

- ``w_b = m_b`` gives a density (rho, or Sigma for column maps);
- ``w_b = m_b A_b / rho_b`` gives the standard SPH interpolant of a field A;
- ``w_b = m_b A_b``, divided by the density sum, gives a mass-weighted (normalised) mean of A, which
  reproduces a constant field exactly; :mod:`dustsph.analysis.reduce` uses it for velocities.

Kernels K:

- points / slices: K = W(|r - r_b|, h_b) evaluated at the target point;
- column maps: K = F0(q) / h^2, F0(q) = int w(sqrt(q^2 + t^2)) dt, the line-of-sight integral of W = w / h^3
  (tabulated once per kernel to ~1e-9, interpolated linearly);
- azimuthal averages at (R, z): K = (1/2pi) int_0^2pi W(|r(R, phi, z) - r_b|, h_b) dphi, computed exactly
  for every particle by Gauss-Legendre quadrature in phi over the part of the ring inside the kernel
  support, split at the kernel's break points (q = 1 for M4; 1 and 2 for M6) so each piece is smooth
  (exact to ~1e-8, independent of where the particles sit in phi);
- azimuthal column averages at R: the same ring average of the column kernel (surface densities), with
  its z^2 moment, int z^2 W dz = (z_b^2 F0(q) + h_b^2 F2(q)) / h_b^2, F2(q) = int t^2 w dt.

Parallelism is gather form only: the targets are grouped in rows, a serial pass lists for every row the
particles whose support reaches it (in particle order), and ``prange`` runs over rows, each output element
being summed by one thread in a fixed order. Results are therefore identical for any number of threads.

Grid values are point samples of the interpolated field: where the grid spacing is coarser than h they are
still correct values at the grid points, but integrals over the grid (masses) need a spacing of about h/2
or finer.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import prange

from .. import jitcache  # noqa: F401  (numba's cache saves locked)
from ..kernel import C_M6, CNORM, kernel_code, kernel_wk, support, wk

__all__ = [
    "INTERPOLATORS",
    "azimuthal_average",
    "azimuthal_column",
    "column_kernel",
    "column_map",
    "get_interpolator",
    "interpolate_points",
    "slice_map",
]

# ------------------------------------------------------------------------------------------------------------
# column-integrated kernel tables F0(q), F2(q) on q in [0, support], per kernel
# ------------------------------------------------------------------------------------------------------------
_NTAB = 4001
_BREAKS = {0: (1.0,), 1: (1.0, 2.0)}  # where the kernels' polynomial pieces meet, below their support


def _kernel(name: str) -> int:
    """The kernel code of a kernel name ('M4', 'M6'); ValueError naming the choices."""
    return kernel_code(name)


def _w_np(q, kk: int):
    """The normalised kernel shape w(q) of family kk (W = w / h^3), vectorised (numpy): the formulas of
    :func:`dustsph.kernel.wk`."""
    q = np.asarray(q, dtype=np.float64)
    if kk == 0:
        return CNORM * np.where(
            q < 1.0,
            1.0 - 1.5 * q**2 + 0.75 * q**3,
            np.where(q < 2.0, 0.25 * np.clip(2.0 - q, 0, None) ** 3, 0.0),
        )
    out = np.clip(3.0 - q, 0, None) ** 5
    out -= 6.0 * np.clip(2.0 - q, 0, None) ** 5
    out += 15.0 * np.clip(1.0 - q, 0, None) ** 5
    return C_M6 * out


def _build_column_tables(kk: int, n: int = _NTAB):
    """F0(q) = int_-inf^inf w(sqrt(q^2+t^2)) dt and F2(q) = int t^2 w(...) dt on [0, support], by
    Gauss-Legendre on the pieces between the kernel's break points."""
    qmax = support(kk)
    q = np.linspace(0.0, qmax, n)
    x, wgl = np.polynomial.legendre.leggauss(40)
    f0 = np.zeros(n)
    f2 = np.zeros(n)
    for i, qi in enumerate(q):
        cuts = [math.sqrt(b * b - qi * qi) for b in _BREAKS[kk] + (qmax,) if b > qi]
        lo = 0.0
        for hi in cuts:
            if hi > lo:
                t = lo + (hi - lo) * 0.5 * (x + 1.0)
                ww = wgl * 0.5 * (hi - lo)
                wv = _w_np(np.sqrt(qi * qi + t * t), kk)
                f0[i] += 2.0 * np.sum(ww * wv)
                f2[i] += 2.0 * np.sum(ww * t * t * wv)
            lo = hi
    return f0, f2


_TABLES: dict = {}


def _tables(kk: int):
    """(F0, F2, dq) of kernel kk, built on first use."""
    if kk not in _TABLES:
        f0, f2 = _build_column_tables(kk)
        _TABLES[kk] = (f0, f2, support(kk) / (_NTAB - 1))
    return _TABLES[kk]


def column_kernel(q, kernel: str = "M4"):
    """Dimensionless column kernel F0(q): int W dz = F0(R_xy / h) / h^2. Vectorised (numpy)."""
    kk = _kernel(kernel)
    f0, _, _ = _tables(kk)
    return np.interp(np.asarray(q, dtype=np.float64), np.linspace(0.0, support(kk), _NTAB), f0, right=0.0)


@nb.njit(cache=True, inline="always")
def _tab(tab, q, dq):
    x = q / dq
    i = int(x)
    if i >= len(tab) - 1:
        return 0.0
    f = x - i
    return tab[i] * (1.0 - f) + tab[i + 1] * f


def _gauss_unit(n: int):
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(int(n))
    return np.ascontiguousarray(0.5 * (x + 1.0)), np.ascontiguousarray(0.5 * w)


# ------------------------------------------------------------------------------------------------------------
# numba kernels (arrays and scalars only)
# ------------------------------------------------------------------------------------------------------------
@nb.njit(cache=True)
def _row_candidates(rows, coord, reach):
    """CSR lists: for each row value (ascending), the particles b with |rows[i] - coord[b]| <= reach[b]."""
    nrow = len(rows)
    n = len(coord)
    lo = np.empty(n, np.int64)
    hi = np.empty(n, np.int64)
    counts = np.zeros(nrow + 1, np.int64)
    for b in range(n):
        lo[b] = np.searchsorted(rows, coord[b] - reach[b])  # first row >= c - reach
        hi[b] = np.searchsorted(rows, coord[b] + reach[b], side="right")  # first row > c + reach
        for i in range(lo[b], hi[b]):
            counts[i + 1] += 1
    offsets = np.cumsum(counts)
    fill = offsets[:-1].copy()
    cand = np.empty(offsets[-1], np.int64)
    for b in range(n):
        for i in range(lo[b], hi[b]):
            cand[fill[i]] = b
            fill[i] += 1
    return offsets, cand


@nb.njit(cache=True, inline="always")
def _gl_piece(s2, rr4, hb, p0, p1, xq, wq, kk):
    """int_{p0}^{p1} w(d(phi) / h) dphi by Gauss-Legendre, d^2 = s2 + 4 R R_b sin^2(phi / 2) (no
    cancellation)."""
    s = 0.0
    dp = p1 - p0
    for k in range(len(xq)):
        sh = math.sin(0.5 * (p0 + dp * xq[k]))
        s += wq[k] * wk(math.sqrt(s2 + rr4 * sh * sh) / hb, kk)
    return s * dp


@nb.njit(cache=True, inline="always")
def _half_angle(num, rr4):
    """phi with 4 R R_b sin^2(phi/2) = num (pi if num >= 4 R R_b)."""
    a = num / rr4
    if a >= 1.0:
        return math.pi
    return 2.0 * math.asin(math.sqrt(a))


@nb.njit(cache=True)
def _ring_w(R, z, Rb, zb, hb, xq, wq, kk, rsup):
    """(1/2pi) int_0^2pi W(|r(R,phi,z) - r_b|, h_b) dphi, exact up to the quadrature (split at the kernel's
    break points q = 1 and, below the support rsup, q = 2)."""
    dz = z - zb
    dR = R - Rb
    h2 = hb * hb
    s2 = dR * dR + dz * dz  # squared distance at phi = 0 (the closest point of the ring)
    if s2 >= rsup * rsup * h2:
        return 0.0
    rr4 = 4.0 * R * Rb
    if rr4 <= 1e-14 * (s2 + h2):  # target or particle on the axis: the distance does not depend on phi
        return kernel_wk(math.sqrt(s2), hb, kk)
    pmax = _half_angle(rsup * rsup * h2 - s2, rr4)
    s = 0.0
    p0 = 0.0
    for qb in (1.0, 2.0):
        if qb >= rsup:
            break
        if s2 >= qb * qb * h2:  # beyond this break point on the whole arc
            continue
        p1 = _half_angle(qb * qb * h2 - s2, rr4)
        if p1 >= pmax:
            break
        if p1 > p0:
            s += _gl_piece(s2, rr4, hb, p0, p1, xq, wq, kk)
            p0 = p1
    s += _gl_piece(s2, rr4, hb, p0, pmax, xq, wq, kk)
    return s / (math.pi * h2 * hb)  # (1/pi) * s * 1/h^3


@nb.njit(cache=True)
def _ring_col(R, Rb, hb, xq, wq, f0tab, f2tab, dq, rsup):
    """Ring averages (1/2pi) int dphi of F0(q) and F2(q) (q in the plane); returns (avg F0, avg F2)."""
    dR = R - Rb
    s2 = dR * dR
    h2 = hb * hb
    if s2 >= rsup * rsup * h2:
        return 0.0, 0.0
    rr4 = 4.0 * R * Rb
    if rr4 <= 1e-14 * (s2 + h2):
        q = math.sqrt(s2) / hb
        return _tab(f0tab, q, dq), _tab(f2tab, q, dq)
    pmax = _half_angle(rsup * rsup * h2 - s2, rr4)
    s0 = 0.0
    sz = 0.0
    for k in range(len(xq)):
        sh = math.sin(0.5 * pmax * xq[k])
        q = math.sqrt(s2 + rr4 * sh * sh) / hb
        s0 += wq[k] * _tab(f0tab, q, dq)
        sz += wq[k] * _tab(f2tab, q, dq)
    return s0 * pmax / math.pi, sz * pmax / math.pi


@nb.njit(parallel=True, cache=True)
def _azimuthal_average(Rg, zg, Rb, zb, hb, weights, xq, wq, offsets, cand, kk, rsup):
    nR = len(Rg)
    nz = len(zg)
    nw = weights.shape[1]
    out = np.zeros((nR, nz, nw))
    for i in prange(nR):
        R = Rg[i]
        for c in range(offsets[i], offsets[i + 1]):
            b = cand[c]
            h = hb[b]
            dR = R - Rb[b]
            lim = rsup * rsup * h * h - dR * dR
            for j in range(nz):
                dz = zg[j] - zb[b]
                if dz * dz >= lim:
                    continue
                kw = _ring_w(R, zg[j], Rb[b], zb[b], h, xq, wq, kk, rsup)
                if kw != 0.0:
                    for k in range(nw):
                        out[i, j, k] += kw * weights[b, k]
    return out


@nb.njit(parallel=True, cache=True)
def _azimuthal_column(Rg, Rb, zb, hb, weights, xq, wq, offsets, cand, f0tab, f2tab, dq, rsup):
    nR = len(Rg)
    nw = weights.shape[1]
    out0 = np.zeros((nR, nw))
    out2 = np.zeros((nR, nw))
    for i in prange(nR):
        R = Rg[i]
        for c in range(offsets[i], offsets[i + 1]):
            b = cand[c]
            h = hb[b]
            a0, a2 = _ring_col(R, Rb[b], h, xq, wq, f0tab, f2tab, dq, rsup)
            if a0 == 0.0 and a2 == 0.0:
                continue
            inv = 1.0 / (h * h)
            k0 = a0 * inv
            k2 = (zb[b] * zb[b] * a0 + h * h * a2) * inv
            for k in range(nw):
                out0[i, k] += k0 * weights[b, k]
                out2[i, k] += k2 * weights[b, k]
    return out0, out2


@nb.njit(parallel=True, cache=True)
def _plane_map(ga, gb, c0, pa, pb, pc, hb, weights, offsets, cand, column, f0tab, dq, kk, rsup):
    """Slice (column=False: W at (a, b, c0)) or column map (column=True: integral of W along c)."""
    na = len(ga)
    nbr = len(gb)
    nw = weights.shape[1]
    out = np.zeros((na, nbr, nw))
    for j in prange(nbr):
        for c in range(offsets[j], offsets[j + 1]):
            b = cand[c]
            h = hb[b]
            db = gb[j] - pb[b]
            s2 = db * db
            if not column:
                dc = c0 - pc[b]
                s2 += dc * dc
            r2max = rsup * rsup * h * h
            if s2 >= r2max:
                continue
            reach = math.sqrt(r2max - s2)
            i0 = np.searchsorted(ga, pa[b] - reach)
            i1 = np.searchsorted(ga, pa[b] + reach, side="right")
            for i in range(i0, i1):
                da = ga[i] - pa[b]
                d2 = s2 + da * da
                if d2 >= r2max:
                    continue
                if column:
                    kw = _tab(f0tab, math.sqrt(d2) / h, dq) / (h * h)
                else:
                    kw = kernel_wk(math.sqrt(d2), h, kk)
                for k in range(nw):
                    out[i, j, k] += kw * weights[b, k]
    return out


@nb.njit(parallel=True, cache=True)
def _points(tx, ty, tz, px_sorted, order, py, pz, hb, hmax, weights, kk, rsup):
    """Gather at arbitrary points; particles sorted by x, scanned within rsup h_max in x."""
    npt = len(tx)
    nw = weights.shape[1]
    out = np.zeros((npt, nw))
    for t in prange(npt):
        i0 = np.searchsorted(px_sorted, tx[t] - rsup * hmax)
        i1 = np.searchsorted(px_sorted, tx[t] + rsup * hmax, side="right")
        for s in range(i0, i1):
            b = order[s]
            h = hb[b]
            dx = tx[t] - px_sorted[s]
            dy = ty[t] - py[b]
            dz = tz[t] - pz[b]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < rsup * rsup * h * h:
                kw = kernel_wk(math.sqrt(d2), h, kk)
                for k in range(nw):
                    out[t, k] += kw * weights[b, k]
    return out


# ------------------------------------------------------------------------------------------------------------
# public functions: check and convert inputs, call the kernels
# ------------------------------------------------------------------------------------------------------------
def _prep(pos, h, weights):
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"pos must have shape (N, 3), got {pos.shape}")
    n = len(pos)
    h = np.ascontiguousarray(h, dtype=np.float64).reshape(-1)
    if len(h) != n:
        raise ValueError(f"h has {len(h)} entries for {n} particles")
    w = np.asarray(weights, dtype=np.float64)
    squeeze = w.ndim == 1
    if w.ndim == 1:
        w = w[:, None]
    w = np.ascontiguousarray(w)
    if w.ndim != 2 or w.shape[0] != n:
        raise ValueError(f"weights must have shape (N,) or (N, k) with N = {n}, got {np.shape(weights)}")
    if n and (not np.all(np.isfinite(pos)) or not np.all(np.isfinite(w))):
        raise ValueError("positions and weights must be finite")
    if n and (not np.all(np.isfinite(h)) or np.any(h <= 0)):
        raise ValueError("smoothing lengths must be positive and finite")
    return pos, h, w, squeeze


def _grid(values, name):
    g = np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(-1))
    if len(g) == 0:
        raise ValueError(f"grid {name!r} is empty")
    if not np.all(np.isfinite(g)):
        raise ValueError(f"grid {name!r} has non-finite values")
    if len(g) > 1 and np.any(np.diff(g) <= 0):
        raise ValueError(f"grid {name!r} must be strictly increasing")
    return g


def azimuthal_average(pos, h, weights, R, z, n_quad: int = 8, kernel: str = "M4"):
    """Azimuthal averages <sum_b w_b W_b>_phi on the tensor grid (R, z).

    Parameters
    ----------
    pos : (N, 3) array, particle positions (any length unit; R, z in the same unit).
    h : (N,) array, smoothing lengths.
    weights : (N,) or (N, k) array; ``m`` gives the azimuthally averaged density.
    R : (nR,) strictly increasing cylindrical radii (>= 0).
    z : (nz,) strictly increasing heights.
    n_quad : Gauss-Legendre nodes per smooth piece of the phi integral (8 gives ~1e-8 relative accuracy).
    kernel : the SPH kernel of the run, 'M4' or 'M6'.

    Returns
    -------
    (nR, nz) or (nR, nz, k) array: (1/2pi) int_0^2pi sum_b w_b W(|r(R, phi, z) - r_b|, h_b) dphi.
    """
    pos, h, w, squeeze = _prep(pos, h, weights)
    Rg = _grid(R, "R")
    zg = _grid(z, "z")
    if Rg[0] < 0:
        raise ValueError("R must be >= 0")
    kk = _kernel(kernel)
    rsup = support(kk)
    Rb = np.ascontiguousarray(np.hypot(pos[:, 0], pos[:, 1]))
    zb = np.ascontiguousarray(pos[:, 2])
    offsets, cand = _row_candidates(Rg, Rb, rsup * h)
    xq, wq = _gauss_unit(n_quad)
    out = _azimuthal_average(Rg, zg, Rb, zb, h, w, xq, wq, offsets, cand, kk, rsup)
    return out[..., 0] if squeeze else out


def azimuthal_column(pos, h, weights, R, n_quad: int = 16, kernel: str = "M4"):
    """Azimuthally averaged column integrals at radii R: <int sum_b w_b W_b dz>_phi and its z^2 moment.

    Returns
    -------
    col, col_z2 : (nR,) or (nR, k) arrays; with ``weights = m``, ``col`` is the surface density Sigma(R) and
        ``sqrt(col_z2 / col)`` the rms height of the interpolated density (kernel smoothing included).
    """
    pos, h, w, squeeze = _prep(pos, h, weights)
    Rg = _grid(R, "R")
    if Rg[0] < 0:
        raise ValueError("R must be >= 0")
    kk = _kernel(kernel)
    rsup = support(kk)
    f0, f2, dq = _tables(kk)
    Rb = np.ascontiguousarray(np.hypot(pos[:, 0], pos[:, 1]))
    zb = np.ascontiguousarray(pos[:, 2])
    offsets, cand = _row_candidates(Rg, Rb, rsup * h)
    xq, wq = _gauss_unit(n_quad)
    c0, c2 = _azimuthal_column(Rg, Rb, zb, h, w, xq, wq, offsets, cand, f0, f2, dq, rsup)
    return (c0[:, 0], c2[:, 0]) if squeeze else (c0, c2)


_AXES = {"xy": (0, 1, 2), "xz": (0, 2, 1), "yz": (1, 2, 0)}


def _axes(axes):
    try:
        return _AXES[axes]
    except KeyError:
        raise ValueError(f"axes {axes!r} unknown; allowed: {', '.join(_AXES)}") from None


def slice_map(pos, h, weights, a, b, axes: str = "xy", offset: float = 0.0, kernel: str = "M4"):
    """Cross-section: sum_b w_b W at the points (a_i, b_j) of a plane at ``offset`` along the third axis.

    ``axes='xy'`` gives a face-on slice at z = offset, ``'xz'`` an edge-on slice at y = offset.
    Returns an (na, nb) or (na, nb, k) array.
    """
    pos, h, w, squeeze = _prep(pos, h, weights)
    ia, ib, ic = _axes(axes)
    ga = _grid(a, "a")
    gb = _grid(b, "b")
    pa, pb, pc = (np.ascontiguousarray(pos[:, i]) for i in (ia, ib, ic))
    kk = _kernel(kernel)
    f0, _, dq = _tables(kk)
    offsets, cand = _row_candidates(gb, pb, support(kk) * h)
    out = _plane_map(ga, gb, float(offset), pa, pb, pc, h, w, offsets, cand, False, f0, dq, kk, support(kk))
    return out[..., 0] if squeeze else out


def column_map(pos, h, weights, a, b, axes: str = "xy", kernel: str = "M4"):
    """Column (projected) map: sum_b w_b int W dc along the third axis, at points (a_i, b_j).

    With ``weights = m`` and ``axes='xy'`` this is the face-on surface density. Returns (na, nb[, k]).
    """
    pos, h, w, squeeze = _prep(pos, h, weights)
    ia, ib, ic = _axes(axes)
    ga = _grid(a, "a")
    gb = _grid(b, "b")
    pa, pb, pc = (np.ascontiguousarray(pos[:, i]) for i in (ia, ib, ic))
    kk = _kernel(kernel)
    f0, _, dq = _tables(kk)
    offsets, cand = _row_candidates(gb, pb, support(kk) * h)
    out = _plane_map(ga, gb, 0.0, pa, pb, pc, h, w, offsets, cand, True, f0, dq, kk, support(kk))
    return out[..., 0] if squeeze else out


def interpolate_points(pos, h, weights, points, kernel: str = "M4"):
    """sum_b w_b W(|r - r_b|, h_b) at arbitrary points (M, 3). Returns (M,) or (M, k)."""
    pos, h, w, squeeze = _prep(pos, h, weights)
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    kk = _kernel(kernel)
    if len(pos) == 0:
        out = np.zeros((len(pts), w.shape[1]))
    else:
        order = np.ascontiguousarray(np.argsort(pos[:, 0], kind="stable"))
        xs = np.ascontiguousarray(pos[order, 0])
        out = _points(
            np.ascontiguousarray(pts[:, 0]),
            np.ascontiguousarray(pts[:, 1]),
            np.ascontiguousarray(pts[:, 2]),
            xs,
            order,
            np.ascontiguousarray(pos[:, 1]),
            np.ascontiguousarray(pos[:, 2]),
            h,
            float(h.max()),
            w,
            kk,
            support(kk),
        )
    return out[:, 0] if squeeze else out


INTERPOLATORS = {
    "azimuthal": azimuthal_average,
    "azimuthal-column": azimuthal_column,
    "slice": slice_map,
    "column": column_map,
    "points": interpolate_points,
}


def get_interpolator(name: str):
    """The interpolation function registered under ``name``; raises ValueError naming the choices."""
    try:
        return INTERPOLATORS[name]
    except KeyError:
        raise ValueError(f"interpolation {name!r} unknown; allowed: {', '.join(INTERPOLATORS)}") from None
