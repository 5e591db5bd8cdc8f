"""M4 cubic-spline kernel (Monaghan & Lattanzio 1985), its gradient and h-derivative, and the
double-hump drag kernel of Laibe & Price (2012, MNRAS 420, 2345, eq. 237) built on it.

3D normalisation 1/(pi h^3); compact support 2h (q = r/h < 2).
W(r, h) = w(q) / (pi h^3),   w(q) = 1 - 1.5 q^2 + 0.75 q^3 (q<1), 0.25 (2-q)^3 (1<=q<2).
Drag kernel D(r, h) = (10 / (9 pi)) q^2 w(q) / h^3, normalised so that
int D(r) (x_hat . x_hat) ... d^3r = 1/3 like W (PHYSICS.md section 3), and D(0) = 0.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)

CNORM = 1.0 / math.pi
CDRAG = 10.0 / (9.0 * math.pi)
RADIUS = 2.0  # support in units of h


@nb.njit(cache=True, inline="always")
def w_shape(q):
    """Dimensionless M4 shape w(q)."""
    if q < 1.0:
        return 1.0 - 1.5 * q * q + 0.75 * q * q * q
    elif q < 2.0:
        t = 2.0 - q
        return 0.25 * t * t * t
    return 0.0


@nb.njit(cache=True, inline="always")
def dw_shape(q):
    """dw/dq of the M4 shape."""
    if q < 1.0:
        return -3.0 * q + 2.25 * q * q
    elif q < 2.0:
        t = 2.0 - q
        return -0.75 * t * t
    return 0.0


DRAG_KERNELS = {"double-hump": 0, "W": 1}


def drag_kernel_code(name: str) -> int:
    """Integer code of a drag kernel by name; raises ValueError naming the choices."""
    try:
        return DRAG_KERNELS[name]
    except KeyError:
        raise ValueError(f"drag_kernel {name!r} unknown; allowed: {', '.join(DRAG_KERNELS)}") from None


# ---------------------------------------------------------------------------------------------------------
# Kernel families for the solver. Codes: 0 = M4 cubic (support 2h, BF05), 1 = M6 quintic (support 3h;
# Schoenberg 1946, the default of Phantom), W = w(q) / h^3 with w normalised to unit integral.
# On a displaced cubic lattice the M4 pressure force is off by 3-30 % depending on h/dx (the zeroth-order
# error of the symmetric SPH gradient), M6 by < 1 % for h/dx >= 1 (measured; tests/test_kernel.py).
# ---------------------------------------------------------------------------------------------------------
KERNELS = {"M4": 0, "M6": 1}
C_M6 = 1.0 / (120.0 * math.pi)


def kernel_code(name: str) -> int:
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(f"kernel {name!r} unknown; allowed: {', '.join(KERNELS)}") from None


def support(kk: int) -> float:
    """Support radius in units of h."""
    return 2.0 if kk == 0 else 3.0


@nb.njit(cache=True, inline="always")
def wk(q, kk):
    """Normalised dimensionless kernel w(q) of family kk (W = w / h^3)."""
    if kk == 0:
        return CNORM * w_shape(q)
    if q >= 3.0:
        return 0.0
    t3 = 3.0 - q
    s = t3 * t3 * t3 * t3 * t3
    if q < 2.0:
        t2 = 2.0 - q
        s -= 6.0 * t2 * t2 * t2 * t2 * t2
        if q < 1.0:
            t1 = 1.0 - q
            s += 15.0 * t1 * t1 * t1 * t1 * t1
    return C_M6 * s


@nb.njit(cache=True, inline="always")
def dwk(q, kk):
    """dw/dq of family kk (normalised)."""
    if kk == 0:
        return CNORM * dw_shape(q)
    if q >= 3.0:
        return 0.0
    t3 = 3.0 - q
    s = t3 * t3 * t3 * t3
    if q < 2.0:
        t2 = 2.0 - q
        s -= 6.0 * t2 * t2 * t2 * t2
        if q < 1.0:
            t1 = 1.0 - q
            s += 15.0 * t1 * t1 * t1 * t1
    return -5.0 * C_M6 * s


@nb.njit(cache=True, inline="always")
def wk_select(q, kk):
    """:func:`wk` without branches on q (every piece computed, the right one selected): bitwise the same
    values, and a loop over pairs that calls it has no branch on the pairs' distances to mispredict."""
    if kk == 0:
        t = 2.0 - q
        inner = 1.0 - 1.5 * q * q + 0.75 * q * q * q
        return CNORM * (inner if q < 1.0 else (0.25 * t * t * t if q < 2.0 else 0.0))
    t3 = 3.0 - q
    t2 = 2.0 - q
    t1 = 1.0 - q
    s3 = t3 * t3 * t3 * t3 * t3
    s2 = s3 - 6.0 * t2 * t2 * t2 * t2 * t2
    s1 = s2 + 15.0 * t1 * t1 * t1 * t1 * t1
    return C_M6 * s1 if q < 1.0 else (C_M6 * s2 if q < 2.0 else (C_M6 * s3 if q < 3.0 else 0.0))


@nb.njit(cache=True, inline="always")
def dwk_select(q, kk):
    """:func:`dwk` without branches on q (as :func:`wk_select`): bitwise the same values."""
    if kk == 0:
        t = 2.0 - q
        inner = -3.0 * q + 2.25 * q * q
        return CNORM * (inner if q < 1.0 else (-0.75 * t * t if q < 2.0 else 0.0))
    t3 = 3.0 - q
    t2 = 2.0 - q
    t1 = 1.0 - q
    s3 = t3 * t3 * t3 * t3
    s2 = s3 - 6.0 * t2 * t2 * t2 * t2
    s1 = s2 + 15.0 * t1 * t1 * t1 * t1
    c = -5.0 * C_M6
    return c * s1 if q < 1.0 else (c * s2 if q < 2.0 else (c * s3 if q < 3.0 else 0.0))


