"""Physical constants and dustsph code units (PHYSICS.md section 1).

Code units: mass 1 M_sun, length 100 au, time such that G = 1, i.e.
``utime = sqrt(udist^3 / (G M_sun))`` (about 159.2 yr; one orbit at 100 au is 2 pi).
Constants are CODATA 2018 / IAU 2015 nominal values (as in astropy.constants).
Everything inside the code is in code units; conversions happen only at the edges
(set-ups, reductions, figures) through the functions and factors below.
"""

from __future__ import annotations

import math

# --- constants (cgs) -------------------------------------------------------------
G_CGS = 6.67430e-8  # cm^3 g^-1 s^-2 (CODATA 2018)
MSUN_G = 1.988409870698051e33  # g (IAU 2015 nominal GM_sun / G)
AU_CM = 1.495978707e13  # cm (IAU 2012)
YR_S = 3.15576e7  # s (Julian year)
KB_CGS = 1.380649e-16  # erg/K
MH_G = 1.67262192369e-24  # proton mass, g (used as hydrogen mass)
M_H2_G = 2.0 * 1.00784 * 1.66053906660e-24  # H2 molecule mass, g
SIGMA_H2_CM2 = (
    2.0e-15  # H2 collision cross-section, cm^2 (Chapman & Cowling value used by Stepinski & Valageas 1996)
)

# --- code units -------------------------------------------------------------------
UMASS_G = MSUN_G
UDIST_CM = 100.0 * AU_CM
UTIME_S = math.sqrt(UDIST_CM**3 / (G_CGS * UMASS_G))
UVEL_CMS = UDIST_CM / UTIME_S
UDENS_GCC = UMASS_G / UDIST_CM**3
UTIME_YR = UTIME_S / YR_S


def au_to_code(r_au: float) -> float:
    """Length in au -> code units (100 au)."""
    return r_au * AU_CM / UDIST_CM


def code_to_au(r):
    """Length in code units -> au."""
    return r * UDIST_CM / AU_CM


def yr_to_code(t_yr: float) -> float:
    """Time in years -> code units."""
    return t_yr / UTIME_YR


def code_to_yr(t):
    """Time in code units -> years."""
    return t * UTIME_YR


def cm_to_code(l_cm):
    """Length in cm -> code units."""
    return l_cm / UDIST_CM


def gcc_to_code(rho_gcc):
    """Density in g/cm^3 -> code units."""
    return rho_gcc / UDENS_GCC


def code_to_gcc(rho):
    """Density in code units -> g/cm^3."""
    return rho * UDENS_GCC


def code_to_cms(v):
    """Velocity in code units -> cm/s."""
    return v * UVEL_CMS


_SIZE_UNITS = {"nm": 1e-7, "um": 1e-4, "mum": 1e-4, "mm": 0.1, "cm": 1.0, "dm": 10.0, "m": 100.0, "km": 1e5}


def parse_length_cm(text) -> float:
    """Parse a grain size such as ``'1um'``, ``'10cm'``, ``'1m'`` or a plain number (cm) into cm.

    Raises
    ------
    ValueError
        If the text is not a positive number followed by one of nm, um, mm, cm, m, km.
    """
    if isinstance(text, (int, float)):
        value = float(text)
        unit = "cm"
    else:
        s = str(text).strip()
        num = s.rstrip("abcdefghijklmnopqrstuvwxyz")
        unit = s[len(num) :] or "cm"
        try:
            value = float(num)
        except ValueError:
            raise ValueError(
                f"grain size {text!r} is not a number with a unit (allowed units: "
                f"{', '.join(_SIZE_UNITS)}; e.g. '1mm', '10cm', '0.1')"
            ) from None
        if unit not in _SIZE_UNITS:
            raise ValueError(
                f"grain size {text!r} has unknown unit {unit!r}; allowed: {', '.join(_SIZE_UNITS)}"
            )
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"grain size {text!r} must be positive and finite")
    return value * _SIZE_UNITS[unit]


def format_length_cm(s_cm: float) -> str:
    """Label for a grain size in cm, e.g. 1e-4 -> '1um', 100 -> '1m'."""
    for unit in ("m", "cm", "mm", "um"):
        v = s_cm / _SIZE_UNITS[unit]
        if v >= 1.0 - 1e-9:
            return f"{v:g}{unit}"
    return f"{s_cm / _SIZE_UNITS['nm']:g}nm"


def parse_time(text) -> float:
    """A time given as a number (code units) or with a unit: '100yr', '8orbits' (orbits at 100 au = 2 pi)."""
    if isinstance(text, (int, float)):
        return float(text)
    s = str(text).strip()
    for suffix, factor in (("yr", 1.0 / UTIME_YR), ("orbits", 2 * math.pi), ("orbit", 2 * math.pi)):
        if s.endswith(suffix):
            try:
                return float(s[: -len(suffix)]) * factor
            except ValueError:
                break
    try:
        return float(s)
    except ValueError:
        raise ValueError(
            f"time {text!r}: expected a number (code units) or a number with 'yr' or 'orbits'"
        ) from None


_WALL_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}


def parse_wall_time(text) -> float:
    """A wall-clock interval in seconds from '30min', '2h', '90s', '1d' or a plain number of seconds; must be
    finite and > 0 (for ``--checkpoint-every``)."""
    s = str(text).strip()
    unit = next((u for u in ("min", "s", "h", "d") if s.endswith(u)), "")
    try:
        value = float(s[: len(s) - len(unit)]) if unit else float(s)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(
            f"wall-clock time {text!r}: expected a number > 0 with a unit s, min, h or d (e.g. 30min)"
        )
    return value * _WALL_UNITS.get(unit, 1.0)
