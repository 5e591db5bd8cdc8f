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


@nb.njit(cache=True, inline="always")
def kernel_w(r, h):
    """W(r, h) in 3D."""
    return CNORM * w_shape(r / h) / (h * h * h)


@nb.njit(cache=True, inline="always")
def kernel_f(r, h):
    """F(r, h) = (1/r) dW/dr, so that grad_a W_ab = F * (r_a - r_b). Finite at r = 0."""
    q = r / h
    h5 = h * h * h * h * h
    if q < 1.0:
        return CNORM * (-3.0 + 2.25 * q) / h5
    elif q < 2.0:
        t = 2.0 - q
        return CNORM * (-0.75 * t * t) / (q * h5)
    return 0.0


@nb.njit(cache=True, inline="always")
def kernel_dwdh(r, h):
    """dW/dh at fixed r: -(3 w + q w') / (pi h^4)."""
    q = r / h
    return -CNORM * (3.0 * w_shape(q) + q * dw_shape(q)) / (h * h * h * h)


@nb.njit(cache=True, inline="always")
def drag_kernel(r, h, kind):
    """Drag kernel. kind 0: double hump (Laibe & Price 2012); kind 1: the SPH kernel W (BF05)."""
    q = r / h
    if kind == 0:
        return CDRAG * q * q * w_shape(q) / (h * h * h)
    return CNORM * w_shape(q) / (h * h * h)


DRAG_KERNELS = {"double-hump": 0, "W": 1}


def drag_kernel_code(name: str) -> int:
    """Integer code of a drag kernel by name; raises ValueError naming the choices."""
    try:
        return DRAG_KERNELS[name]
    except KeyError:
        raise ValueError(f"drag_kernel {name!r} unknown; allowed: {', '.join(DRAG_KERNELS)}") from None
