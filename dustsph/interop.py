"""The SPH ecosystem: Phantom dumps (for SPLASH, sarracen and Phantom) and sarracen DataFrames.

- :func:`write_phantom` / ``dustsph export --format phantom SNAPSHOT -o DUMP``: a Phantom full dump, written
  with sarracen's writer (``sarracen.write_phantom``) and read back by ``sarracen.read_phantom`` and SPLASH.
- :func:`to_sarracen`: gas and dust as :class:`sarracen.SarracenDataFrame` objects (Phantom conventions), so that
  ``sarracen.render``, ``sarracen.disc.surface_density``, ``azimuthal_average`` etc. run on dustsph data.

sarracen is optional (``pip install 'dustsph[interop]'``); it is imported only when these functions run.

Phantom conventions followed (Phantom ``src/main/part.F90``, ``readwrite_dumps_common.f90``, ``eos.F90``):

- particle types ``itype``: gas = 1 (``igas``), two-fluid dust = 7 (``idust``, the first large-grain species
  since Phantom 2019; ``ndustlarge = 1``, ``ndustsmall = 0`` in the header);
- ONE mass per type (``massoftype``, ``massoftype_7``): a species whose particles differ in mass cannot be
  written (ValueError);
- header: ``time``, ``hfact``, ``alpha`` (= BF05's zeta), ``C_cour``, ``tolh``, ``grainsize`` and ``graindens``
  in CODE units (cm / udist, g cm^-3 / (umass / udist^3)), ``udist``, ``umass``, ``utime`` and ``umagfd`` (cgs),
  ``ieos`` = 3 (locally isothermal, c_s^2 = polyk r^(-2 qfacdisc)) with ``RK2 = 1.5 polyk``, ``qfacdisc = q``,
  or ``ieos`` = 1 (isothermal, c_s^2 = polyk) for an isothermal run;
- arrays: ``x, y, z, vx, vy, vz`` (float64), ``h`` (float32, Phantom's real*4, where SPLASH looks for it),
  ``itype`` (int8), ``iorig`` (int64: the dustsph particle id), plus ``rho`` (float64, the density of the
  particle's own species, BF05 eq. 8), which Phantom does not write: sarracen uses it as the density column;
  SPLASH recomputes its density column from h (below);
- the star: ``star='external'`` (default) sets ``iexternalforce = 1`` (Phantom's fixed point-mass star at the
  origin, mass1 = 1 code unit = 1 M_sun, which is dustsph's star); ``star='sink'`` writes it as a sink particle
  instead (``nptmass = 1``; m = M_star, h = accretion radius, ``maccreted`` = mass accreted so far).

Differences a reader must know about:

- dustsph's h follows the number density of gas AND dust together (BF05 eq. 9). SPLASH (and Phantom) derive a
  particle's density as massoftype (hfact / h)^3, which therefore overestimates the density of a species by
  n_all / n_species (about 2 where dust lies on the gas): use the ``rho`` column for particle densities. Column
  (projected) and cross-section renderings weight by m / rho and are not affected when ``rho`` is used.
- Phantom's ieos 3 uses the SPHERICAL radius r; dustsph's c_s(R) uses the cylindrical R. They agree in the
  midplane and differ by (1 + z^2/R^2)^(-q/2) above it (< 0.1 % at z = H for H/R = 0.05).
- The accreted and escaped records go to extra header entries ``maccr_gas``, ``maccr_dust``, ``mesc_gas``,
  ``mesc_dust`` (code units), ``naccr_gas``, ``naccr_dust``, ``nesc_gas``, ``nesc_dust``; the run's
  configuration does not fit a Phantom header and is not written (it stays in the HDF5 snapshot).
"""
from __future__ import annotations

import math
import os
from collections import namedtuple
from pathlib import Path

import numpy as np

from . import __version__, units
from .particles import DUST, GAS

__all__ = ["IDUST", "IGAS", "SarracenFrames", "phantom_header", "register", "to_sarracen", "write_phantom"]

IGAS = 1  # Phantom part.F90: igas
IDUST = 7  # Phantom part.F90: idust (first large-grain dust species, two-fluid)
ITYPE = {GAS: IGAS, DUST: IDUST}
STAR_CHOICES = ("external", "sink", "none")
FORMATS = ("phantom",)

#: what each column of a frame holds (code units: length 100 au, mass 1 M_sun, time with G = 1)
COLUMNS = {
    "x": "position x [udist]", "y": "position y [udist]", "z": "position z [udist]",
    "vx": "velocity x [udist/utime]", "vy": "velocity y [udist/utime]", "vz": "velocity z [udist/utime]",
    "h": "smoothing length [udist] (from the gas+dust number density, BF05 eq. 9)",
    "m": "particle mass [umass]",
    "rho": "density of the particle's own species [umass/udist^3] (BF05 eq. 8)",
    "iorig": "dustsph particle id (stable across a run)",
    "itype": "Phantom particle type: 1 gas, 7 dust",
}

