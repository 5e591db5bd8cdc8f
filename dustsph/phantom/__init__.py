"""Phantom both ways: the units Phantom accepts, its ``.in`` file, Phantom dumps as dustsph snapshots.

Phantom (Price et al. 2018, PASA 35, e031; https://github.com/danieljprice/phantom) is the SPH code whose
two-fluid dust (Laibe & Price 2012, 2014) descends from BF05's scheme. This module targets Phantom 2026.0.x
(tested: v2026.0.1, commit c524a12b3a3a4c5d37ca278bf18c64510558f9e1) built with its two-fluid dusty-disc
set-up, ``make SETUP=dustydisc`` (ISOTHERMAL, DUST, IND_TIMESTEPS; the quintic M6 kernel by default):
docs/phantom.md has the build commands and the measured runs.

Units (Phantom ``src/main/units.f90``, ``physcon.f90``, ``checksetup.f90``, ``externalforces.f90``)
    Phantom reads ``udist``, ``umass``, ``utime`` (cgs) from the dump header and computes G in code units as
    ``gg umass utime^2 / udist^3`` with its own constant ``gg = 6.672041e-8`` (physcon.f90), not CODATA's
    6.67430e-8 that dustsph's units use (:mod:`dustsph.units`). A point-mass star (``iexternalforce = 1``)
    or a sink needs ``|G - 1| < 1e-12`` (``G_is_unity``): with dustsph's ``utime`` Phantom gets
    G = 0.99966 and stops (external star), or resets its units to au, M_sun and G = 1 without converting
    the data (sink), reading the disc 100 times too small. The export therefore keeps dustsph's length and
    mass units (100 au, 1 M_sun: lengths, masses, densities, grain size and grain density are the same in
    cgs) and takes the time unit from Phantom's G, :data:`UTIME_S` = sqrt(udist^3 / (gg umass)), the choice
    Phantom itself makes for au, M_sun and G = 1. Every number in code units (positions, velocities, masses,
    h, time, polyk, M_star = 1) is then the same in both codes, G = 1 and M_star = 1 in both: Phantom evolves
    exactly the same dimensionless problem (orbits, Stokes numbers, H/R). Only Phantom's reading of a code
    time or speed in seconds differs, by sqrt(G_CODATA / gg) = 1 + 1.69e-4 (:data:`TIME_RATIO`): a Phantom
    year of our disc is that much longer, its sound speeds in cm/s that much slower.

    The import reverses this: lengths and masses through the dump's ``udist`` and ``umass`` (cgs), times
    from G = 1 in each code, t_dustsph = t_phantom sqrt(lr^3 / (mr G_phantom)) with lr, mr the ratios of
    Phantom's to dustsph's length and mass units and G_phantom Phantom's G in its code units (taken as 1
    where Phantom takes it as 1, ``|G - 1| < 1e-12``). A Keplerian Phantom disc stays Keplerian in dustsph,
    and a dustsph export comes back with every code-unit number unchanged.

The ``.in`` file (:func:`infile_options`, :func:`write_infile`; Phantom ``readwrite_infile.f90``, ``eos.f90``,
``externalforces.f90``, ``ptmass.F90``, ``dust.f90``, ``shock_capturing.f90``)
    Phantom takes the equation of state, the star and the drag from its ``.in`` file, not from the dump, so
    the export writes one beside the dump: ``ieos`` 3 (or 1) with the polyk and qfacdisc of the dump header,
    the star (``iexternalforce = 1``, ``mass1`` = M_star, ``accradius1`` = ``accradius1_hard`` = r_acc, or a
    sink with ``f_acc = 1``: both accrete every particle inside r_acc, as dustsph does), the drag (``idrag``
    1 Epstein/Stokes, 2 constant K, 3 constant t_s; ``icut_backreaction`` = 1 without backreaction),
    ``alpha`` = ``alphamax`` = zeta with ``disc_viscosity`` (Phantom's Murray-type disc viscosity on all
    pairs, as dustsph's), ``rkill`` = r_escape, and full dumps every ``dtmax``.

The import (:func:`read_dump`)
    gas (itype 1), ONE two-fluid dust species (itype 7) and a sink (the star, at most one) or Phantom's
    external point mass (``iexternalforce = 1``, whose mass and accretion radius are in the ``.in`` file,
    not the dump) become a dustsph snapshot with the physics of ``dustsph setup disc`` (power-law eos with
    cs0, q and R0 = 1 from polyk and qfacdisc, the star's gravity, M_star, r_acc) in dustsph code units.
    The star is put at the origin at rest (dustsph's star is fixed there): a sink's position and velocity
    are subtracted from every particle. Accreted (h < 0) and killed (h = 0) particles go to the accreted
    and escaped records. Numerical parameters that differ between the codes (hfact, the kernel, the beta
    viscosity and its switch, Courant factors, tolerances) are those of ``dustsph setup disc``; ``--set``
    changes any of them.

Differences between the codes a user must know (also in docs/phantom.md):

- Epstein drag: Phantom (dust.f90 get_ts) uses t_s = rho_int s / (sqrt(8 / (pi gamma)) c_s (rho_g + rho_d)),
  with Kwok's (1975) supersonic correction; BF05 (19) and dustsph use t_s = rho_int s / (c_s rho_g): for the
  same grains Phantom's stopping time is sqrt(8/pi) = 1.6 times shorter (and shorter by rho_g/(rho_g+rho_d)).
  The Stokes regime starts where Phantom's mean free path, seff / rho_g with seff = (5 pi / (64 sqrt 2))
  2 m_p / sigma_H2 (sigma_H2 = 2.367e-15 cm^2), is below 4 s / 9; dustsph's lambda = m_H2 / (sigma rho_g)
  with sigma = 2e-15 cm^2.
- Phantom's ``ieos`` 3 uses the spherical radius r, dustsph the cylindrical R (equal in the midplane).
- Phantom's h follows each species' own density, as dustsph's by default (``h_from = species``; BF05's
  ``h_from = all``: the number density of gas and dust together, eq. 9); Phantom recomputes h at start-up.
  The dusty-disc build uses the M6 quintic kernel (hfact 1.0) unless built with ``KERNEL=cubic`` (BF05's M4,
  hfact 1.2).
"""

from __future__ import annotations

from .dumps import import_file, read_dump
from .infile import (
    GG_PHANTOM_CGS,
    IDUST,
    IGAS,
    KERNEL_HFACT,
    STARS,
    TESTED_VERSION,
    TIME_RATIO,
    UTIME_S,
    g_code,
    g_is_unity,
    header_units,
    infile_options,
    infile_path,
    not_carried,
    read_infile,
    write_infile,
)

__all__ = [
    "GG_PHANTOM_CGS",
    "IDUST",
    "IGAS",
    "KERNEL_HFACT",
    "STARS",
    "TESTED_VERSION",
    "TIME_RATIO",
    "UTIME_S",
    "g_code",
    "g_is_unity",
    "header_units",
    "import_file",
    "infile_options",
    "infile_path",
    "not_carried",
    "read_dump",
    "read_infile",
    "write_infile",
]
