"""The grids of a reduction: :class:`GridSpec`, the one specification of every grid option (API, command
line and workflow all take it), and the disc parameters the grids and theory curves need.

Grids: the meridional (R, z) grid (R log- or linearly spaced from the disc's R_in to R_out, z sinh- or
linearly spaced up to 3.5 H(R_max)), the face-on (x, y) and edge-on (x, z_edge) slices, and the vertical
profile heights at ``profile_radius_au`` (BF05 Fig. 5). Defaults come from the run's config.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import units
from ..eos import sound_speed
from ..params import Table, param
from . import theory

__all__ = ["GridSpec", "disc_parameters", "make_grid"]

R_SPACINGS = ("log", "linear")
Z_SPACINGS = ("sinh", "linear")
Z_STRETCH = (
    4.0  # z = z_max sinh(a xi) / sinh(a), xi uniform in [-1, 1]: 27x finer at the midplane than the top
)


@dataclass(frozen=True)
class GridSpec(Table):
    """Every grid option of a reduction (``dustsph reduce`` options, the workflow's ``reduce:`` block)."""

    nR: int = param(64, "radii of the (R, z) grid", ge=2, le=4096)
    nz: int = param(64, "heights of the (R, z) grid", ge=2, le=4096)
    nxy: int = param(
        128, "pixels per side of the face-on slice, and along x of the edge-on one", ge=2, le=8192
    )
    nz_edge: int = param(64, "pixels along z of the edge-on slice", ge=2, le=8192)
    nz_vprof: int = param(101, "heights of the vertical profiles", ge=2, le=8192)
    r_spacing: str = param("log", "R spacing", choices=R_SPACINGS)
    z_spacing: str = param("sinh", "z spacing; sinh is finer near the midplane", choices=Z_SPACINGS)
    r_min_au: float | None = param(
        None, "smallest R (default: the disc's R_in)", unit="au", ge=0, nullable=True
    )
    r_max_au: float | None = param(
        None, "largest R (default: the disc's R_out)", unit="au", gt=0, nullable=True
    )
    z_max_au: float | None = param(
        None, "largest |z| (default: 3.5 H(R_max))", unit="au", gt=0, nullable=True
    )
    extent_au: float | None = param(
        None,
        "half width of the slices (default: R_max or the reach of the gas kernels)",
        unit="au",
        gt=0,
        nullable=True,
    )
    z_edge_max_au: float | None = param(
        None,
        "half height of the edge-on slice (default: the reach of the gas kernels)",
        unit="au",
        gt=0,
        nullable=True,
    )
    profile_radius_au: float = param(
        150.0, "radius of the vertical profiles (BF05 Fig. 5: 150)", unit="au", gt=0
    )

    def check(self, where: str = "") -> None:
        if self.r_min_au is not None and self.r_max_au is not None and not self.r_min_au < self.r_max_au:
            raise ValueError(
                f"{where}r_min_au = {self.r_min_au:g} must be smaller than {where}r_max_au = "
                f"{self.r_max_au:g}"
            )

    @staticmethod
    def add_arguments(group) -> None:
        """One command-line option per field (--nR, --nz-edge, --r-min-au, ...), defaults None (= the
        table's)."""
        for f in dataclasses.fields(GridSpec):
            m = f.metadata
            kw = {"default": None, "dest": f.name, "help": f"{m['doc']} [{m['unit']}] (default {f.default})"}
            if m["choices"]:
                kw["choices"] = m["choices"]
            else:
                kw["type"] = (
                    _int_at_least_2 if f.default is not None and isinstance(f.default, int) else float
                )
            group.add_argument("--" + f.name.replace("_", "-"), **kw)

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> "GridSpec":
        return cls.from_dict(
            {
                f.name: getattr(args, f.name)
                for f in dataclasses.fields(cls)
                if getattr(args, f.name, None) is not None
            }
        )

    def cli_args(self) -> str:
        """The options that give this grid on the command line (the workflow's reduce rule)."""
        out = []
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out.append(f"--{f.name.replace('_', '-')} {v}")
        return " ".join(out)


def _int_at_least_2(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 2:
        raise argparse.ArgumentTypeError(f"{v} must be >= 2")
    return v


def disc_parameters(config: dict, gas_pos: np.ndarray | None = None) -> dict:
    """Disc parameters (code units) from a run's config, with fallbacks.

    Uses ``config['physics']`` (eos, cs0, q, R0, M_star) and ``config['setup']`` (p, H_over_R, R0_au,
    R_in_au, R_out_au). Missing values fall back to: M_star = 1, R0 = 1 (100 au), q = 0.375, p = 1.5,
    cs0 = (H/R)_0 v_K(R0) with (H/R)_0 = setup H_over_R (else 0.05), R_in/R_out = the extent of the gas
    particles ``gas_pos`` (else 0.5 and 300 au). ``sources`` lists what came from a fallback.
    """
    phys = dict(config.get("physics", {}) or {})
    setup = dict(config.get("setup", {}) or {})
    fallbacks = []
    M_star = float(phys.get("M_star", 1.0))
    if "R0" in phys:
        R0 = float(phys["R0"])
    elif "R0_au" in setup:
        R0 = units.au_to_code(float(setup["R0_au"]))
    else:
        R0 = 1.0
        fallbacks.append("R0=100au")
    eos = phys.get("eos", "power-law")
    q_cs = float(phys.get("q", setup.get("q", 0.375)))
    if "q" not in phys and "q" not in setup:
        fallbacks.append("q=0.375")
    if eos == "isothermal":
        q_cs = 0.0
    if "cs0" in phys:
        cs0 = float(phys["cs0"])
        hr0 = cs0 / math.sqrt(M_star / R0)
    else:
        hr0 = float(setup.get("H_over_R", 0.05))
        if "H_over_R" not in setup:
            fallbacks.append("H_over_R=0.05")
        cs0 = hr0 * math.sqrt(M_star / R0)
        fallbacks.append("cs0 from H_over_R")
    p = float(setup.get("p", 1.5))
    if "p" not in setup:
        fallbacks.append("p=1.5")
    R_in = R_out = None
    if "R_in_au" in setup:
        R_in = units.au_to_code(float(setup["R_in_au"]))
    if "R_out_au" in setup:
        R_out = units.au_to_code(float(setup["R_out_au"]))
    if (R_in is None or R_out is None) and gas_pos is not None and len(gas_pos):
        Rg = np.hypot(gas_pos[:, 0], gas_pos[:, 1])
        R_in = float(max(Rg.min(), 1e-3 * Rg.max())) if R_in is None else R_in
        R_out = float(Rg.max()) if R_out is None else R_out
        fallbacks.append("R range from particles")
    if R_in is None:
        R_in = units.au_to_code(0.5)
        fallbacks.append("R_in=0.5au")
    if R_out is None:
        R_out = units.au_to_code(300.0)
        fallbacks.append("R_out=300au")
    return dict(
        M_star=M_star,
        R0=R0,
        eos=eos if eos in ("isothermal", "power-law") else "power-law",
        cs0=cs0,
        q=q_cs,
        p=p,
        H_over_R=hr0,
        R_in=R_in,
        R_out=R_out,
        fallbacks=fallbacks,
        physics=dict(eos=eos if eos in ("isothermal", "power-law") else "power-law", cs0=cs0, q=q_cs, R0=R0),
    )


def _cs_at_R(R, disc):
    R = np.asarray(R, dtype=np.float64)
    pos = np.zeros((R.size, 3))
    pos[:, 0] = R.ravel()
    return sound_speed(pos, disc["physics"]).reshape(R.shape)


def _scale_height(R, disc):
    return _cs_at_R(R, disc) / theory.keplerian_omega(R, disc["M_star"])


def make_grid(disc: dict, gas_pos, gas_h, spec: GridSpec, support: float = 2.0) -> dict:
    """The grids (code units) of ``spec`` for a disc (:func:`disc_parameters`) whose gas particles are at
    ``gas_pos`` with smoothing lengths ``gas_h`` and kernel ``support`` (in units of h)."""
    rmin = units.au_to_code(spec.r_min_au) if spec.r_min_au is not None else disc["R_in"]
    rmax = units.au_to_code(spec.r_max_au) if spec.r_max_au is not None else disc["R_out"]
    if not (rmax > rmin >= 0):
        raise ValueError(
            f"need 0 <= r_min < r_max, got {units.code_to_au(rmin)} and {units.code_to_au(rmax)} au"
        )
    if spec.r_spacing == "log":
        if rmin <= 0:
            raise ValueError("log-spaced R needs r_min > 0 (use --r-spacing linear for R from 0)")
        R = np.geomspace(rmin, rmax, spec.nR)
    else:
        R = np.linspace(rmin, rmax, spec.nR)
    zmax = (
        units.au_to_code(spec.z_max_au)
        if spec.z_max_au is not None
        else 3.5 * float(_scale_height(rmax, disc))
    )
    # the slices reach as far as the gas kernels do (99.9 % of them), so the gas surface (BF05 Fig. 2) is
    # inside
    reach_R = (
        float(np.percentile(np.hypot(gas_pos[:, 0], gas_pos[:, 1]) + support * gas_h, 99.9))
        if len(gas_h)
        else 0
    )
    reach_z = float(np.percentile(np.abs(gas_pos[:, 2]) + support * gas_h, 99.9)) if len(gas_h) else 0
    ext = units.au_to_code(spec.extent_au) if spec.extent_au is not None else max(rmax, reach_R)
    zedge = units.au_to_code(spec.z_edge_max_au) if spec.z_edge_max_au is not None else max(zmax, reach_z)
    if zmax <= 0 or ext <= 0 or zedge <= 0:
        raise ValueError("z_max, extent and z_edge_max must be positive")
    rprof = units.au_to_code(spec.profile_radius_au)
    zpmax = 4.0 * float(_scale_height(rprof, disc))
    xi = np.linspace(-1.0, 1.0, spec.nz)
    z = zmax * (np.sinh(Z_STRETCH * xi) / np.sinh(Z_STRETCH) if spec.z_spacing == "sinh" else xi)
    return dict(
        R=R,
        z=z,
        xy=np.linspace(-ext, ext, spec.nxy),
        z_edge=np.linspace(-zedge, zedge, spec.nz_edge),
        z_vprof=np.linspace(-zpmax, zpmax, spec.nz_vprof),
        R_prof=rprof,
    )
