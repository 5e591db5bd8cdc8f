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
- Phantom's h follows each species' own density, dustsph's the number density of gas and dust together (BF05
  eq. 9); Phantom recomputes h at start-up. The dusty-disc build uses the M6 quintic kernel (hfact 1.0)
  unless built with ``KERNEL=cubic`` (BF05's M4, hfact 1.2).
"""
from __future__ import annotations

import math
import os
import re
import struct
from pathlib import Path

import numpy as np

from . import __version__, units
from .particles import DUST, GAS, Particles

__all__ = ["GG_PHANTOM_CGS", "IDUST", "IGAS", "TIME_RATIO", "UTIME_S", "g_code", "g_is_unity", "header_units",
           "import_file", "infile_options", "infile_path", "read_dump", "read_infile", "write_infile"]

#: Phantom's gravitational constant [cm^3 g^-1 s^-2] (src/main/physcon.f90: gg)
GG_PHANTOM_CGS = 6.672041e-8
#: Phantom's tolerance on G = 1 in code units (src/main/units.f90: G_is_unity)
G_UNITY_TOL = 1e-12
#: the time unit of an export [s]: G = 1 in Phantom's constant for udist = 100 au, umass = 1 M_sun
UTIME_S = math.sqrt(units.UDIST_CM**3 / (GG_PHANTOM_CGS * units.UMASS_G))
#: seconds of one Phantom code time unit per second of one dustsph code time unit (1 + 1.69e-4)
TIME_RATIO = UTIME_S / units.UTIME_S
#: Phantom version and commit these files were checked against (docs/phantom.md)
TESTED_VERSION = "2026.0.1 (c524a12b3a3a4c5d37ca278bf18c64510558f9e1)"

IGAS = 1  # part.F90: igas
IDUST = 7  # part.F90: idust (first large-grain, two-fluid dust species)
#: Phantom's particle type labels (part.F90 labeltype); dust types run from 7 to 6 + maxdustlarge
TYPE_LABELS = {0: "unknown/dead", 1: "gas", 2: "empty", 3: "boundary", 4: "star", 5: "dark matter",
               6: "bulge"}
#: Phantom's default hfact of each kernel it builds (src/main/kernel_*.f90: hfact_default)
KERNEL_HFACT = {"quintic": 1.0, "cubic": 1.2}
IEOS = {"power-law": 3, "isothermal": 1}  # eos.f90: 3 locally isothermal c_s^2 = polyk r^-2q, 1 isothermal
IDRAG = {"physical": 1, "constant-K": 2, "constant-ts": 3}  # dust.f90: idrag
STARS = ("external", "sink", "none")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# sarracen.read_phantom on a file that is not a whole dump: AssertionError (capture pattern, Fortran record
# tags), ValueError (short buffers), struct/EOF/Unicode errors on odd headers
_READ_ERRORS = (AssertionError, ValueError, OSError, EOFError, KeyError, IndexError, struct.error,
                UnicodeDecodeError)


# ------------------------------------------------------------------------------------------------ units
def g_code(udist: float, umass: float, utime: float) -> float:
    """G in the code units of a Phantom dump, as Phantom computes it (units.f90 ``get_G_code``).

    Parameters
    ----------
    udist, umass, utime : the dump's units [cm, g, s].

    Returns
    -------
    ``gg umass utime**2 / udist**3`` evaluated in Fortran's order with Phantom's ``gg``.
    """
    return GG_PHANTOM_CGS * float(umass) * float(utime) ** 2 / float(udist) ** 3


def g_is_unity(udist: float, umass: float, utime: float) -> bool:
    """Phantom's check ``|G - 1| < 1e-12`` (units.f90 ``G_is_unity``), which a star or a sink needs."""
    return abs(g_code(udist, umass, utime) - 1.0) < G_UNITY_TOL


def header_units() -> dict:
    """The unit entries of an export's header (cgs, real*8): ``udist`` = 100 au, ``umass`` = 1 M_sun (as
    dustsph), ``utime`` = :data:`UTIME_S` (G = 1 in Phantom's constant) and ``umagfd`` =
    sqrt(4 pi umass / udist) / utime (units.f90)."""
    udist, umass, utime = units.UDIST_CM, units.UMASS_G, UTIME_S
    return {"udist": np.float64(udist), "umass": np.float64(umass), "utime": np.float64(utime),
            "umagfd": np.float64(math.sqrt(4.0 * math.pi * umass / udist) / utime)}


# ------------------------------------------------------------------------------------------------ .in
def infile_path(dump) -> Path:
    """Where the export's ``.in`` goes: beside the dump, named as Phantom names it (``disc_00005`` ->
    ``disc.in``: the dump's name without its trailing ``_NNNNN``)."""
    dump = Path(dump)
    prefix = re.sub(r"_?\d+$", "", dump.name) or dump.name
    return dump.with_name(f"{prefix}.in")


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "T" if v else "F"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def infile_options(snapshot, dump_name: str, *, star: str = "external", tmax: float | None = None,
                   dtmax: float | None = None, kernel: str = "quintic") -> list[tuple[str, list]]:
    """The options of a Phantom ``.in`` file that continues ``snapshot`` from the dump ``dump_name``.

    Parameters
    ----------
    snapshot : Snapshot or snapshot path.
    dump_name : the dump's file name (Phantom runs in the dump's folder).
    star : 'external' (``iexternalforce = 1``), 'sink' or 'none', as the dump was written ('external' is
        'none' for a snapshot without star gravity).
    tmax : end time [code units, the same number in Phantom]; default: one orbit at 100 au (2 pi) after the
        snapshot's time.
    dtmax : time between (full) dumps [code units]; default: the run's ``dt_out``, else 2 pi / 10.
    kernel : the kernel Phantom was built with, 'quintic' (``make SETUP=dustydisc``) or 'cubic'
        (``KERNEL=cubic``, BF05's M4): sets hfact to Phantom's default for it.

    Returns
    -------
    [(section comment, [(key, value, comment), ...]), ...] in the order Phantom writes them.

    Raises
    ------
    ValueError
        unknown star or kernel, a sink for a snapshot without star gravity, tmax before the snapshot's time,
        dtmax <= 0, an eos or drag mode Phantom's dusty-disc build cannot run.
    """
    from .interop import _load, _physics

    if star not in STARS:
        raise ValueError(f"star {star!r} unknown; allowed: {', '.join(STARS)}")
    if kernel not in KERNEL_HFACT:
        raise ValueError(f"kernel {kernel!r} unknown; allowed: {', '.join(KERNEL_HFACT)}")
    snap = _load(snapshot)
    phys = _physics(snap)
    if not phys.get("gravity", False):
        if star == "sink":
            raise ValueError("star 'sink': the snapshot has no star gravity (physics gravity = false); "
                             "use --star none")
        star = "none"  # as the dump's header (iexternalforce = 0)
    t0 = float(snap.time)
    tmax = t0 + 2.0 * math.pi if tmax is None else float(tmax)
    if dtmax is None:
        dtmax = float((snap.config.get("run") or {}).get("dt_out") or 2.0 * math.pi / 10.0)
    dtmax = float(dtmax)
    if not (math.isfinite(tmax) and tmax > t0):
        raise ValueError(f"tmax = {tmax!r} must be later than the snapshot's time {t0!r} (code units)")
    if not (math.isfinite(dtmax) and dtmax > 0):
        raise ValueError(f"dtmax = {dtmax!r} must be > 0 (code units)")
    eos = phys.get("eos", "isothermal")
    if eos not in IEOS:
        raise ValueError(f"eos {eos!r} has no Phantom counterpart here; allowed: {', '.join(IEOS)}")
    prefix = re.sub(r"_?\d+$", "", dump_name) or dump_name
    zeta = float(phys["zeta"])
    out = [
        ("job name", [("logfile", f"{prefix}01.log", "file to which output is directed"),
                      ("dumpfile", dump_name, "dump file to start from")]),
        ("options controlling run time and input/output", [
            ("tmax", tmax, "end time"), ("dtmax", dtmax, "time between dumps"),
            ("nmax", -1, "maximum number of timesteps (0=just get derivs and stop)"),
            ("nout", -1, "write dumpfile every n dtmax (-ve=ignore)"),
            ("twallmax", "000:00", "maximum wall time (hhh:mm, 000:00=ignore)"),
            ("nfulldump", 1, "full dump every n dumps (with velocities, as dustsph import needs)"),
            ("iverbose", 0, "verboseness of log (-1=quiet 0=default 1=allsteps 2=debug 5=max)"),
            ("dtwallmax", "024:00", "maximum wall time between dumps (hhh:mm, 000:00=ignore)")]),
        ("options controlling accuracy (Phantom's defaults; hfact: its default for the kernel)", [
            ("C_cour", 0.3, "Courant factor"), ("C_force", 0.25, "dt_force factor"),
            ("tolv", 0.01, "tolerance on v iterations in timestepping"),
            ("hfact", KERNEL_HFACT[kernel], f"h in units of particle spacing, {kernel} kernel"),
            ("tolh", 1e-4, "tolerance on h-rho iterations")]),
        ("shock capturing (dustsph zeta; Murray-type viscosity on all pairs if disc_viscosity)", [
            ("alpha", zeta, "MINIMUM shock viscosity parameter"),
            ("alphamax", zeta, "MAXIMUM shock viscosity parameter"),
            ("beta", float(phys.get("av_beta", 0.0)), "non-linear shock viscosity parameter"),
            ("disc_viscosity", bool(phys.get("av_all_pairs", True)),
             "use cs, multiply by h/|rij| and apply to approaching/receding")]),
        ("options controlling equation of state", [
            ("ieos", IEOS[eos], "eqn of state (1=isoth;2=adiab;3=locally iso;8=barotropic)"),
            ("mu", 2.381, "mean molecular weight")]),
    ]
    if star == "sink":
        out.append(("options controlling sink particles", [
            ("isink_potential", 0, "sink potential (0=1/r,1=surf)"),
            ("h_soft_sinksink", 0.0, "softening length between sink particles"),
            ("f_acc", 1.0, "particles < f_acc*h_acc accreted without checks (1: as dustsph)")]))
    ext = [("iexternalforce", 1 if star == "external" else 0, "1=star (fixed point mass at the origin)")]
    if star == "external":
        r_acc = float(phys["r_acc"])
        ext += [("mass1", float(phys["M_star"]), "mass of central object in code units"),
                ("accradius1", r_acc, "soft accretion radius of central object"),
                ("accradius1_hard", r_acc, "hard accretion radius of central object"),
                ("eps_soft", 0.0, "softening length (Plummer) for central potential in code units")]
    out.append(("options relating to external forces", ext))
    if not phys.get("av_all_pairs", True):  # Phantom reads these only without disc_viscosity
        out.append(("options controlling physical viscosity", [
            ("irealvisc", 0, "physical viscosity type (0=none,1=const,2=Shakura/Sunyaev)"),
            ("shearparam", 0.1, "magnitude of shear viscosity (irealvisc=1) or alpha_SS (irealvisc=2)"),
            ("bulkvisc", 0.0, "magnitude of bulk viscosity")]))
    drag_mode = phys.get("drag_mode", "physical")
    if drag_mode not in IDRAG:
        raise ValueError(f"drag_mode {drag_mode!r} has no Phantom counterpart; allowed: {', '.join(IDRAG)}")
    dust = [("idrag", IDRAG[drag_mode], "gas/dust drag (0=off,1=Epstein/Stokes,2=const K,3=const ts)")]
    if drag_mode == "physical":
        s_cm = snap.grain_size_cm if snap.grain_size_cm is not None else float(phys["grain_size_cm"] or 0.1)
        rho_gcc = snap.grain_density_gcc if snap.grain_density_gcc is not None else float(
            phys["grain_density_gcc"])
        dust += [("grainsize", float(s_cm), "Grain size in cm"),
                 ("graindens", float(rho_gcc), "Intrinsic grain density in g/cm^3")]
    else:
        K = float(phys["drag_K"] if drag_mode == "constant-K" else phys["drag_ts"])
        dust.append(("K_code", K, "drag constant when constant drag is used"))
    dust += [("irecon", 1, "use reconstruction in gas/dust drag (-1=off,0=no slope limiter,1=van leer MC)"),
             ("drag_implicit", False, "gas/dust drag implicit scheme (works only with IND_TIMESTEPS=no)"),
             ("icut_backreaction", 0 if phys.get("backreaction", False) else 1,
              "cut the drag on the gas phase (0=no, 1=yes)")]
    out.append(("options controlling dust", dust))
    r_esc = float(phys.get("r_escape", 0.0))
    out.append(("options for injecting/removing particles", [
        ("rkill", r_esc if r_esc > 0 else -1.0, "deactivate particles outside this radius (<0 is off)")]))
    out.append(("optional outputs", [("curlv", False, "output curl v in dump files"),
                                     ("track_lum", False, 'write du/dt to dump files (for a "lightcurve")'),
                                     ("gw", False, "calculate gravitational wave strain")]))
    return out


def not_carried(snapshot, kernel: str = "quintic") -> list[str]:
    """dustsph physics settings of ``snapshot`` that the ``.in`` for a Phantom built with ``kernel`` cannot
    express (each 'key = value: why')."""
    from .interop import _load, _physics

    phys = _physics(_load(snapshot))
    notes = []
    if float(phys.get("omega_z", 0.0)):
        notes.append(f"omega_z = {phys['omega_z']}: a local box's vertical gravity has no Phantom option")
    if float(phys.get("damping", 0.0)):
        notes.append(f"damping = {phys['damping']}: Phantom's relaxation damping (idamp) is not set")
    if any(float(b) > 0 for b in phys.get("box", [0.0, 0.0, 0.0])):
        notes.append(f"box = {phys['box']}: periodic boundaries need a Phantom build with PERIODIC=yes")
    if phys.get("av_switch", "none") != "none" and float(phys.get("av_beta", 0.0)):
        notes.append(f"av_switch = {phys['av_switch']}: Phantom applies beta to every approaching pair")
    ours = phys.get("kernel", "M4")
    if (ours, kernel) == ("M4", "quintic"):
        notes.append("kernel = M4: the dusty-disc build uses the M6 quintic kernel unless built with "
                     "KERNEL=cubic")
    elif (ours, kernel) == ("M6", "cubic"):
        notes.append("kernel = M6: a Phantom built with KERNEL=cubic uses the M4 kernel")
    return notes


def write_infile(snapshot, dump, path=None, *, overwrite: bool = False, **options) -> Path:
    """Write the Phantom ``.in`` file of :func:`infile_options` atomically (temporary file + rename).

    Parameters
    ----------
    snapshot : Snapshot or snapshot path.
    dump : the dump the ``.in`` starts from (its name goes into ``dumpfile``).
    path : the ``.in`` to write; default :func:`infile_path` of ``dump``.
    overwrite : replace an existing file.
    **options : ``star``, ``tmax``, ``dtmax``, ``kernel`` of :func:`infile_options`.

    Raises
    ------
    ValueError
        ``path`` exists (without ``overwrite``) or is a folder, and the errors of :func:`infile_options`.
    """
    dump = Path(dump)
    path = infile_path(dump) if path is None else Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory")
    if path.exists() and not overwrite:
        raise ValueError(f"{path} exists; use --force to overwrite")
    sections = infile_options(snapshot, dump.name, **options)
    version = TESTED_VERSION.split()[0]
    lines = [f"# Runtime options file for Phantom {version} (SETUP=dustydisc), by dustsph {__version__}",
             "# Code units: udist = 100 au, umass = 1 M_sun, utime from G = 1 with Phantom's gg (header);",
             "# times, masses and lengths below are the dustsph code-unit numbers.",
             f"# Run: phantom {path.name} (in this folder)"]
    for note in not_carried(snapshot, options.get("kernel", "quintic")):
        lines.append(f"# not carried over: {note}")
    for title, opts in sections:
        lines += ["", f"# {title}"]
        lines += [f"{key:>20} = {_fmt(value):>12}    ! {comment}" for key, value, comment in opts]
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_infile(path) -> dict[str, str]:
    """The ``key = value`` entries of a Phantom ``.in`` file (values as text; comments after ``!`` dropped).

    Raises
    ------
    ValueError
        the file does not exist or holds no ``key = value`` line.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such .in file")
    out = {}
    for line in path.read_text(errors="replace").splitlines():
        line = line.split("!", 1)[0].strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, value = (s.strip() for s in line.split("=", 1))
        if key:
            out[key] = value
    if not out:
        raise ValueError(f"{path}: not a Phantom .in file (no 'key = value' line)")
    return out


def _in_float(opts: dict, key: str, path) -> float | None:
    if key not in opts:
        return None
    text = opts[key].lower().replace("d", "e")
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{path}: {key} = {opts[key]!r} is not a number") from None


# ------------------------------------------------------------------------------------------------ import
def _is_dustsph_snapshot(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == _HDF5_SIGNATURE


def _type_label(itype: int, n_dust_types: int) -> str:
    if itype in TYPE_LABELS:
        return TYPE_LABELS[itype]
    if IDUST <= itype < IDUST + n_dust_types:
        return f"dust species {itype - IDUST + 1}"
    return "dust boundary" if itype >= IDUST + n_dust_types else "?"


def _header_float(prm: dict, key: str, path, required: bool = True) -> float | None:
    if key not in prm:
        if required:
            raise ValueError(f"{path}: the Phantom header has no {key!r}")
        return None
    v = float(prm[key])
    if not math.isfinite(v):
        raise ValueError(f"{path}: header {key} = {v!r} is not finite")
    return v


def _fit_p(R: np.ndarray, m: np.ndarray) -> float | None:
    """Sigma ~ R^-p fitted (least squares in log-log) to the mass in 10 log rings between the 20th and 80th
    percentile radii; None for fewer than 100 particles or a degenerate range."""
    if len(R) < 100:
        return None
    lo, hi = np.percentile(R, [20.0, 80.0])
    if not hi > 1.05 * lo > 0:
        return None
    edges = np.geomspace(lo, hi, 11)
    mass, _ = np.histogram(R, bins=edges, weights=m)
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    ok = mass > 0
    if ok.sum() < 3:
        return None
    mid = np.sqrt(edges[1:] * edges[:-1])
    slope = np.polyfit(np.log(mid[ok]), np.log(mass[ok] / area[ok]), 1)[0]
    return float(-slope)


def read_dump(path, *, infile=None, m_star: float | None = None, r_acc_au: float | None = None,
              gas_only: bool = False, settings=()):
    """A Phantom full dump as a dustsph :class:`~dustsph.io.Snapshot` in dustsph code units (see the module).

    Parameters
    ----------
    path : the Phantom dump (read with ``sarracen.read_phantom``).
    infile : the Phantom ``.in`` file of the run (optional): ``mass1`` and ``accradius1`` of the external
        star (``iexternalforce = 1``, not stored in dumps), ``rkill`` (-> r_escape), the drag (``idrag``,
        ``K_code``, ``icut_backreaction``).
    m_star : the star's mass [M_sun], overriding the dump's sink or the ``.in`` file's ``mass1``.
    r_acc_au : the accretion radius [au], overriding the sink's or the ``.in`` file's.
    gas_only : drop the dust (e.g. for a relaxed disc that starts a dustsph study, which adds its own dust).
    settings : ``key=value`` strings applied last: physics parameters (as ``dustsph run --set``) and the
        set-up entries ``p``, ``R_in_au``, ``R_out_au`` (used by the reductions' theory curves).

    Returns
    -------
    Snapshot with ``config`` = {'setup': {'problem': 'phantom', the source, its units, ...}, 'physics': ...}.

    Raises
    ------
    ValueError
        not a readable full Phantom dump; particle types other than gas and one dust species; more than one
        sink, or a sink and an external star; an external force other than 1; an equation of state other than
        1 or 3; an external star whose mass or accretion radius is not given; a bad setting.
    ImportError
        sarracen is not installed.
    """
    from . import setups
    from .config import apply_settings, check_physics, default_physics
    from .interop import _sarracen
    from .io import Snapshot

    sarracen = _sarracen()
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        frames = sarracen.read_phantom(str(path), separate_types="sinks", ignore_inactive=False)
    except _READ_ERRORS as e:  # what sarracen raises on files that are not (whole) dumps
        raise ValueError(f"{path}: not a Phantom dump sarracen can read ({type(e).__name__}: {e})") from None
    parts, sinks = (frames[0], frames[1]) if isinstance(frames, list) else (frames, None)
    prm = dict(parts.params)
    fileid = str(prm.get("file_identifier", ""))
    if not fileid.startswith("F"):
        raise ValueError(f"{path}: not a full Phantom dump (file identifier {fileid[:40]!r}): small dumps "
                         "hold no velocities; use a full dump (nfulldump = 1 in the .in file)")
    missing = [c for c in ("x", "y", "z", "h", "vx", "vy", "vz") if c not in parts.columns]
    if missing:
        raise ValueError(f"{path}: the dump lacks the arrays {', '.join(missing)}")
    udist, umass, utime = (_header_float(prm, k, path) for k in ("udist", "umass", "utime"))
    if not (udist > 0 and umass > 0 and utime > 0):
        raise ValueError(f"{path}: units udist = {udist!r}, umass = {umass!r}, utime = {utime!r} must be > 0")
    G_ph = g_code(udist, umass, utime)
    G_eff = 1.0 if abs(G_ph - 1.0) < G_UNITY_TOL else G_ph
    lr = udist / units.UDIST_CM  # Phantom length unit in dustsph length units
    mr = umass / units.UMASS_G
    tr = math.sqrt(lr**3 / (mr * G_eff))  # from G = 1 in both codes (module docstring)
    vr = lr / tr
    opts = read_infile(infile) if infile is not None else {}

    # --- particle types
    ntypes = int(prm.get("ntypes", 8))
    n_dust_types = max((ntypes - 6) // 2, 1)
    itype = parts["itype"].to_numpy().astype(np.int64) if "itype" in parts.columns \
        else np.full(len(parts), IGAS)
    present = sorted(set(itype.tolist()))
    dust_types = [t for t in present if IDUST <= t < IDUST + n_dust_types]
    bad = [t for t in present if t != IGAS and t not in dust_types]
    if bad:
        named = ", ".join(f"{t} ({_type_label(t, n_dust_types)})" for t in bad)
        raise ValueError(f"{path}: particle type(s) {named} have no dustsph counterpart; dustsph reads gas "
                         "(itype 1) and one dust species (itype 7)")
    if len(dust_types) > 1:
        raise ValueError(f"{path}: {len(dust_types)} dust species (itypes {dust_types}): a dustsph run has "
                         "one grain size; split the dump by species first")
    h_raw = parts["h"].to_numpy().astype(np.float64)
    species = np.where(itype == IGAS, GAS, DUST).astype(np.int8)
    mass_of = {}
    for t in present:
        key = "massoftype" if t == 1 else f"massoftype_{t}"
        m = _header_float(prm, key, path)
        if not m > 0:
            raise ValueError(f"{path}: {key} = {m!r} for {int((itype == t).sum())} particles of type {t}: "
                             "must be > 0")
        mass_of[t] = m * mr
    mass = np.array([mass_of[t] for t in present])[np.searchsorted(present, itype)] if len(itype) \
        else np.zeros(0)
    alive = h_raw > 0
    records = {k: np.zeros(2) for k in ("accreted_mass", "escaped_mass")}
    counts = {k: np.zeros(2, dtype=np.int64) for k in ("accreted_count", "escaped_count")}
    for code in (GAS, DUST):  # Phantom: accreted particles keep h < 0, killed ones h = 0 (part.F90)
        acc = (species == code) & (h_raw < 0)
        esc = (species == code) & (h_raw == 0)
        records["accreted_mass"][code] = mass[acc].sum()
        records["escaped_mass"][code] = mass[esc].sum()
        counts["accreted_count"][code] = acc.sum()
        counts["escaped_count"][code] = esc.sum()
    own = {"maccr_gas": ("accreted_mass", GAS), "maccr_dust": ("accreted_mass", DUST),
           "mesc_gas": ("escaped_mass", GAS), "mesc_dust": ("escaped_mass", DUST)}
    notes = []
    if all(k in prm for k in own):  # a dustsph export: its records, exactly
        for k, (rec, code) in own.items():
            records[rec][code] += float(prm[k]) * mr
        own_counts = {"naccr_gas": ("accreted_count", GAS), "naccr_dust": ("accreted_count", DUST),
                      "nesc_gas": ("escaped_count", GAS), "nesc_dust": ("escaped_count", DUST)}
        for k, (rec, code) in own_counts.items():
            counts[rec][code] += int(prm.get(k, 0))

    # --- the star
    nsink = max(0 if sinks is None else len(sinks), int(prm.get("nptmass", 0)))  # the header's count wins
    iext = int(prm.get("iexternalforce", 0))
    if "iexternalforce" in opts:
        iext = int(_in_float(opts, "iexternalforce", infile))
    if nsink > 1:
        raise ValueError(f"{path}: {nsink} sink particles; dustsph has one star (at most one sink)")
    if iext not in (0, 1):
        raise ValueError(f"{path}: iexternalforce = {iext}; dustsph's star is Phantom's point mass "
                         "(iexternalforce = 1) or one sink")
    if iext == 1 and nsink:
        raise ValueError(f"{path}: a sink particle and iexternalforce = 1: two stars; dustsph has one")
    offset = np.zeros(3)
    voffset = np.zeros(3)
    star = {"kind": "none"}
    M_star = r_acc = None
    if nsink and (sinks is None or not len(sinks)):
        raise ValueError(f"{path}: nptmass = {nsink} in the header but no sink particle data")
    if nsink:
        s = sinks.iloc[0]
        offset = np.array([float(s["x"]), float(s["y"]), float(s["z"])])
        voffset = np.array([float(s.get("vx", 0.0)), float(s.get("vy", 0.0)), float(s.get("vz", 0.0))])
        M_star, r_acc = float(s["m"]) * mr, float(s["h"]) * lr
        star = {"kind": "sink", "position": (offset * lr).tolist(), "velocity": (voffset * vr).tolist()}
        macc = float(s.get("maccreted", 0.0)) * mr
        missing_acc = macc - records["accreted_mass"].sum()
        if missing_acc > 1e-12 * max(macc, 1e-300) and not all(k in prm for k in own):
            records["accreted_mass"][GAS] += missing_acc  # the particles are gone from the dump
            notes.append(f"the sink accreted {missing_acc:.6g} M_sun more than the dump's accreted particles "
                         "hold (Phantom does not record of which species): counted as accreted gas")
    elif iext == 1:
        if not all(k in prm for k in own):
            notes.append("Phantom's dumps hold no accreted mass of its external star: the accreted and "
                         "escaped records count only the dead particles in this dump")
        M_star = _in_float(opts, "mass1", infile)
        r_acc = _in_float(opts, "accradius1", infile)
        r_acc = r_acc * lr if r_acc is not None else None
        M_star = M_star * mr if M_star is not None else None
        star = {"kind": "external"}
    if m_star is not None:
        M_star = float(m_star)
    if r_acc_au is not None:
        r_acc = units.au_to_code(float(r_acc_au))
    if star["kind"] == "external" and (M_star is None or r_acc is None):
        lacking = [w for w, v in (("mass (mass1)", M_star), ("accretion radius (accradius1)", r_acc))
                   if v is None]
        raise ValueError(f"{path}: iexternalforce = 1: the star's {' and '.join(lacking)} "
                         f"{'are' if len(lacking) > 1 else 'is'} in Phantom's .in file, not the dump: give "
                         "--infile RUN.in, or --m-star and --r-acc")
    if star["kind"] == "none" and (m_star is not None or r_acc_au is not None):
        raise ValueError(f"{path}: no sink and iexternalforce = 0 (no star): --m-star and --r-acc have "
                         "nothing to set")
    if M_star is not None and not M_star > 0:
        raise ValueError(f"{path}: the star's mass {M_star!r} M_sun must be > 0")
    if r_acc is not None and not r_acc >= 0:
        raise ValueError(f"{path}: the accretion radius {r_acc!r} (code units) must be >= 0")

    # --- particles, in the star's frame
    pos = (parts[["x", "y", "z"]].to_numpy(dtype=np.float64) - offset) * lr
    vel = (parts[["vx", "vy", "vz"]].to_numpy(dtype=np.float64) - voffset) * vr
    if "iorig" in parts.columns:
        ids = parts["iorig"].to_numpy().astype(np.int64)
        if len(np.unique(ids)) != len(ids):
            raise ValueError(f"{path}: iorig holds repeated particle ids")
    else:
        ids = np.arange(len(parts), dtype=np.int64)
    rho = parts["rho"].to_numpy(dtype=np.float64) * (mr / lr**3) if "rho" in parts.columns \
        else np.zeros(len(parts))
    keep = alive & ((species == GAS) if gas_only else True)
    n_dropped = int((alive & (species == DUST)).sum()) if gas_only else 0
    p = Particles(pos[keep], vel[keep], mass[keep], h_raw[keep] * lr, species[keep], ids[keep], rho[keep])
    if gas_only:
        for rec in (records["accreted_mass"], records["escaped_mass"]):
            rec[DUST] = 0.0
        for rec in (counts["accreted_count"], counts["escaped_count"]):
            rec[DUST] = 0
    has_dust = bool(dust_types) and not gas_only and p.count(DUST) > 0

    # --- physics: dustsph's disc defaults, then what the dump (and .in) define
    # `dustsph setup disc`'s physics (its viscosity, r_escape, eos, gravity, ...), through the set-up contract
    physics = {**default_physics(), **setups.make("disc", ["N_gas=10"]).config["physics"]}
    if star["kind"] == "none":
        physics["gravity"] = False
    else:
        physics["M_star"], physics["r_acc"] = M_star, r_acc
    ieos = int(prm.get("ieos", 3 if float(prm.get("qfacdisc", 0.0)) > 0 else 1))
    if "ieos" in opts:
        ieos = int(_in_float(opts, "ieos", infile))
    if ieos not in (1, 3):
        raise ValueError(f"{path}: ieos = {ieos}; dustsph runs locally isothermal (3) or isothermal (1) gas")
    polyk = 2.0 / 3.0 * _header_float(prm, "RK2", path)
    if not polyk > 0:
        raise ValueError(f"{path}: polyk = 2/3 RK2 = {polyk!r} must be > 0 (the sound speed)")
    q = float(prm.get("qfacdisc", 0.0)) if ieos == 3 else 0.0
    if ieos == 3 and not q > 0:
        raise ValueError(f"{path}: ieos = 3 with qfacdisc = {q!r}: Phantom itself refuses qfacdisc <= 0")
    # Phantom: c_s = sqrt(polyk) r_ph^-q in its units; dustsph: c_s = cs0 (R / R0)^-q with R0 = 1 (100 au)
    physics.update(eos="power-law" if ieos == 3 else "isothermal", q=q, R0=1.0,
                   cs0=math.sqrt(polyk) * vr * lr**q)
    if "alpha" in prm and float(prm["alpha"]) >= 0:
        physics["zeta"] = float(prm["alpha"])
    if "xmin" in prm and "xmax" in prm:
        physics["box"] = [(float(prm[f"{a}max"]) - float(prm[f"{a}min"])) * lr for a in "xyz"]
    rkill = _in_float(opts, "rkill", infile)
    if rkill is not None and rkill > 0:
        physics["r_escape"] = rkill * lr
    if "idrag" in opts:
        idrag = int(_in_float(opts, "idrag", infile))
        modes = {v: k for k, v in IDRAG.items()}
        if idrag not in modes:
            raise ValueError(f"{infile}: idrag = {idrag}; dustsph has 1 (Epstein/Stokes), 2 (K) and 3 (t_s)")
        physics["drag_mode"] = modes[idrag]
        K = _in_float(opts, "K_code", infile)
        if idrag == 2 and K is not None:
            physics["drag_K"] = K * (mr / lr**3) / tr
        if idrag == 3 and K is not None:
            physics["drag_ts"] = K * tr
    if "icut_backreaction" in opts:
        physics["backreaction"] = int(_in_float(opts, "icut_backreaction", infile)) == 0
    grain_cm = grain_gcc = None
    if has_dust:
        sfx = "" if dust_types[0] == IDUST else f"_{dust_types[0] - IDUST + 1}"
        grain_cm = _header_float(prm, "grainsize" + sfx, path) * udist
        grain_gcc = _header_float(prm, "graindens" + sfx, path) * umass / udist**3
        if not (grain_cm > 0 and grain_gcc > 0):
            raise ValueError(f"{path}: grain size {grain_cm!r} cm, density {grain_gcc!r} g/cm^3 must be > 0")
        physics["grain_size_cm"], physics["grain_density_gcc"] = grain_cm, grain_gcc

    g = p.species == GAS
    Rg = np.hypot(p.pos[g, 0], p.pos[g, 1])
    setup = {"problem": "phantom", "source": str(path), "file_identifier": fileid.strip(),
             "phantom_units": {"udist_cm": udist, "umass_g": umass, "utime_s": utime, "G_code": G_ph},
             "infile": str(infile) if infile is not None else None, "star": star,
             "R0_au": 100.0, "q": q}
    if len(Rg):
        setup["R_in_au"] = float(units.code_to_au(Rg.min()))
        setup["R_out_au"] = float(units.code_to_au(Rg.max()))
    if star["kind"] != "none":
        setup["M_star"] = M_star
        setup["r_acc_au"] = float(units.code_to_au(r_acc))
        setup["H_over_R"] = physics["cs0"] / math.sqrt(M_star / physics["R0"])
    p_fit = _fit_p(Rg, p.mass[g])
    if p_fit is not None:
        setup["p"] = p_fit
        setup["p_source"] = "fit of the gas surface density between its 20th and 80th percentile radii"
    if notes:
        setup["notes"] = notes
    if settings:
        apply_settings(list(settings), {"p": (1.5, ""), "R_in_au": (0.5, ""), "R_out_au": (300.0, "")}, setup,
                       physics)
    check_physics(physics)
    config = {"setup": setup, "physics": physics}
    time = _header_float(prm, "time", path) * tr
    if has_dust:
        t_inj = float(prm["t_inject"]) * tr if "t_inject" in prm else 0.0
        m_d, m_g = p.mass[p.species == DUST].sum(), p.mass[g].sum()
        config["t_inject"] = t_inj
        config["dust"] = {"grain_size": units.format_length_cm(grain_cm),
                          "grain_label": units.format_length_cm(grain_cm), "grain_size_cm": grain_cm,
                          "dust_fraction": float(m_d / (m_d + m_g)), "grain_density_gcc": grain_gcc,
                          "t_inject": t_inj}
    snap = Snapshot(p, time=time, step=0, config=config, grain_size_cm=grain_cm, grain_density_gcc=grain_gcc,
                    **records, **counts)
    snap.import_summary = {"n_dust_dropped": n_dropped, "notes": notes, "G_code": G_ph}
    return snap


def _drop_dust(snap):
    """``snap`` without its dust (gas-only), with its dust records cleared."""
    from .io import Snapshot

    p = snap.particles
    if not p.count(DUST):
        return snap, 0
    config = dict(snap.config)
    config.pop("dust", None)
    config.pop("t_inject", None)
    physics = dict(config.get("physics", {}))
    physics["grain_size_cm"] = 0.0
    config["physics"] = physics
    acc, esc = snap.accreted_mass.copy(), snap.escaped_mass.copy()
    nacc, nesc = snap.accreted_count.copy(), snap.escaped_count.copy()
    acc[DUST] = esc[DUST] = 0.0
    nacc[DUST] = nesc[DUST] = 0
    initial = snap.initial_mass.copy()
    initial[DUST] = 0.0
    new = Snapshot(p.select(p.species == GAS), time=snap.time, step=snap.step, config=config,
                   accreted_mass=acc, escaped_mass=esc, accreted_count=nacc, escaped_count=nesc,
                   initial_mass=initial)
    return new, p.count(DUST)


def import_file(path, output, *, overwrite: bool = False, **options) -> tuple[Path, object]:
    """Write the dustsph snapshot of a Phantom dump (:func:`read_dump`) or of a dustsph snapshot to
    ``output``.

    A dustsph snapshot (an HDF5 file of dustsph's schema) is read, checked and written again, without its dust
    with ``gas_only`` and with ``settings`` applied to its physics: so that a study can start from either.

    Parameters
    ----------
    path : a Phantom full dump or a dustsph snapshot.
    output : the dustsph snapshot to write (atomically; see :func:`dustsph.io.write_snapshot`).
    overwrite : replace an existing ``output``.
    **options : ``infile``, ``m_star``, ``r_acc_au``, ``gas_only``, ``settings`` of :func:`read_dump`.

    Returns
    -------
    (the path written, the Snapshot).

    Raises
    ------
    ValueError
        ``output`` exists (without ``overwrite``) or is a folder, ``path`` is missing, and the errors of
        :func:`read_dump`.
    """
    from .config import apply_settings, check_physics, default_physics
    from .io import read_snapshot, write_snapshot

    path, output = Path(path), Path(output)
    if output.is_dir():
        raise ValueError(f"{output} is a directory")
    if output.exists() and not overwrite:
        raise ValueError(f"{output} exists; use --force to overwrite")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    if path.resolve() == output.resolve():
        raise ValueError(f"{output} is the input file")
    if _is_dustsph_snapshot(path):
        extra = {k for k in ("infile", "m_star", "r_acc_au") if options.get(k) is not None}
        if extra:
            raise ValueError(f"{path} is a dustsph snapshot: {', '.join(sorted(extra))} apply to Phantom "
                             "dumps only")
        snap = read_snapshot(path)
        dropped = 0
        if options.get("gas_only"):
            snap, dropped = _drop_dust(snap)
        if options.get("settings"):
            physics = {**default_physics(), **(snap.config.get("physics") or {})}
            setup = dict(snap.config.get("setup") or {})
            numeric = {k: (v, "") for k, v in setup.items()
                       if isinstance(v, (int, float)) and not isinstance(v, bool)}
            apply_settings(list(options["settings"]), numeric, setup, physics)
            check_physics(physics)
            snap.config = {**snap.config, "physics": physics, "setup": setup}
        snap.import_summary = {"n_dust_dropped": dropped, "notes": [], "G_code": None}
    else:
        snap = read_dump(path, **options)
    snap.particles.validate()
    write_snapshot(output, snap)
    return output, snap
