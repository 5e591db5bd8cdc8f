"""Phantom's units and its ``.in`` file: the G check of Phantom's reader, the time unit of an export, the
``.in`` options that continue a dustsph snapshot in Phantom, and a reader of ``.in`` files (the package
docstring, :mod:`dustsph.phantom`, says why and what)."""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import numpy as np

from .. import __version__, units
from ..atomic import atomic_write_text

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
TYPE_LABELS = {
    0: "unknown/dead",
    1: "gas",
    2: "empty",
    3: "boundary",
    4: "star",
    5: "dark matter",
    6: "bulge",
}
#: Phantom's default hfact of each kernel it builds (src/main/kernel_*.f90: hfact_default)
KERNEL_HFACT = {"quintic": 1.0, "cubic": 1.2}
IEOS = {"power-law": 3, "isothermal": 1}  # eos.f90: 3 locally isothermal c_s^2 = polyk r^-2q, 1 isothermal
IDRAG = {"physical": 1, "constant-K": 2, "constant-ts": 3}  # dust.f90: idrag
STARS = ("external", "sink", "none")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# sarracen.read_phantom on a file that is not a whole dump: AssertionError (capture pattern, Fortran record
# tags), ValueError (short buffers), struct/EOF/Unicode errors on odd headers
_READ_ERRORS = (
    AssertionError,
    ValueError,
    OSError,
    EOFError,
    KeyError,
    IndexError,
    struct.error,
    UnicodeDecodeError,
)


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
    return {
        "udist": np.float64(udist),
        "umass": np.float64(umass),
        "utime": np.float64(utime),
        "umagfd": np.float64(math.sqrt(4.0 * math.pi * umass / udist) / utime),
    }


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