SarracenFrames = namedtuple("SarracenFrames", ["gas", "dust"])
SarracenFrames.__doc__ = """Gas and dust SarracenDataFrames of one snapshot (``dust`` is None without dust)."""


def _sarracen():
    try:
        import sarracen
    except ImportError as e:
        raise ImportError(f"sarracen is needed for this and cannot be imported ({e}): "
                          "pip install 'dustsph[interop]'") from None
    return sarracen


def _load(snapshot):
    from .io import Snapshot, read_snapshot

    if isinstance(snapshot, Snapshot):
        return snapshot
    if isinstance(snapshot, (str, os.PathLike)):
        return read_snapshot(snapshot)
    raise TypeError(f"expected a dustsph Snapshot or a snapshot path, got {type(snapshot).__name__}")


def _densities(snap) -> np.ndarray:
    """Own-species density at every particle: the snapshot's, or SPH sums where it holds none (initial
    conditions are written before any density is computed)."""
    p = snap.particles
    rho = p.rho.copy()
    if p.n and not np.all(rho > 0):
        from .summary import sph_densities

        rho_g, rho_d = sph_densities(snap)
        rho = np.where(p.species == GAS, rho_g, rho_d)
    return rho


def _physics(snap) -> dict:
    from .config import default_physics

    return {**default_physics(), **(snap.config.get("physics") or {})}


def _species_mass(snap, code, strict: bool = True) -> float:
    p = snap.particles
    m = p.mass[p.species == code]
    if len(m) == 0:
        return 0.0
    lo, hi = float(m.min()), float(m.max())
    if strict and hi - lo > 1e-12 * hi:
        name = "gas" if code == GAS else "dust"
        raise ValueError(f"{name} particles have masses from {lo:.6g} to {hi:.6g} (code units): a Phantom dump "
                         "stores one mass per particle type (massoftype), so it cannot hold this snapshot")
    return float(m[0])


def phantom_header(snapshot, star: str = "external", strict_masses: bool = True) -> dict:
    """The Phantom header entries (numpy scalars, code units) for ``snapshot``; see the module docstring.

    Raises ValueError for a star mode other than 'external', 'sink' or 'none', and (with ``strict_masses``)
    for unequal masses within a species; otherwise ``massoftype`` holds the first particle's mass.
    """
    if star not in STAR_CHOICES:
        raise ValueError(f"star {star!r} unknown; allowed: {', '.join(STAR_CHOICES)}")
    snap = _load(snapshot)
    p = snap.particles
    phys = _physics(snap)
    n_gas, n_dust = p.count(GAS), p.count(DUST)
    has_dust = n_dust > 0 or snap.grain_size_cm is not None
    i32, i64, f64 = np.int32, np.int64, np.float64
    hdr = {
        "nparttot": i32(p.n), "ntypes": i32(8),
        "npartoftype": i32(n_gas), **{f"npartoftype_{i}": i32(0) for i in range(2, 9)},
        "nblocks": i32(1), "nptmass": i32(1 if star == "sink" else 0),
        "ndustlarge": i32(1 if has_dust else 0), "ndustsmall": i32(0), "idust": i32(IDUST),
        "isink": i32(0),
        # int*8 copies, as Phantom writes them
        "nparttot_2": i64(p.n), "ntypes_2": i64(8),
        **{f"npartoftype_{i}": i64(0) for i in range(9, 17)},
    }
    hdr["npartoftype_7"] = i32(n_dust)
    hdr["npartoftype_9"] = i64(n_gas)
    hdr["npartoftype_15"] = i64(n_dust)
    eos = phys.get("eos", "isothermal")
    cs0 = float(phys["cs0"])
    q = float(phys["q"]) if eos == "power-law" else 0.0
    R0 = float(phys["R0"])
    polyk = cs0**2 * R0 ** (2.0 * q)  # c_s^2 = polyk r^(-2q) with r in code units
    hdr.update({
        "iexternalforce": i32(1 if (star == "external" and phys.get("gravity", False)) else 0),
        "ieos": i32(3 if eos == "power-law" else 1),
    })
    reals = {
        "time": snap.time, "dtmax": float((snap.config.get("run") or {}).get("dt_out") or 0.0),
        "gamma": 1.0, "rhozero": 0.0, "RK2": 1.5 * polyk, "polyk2": 0.0, "qfacdisc": q, "qfacdisc2": 0.0,
        "hfact": float(phys["hfact"]), "tolh": float(phys["h_tol"]), "C_cour": float(phys["courant"]),
        "C_force": float(phys["force_factor"]), "alpha": float(phys["zeta"]), "alphau": 0.0, "alphaB": 0.0,
        "massoftype": _species_mass(snap, GAS, strict_masses), **{f"massoftype_{i}": 0.0 for i in range(2, 9)},
        "Bextx": 0.0, "Bexty": 0.0, "Bextz": 0.0,
        "get_conserv": 1.0, "etot_in": 0.0, "angtot_in": 0.0, "totmom_in": 0.0,
        "maccr_gas": snap.accreted_mass[GAS], "maccr_dust": snap.accreted_mass[DUST],
        "mesc_gas": snap.escaped_mass[GAS], "mesc_dust": snap.escaped_mass[DUST],
    }
    reals["massoftype_7"] = _species_mass(snap, DUST, strict_masses)
    box = [float(b) for b in phys.get("box", [0.0, 0.0, 0.0])]
    for k, (ax, L) in enumerate(zip("xyz", box)):
        if L > 0 and p.n:  # periodic: dustsph stores only the lengths; centre the domain on the particles
            lo, hi = float(p.pos[:, k].min()), float(p.pos[:, k].max())
            reals[f"{ax}min"] = lo - 0.5 * (L - (hi - lo))
            reals[f"{ax}max"] = reals[f"{ax}min"] + L
    if has_dust:
        reals["mdust_in"] = float(snap.initial_mass[DUST])
        reals["grainsize"] = units.cm_to_code(float(snap.grain_size_cm))
        reals["graindens"] = units.gcc_to_code(float(snap.grain_density_gcc))
    hdr.update({k: f64(v) for k, v in reals.items()})
    for k, v in (("naccr_gas", snap.accreted_count[GAS]), ("naccr_dust", snap.accreted_count[DUST]),
                 ("nesc_gas", snap.escaped_count[GAS]), ("nesc_dust", snap.escaped_count[DUST])):
        hdr[k] = i32(v)
    # real*8 units (cgs), as Phantom: udist, umass, utime, umagfd = sqrt(4 pi umass / udist) / utime (Gauss)
    hdr.update({"udist": f64(units.UDIST_CM), "umass": f64(units.UMASS_G), "utime": f64(units.UTIME_S),
                "umagfd": f64(math.sqrt(4.0 * math.pi * units.UMASS_G / units.UDIST_CM) / units.UTIME_S)})
    return hdr


