"""The SPH ecosystem: Phantom dumps (for SPLASH, sarracen and Phantom) and sarracen DataFrames.

- :func:`write_phantom` / ``dustsph export --format phantom SNAPSHOT -o DUMP``: a Phantom full dump, written
  with sarracen's writer (``sarracen.write_phantom``), read back by ``sarracen.read_phantom`` and SPLASH, and
  continued by Phantom itself (2026.0.x, ``make SETUP=dustydisc``) with the ``.in`` file written beside it
  (:mod:`dustsph.phantom`: the units Phantom accepts, the ``.in`` options, docs/phantom.md).
- ``dustsph import FILE -o SNAP``: a Phantom dump (gas, dust, the star as a sink or Phantom's external point
  mass) as a dustsph snapshot (:func:`dustsph.phantom.read_dump`), e.g. a disc relaxed with Phantom that
  starts a dustsph study.
- :func:`to_sarracen`: gas and dust as :class:`sarracen.SarracenDataFrame` objects (Phantom conventions), so
  that ``sarracen.render``, ``sarracen.disc.surface_density``, ``azimuthal_average`` etc. run on dustsph data.

sarracen is optional (``pip install 'dustsph[interop]'``); it is imported only when these functions run.

Phantom conventions followed (Phantom ``src/main/part.F90``, ``readwrite_dumps_common.f90``, ``eos.f90``,
``units.f90``):

- particle types ``itype``: gas = 1 (``igas``), two-fluid dust = 7 (``idust``, the first large-grain species
  since Phantom 2019; ``ndustlarge = 1``, ``ndustsmall = 0`` in the header);
- ONE mass per type (``massoftype``, ``massoftype_7``): a species whose particles differ in mass cannot be
  written (ValueError);
- header: ``time``, ``hfact``, ``alpha`` (= BF05's zeta), ``C_cour``, ``tolh``, ``grainsize`` and
  ``graindens`` in CODE units (cm / udist, g cm^-3 / (umass / udist^3)), ``udist`` = 100 au and ``umass`` = 1
  M_sun (cgs, as dustsph's), ``utime`` from G = 1 in PHANTOM's gravitational constant
  (:data:`dustsph.phantom.UTIME_S`, 1.69e-4 longer than dustsph's: Phantom's star and sink need G = 1 to
  1e-12; every code-unit number is the same in both codes), ``umagfd``; ``ieos`` = 3 (locally isothermal,
  c_s^2 = polyk r^(-2 qfacdisc)) with ``RK2 = 1.5 polyk``, ``qfacdisc = q``, or ``ieos`` = 1 (isothermal,
  c_s^2 = polyk) for an isothermal run; ``idtmax_n``, ``idtmax_frac``, ``idumpfile``, ``cs_min``, ``mtot_in``,
  which Phantom's reader looks for;
- arrays: ``x, y, z, vx, vy, vz`` (float64), ``h`` (float32, Phantom's real*4, where SPLASH looks for it),
  ``alpha`` (float32, zeta), ``itype`` (int8), ``iorig`` (int64: the dustsph particle id), plus ``rho``
  (float64, the density of the particle's own species, BF05 eq. 8), which Phantom does not write: sarracen
  uses it as the density column; SPLASH recomputes its density column from h (below);
- the star: ``star='external'`` (default) sets ``iexternalforce = 1`` (Phantom's fixed point-mass star at the
  origin; its mass ``mass1`` = M_star and accretion radius are set in the ``.in`` file); ``star='sink'``
  writes it as a sink particle instead (``nptmass = 1``; m = M_star, h = accretion radius, ``maccreted`` =
  mass accreted so far).

Differences a reader must know about:

- dustsph's h follows the number density of each particle's own species by default (``h_from = species``,
  as Phantom's), or of gas AND dust together with BF05's ``h_from = all`` (eq. 9). SPLASH (and Phantom) derive
  a particle's density as massoftype (hfact / h)^3, which with BF05's h overestimates the density of a species
  by n_all / n_species (about 2 where dust lies on the gas): use the ``rho`` column for particle densities.
  Column (projected) and cross-section renderings weight by m / rho and are not affected when ``rho`` is
  used.
- Phantom's ieos 3 uses the SPHERICAL radius r; dustsph's c_s(R) uses the cylindrical R. They agree in the
  midplane and differ by (1 + z^2/R^2)^(-q/2) above it (< 0.1 % at z = H for H/R = 0.05).
- The accreted and escaped records go to extra header entries ``maccr_gas``, ``maccr_dust``, ``mesc_gas``,
  ``mesc_dust`` (code units), ``naccr_gas``, ``naccr_dust``, ``nesc_gas``, ``nesc_dust``, the dust injection
  time to ``t_inject``; the run's configuration does not fit a Phantom header and is not written (it stays in
  the HDF5 snapshot; the ``.in`` file carries what Phantom needs of it).
"""