@nb.njit(cache=True, inline="always")
def kernel_fk_select(r, h, h5, kk):
    """:func:`kernel_fk` with h5 = h^5 given (h * h * h * h * h) and no branches on r: bitwise the same."""
    q = r / h
    q = 1e-6 if q < 1e-6 else q
    return dwk_select(q, kk) / (q * h5)


@nb.njit(cache=True, inline="always")
def pair_gradients(r2, hj, m, hi, kk, f):
    """f[0, k] and f[1, k] = :func:`kernel_fk` (sqrt(r2[k]), h) with h = hi and h = hj[k], for k < m: the
    same values, from a loop without branches, one per kernel family (a family chosen inside the loop
    costs both families' arithmetic)."""
    h5i = hi * hi * hi * hi * hi
    if kk == 0:
        for k in range(m):
            r = np.sqrt(r2[k])
            h = hj[k]
            f[0, k] = kernel_fk_select(r, hi, h5i, 0)
            f[1, k] = kernel_fk_select(r, h, h * h * h * h * h, 0)
    else:
        for k in range(m):
            r = np.sqrt(r2[k])
            h = hj[k]
            f[0, k] = kernel_fk_select(r, hi, h5i, 1)
            f[1, k] = kernel_fk_select(r, h, h * h * h * h * h, 1)


@nb.njit(cache=True, inline="always")
def _own_values(r2, m, h, kk, grad, out):
    """The loop of :func:`own_kernel_values` for one family (kk a constant where it is inlined)."""
    h3 = h * h * h
    h4 = h * h * h * h
    h5 = h * h * h * h * h
    for k in range(m):
        r = np.sqrt(r2[k])
        q = r / h
        w = wk_select(q, kk)
        dw = dwk_select(q, kk)
        out[0, k] = w / h3
        out[1, k] = -(3.0 * w + q * dw) / h4
        if grad:
            qc = 1e-6 if q < 1e-6 else q
            out[2, k] = dwk_select(qc, kk) / (qc * h5)


@nb.njit(cache=True, inline="always")
def own_kernel_values(r2, m, h, kk, grad, out):
    """out[0, k], out[1, k] (and with ``grad`` out[2, k]) = :func:`kernel_wk`, :func:`kernel_dwdhk` (and
    :func:`kernel_fk`) at (sqrt(r2[k]), h) for k < m: the same values, from a loop without branches on r."""
    if kk == 0:
        _own_values(r2, m, h, 0, grad, out)
    else:
        _own_values(r2, m, h, 1, grad, out)


@nb.njit(cache=True, inline="always")
def kernel_wk(r, h, kk):
    return wk(r / h, kk) / (h * h * h)


@nb.njit(cache=True, inline="always")
def kernel_fk(r, h, kk):
    """(1/r) dW/dr, finite at r = 0."""
    q = r / h
    h5 = h * h * h * h * h
    if q < 1e-6:
        q = 1e-6  # both families have dw/dq ~ -c q near 0
    return dwk(q, kk) / (q * h5)


@nb.njit(cache=True, inline="always")
def kernel_dwdhk(r, h, kk):
    q = r / h
    return -(3.0 * wk(q, kk) + q * dwk(q, kk)) / (h * h * h * h)


def _drag_norm(kk):
    """Constant c with D = c q^2 w(q) / h^3 of unit integral."""
    q = np.linspace(0.0, support(kk), 200001)
    f = np.array([q4 * wk(x, kk) for x, q4 in zip(q, q**4)])
    integral = np.trapezoid(f, q) if hasattr(np, "trapezoid") else np.trapz(f, q)
    return 1.0 / (4.0 * math.pi * integral)


CDRAG_K = (_drag_norm(0), _drag_norm(1))
_CD0, _CD1 = CDRAG_K


@nb.njit(cache=True, inline="always")
def drag_kernel_k(r, h, kind, kk):
    """Drag kernel of family kk: kind 0 double hump c q^2 w(q)/h^3 (Laibe & Price 2012), kind 1 W itself."""
    q = r / h
    w = wk(q, kk) / (h * h * h)
    if kind == 1:
        return w
    return (_CD0 if kk == 0 else _CD1) * q * q * w


@nb.njit(cache=True, inline="always")
def drag_kernel_select(r, h, kind, kk):
    """:func:`drag_kernel_k` without branches on r (:func:`wk_select`): bitwise the same values."""
    q = r / h
    w = wk_select(q, kk) / (h * h * h)
    return w if kind == 1 else (_CD0 if kk == 0 else _CD1) * q * q * w


@nb.njit(cache=True, inline="always")
def kernel_w(r, h):
    """W(r, h) of the M4 kernel in 3D."""
    return CNORM * w_shape(r / h) / (h * h * h)


@nb.njit(cache=True, inline="always")
def kernel_f(r, h):
    """F(r, h) = (1/r) dW/dr of M4, so that grad_a W_ab = F * (r_a - r_b). Finite at r = 0."""
    return kernel_fk(r, h, 0)


@nb.njit(cache=True, inline="always")
def kernel_dwdh(r, h):
    """dW/dh of M4 at fixed r."""
    return kernel_dwdhk(r, h, 0)


@nb.njit(cache=True, inline="always")
def drag_kernel(r, h, kind):
    """M4 drag kernel. kind 0: double hump (Laibe & Price 2012); kind 1: the SPH kernel W (BF05)."""
    return drag_kernel_k(r, h, kind, 0)