def _frame_data(snap, sel, rho, with_mass: bool) -> dict:
    p = snap.particles
    data = {"x": p.pos[sel, 0], "y": p.pos[sel, 1], "z": p.pos[sel, 2], "h": p.h[sel],
            "vx": p.vel[sel, 0], "vy": p.vel[sel, 1], "vz": p.vel[sel, 2]}
    if with_mass:
        data["m"] = p.mass[sel]
    data["rho"] = rho[sel]
    data["iorig"] = p.ids[sel].astype(np.int64)
    data["itype"] = np.where(p.species[sel] == GAS, IGAS, IDUST).astype(np.int8)
    return data


def to_sarracen(snapshot) -> SarracenFrames:
    """Gas and dust of a snapshot as SarracenDataFrames in code units, with their units in ``params``.

    Parameters
    ----------
    snapshot : a :class:`dustsph.io.Snapshot` or the path of a snapshot file.

    Returns
    -------
    SarracenFrames(gas, dust): one SarracenDataFrame per species (``dust`` is None when the snapshot holds no
    dust). Columns ``x y z vx vy vz h m rho iorig itype`` (see ``dustsph.interop.COLUMNS``); ``params`` holds
    the Phantom header of :func:`phantom_header` (``udist``, ``umass``, ``utime`` in cgs, ``hfact``, ``time``,
    ``grainsize``/``graindens`` in code units, ...) plus ``mass`` (the species' particle mass) and
    ``grain_size_cm``, ``grain_density_gcc`` for the dust. ``rho`` is the snapshot's density, or the SPH sum
    where the snapshot holds none. ``frame.attrs['units']`` describes each column.

    Raises
    ------
    ImportError
        sarracen is not installed (``pip install 'dustsph[interop]'``).
    """
    sarracen = _sarracen()
    snap = _load(snapshot)
    p = snap.particles
    rho = _densities(snap)
    hdr = phantom_header(snap, strict_masses=False)  # per-particle masses are in the 'm' column
    frames = []
    for code in (GAS, DUST):
        sel = p.species == code
        if code == DUST and not np.any(sel):
            frames.append(None)
            continue
        params = dict(hdr)
        params["mass"] = np.float64(p.mass[sel][0]) if np.any(sel) and np.ptp(p.mass[sel]) == 0 else None
        if params["mass"] is None:
            del params["mass"]
        if code == DUST:
            params["grain_size_cm"] = np.float64(snap.grain_size_cm)
            params["grain_density_gcc"] = np.float64(snap.grain_density_gcc)
        sdf = sarracen.SarracenDataFrame(_frame_data(snap, sel, rho, with_mass=True), params=params)
        sdf.attrs["units"] = dict(COLUMNS)
        sdf.attrs["species"] = "gas" if code == GAS else "dust"
        frames.append(sdf)
    return SarracenFrames(*frames)