from __future__ import annotations

import os
from collections import namedtuple
from pathlib import Path

import numpy as np

from . import __version__, phantom, units
from .atomic import atomic_path
from .particles import DUST, GAS
from .phantom import IDUST, IGAS
from .units import parse_time

__all__ = ["IDUST", "IGAS", "SarracenFrames", "phantom_header", "register", "to_sarracen", "write_phantom"]

ITYPE = {GAS: IGAS, DUST: IDUST}
STAR_CHOICES = phantom.STARS
FORMATS = ("phantom",)

#: what each column of a frame holds (code units: length 100 au, mass 1 M_sun, time with G = 1)
COLUMNS = {
    "x": "position x [udist]",
    "y": "position y [udist]",
    "z": "position z [udist]",
    "vx": "velocity x [udist/utime]",
    "vy": "velocity y [udist/utime]",
    "vz": "velocity z [udist/utime]",
    "h": "smoothing length [udist] (from the own species' number density, or the gas+dust one, BF05 eq. 9)",
    "m": "particle mass [umass]",
    "rho": "density of the particle's own species [umass/udist^3] (BF05 eq. 8)",
    "iorig": "dustsph particle id (stable across a run)",
    "itype": "Phantom particle type: 1 gas, 7 dust",
}

SarracenFrames = namedtuple("SarracenFrames", ["gas", "dust"])
SarracenFrames.__doc__ = (
    """Gas and dust SarracenDataFrames of one snapshot (``dust`` is None without dust)."""
)


def _sarracen():
    try:
        import sarracen
    except ImportError as e:
        raise ImportError(
            f"sarracen is needed for this and cannot be imported ({e}): pip install 'dustsph[interop]'"
        ) from None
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
        from .diagnostics import sph_densities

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
        raise ValueError(
            f"{name} particles have masses from {lo:.6g} to {hi:.6g} (code units): a Phantom dump "
            "stores one mass per particle type (massoftype), so it cannot hold this snapshot"
        )
    return float(m[0])


