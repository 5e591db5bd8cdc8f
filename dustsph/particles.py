"""The particle state: one struct of arrays for all species (as Phantom's iphase).

Species codes: GAS = 0, DUST = 1. The neighbour structure and the number density that sets h cover
all species together (BF05 eq. 9). Arrays are float64 (ids int64, species int8), C-contiguous.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GAS = 0
DUST = 1
SPECIES_NAMES = {GAS: "gas", DUST: "dust"}


@dataclass
class Particles:
    """Particle arrays in code units.

    Attributes
    ----------
    pos, vel : (N, 3) float64
    mass, h : (N,) float64
    species : (N,) int8, GAS or DUST
    ids : (N,) int64, stable across a run
    rho : (N,) float64, density of the particle's own species at its position (BF05 eq. 8)
    """

    pos: np.ndarray
    vel: np.ndarray
    mass: np.ndarray
    h: np.ndarray
    species: np.ndarray
    ids: np.ndarray
    rho: np.ndarray = field(default=None)

    def __post_init__(self):
        n = len(self.mass)
        self.pos = np.ascontiguousarray(self.pos, dtype=np.float64).reshape(n, 3)
        self.vel = np.ascontiguousarray(self.vel, dtype=np.float64).reshape(n, 3)
        self.mass = np.ascontiguousarray(self.mass, dtype=np.float64)
        self.h = np.ascontiguousarray(self.h, dtype=np.float64)
        self.species = np.ascontiguousarray(self.species, dtype=np.int8)
        self.ids = np.ascontiguousarray(self.ids, dtype=np.int64)
        self.rho = np.zeros(n) if self.rho is None else np.ascontiguousarray(self.rho, dtype=np.float64)
        for name in ("vel", "mass", "h", "species", "ids", "rho"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"particle array {name!r} has length {len(getattr(self, name))}, expected {n}"
                )

    @property
    def n(self) -> int:
        return len(self.mass)

    def count(self, species: int) -> int:
        return int(np.count_nonzero(self.species == species))

    def select(self, keep: np.ndarray) -> "Particles":
        """A new Particles with the rows where ``keep`` (bool mask or index array) holds."""
        return Particles(
            self.pos[keep],
            self.vel[keep],
            self.mass[keep],
            self.h[keep],
            self.species[keep],
            self.ids[keep],
            self.rho[keep],
        )

    def copy(self) -> "Particles":
        return self.select(np.arange(self.n))

    @staticmethod
    def concatenate(parts: list["Particles"]) -> "Particles":
        return Particles(
            *(
                np.concatenate([getattr(p, a) for p in parts])
                for a in ("pos", "vel", "mass", "h", "species", "ids", "rho")
            )
        )

    def validate(self) -> None:
        """Raise ValueError if masses or h are not positive or any value is not finite."""
        for name in ("pos", "vel", "mass", "h"):
            arr = getattr(self, name)
            if not np.all(np.isfinite(arr)):
                bad = int(np.argmax(~np.isfinite(arr).reshape(len(arr), -1).all(axis=1)))
                raise ValueError(f"particle {int(self.ids[bad])}: {name} is not finite ({arr[bad]})")
        if np.any(self.mass <= 0):
            i = int(np.argmin(self.mass))
            raise ValueError(f"particle {int(self.ids[i])}: mass {float(self.mass[i])!r} must be > 0")
        if np.any(self.h <= 0):
            i = int(np.argmin(self.h))
            raise ValueError(
                f"particle {int(self.ids[i])}: smoothing_length {float(self.h[i])!r} must be > 0"
            )
        if not np.all(np.isin(self.species, list(SPECIES_NAMES))):
            raise ValueError(
                f"unknown species codes {sorted(set(self.species.tolist()) - set(SPECIES_NAMES))}"
            )