def infile_options(
    snapshot,
    dump_name: str,
    *,
    star: str = "external",
    tmax: float | None = None,
    dtmax: float | None = None,
    kernel: str = "quintic",
) -> list[tuple[str, list]]:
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
    from ..interop import _load, _physics

    if star not in STARS:
        raise ValueError(f"star {star!r} unknown; allowed: {', '.join(STARS)}")
    if kernel not in KERNEL_HFACT:
        raise ValueError(f"kernel {kernel!r} unknown; allowed: {', '.join(KERNEL_HFACT)}")
    snap = _load(snapshot)
    phys = _physics(snap)
    if not phys.get("gravity", False):
        if star == "sink":
            raise ValueError(
                "star 'sink': the snapshot has no star gravity (physics gravity = false); use --star none"
            )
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
        (
            "job name",
            [
                ("logfile", f"{prefix}01.log", "file to which output is directed"),
                ("dumpfile", dump_name, "dump file to start from"),
            ],
        ),
        (
            "options controlling run time and input/output",
            [
                ("tmax", tmax, "end time"),
                ("dtmax", dtmax, "time between dumps"),
                ("nmax", -1, "maximum number of timesteps (0=just get derivs and stop)"),
                ("nout", -1, "write dumpfile every n dtmax (-ve=ignore)"),
                ("twallmax", "000:00", "maximum wall time (hhh:mm, 000:00=ignore)"),
                ("nfulldump", 1, "full dump every n dumps (with velocities, as dustsph import needs)"),
                ("iverbose", 0, "verboseness of log (-1=quiet 0=default 1=allsteps 2=debug 5=max)"),
                ("dtwallmax", "024:00", "maximum wall time between dumps (hhh:mm, 000:00=ignore)"),
            ],
        ),
        (
            "options controlling accuracy (Phantom's defaults; hfact: its default for the kernel)",
            [
                ("C_cour", 0.3, "Courant factor"),
                ("C_force", 0.25, "dt_force factor"),
                ("tolv", 0.01, "tolerance on v iterations in timestepping"),
                ("hfact", KERNEL_HFACT[kernel], f"h in units of particle spacing, {kernel} kernel"),
                ("tolh", 1e-4, "tolerance on h-rho iterations"),
            ],
        ),
        (
            "shock capturing (dustsph zeta; Murray-type viscosity on all pairs if disc_viscosity)",
            [
                ("alpha", zeta, "MINIMUM shock viscosity parameter"),
                ("alphamax", zeta, "MAXIMUM shock viscosity parameter"),
                ("beta", float(phys.get("av_beta", 0.0)), "non-linear shock viscosity parameter"),
                (
                    "disc_viscosity",
                    bool(phys.get("av_all_pairs", True)),
                    "use cs, multiply by h/|rij| and apply to approaching/receding",
                ),
            ],
        ),
        (
            "options controlling equation of state",
            [
                ("ieos", IEOS[eos], "eqn of state (1=isoth;2=adiab;3=locally iso;8=barotropic)"),
                ("mu", 2.381, "mean molecular weight"),
            ],
        ),
    ]
    if star == "sink":
        out.append(
            (
                "options controlling sink particles",
                [
                    ("isink_potential", 0, "sink potential (0=1/r,1=surf)"),
                    ("h_soft_sinksink", 0.0, "softening length between sink particles"),
                    ("f_acc", 1.0, "particles < f_acc*h_acc accreted without checks (1: as dustsph)"),
                ],
            )
        )
    ext = [("iexternalforce", 1 if star == "external" else 0, "1=star (fixed point mass at the origin)")]
    if star == "external":
        r_acc = float(phys["r_acc"])
        ext += [
            ("mass1", float(phys["M_star"]), "mass of central object in code units"),
            ("accradius1", r_acc, "soft accretion radius of central object"),
            ("accradius1_hard", r_acc, "hard accretion radius of central object"),
            ("eps_soft", 0.0, "softening length (Plummer) for central potential in code units"),
        ]
    out.append(("options relating to external forces", ext))
    if not phys.get("av_all_pairs", True):  # Phantom reads these only without disc_viscosity
        out.append(
            (
                "options controlling physical viscosity",
                [
                    ("irealvisc", 0, "physical viscosity type (0=none,1=const,2=Shakura/Sunyaev)"),
                    (
                        "shearparam",
                        0.1,
                        "magnitude of shear viscosity (irealvisc=1) or alpha_SS (irealvisc=2)",
                    ),
                    ("bulkvisc", 0.0, "magnitude of bulk viscosity"),
                ],
            )
        )
    drag_mode = phys.get("drag_mode", "physical")
    if drag_mode not in IDRAG:
        raise ValueError(f"drag_mode {drag_mode!r} has no Phantom counterpart; allowed: {', '.join(IDRAG)}")
    dust = [("idrag", IDRAG[drag_mode], "gas/dust drag (0=off,1=Epstein/Stokes,2=const K,3=const ts)")]
    if drag_mode == "physical":
        s_cm = snap.grain_size_cm if snap.grain_size_cm is not None else float(phys["grain_size_cm"] or 0.1)
        rho_gcc = (
            snap.grain_density_gcc if snap.grain_density_gcc is not None else float(phys["grain_density_gcc"])
        )
        dust += [
            ("grainsize", float(s_cm), "Grain size in cm"),
            ("graindens", float(rho_gcc), "Intrinsic grain density in g/cm^3"),
        ]
    else:
        K = float(phys["drag_K"] if drag_mode == "constant-K" else phys["drag_ts"])
        dust.append(("K_code", K, "drag constant when constant drag is used"))
    dust += [
        ("irecon", 1, "use reconstruction in gas/dust drag (-1=off,0=no slope limiter,1=van leer MC)"),
        ("drag_implicit", False, "gas/dust drag implicit scheme (works only with IND_TIMESTEPS=no)"),
        (
            "icut_backreaction",
            0 if phys.get("backreaction", False) else 1,
            "cut the drag on the gas phase (0=no, 1=yes)",
        ),
    ]
    out.append(("options controlling dust", dust))
    r_esc = float(phys.get("r_escape", 0.0))
    out.append(
        (
            "options for injecting/removing particles",
            [("rkill", r_esc if r_esc > 0 else -1.0, "deactivate particles outside this radius (<0 is off)")],
        )
    )
    out.append(
        (
            "optional outputs",
            [
                ("curlv", False, "output curl v in dump files"),
                ("track_lum", False, 'write du/dt to dump files (for a "lightcurve")'),
                ("gw", False, "calculate gravitational wave strain"),
            ],
        )
    )
    return out


def not_carried(snapshot, kernel: str = "quintic") -> list[str]:
    """dustsph physics settings of ``snapshot`` that the ``.in`` for a Phantom built with ``kernel`` cannot
    express (each 'key = value: why')."""
    from ..interop import _load, _physics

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
    if float(phys.get("av_noise", 0.0)):
        notes.append(
            f"av_noise = {phys['av_noise']}: Phantom has no viscosity on the reconstructed pair velocities "
            "(its alpha acts on the whole pair velocity)"
        )
    if phys.get("h_from", "species") == "all":
        notes.append("h_from = all: Phantom's h follows each species' own density")
    ours = phys.get("kernel", "M4")
    if (ours, kernel) == ("M4", "quintic"):
        notes.append(
            "kernel = M4: the dusty-disc build uses the M6 quintic kernel unless built with KERNEL=cubic"
        )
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
    lines = [
        f"# Runtime options file for Phantom {version} (SETUP=dustydisc), by dustsph {__version__}",
        "# Code units: udist = 100 au, umass = 1 M_sun, utime from G = 1 with Phantom's gg (header);",
        "# times, masses and lengths below are the dustsph code-unit numbers.",
        f"# Run: phantom {path.name} (in this folder)",
    ]
    for note in not_carried(snapshot, options.get("kernel", "quintic")):
        lines.append(f"# not carried over: {note}")
    for title, opts in sections:
        lines += ["", f"# {title}"]
        lines += [f"{key:>20} = {_fmt(value):>12}    ! {comment}" for key, value, comment in opts]
    return atomic_write_text(path, "\n".join(lines) + "\n")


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
