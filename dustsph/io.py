"""Snapshots: HDF5 files with the stable schema of DESIGN.md, written atomically.

Root attributes: ``schema`` ('dustsph-snapshot'), ``schema_version``, ``time`` (code units), ``step``,
``umass_g``, ``udist_cm``, ``utime_s``, ``dustsph_version``, ``config`` (the run's resolved configuration,
JSON), ``accreted_mass`` and ``escaped_mass`` (code units, [gas, dust]), ``accreted_count``, ``escaped_count``
([gas, dust]), ``initial_mass`` ([gas, dust]), ``t_inject`` (the dust injection time, code units; absent
without dust; schema 2: version 1 files kept it in the configuration, from where it is read). Groups ``gas``
and ``dust`` (dust absent before injection), each with datasets ``position`` (N,3), ``velocity`` (N,3),
``mass`` (N), ``smoothing_length`` (N), ``density`` (N), ``id`` (N, int64). Dust group attributes:
``grain_size_cm``, ``grain_density_gcc``. Files are written atomically (:mod:`dustsph.atomic`), so a killed
writer never leaves a half-written file under the final name; a reader rejects files of another schema.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from . import __version__, units
from .atomic import atomic_write_bytes
from .particles import DUST, GAS, Particles

SCHEMA = "dustsph-snapshot"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
SNAP_RE = re.compile(r"^snap_(\d{5,})\.h5$")


class SnapshotError(ValueError):
    """A file is not a readable dustsph snapshot."""


class SchemaVersionError(SnapshotError):
    """A dustsph snapshot of a schema version this dustsph does not read (written by a newer one): not damage,
    so a run directory holding it is not resumed over it."""


@dataclass
class Snapshot:
    """A snapshot in memory: particles plus metadata (code units)."""

    particles: Particles
    time: float = 0.0
    step: int = 0
    config: dict = field(default_factory=dict)
    accreted_mass: np.ndarray = field(default_factory=lambda: np.zeros(2))
    escaped_mass: np.ndarray = field(default_factory=lambda: np.zeros(2))
    accreted_count: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    escaped_count: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    initial_mass: np.ndarray = None
    grain_size_cm: float = None
    grain_density_gcc: float = None
    extra: dict = field(default_factory=dict)  # restart data (e.g. accelerations), stored under /restart
    t_inject: float = None  # dust injection time (code units), None without dust
    written_by: str = None  # dustsph version that wrote the file (read back from the root attribute)

    def __post_init__(self):
        for name in ("accreted_mass", "escaped_mass"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(2))
        for name in ("accreted_count", "escaped_count"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.int64).reshape(2))
        if self.initial_mass is None:
            p = self.particles
            self.initial_mass = np.array([p.mass[p.species == GAS].sum(), p.mass[p.species == DUST].sum()])
            self.initial_mass = self.initial_mass + self.accreted_mass + self.escaped_mass
        self.initial_mass = np.asarray(self.initial_mass, dtype=np.float64).reshape(2)

    def species_mass(self) -> np.ndarray:
        p = self.particles
        return np.array([p.mass[p.species == GAS].sum(), p.mass[p.species == DUST].sum()])


def write_snapshot(path, snap: Snapshot) -> Path:
    """Write ``snap`` to ``path`` atomically (temporary file + fsync + rename).

    The HDF5 file is built in memory and written with plain file I/O: the HDF5 library, meeting a full
    disk while flushing, can crash the process (a segfault in h5py's clean-up) instead of raising, and
    plain writes give one clear OSError (ENOSPC) that the driver turns into exit 74."""
    path = Path(path)
    p = snap.particles
    with h5py.File(f"{path.name}.image", "w", driver="core", backing_store=False) as f:
        a = f.attrs
        a["schema"] = SCHEMA
        a["schema_version"] = SCHEMA_VERSION
        a["time"] = float(snap.time)
        a["step"] = int(snap.step)
        a["umass_g"] = units.UMASS_G
        a["udist_cm"] = units.UDIST_CM
        a["utime_s"] = units.UTIME_S
        a["dustsph_version"] = __version__
        a["config"] = json.dumps(snap.config, sort_keys=True, default=_json_default)
        a["accreted_mass"] = snap.accreted_mass
        a["escaped_mass"] = snap.escaped_mass
        a["accreted_count"] = snap.accreted_count
        a["escaped_count"] = snap.escaped_count
        a["initial_mass"] = snap.initial_mass
        if snap.t_inject is not None:
            a["t_inject"] = float(snap.t_inject)
        for code, name in ((GAS, "gas"), (DUST, "dust")):
            sel = p.species == code
            if code == DUST and not np.any(sel) and snap.grain_size_cm is None:
                continue
            g = f.create_group(name)
            g.create_dataset("position", data=p.pos[sel])
            g.create_dataset("velocity", data=p.vel[sel])
            g.create_dataset("mass", data=p.mass[sel])
            g.create_dataset("smoothing_length", data=p.h[sel])
            g.create_dataset("density", data=p.rho[sel])
            g.create_dataset("id", data=p.ids[sel])
            if code == DUST:
                g.attrs["grain_size_cm"] = float(snap.grain_size_cm)
                g.attrs["grain_density_gcc"] = float(snap.grain_density_gcc)
        if snap.extra:
            r = f.create_group("restart")
            for k, v in snap.extra.items():
                r.create_dataset(k, data=np.asarray(v))
        f.flush()
        image = f.id.get_file_image()
    atomic_write_bytes(path, image)
    return path


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def read_snapshot(path, restart: bool = False) -> Snapshot:
    """Read a dustsph snapshot. Raises SnapshotError (a ValueError) for anything else."""
    path = Path(path)
    if not path.is_file():
        raise SnapshotError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise SnapshotError(f"{path}: not a dustsph snapshot (not an HDF5 file)") from None
    with f:
        if f.attrs.get("schema") != SCHEMA:
            raise SnapshotError(f"{path}: not a dustsph snapshot (HDF5 file without schema={SCHEMA!r})")
        ver = int(f.attrs.get("schema_version", -1))
        if ver not in READABLE_VERSIONS:
            raise SchemaVersionError(
                f"{path}: snapshot schema version {ver}, this dustsph reads "
                f"{', '.join(map(str, READABLE_VERSIONS))}"
            )
        for key in ("umass_g", "udist_cm", "utime_s"):
            if not np.isclose(float(f.attrs[key]), getattr(units, key.upper()), rtol=1e-12):
                raise SnapshotError(f"{path}: unit {key}={f.attrs[key]} differs from dustsph code units")
        parts = []
        gsize = gdens = None
        for code, name in ((GAS, "gas"), (DUST, "dust")):
            if name not in f:
                continue
            g = f[name]
            try:
                n = g["mass"].shape[0]
                parts.append(
                    Particles(
                        g["position"][...],
                        g["velocity"][...],
                        g["mass"][...],
                        g["smoothing_length"][...],
                        np.full(n, code, np.int8),
                        g["id"][...],
                        g["density"][...],
                    )
                )
            except KeyError as e:
                raise SnapshotError(f"{path}: group {name!r} lacks dataset {e}") from None
            if code == DUST:
                gsize = float(g.attrs["grain_size_cm"])
                gdens = float(g.attrs["grain_density_gcc"])
        if not parts:
            raise SnapshotError(f"{path}: snapshot holds neither a 'gas' nor a 'dust' group")
        extra = {}
        if restart and "restart" in f:
            extra = {k: f["restart"][k][...] for k in f["restart"]}
        a = f.attrs
        config = json.loads(a["config"])
        if "t_inject" in a:
            t_inject = float(a["t_inject"])
        else:
            t_inject = _config_t_inject(config) if ver == 1 and gsize is not None else None
        return Snapshot(
            Particles.concatenate(parts),
            time=float(a["time"]),
            step=int(a["step"]),
            config=config,
            t_inject=t_inject,
            accreted_mass=a["accreted_mass"],
            escaped_mass=a["escaped_mass"],
            accreted_count=a["accreted_count"],
            escaped_count=a["escaped_count"],
            initial_mass=a["initial_mass"],
            grain_size_cm=gsize,
            grain_density_gcc=gdens,
            extra=extra,
            written_by=str(a.get("dustsph_version", "?")),
        )


def _config_t_inject(config: dict):
    """The injection time of a schema-1 snapshot, from its configuration (run, dust, then top level)."""
    for sec in (config.get("run"), config.get("dust"), config):
        if isinstance(sec, dict):
            if sec.get("t_inject") is not None:
                return float(sec["t_inject"])
            if sec.get("t_inject_yr") is not None:
                return units.yr_to_code(float(sec["t_inject_yr"]))
    return None


def snapshot_name(index: int) -> str:
    return f"snap_{index:05d}.h5"


def list_snapshots(rundir) -> list[Path]:
    """Snapshots ``snap_NNNNN.h5`` in a run directory, sorted by index."""
    rundir = Path(rundir)
    if not rundir.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in rundir.iterdir() if (m := SNAP_RE.match(p.name))]
    return [p for _, p in sorted(found)]