def _sink_frame(snap, sarracen):
    phys = _physics(snap)
    data = {"x": [0.0], "y": [0.0], "z": [0.0], "m": [float(phys["M_star"])], "h": [float(phys["r_acc"])],
            "hsoft": [0.0], "maccreted": [float(snap.accreted_mass.sum())], "spinx": [0.0], "spiny": [0.0],
            "spinz": [0.0], "tlast": [0.0], "vx": [0.0], "vy": [0.0], "vz": [0.0]}
    return sarracen.SarracenDataFrame({k: np.asarray(v, dtype=np.float64) for k, v in data.items()}, params={})


def write_phantom(snapshot, path, *, star: str = "external", overwrite: bool = False) -> Path:
    """Write ``snapshot`` as a Phantom full dump (gas itype 1, dust itype 7) with sarracen's writer.

    The file is written to a temporary name in the same folder and renamed, so a failed export leaves no
    half-written dump. Read it back with ``sarracen.read_phantom(path, separate_types='all')`` or open it with
    SPLASH (``splash -f phantom DUMP``).

    Parameters
    ----------
    snapshot : Snapshot or snapshot path.
    path : the dump to write.
    star : 'external' (Phantom's fixed point-mass star, iexternalforce = 1), 'sink' (a sink particle) or
        'none'.
    overwrite : replace an existing ``path``.

    Raises
    ------
    ValueError
        ``path`` exists (without ``overwrite``), unknown ``star``, unequal masses within a species.
    ImportError
        sarracen is not installed.
    """
    import warnings

    sarracen = _sarracen()
    path = Path(path)
    if path.exists() and not overwrite:
        raise ValueError(f"{path} exists; use --force to overwrite")
    if path.is_dir():
        raise ValueError(f"{path} is a directory")
    snap = _load(snapshot)
    hdr = phantom_header(snap, star=star)
    p = snap.particles
    order = np.argsort(p.species, kind="stable")  # gas first, then dust, as Phantom stores them
    data = _frame_data(snap, order, _densities(snap), with_mass=False)
    data["h"] = data["h"].astype(np.float32)  # Phantom writes h as real*4, and SPLASH looks for it there
    # 'F' full dump, 'T' tagged, 'Phantom' in the name: how Phantom and SPLASH recognise the format
    hdr["file_identifier"] = f"FT:Phantom:dustsph {__version__}: two-fluid gas+dust"[:100]
    sdf = sarracen.SarracenDataFrame(data, params=hdr)
    sinks = _sink_frame(snap, sarracen) if star == "sink" else None
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # units are set; sarracen warns when they are not
            sarracen.write_phantom(str(tmp), sdf, sinks)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _cmd_export(args):
    if args.format not in FORMATS:
        raise ValueError(f"format {args.format!r} unknown; allowed: {', '.join(FORMATS)}")
    from .io import read_snapshot

    snap = read_snapshot(args.snapshot)  # a clear SnapshotError (ValueError) for anything else
    try:
        out = write_phantom(snap, args.output, star=args.star, overwrite=args.force)
    except ImportError as e:
        raise ValueError(str(e)) from None
    p = snap.particles
    print(f"{args.snapshot}: {p.count(GAS)} gas (itype {IGAS}) + {p.count(DUST)} dust (itype {IDUST}) particles, "
          f"t = {snap.time:.6g} -> Phantom dump {out}")


def register(subparsers) -> None:
    """Add ``dustsph export --format phantom SNAPSHOT -o DUMP [--star external|sink|none] [--force]`` and
    ``dustsph summary`` (:mod:`dustsph.summary`)."""
    s = subparsers.add_parser("export", help="write a snapshot in another code's format (Phantom dump for "
                              "SPLASH / sarracen / Phantom)")
    s.add_argument("snapshot", help="a dustsph snapshot (HDF5)")
    s.add_argument("--format", default="phantom", help="output format: phantom (default)")
    s.add_argument("-o", "--output", required=True, metavar="DUMP", help="the file to write")
    s.add_argument("--star", default="external", choices=STAR_CHOICES,
                   help="the central star: Phantom's fixed external point mass (default), a sink particle, or none")
    s.add_argument("--force", action="store_true", help="overwrite an existing output")
    s.set_defaults(func=_cmd_export)
    from .summary import register as register_summary

    register_summary(subparsers)  # `dustsph summary` (skipped if dustsph.cli registers dustsph.summary itself)