def phantom_header(snapshot, star: str = "external", strict_masses: bool = True) -> dict:
    """The Phantom header entries (numpy scalars, code units) for ``snapshot``; see the module docstring.

    Raises ValueError for a star mode other than 'external', 'sink' or 'none', a sink for a snapshot without
    star gravity, and (with ``strict_masses``) for unequal masses within a species; otherwise ``massoftype``
    holds the first particle's mass. Without star gravity, 'external' writes no star (``iexternalforce = 0``).
    """
    if star not in STAR_CHOICES:
        raise ValueError(f"star {star!r} unknown; allowed: {', '.join(STAR_CHOICES)}")
    snap = _load(snapshot)
    p = snap.particles
    phys = _physics(snap)
    if star == "sink" and not phys.get("gravity", False):
        raise ValueError(
            "star 'sink': the snapshot has no star gravity (physics gravity = false); use --star none"
        )
    n_gas, n_dust = p.count(GAS), p.count(DUST)
    has_dust = n_dust > 0 or snap.grain_size_cm is not None
    i32, i64, f64 = np.int32, np.int64, np.float64
    hdr = {
        "nparttot": i32(p.n),
        "ntypes": i32(8),
        "npartoftype": i32(n_gas),
        **{f"npartoftype_{i}": i32(0) for i in range(2, 9)},
        "nblocks": i32(1),
        "nptmass": i32(1 if star == "sink" else 0),
        "ndustlarge": i32(1 if has_dust else 0),
        "ndustsmall": i32(0),
        "idust": i32(IDUST),
        "isink": i32(0),
        # int*8 copies, as Phantom writes them
        "nparttot_2": i64(p.n),
        "ntypes_2": i64(8),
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
    hdr.update(
        {
            "iexternalforce": i32(1 if (star == "external" and phys.get("gravity", False)) else 0),
            "ieos": i32(3 if eos == "power-law" else 1),
        }
    )
    reals = {
        "time": snap.time,
        "dtmax": float((snap.config.get("run") or {}).get("dt_out") or 0.0),
        "gamma": 1.0,
        "rhozero": 0.0,
        "RK2": 1.5 * polyk,
        "polyk2": 0.0,
        "qfacdisc": q,
        "qfacdisc2": 0.0,
        "hfact": float(phys["hfact"]),
        "tolh": float(phys["h_tol"]),
        "C_cour": float(phys["courant"]),
        "C_force": float(phys["force_factor"]),
        "alpha": float(phys["zeta"]),
        "alphau": 0.0,
        "alphaB": 0.0,
        "massoftype": _species_mass(snap, GAS, strict_masses),
        **{f"massoftype_{i}": 0.0 for i in range(2, 9)},
        "Bextx": 0.0,
        "Bexty": 0.0,
        "Bextz": 0.0,
        "get_conserv": 1.0,
        "etot_in": 0.0,
        "angtot_in": 0.0,
        "totmom_in": 0.0,
        "maccr_gas": snap.accreted_mass[GAS],
        "maccr_dust": snap.accreted_mass[DUST],
        "mesc_gas": snap.escaped_mass[GAS],
        "mesc_dust": snap.escaped_mass[DUST],
        # looked for by Phantom's reader (readwrite_dumps_common.f90, eos.f90): no sound-speed floor, the
        # total mass for its conservation check
        "cs_min": 0.0,
        "mtot_in": float(snap.initial_mass.sum()),
    }
    hdr.update({"idtmax_n": i32(1), "idtmax_frac": i32(0), "idumpfile": i32(0)})
    reals["massoftype_7"] = _species_mass(snap, DUST, strict_masses)
    box = [float(b) for b in phys.get("box", [0.0, 0.0, 0.0])]
    for k, (ax, L) in enumerate(zip("xyz", box)):
        if L > 0 and p.n:  # periodic: dustsph stores only the lengths; centre the domain on the particles
            lo, hi = float(p.pos[:, k].min()), float(p.pos[:, k].max())
            reals[f"{ax}min"] = lo - 0.5 * (L - (hi - lo))
            reals[f"{ax}max"] = reals[f"{ax}min"] + L
    if has_dust and snap.t_inject is not None:
        reals["t_inject"] = float(snap.t_inject)
    if has_dust:
        reals["mdust_in"] = float(snap.initial_mass[DUST])
        reals["grainsize"] = units.cm_to_code(float(snap.grain_size_cm))
        reals["graindens"] = units.gcc_to_code(float(snap.grain_density_gcc))
    hdr.update({k: f64(v) for k, v in reals.items()})
    for k, v in (
        ("naccr_gas", snap.accreted_count[GAS]),
        ("naccr_dust", snap.accreted_count[DUST]),
        ("nesc_gas", snap.escaped_count[GAS]),
        ("nesc_dust", snap.escaped_count[DUST]),
    ):
        hdr[k] = i32(v)
    # real*8 units (cgs): 100 au, 1 M_sun and the time unit of G = 1 in Phantom's constant (dustsph.phantom)
    hdr.update(phantom.header_units())
    return hdr


def _frame_data(snap, sel, rho, with_mass: bool) -> dict:
    p = snap.particles
    data = {
        "x": p.pos[sel, 0],
        "y": p.pos[sel, 1],
        "z": p.pos[sel, 2],
        "h": p.h[sel],
        "vx": p.vel[sel, 0],
        "vy": p.vel[sel, 1],
        "vz": p.vel[sel, 2],
    }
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
    the Phantom header of :func:`phantom_header` but with dustsph's own ``utime`` (``udist``, ``umass``,
    ``utime`` of :mod:`dustsph.units` in cgs, ``hfact``, ``time``,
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
    # frames hold dustsph's code units: its own time unit (CODATA G), not the one a Phantom dump needs
    hdr.update(
        {
            "utime": np.float64(units.UTIME_S),
            "umagfd": np.float64((4.0 * np.pi * units.UMASS_G / units.UDIST_CM) ** 0.5 / units.UTIME_S),
        }
    )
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


#: the sink properties Phantom 2026 writes and reads, in its order (part.F90 xyzmh_ptmass_label), then v
SINK_COLUMNS = (
    "x",
    "y",
    "z",
    "m",
    "h",
    "hsoft",
    "maccreted",
    "spinx",
    "spiny",
    "spinz",
    "tlast",
    "lum",
    "Teff",
    "Reff",
    "mdotloss",
    "mdotav",
    "mprev",
    "massenc",
    "J2",
    "Rstrom",
    "rate_ion",
    "tbirth",
    "vwind",
    "Twind",
    "ieject",
    "sftype",
    "nseed",
    "Rbondi",
    "Pr_Bondi",
    "vx",
    "vy",
    "vz",
)


def _sink_frame(snap, sarracen):
    phys = _physics(snap)
    data = dict.fromkeys(SINK_COLUMNS, 0.0)  # at the origin, at rest, no softening, no luminosity
    data.update(m=float(phys["M_star"]), h=float(phys["r_acc"]), maccreted=float(snap.accreted_mass.sum()))
    columns = {k: np.array([v], dtype=np.float64) for k, v in data.items()}
    return sarracen.SarracenDataFrame(columns, params={})


def write_phantom(
    snapshot,
    path,
    *,
    star: str = "external",
    overwrite: bool = False,
    infile=True,
    tmax: float | None = None,
    dtmax: float | None = None,
    kernel: str = "quintic",
) -> Path:
    """Write ``snapshot`` as a Phantom full dump (gas itype 1, dust itype 7) with sarracen's writer, and the
    Phantom ``.in`` file that continues it (:func:`dustsph.phantom.write_infile`).

    Both files are written to temporary names in the same folder and renamed, so a failed export leaves no
    half-written file; both are checked before either is written. Read the dump back with
    ``sarracen.read_phantom(path, separate_types='all')``, open it with SPLASH (``splash -f phantom DUMP``),
    or run Phantom on it (``phantom disc.in`` in the dump's folder; docs/phantom.md).

    Parameters
    ----------
    snapshot : Snapshot or snapshot path.
    path : the dump to write (Phantom numbers its outputs on from the digits ending the name: ``disc_00000``).
    star : 'external' (Phantom's fixed point-mass star, iexternalforce = 1), 'sink' (a sink particle) or
        'none'.
    overwrite : replace an existing dump or ``.in`` file.
    infile : True (default): the ``.in`` beside the dump (:func:`dustsph.phantom.infile_path`: ``disc.in``
        for ``disc_00000``); a path: there; False or None: none.
    tmax, dtmax, kernel : the ``.in`` file's end time and dump interval (code units; the same numbers in
        Phantom) and the kernel Phantom was built with (:func:`dustsph.phantom.infile_options`).

    Returns
    -------
    the dump's path.

    Raises
    ------
    ValueError
        ``path`` or the ``.in`` exists (without ``overwrite``) or is a folder, unknown ``star``, a sink
        without star gravity, unequal masses within a species, and the errors of
        :func:`dustsph.phantom.infile_options`.
    ImportError
        sarracen is not installed.
    """
    import warnings

    sarracen = _sarracen()
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory")
    if path.exists() and not overwrite:
        raise ValueError(f"{path} exists; use --force to overwrite")
    in_path = None
    if infile is not None and infile is not False:
        in_path = phantom.infile_path(path) if infile is True else Path(infile)
        if in_path.is_dir():
            raise ValueError(f"{in_path} is a directory")
        if in_path.exists() and not overwrite:
            raise ValueError(f"{in_path} exists; use --force to overwrite")
        if in_path.resolve() == path.resolve():
            raise ValueError(f"the .in file {in_path} and the dump are the same file")
    snap = _load(snapshot)
    hdr = phantom_header(snap, star=star)
    if in_path is not None:  # checks the .in options before anything is written
        phantom.infile_options(snap, path.name, star=star, tmax=tmax, dtmax=dtmax, kernel=kernel)
    p = snap.particles
    order = np.argsort(p.species, kind="stable")  # gas first, then dust, as Phantom stores them
    data = _frame_data(snap, order, _densities(snap), with_mass=False)
    data["h"] = data["h"].astype(np.float32)  # Phantom writes h as real*4, and SPLASH looks for it there
    data["alpha"] = np.full(p.n, float(_physics(snap)["zeta"]), dtype=np.float32)  # Phantom's alphaind
    # 'F' full dump, 'T' tagged, 'Phantom' in the name: how Phantom and SPLASH recognise the format
    hdr["file_identifier"] = f"FT:Phantom:dustsph {__version__}: two-fluid gas+dust"[:100]
    sdf = sarracen.SarracenDataFrame(data, params=hdr)
    sinks = _sink_frame(snap, sarracen) if star == "sink" else None
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # units are set; sarracen warns when they are not
        sarracen.write_phantom(str(tmp), sdf, sinks)
    if in_path is not None:
        phantom.write_infile(
            snap, path, in_path, overwrite=True, star=star, tmax=tmax, dtmax=dtmax, kernel=kernel
        )
    return path


def _parse_time(text):
    return None if text is None else parse_time(text)


def _cmd_export(args):
    if args.format not in FORMATS:
        raise ValueError(f"format {args.format!r} unknown; allowed: {', '.join(FORMATS)}")
    from .io import read_snapshot

    snap = read_snapshot(args.snapshot)  # a clear SnapshotError (ValueError) for anything else
    infile = False if args.no_infile else (args.infile or True)
    try:
        out = write_phantom(
            snap,
            args.output,
            star=args.star,
            overwrite=args.force,
            infile=infile,
            tmax=_parse_time(args.tmax),
            dtmax=_parse_time(args.dtmax),
            kernel=args.phantom_kernel,
        )
    except ImportError as e:
        raise ValueError(str(e)) from None
    p = snap.particles
    print(
        f"{args.snapshot}: {p.count(GAS)} gas (itype {IGAS}) + {p.count(DUST)} dust (itype {IDUST}) "
        "particles, "
        f"t = {snap.time:.6g} -> Phantom dump {out}"
    )
    if infile:
        in_path = phantom.infile_path(out) if infile is True else Path(infile)
        run = (
            f"phantom {in_path.name}"
            if in_path.parent == Path(".")
            else f"cd {in_path.parent} && phantom {in_path.name}"
        )
        version = phantom.TESTED_VERSION.split()[0]
        print(
            f"  Phantom run-time file {in_path} (Phantom {version}, SETUP=dustydisc, {args.phantom_kernel} "
            f"kernel): {run}"
        )
        for note in phantom.not_carried(snap, args.phantom_kernel):
            print(f"  not carried over: {note}")


def _cmd_import(args):
    try:
        out, snap = phantom.import_file(
            args.file,
            args.output,
            overwrite=args.force,
            infile=args.infile,
            m_star=args.m_star,
            r_acc_au=args.r_acc,
            gas_only=args.gas_only,
            settings=args.set,
        )
    except ImportError as e:
        raise ValueError(str(e)) from None
    p = snap.particles
    info = snap.import_summary
    phys = snap.config.get("physics", {})
    star = "no star"
    if phys.get("gravity"):
        star = f"star M = {phys['M_star']:.6g} M_sun, r_acc = {units.code_to_au(phys['r_acc']):.6g} au"
    src = (
        "dustsph snapshot"
        if info["G_code"] is None
        else f"Phantom dump (G = {info['G_code']:.15g} code units)"
    )
    print(
        f"{args.file}: {src}: {p.count(GAS)} gas + {p.count(DUST)} dust particles, t = {snap.time:.8g} "
        f"({units.code_to_yr(snap.time):.6g} yr), {star} -> {out}"
    )
    if info["n_dust_dropped"]:
        print(f"  --gas-only: {info['n_dust_dropped']} dust particles left out")
    for note in info["notes"]:
        print(f"  note: {note}")


def register(subparsers) -> None:
    """Add ``dustsph export --format phantom SNAPSHOT -o DUMP [--star external|sink|none] [--infile IN |
    --no-infile] [--tmax T] [--dtmax DT] [--phantom-kernel K] [--force]``, ``dustsph import FILE -o SNAP``
    (:func:`dustsph.phantom.import_file`)."""
    s = subparsers.add_parser(
        "export",
        help="write a snapshot in another code's format (Phantom dump for "
        "SPLASH / sarracen / Phantom, with Phantom's .in file)",
    )
    s.add_argument("snapshot", help="a dustsph snapshot (HDF5)")
    s.add_argument("--format", default="phantom", help="output format: phantom (default)")
    s.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="DUMP",
        help="the dump to write; end its name in digits (disc_00000): Phantom numbers its outputs on",
    )
    s.add_argument(
        "--star",
        default="external",
        choices=STAR_CHOICES,
        help="the central star: Phantom's fixed external point mass (default), a sink particle, or none",
    )
    s.add_argument(
        "--infile",
        metavar="IN",
        help="the Phantom .in file to write (default: beside the dump, disc.in for disc_00000)",
    )
    s.add_argument("--no-infile", action="store_true", help="write no .in file")
    s.add_argument(
        "--tmax",
        help="the .in file's end time (code units, or with yr/orbits; default: one "
        "orbit at 100 au after the snapshot)",
    )
    s.add_argument("--dtmax", help="the .in file's interval between (full) dumps (default: the run's dt_out)")
    s.add_argument(
        "--phantom-kernel",
        default="quintic",
        choices=tuple(phantom.KERNEL_HFACT),
        help="the kernel Phantom was built with (sets hfact): quintic (make SETUP=dustydisc, "
        "default) or cubic (KERNEL=cubic, BF05's M4)",
    )
    s.add_argument("--force", action="store_true", help="overwrite an existing output")
    s.set_defaults(func=_cmd_export)

    s = subparsers.add_parser("import", help="a Phantom dump (gas, dust, the star) as a dustsph snapshot")
    s.add_argument("file", help="a Phantom full dump (or a dustsph snapshot, checked and written again)")
    s.add_argument("-o", "--output", required=True, metavar="SNAP", help="the dustsph snapshot to write")
    s.add_argument(
        "--infile",
        metavar="IN",
        help="the Phantom .in file of the run: the external star's "
        "mass1 and accradius1 (not in dumps), rkill, the drag",
    )
    s.add_argument("--m-star", type=float, metavar="M_SUN", help="the star mass [M_sun] (overrides the dump)")
    s.add_argument("--r-acc", type=float, metavar="AU", help="the accretion radius [au] (overrides the dump)")
    s.add_argument("--gas-only", action="store_true", help="leave the dust out (a relaxed disc to add dust)")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="physics parameter (as dustsph run --set) or set-up entry p, R_in_au, R_out_au; repeatable",
    )
    s.add_argument("--force", action="store_true", help="overwrite an existing output")
    s.set_defaults(func=_cmd_import)
