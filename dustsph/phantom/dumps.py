"""Phantom dumps as dustsph snapshots (``dustsph import``; the package docstring, :mod:`dustsph.phantom`,
gives the conversions)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import units
from ..params import Table, param
from ..particles import DUST, GAS, Particles
from .infile import (
    _HDF5_SIGNATURE,
    _READ_ERRORS,
    G_UNITY_TOL,
    IDRAG,
    IDUST,
    IGAS,
    TYPE_LABELS,
    _in_float,
    g_code,
    read_infile,
)


@dataclass(frozen=True)
class ImportedDisc(Table):
    """The set-up entries of an imported disc that ``--set`` may change (the reductions' theory curves use
    them)."""

    p: float = param(1.5, "surface density index, Sigma ~ R^-p", ge=0, lt=2)
    R_in_au: float = param(0.5, "inner radius", unit="au", gt=0)
    R_out_au: float = param(300.0, "outer radius", unit="au", gt=0)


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


def read_dump(
    path,
    *,
    infile=None,
    m_star: float | None = None,
    r_acc_au: float | None = None,
    gas_only: bool = False,
    settings=(),
):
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
    from .. import setups
    from ..config import apply_settings, check_physics, default_physics
    from ..interop import _sarracen
    from ..io import Snapshot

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
        raise ValueError(
            f"{path}: not a full Phantom dump (file identifier {fileid[:40]!r}): small dumps "
            "hold no velocities; use a full dump (nfulldump = 1 in the .in file)"
        )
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
    itype = (
        parts["itype"].to_numpy().astype(np.int64) if "itype" in parts.columns else np.full(len(parts), IGAS)
    )
    present = sorted(set(itype.tolist()))
    dust_types = [t for t in present if IDUST <= t < IDUST + n_dust_types]
    bad = [t for t in present if t != IGAS and t not in dust_types]
    if bad:
        named = ", ".join(f"{t} ({_type_label(t, n_dust_types)})" for t in bad)
        raise ValueError(
            f"{path}: particle type(s) {named} have no dustsph counterpart; dustsph reads gas "
            "(itype 1) and one dust species (itype 7)"
        )
    if len(dust_types) > 1:
        raise ValueError(
            f"{path}: {len(dust_types)} dust species (itypes {dust_types}): a dustsph run has "
            "one grain size; split the dump by species first"
        )
    h_raw = parts["h"].to_numpy().astype(np.float64)
    species = np.where(itype == IGAS, GAS, DUST).astype(np.int8)
    mass_of = {}
    for t in present:
        key = "massoftype" if t == 1 else f"massoftype_{t}"
        m = _header_float(prm, key, path)
        if not m > 0:
            raise ValueError(
                f"{path}: {key} = {m!r} for {int((itype == t).sum())} particles of type {t}: must be > 0"
            )
        mass_of[t] = m * mr
    mass = (
        np.array([mass_of[t] for t in present])[np.searchsorted(present, itype)]
        if len(itype)
        else np.zeros(0)
    )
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
    own = {
        "maccr_gas": ("accreted_mass", GAS),
        "maccr_dust": ("accreted_mass", DUST),
        "mesc_gas": ("escaped_mass", GAS),
        "mesc_dust": ("escaped_mass", DUST),
    }
    notes = []
    if all(k in prm for k in own):  # a dustsph export: its records, exactly
        for k, (rec, code) in own.items():
            records[rec][code] += float(prm[k]) * mr
        own_counts = {
            "naccr_gas": ("accreted_count", GAS),
            "naccr_dust": ("accreted_count", DUST),
            "nesc_gas": ("escaped_count", GAS),
            "nesc_dust": ("escaped_count", DUST),
        }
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
        raise ValueError(
            f"{path}: iexternalforce = {iext}; dustsph's star is Phantom's point mass "
            "(iexternalforce = 1) or one sink"
        )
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
            notes.append(
                f"the sink accreted {missing_acc:.6g} M_sun more than the dump's accreted particles "
                "hold (Phantom does not record of which species): counted as accreted gas"
            )
    elif iext == 1:
        if not all(k in prm for k in own):
            notes.append(
                "Phantom's dumps hold no accreted mass of its external star: the accreted and "
                "escaped records count only the dead particles in this dump"
            )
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
        lacking = [
            w for w, v in (("mass (mass1)", M_star), ("accretion radius (accradius1)", r_acc)) if v is None
        ]
        raise ValueError(
            f"{path}: iexternalforce = 1: the star's {' and '.join(lacking)} "
            f"{'are' if len(lacking) > 1 else 'is'} in Phantom's .in file, not the dump: give "
            "--infile RUN.in, or --m-star and --r-acc"
        )
    if star["kind"] == "none" and (m_star is not None or r_acc_au is not None):
        raise ValueError(
            f"{path}: no sink and iexternalforce = 0 (no star): --m-star and --r-acc have nothing to set"
        )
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
    rho = (
        parts["rho"].to_numpy(dtype=np.float64) * (mr / lr**3)
        if "rho" in parts.columns
        else np.zeros(len(parts))
    )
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
    physics.update(
        eos="power-law" if ieos == 3 else "isothermal", q=q, R0=1.0, cs0=math.sqrt(polyk) * vr * lr**q
    )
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
    setup = {
        "problem": "phantom",
        "source": str(path),
        "file_identifier": fileid.strip(),
        "phantom_units": {"udist_cm": udist, "umass_g": umass, "utime_s": utime, "G_code": G_ph},
        "infile": str(infile) if infile is not None else None,
        "star": star,
        "R0_au": 100.0,
        "q": q,
    }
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
        apply_settings(list(settings), ImportedDisc, setup, physics)
    check_physics(physics)
    config = {"setup": setup, "physics": physics}
    time = _header_float(prm, "time", path) * tr
    if has_dust:
        t_inj = float(prm["t_inject"]) * tr if "t_inject" in prm else 0.0
        m_d, m_g = p.mass[p.species == DUST].sum(), p.mass[g].sum()
        config["dust"] = {
            "grain_size": units.format_length_cm(grain_cm),
            "grain_label": units.format_length_cm(grain_cm),
            "grain_size_cm": grain_cm,
            "dust_fraction": float(m_d / (m_d + m_g)),
            "grain_density_gcc": grain_gcc,
        }
    snap = Snapshot(
        p,
        time=time,
        step=0,
        config=config,
        grain_size_cm=grain_cm,
        grain_density_gcc=grain_gcc,
        t_inject=t_inj if has_dust else None,
        **records,
        **counts,
    )
    snap.import_summary = {"n_dust_dropped": n_dropped, "notes": notes, "G_code": G_ph}
    return snap


def _drop_dust(snap):
    """``snap`` without its dust (gas-only), with its dust records cleared."""
    from ..io import Snapshot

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
    new = Snapshot(
        p.select(p.species == GAS),
        time=snap.time,
        step=snap.step,
        config=config,
        accreted_mass=acc,
        escaped_mass=esc,
        accreted_count=nacc,
        escaped_count=nesc,
        initial_mass=initial,
    )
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
    from ..config import apply_settings, check_physics, default_physics
    from ..io import read_snapshot, write_snapshot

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
            raise ValueError(
                f"{path} is a dustsph snapshot: {', '.join(sorted(extra))} apply to Phantom dumps only"
            )
        snap = read_snapshot(path)
        dropped = 0
        if options.get("gas_only"):
            snap, dropped = _drop_dust(snap)
        if options.get("settings"):
            physics = {**default_physics(), **(snap.config.get("physics") or {})}
            setup = dict(snap.config.get("setup") or {})
            numeric = {
                k: v for k, v in setup.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
            }
            apply_settings(list(options["settings"]), numeric, setup, physics)
            check_physics(physics)
            snap.config = {**snap.config, "physics": physics, "setup": setup}
        snap.import_summary = {"n_dust_dropped": dropped, "notes": [], "G_code": None}
    else:
        snap = read_dump(path, **options)
    snap.particles.validate()
    write_snapshot(output, snap)
    return output, snap
