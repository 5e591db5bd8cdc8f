"""DUSTYWAVE (Laibe & Price 2011): a linear sound wave in a gas-dust mixture in a 3D periodic slab.

Both fluids start with rho = rho0 (1 + A sin kx) (particles displaced, equal masses) and v = A c_s sin kx;
the exact solution (tests/exact.py) follows from the 4x4 linear system whose eigenvalues are the roots of
the dispersion cubic (PHYSICS.md section 7). The dust lattice is shifted by half a spacing in y and z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..io import Snapshot
from ..params import Table, param
from . import lattice, two_fluid


@dataclass(frozen=True)
class Params(Table):
    n_x: int = param(64, "particles of each species per wavelength", ge=4)
    n_yz: int = param(
        8, "particles across the slab (the M6 support 3h must stay below half the slab width)", ge=4
    )
    wavelength: float = param(1.0, "wavelength = slab length", unit="code length", gt=0)
    rho_gas: float = param(1.0, "gas density", unit="code density", gt=0)
    dust_to_gas: float = param(1.0, "dust-to-gas ratio", gt=0)
    K: float = param(1.0, "drag coefficient (drag_mode constant-K)", unit="code density / code time", gt=0)
    cs: float = param(1.0, "isothermal sound speed", unit="code velocity", gt=0)
    amplitude: float = param(
        1e-4, "relative amplitude A of the density and velocity (in c_s) perturbations", gt=0
    )


# M6 with hfact 1.3 and h from the number density of both fluids (BF05's h_from = all; h/dx = 1.03 per
# fluid): on the displaced lattice the M4 pressure force is off by 3-30 % depending on h/dx, M6 by < 1 %
# (tests/test_kernel.py); gas L1 error after one period at 64/lambda, K = 1: M4 hfact 1.2: 42 %, M6: 0.2 %.
# With h per species (the disc's default) at the same h (hfact 1.03) the nearly free sound wave of K = 0.01
# is ten times worse: SPH's own error for the gas wave on this lattice, the same with the dust decoupled
# (docs/physics.md, Smoothing length; tests/test_dustywave.py).
PHYSICS = {
    "eos": "isothermal",
    "drag_mode": "constant-K",
    "zeta": 0.0,
    "av_all_pairs": False,
    "kernel": "M6",
    "hfact": 1.3,
    "h_from": "all",
    "backreaction": True,
}


def build(p, physics):
    lam = p["wavelength"]
    n = p["n_x"]
    dx = lam / n
    nyz = p["n_yz"]
    W = nyz * dx
    k = 2 * math.pi / lam
    A = p["amplitude"]
    g = lattice(n, nyz, nyz, dx, dx, dx, (0.0, -0.5 * W, -0.5 * W))
    d = g.copy()
    d[:, 1:] += 0.5 * dx
    d[:, 1:] -= W * np.floor(d[:, 1:] / W + 0.5)
    pos = np.concatenate([g, d])
    x0 = pos[:, 0].copy()
    pos[:, 0] = x0 + (A / k) * np.cos(k * x0)
    N = len(g)
    vel = np.zeros_like(pos)
    vel[:, 0] = A * p["cs"] * np.sin(k * pos[:, 0])
    mg = p["rho_gas"] * lam * W * W / N
    md = p["dust_to_gas"] * mg
    physics.update(cs0=p["cs"], box=[lam, W, W], drag_K=p["K"])
    # h guess for the combined number density 2/dx^3 (the h-n solve refines it)
    parts = two_fluid(pos[:N], pos[N:], vel, mg, md, physics["hfact"] * dx / 2 ** (1 / 3))
    return Snapshot(
        parts,
        config={"setup": {"problem": "dustywave", **p}, "physics": physics},
        grain_size_cm=0.0,
        grain_density_gcc=physics["grain_density_gcc"],
    )
