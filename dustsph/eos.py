"""Locally isothermal equation of state (BF05 section 4; PHYSICS.md section 1-2).

P = c_s(R)^2 rho_gas with c_s = cs0 (R / R0)^(-q), R the cylindrical radius (``eos = 'power-law'``),
or c_s = cs0 everywhere (``eos = 'isothermal'``, for tests). Parameters live in the run config under
``physics``: ``eos``, ``cs0`` (code units), ``q``, ``R0`` (code units).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import jitcache  # noqa: F401  (numba's cache saves locked)

EOS_CODES = {"isothermal": 0, "power-law": 1}


def eos_code(name: str) -> int:
    try:
        return EOS_CODES[name]
    except KeyError:
        raise ValueError(f"eos {name!r} unknown; allowed: {', '.join(EOS_CODES)}") from None


@nb.njit(cache=True, inline="always")
def sound_speed_at(x, y, kind, cs0, q, r0):
    """c_s at a position (code units)."""
    if kind == 0:
        return cs0
    r2 = x * x + y * y
    return cs0 * (r2 / (r0 * r0)) ** (-0.5 * q)


def sound_speed(pos: np.ndarray, physics: dict) -> np.ndarray:
    """c_s (code units) at positions (N,3) from a run's ``physics`` config (numpy, for analysis)."""
    pos = np.asarray(pos, dtype=np.float64)
    kind = eos_code(physics.get("eos", "isothermal"))
    cs0 = float(physics["cs0"])
    if kind == 0:
        return np.full(len(pos), cs0)
    r2 = pos[:, 0] ** 2 + pos[:, 1] ** 2
    return cs0 * (r2 / float(physics["R0"]) ** 2) ** (-0.5 * float(physics["q"]))
