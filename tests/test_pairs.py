"""The pair functions against the two one-sided evaluations of their pair (as SWIFT's testSymmetry): the hydro
pair forces are equal and opposite (m_i c_ij = m_j c_ji, the same signal term), the drag coefficient
c_ij / m_j and the drag weight are symmetric; on random pairs of each species combination, both kernels, with
and without grad-h terms. Tolerance: round-off (1e-14 relative)."""

import numpy as np
import pytest

from dustsph.drag import drag_pair, drag_pair_shape, drag_pair_weight
from dustsph.forces import hydro_pair
from dustsph.kernel import kernel_code, kernel_fk
from dustsph.particles import DUST, GAS

RTOL = 1e-14


def _pair(rng, si, sj):
    """Two particles of species si, sj with random state (code units), closer than both M4 supports (2h)."""
    h = rng.uniform(0.5, 1.0, 2)
    u = rng.normal(size=3)
    pos = np.stack([np.zeros(3), -u / np.linalg.norm(u) * rng.uniform(0.05, 1.9) * h.min()])
    vel = rng.normal(size=(2, 3))
    arrays = {
        "vel": vel,
        "mass": rng.uniform(0.5, 2.0, 2),
        "h": h,
        "species": np.array([si, sj], np.int8),
        "rho_own": rng.uniform(0.5, 2.0, 2),
        "pres": np.where(np.array([si, sj]) == GAS, rng.uniform(0.1, 1, 2), 0.0),
        "cs": rng.uniform(0.5, 1.5, 2),
        "theta": rng.uniform(0.9, 1.0, 2),
        "omega": rng.uniform(0.8, 1.2, 2),
        "fsw": rng.uniform(0.0, 1.0, 2),
    }
    d = pos[0] - pos[1]
    return d, float(d @ d), arrays


def _hydro(i, j, d, r2, a, kk, gradh):
    r = np.sqrt(r2)
    return hydro_pair(
        i,
        j,
        d[0],
        d[1],
        d[2],
        r2,
        kernel_fk(r, a["h"][i], kk),
        kernel_fk(r, a["h"][j], kk),
        a["vel"],
        a["mass"],
        a["h"],
        a["species"],
        a["rho_own"],
        a["pres"],
        a["cs"],
        a["theta"],
        0.7,
        0.1,
        1.5,
        True,
        gradh,
        a["omega"],
        a["fsw"],
        False,
        0.0,
        np.zeros((1, 9)),
    )


@pytest.mark.parametrize("kernel", ["M4", "M6"])
@pytest.mark.parametrize("gradh", [False, True])
@pytest.mark.parametrize("species", [(GAS, GAS), (GAS, DUST)])
def test_hydro_pair_forces_are_equal_and_opposite(kernel, gradh, species):
    rng = np.random.default_rng(5)
    kk = kernel_code(kernel)
    approaching = 0
    for _ in range(200):
        d, r2, a = _pair(rng, *species)
        cij, sij = _hydro(0, 1, d, r2, a, kk, gradh)
        cji, sji = _hydro(1, 0, -d, r2, a, kk, gradh)
        assert cij != 0.0
        m = a["mass"]
        assert m[0] * cij == pytest.approx(m[1] * cji, rel=RTOL, abs=0)  # F_ij = m_i c_ij r_ij = -F_ji
        assert sij == sji
        approaching += sij > 0
    if species == (GAS, GAS):
        assert approaching > 20  # the viscous signal term was exercised
    else:
        assert approaching == 0  # no viscosity between gas and dust


@pytest.mark.parametrize("kernel", ["M4", "M6"])
@pytest.mark.parametrize("kind", [0, 1])  # double hump, W
@pytest.mark.parametrize("mode", [0, 1, 2])  # physical, constant K, constant t_s
def test_drag_pair_coefficients_are_symmetric(kernel, kind, mode):
    rng = np.random.default_rng(11)
    kk = kernel_code(kernel)
    for _ in range(200):
        d, r2, a = _pair(rng, DUST, GAS)
        r = np.sqrt(r2)
        # s, rho_int, lam_rho chosen so that the physical mode visits Epstein and the Stokes regimes
        s, rho_int, lam_rho = rng.choice([1e-3, 1.0, 30.0]), 1.0, 0.5
        hi, hj = a["h"]
        args = (a["vel"], a["mass"], a["species"], a["rho_own"], a["cs"], mode, s, rho_int, lam_rho, 1.3, 0.4)
        dbar, den = drag_pair_shape(r, r2, hi, hj, kind, kk)
        assert (dbar, den) == drag_pair_shape(r, r2, hj, hi, kind, kk)
        cij, rij = drag_pair(0, 1, r2, dbar, den, *args)
        cji, rji = drag_pair(1, 0, r2, dbar, den, *args)
        assert cij > 0 and rij == rji and (rij >= 0) == (mode == 0)
        assert cij / a["mass"][1] == pytest.approx(cji / a["mass"][0], rel=RTOL, abs=0)
        assert drag_pair_weight(1.0, r, r2, hi, hj, kind, kk) == drag_pair_weight(
            1.0, r, r2, hj, hi, kind, kk
        )
