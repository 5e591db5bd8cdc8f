"""Vertical settling column: a local box at R0 (periodic in x and y, open in z) with vertical gravity
-Omega^2 z, gas in vertical hydrostatic equilibrium (Gaussian, H = (H/R) R0), dust on top of the gas.

The gas is a cubic lattice (n_xy x n_xy x n_z, one spacing in every direction) out to +-z_max_H H whose
particle masses follow the Gaussian, so h is uniform and the column is resolved at all heights (h from the
number density, BF05 eq. 9, copes with the unequal masses). Epstein drag gives t_s = s rho_int / (rho_g c_s):
strong drag, terminal velocity -Omega^2 t_s z; weak drag, damped oscillation z'' + z'/t_s + Omega^2 z = 0
(PHYSICS.md section 7). With grain_size_cm = 0 the column holds gas only.

The defaults give a column that runs: the lattice is not in equilibrium as built (its surface layers
expand), so the set-up relaxes the gas for ``relax_omega_t`` / Omega with the velocity damping
``relax_damping`` Omega before the dust goes in, and the run keeps that damping on the gas only (the gas is
held in equilibrium while the dust settles through it, as in tests/test_settling.py). The relaxed lattice's
outermost layer buckles from round-off and saturates within ~10 / Omega with a surface h ~ 0.6 H, so the
default relaxation outlasts that and the default column is 16 particles wide (the kernel support must stay
below half the box; narrower columns stop with "kernel support reaches half the periodic box").
``relax_omega_t = 0`` builds the bare lattice (the validation tests relax it themselves).
With one dust particle per gas particle, grains that cross the midplane together (St >~ 1) raise the number
density that sets h (BF05 eq. 9) so much that the gas density estimate, and with it the drag, blows up there;
the validation uses tracer dust for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import units
from ..io import Snapshot
from ..params import Table, param
from ..particles import DUST, GAS, Particles
from .disc import sigma0


@dataclass(frozen=True)
class Params(Table):
    R0_au: float = param(100.0, "radius of the column", unit="au", gt=0)
    H_over_R: float = param(0.05, "aspect ratio H/R", gt=0)
    M_star: float = param(1.0, "star mass", unit="M_sun", gt=0)
    rho0_gcc: float = param(0.0, "midplane gas density; 0 = that of the BF05 disc at R0", unit="g/cm^3", ge=0)
    grain_size_cm: float = param(0.01, "grain radius; 0 = gas only", unit="cm", ge=0)
    grain_density_gcc: float = param(1.0, "intrinsic grain density", unit="g/cm^3", gt=0)
    dust_to_gas: float = param(0.01, "dust-to-gas mass ratio", gt=0)
    n_z: int = param(30, "gas layers across the column", ge=8, le=2000)
    n_xy: int = param(
        16, "particles per side of a layer (the kernel support must stay below half the width)", ge=4, le=2000
    )
    z_max_H: float = param(3.0, "column half-height in units of H", gt=0, le=100)
    zeta: float = param(0.1, "artificial viscosity parameter", ge=0)
    relax_omega_t: float = param(
        12.0,
        "relaxation of the gas in the set-up, before the dust goes in; 0 = the lattice as built",
        unit="1/Omega",
        ge=0,
        le=1000,
    )
    relax_damping: float = param(
        3.0,
        "velocity damping rate of the relaxation, kept on the gas alone in the run (with relax_omega_t > 0)",
        unit="Omega",
        ge=0,
    )


PHYSICS = {"eos": "isothermal", "drag_mode": "physical", "av_all_pairs": False}


def build(p, physics):
    R0 = units.au_to_code(p["R0_au"])
    gm = p["M_star"]
    omega = math.sqrt(gm / R0**3)
    H = p["H_over_R"] * R0
    cs = H * omega
    if p["rho0_gcc"] > 0:
        rho0 = units.gcc_to_code(p["rho0_gcc"])
    else:
        sig = sigma0(0.0099, units.au_to_code(0.5), units.au_to_code(300.0), R0, 1.5)
        rho0 = sig / (math.sqrt(2 * math.pi) * H)
    nz = p["n_z"]
    nxy = p["n_xy"]
    zmax = p["z_max_H"] * H
    d = 2 * zmax / nz  # one spacing in x, y and z: h is uniform, the masses carry the Gaussian
    Lxy = nxy * d
    zs = -zmax + (np.arange(nz) + 0.5) * d
    xs = (np.arange(nxy) + 0.5) * d - 0.5 * Lxy
    X, Y, Z = np.meshgrid(xs, xs, zs, indexing="ij")
    g = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    N = len(g)
    rho = rho0 * np.exp(-0.5 * (g[:, 2] / H) ** 2)
    m = rho * d**3
    h = np.full(N, physics["hfact"] * d)
    physics.update(cs0=cs, box=[Lxy, Lxy, 0.0], omega_z=omega, zeta=p["zeta"])
    gas = Particles(g, np.zeros((N, 3)), m, h, np.full(N, GAS, np.int8), np.arange(N))
    cfg = {
        "setup": {"problem": "settling", **p, "H": H, "omega": omega, "rho0": rho0, "z_max": zmax},
        "physics": physics,
    }
    if p["relax_omega_t"] > 0:
        gas = _relaxed(gas, cfg, p["relax_omega_t"] / omega, p["relax_damping"] * omega)
        physics.update(damping=p["relax_damping"] * omega, damping_gas_only=True)
    if p["grain_size_cm"] <= 0:
        return Snapshot(gas, config=cfg)
    physics.update(grain_size_cm=p["grain_size_cm"], grain_density_gcc=p["grain_density_gcc"])
    dust = Particles(  # dust particle N + k on gas particle k, at rest with it
        gas.pos.copy(),
        gas.vel.copy(),
        gas.mass * p["dust_to_gas"],
        gas.h.copy(),
        np.full(N, DUST, np.int8),
        N + gas.ids,
    )
    return Snapshot(
        Particles.concatenate([gas, dust]),
        config=cfg,
        grain_size_cm=p["grain_size_cm"],
        grain_density_gcc=p["grain_density_gcc"],
        t_inject=0.0,
    )


def _relaxed(gas: Particles, cfg: dict, duration: float, damping: float) -> Particles:
    """The gas column evolved for ``duration`` (code time) with every velocity damped at rate ``damping``:
    its hydrostatic equilibrium on the lattice's particles (time and restart data not kept)."""
    from ..simulation import Simulation

    config = {**cfg, "physics": {**cfg["physics"], "damping": damping, "damping_gas_only": False}}
    sim = Simulation(Snapshot(gas, config=config))
    while sim.time < duration * (1 - 1e-12):
        sim.advance(min(sim.timestep(), duration - sim.time))
    p = sim.p
    order = np.argsort(p.ids)  # back in lattice order
    return Particles(
        p.pos[order], p.vel[order], p.mass[order], p.h[order], p.species[order], p.ids[order], p.rho[order]
    )
