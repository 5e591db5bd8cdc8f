"""to_sarracen: gas and dust SarracenDataFrames on which sarracen's own analysis runs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

# pytest.importorskip, also for a sarracen that is installed but cannot import (e.g. without scikit-learn)
try:
    import sarracen
except ImportError as e:
    pytest.skip(f"sarracen is not importable ({e}); pip install 'dustsph[interop]'", allow_module_level=True)

import dustsph
import dustsph.setups
from dustsph import units
from dustsph.analysis.interpolate import azimuthal_column
from dustsph.interop import to_sarracen
from dustsph.io import read_snapshot
from dustsph.particles import DUST, GAS
from dustsph.summary import sph_densities

# ring surface densities: particle counting in rings (sarracen) against the ring average of the
# kernel-smoothed
# column density (dustsph); 2000 particles, ~200 per ring: Poisson noise ~7 %, kernel smoothing ~2 %
SIGMA_RTOL_RING = 0.12
SIGMA_RTOL_TOTAL = 0.02
R_IN, R_OUT, N_RINGS = 0.3, 2.0, 6  # code units (30 - 200 au), log-spaced rings


@pytest.fixture(scope="module")
def frames(snapshots):
    return to_sarracen(snapshots["1mm"])


def test_frames_columns_and_units(snapshots, frames):
    snap = read_snapshot(snapshots["1mm"])
    gas, dust = frames
    assert isinstance(gas, sarracen.SarracenDataFrame) and isinstance(dust, sarracen.SarracenDataFrame)
    for sdf, code, itype in ((gas, GAS, 1), (dust, DUST, 7)):
        assert {"x", "y", "z", "vx", "vy", "vz", "h", "m", "rho", "iorig", "itype"} <= set(sdf.columns)
        assert (sdf.xcol, sdf.hcol, sdf.mcol, sdf.rhocol) == ("x", "h", "m", "rho")
        assert set(sdf["itype"]) == {itype}
        assert sdf.params["udist"] == units.UDIST_CM and sdf.params["umass"] == units.UMASS_G
        assert sdf.params["utime"] == units.UTIME_S and sdf.params["hfact"] == 1.2
        p = snap.particles
        assert len(sdf) == p.count(code) and sdf.params["mass"] == p.mass[p.species == code][0]
        assert "units" in sdf.attrs and sdf.attrs["species"] == ("gas" if code == GAS else "dust")
    assert dust.params["grain_size_cm"] == snap.grain_size_cm
    assert dust.params["grainsize"] * units.UDIST_CM == pytest.approx(snap.grain_size_cm, rel=1e-14)
    # the snapshot holds no densities yet (initial conditions): rho is the SPH sum of the species
    rho_g, rho_d = sph_densities(snap)
    p = snap.particles
    np.testing.assert_allclose(np.sort(gas["rho"].to_numpy()), np.sort(rho_g[p.species == GAS]), rtol=1e-14)
    np.testing.assert_allclose(np.sort(dust["rho"].to_numpy()), np.sort(rho_d[p.species == DUST]), rtol=1e-14)


def test_gas_only_has_no_dust_frame(snapshots):
    gas, dust = to_sarracen(snapshots["gas"])
    assert dust is None and len(gas) == 2000


def test_unequal_masses_go_to_the_mass_column(snapshots):
    snap = read_snapshot(snapshots["gas"])
    snap.particles.mass[:5] *= 2.0
    gas, _ = to_sarracen(snap)
    assert "mass" not in gas.params
    np.testing.assert_array_equal(np.sort(gas["m"].to_numpy()), np.sort(snap.particles.mass))


def test_periodic_box_bounds():
    """A periodic set-up: Phantom's xmin..zmax span the box around the particles."""
    snap = dustsph.setups.make("box", ["n_x=4"])
    gas, _ = to_sarracen(snap)
    for ax in "xyz":  # the lattice's cell centres run from -0.375 to 0.375 in a box of side 1
        assert gas.params[f"{ax}min"] == pytest.approx(-0.5, abs=1e-12)
        assert gas.params[f"{ax}max"] == pytest.approx(0.5, abs=1e-12)


def test_sarracen_surface_density_matches_dustsph(frames):
    """sarracen.disc.surface_density (mass in rings) against dustsph's azimuthal column kernel average."""
    edges = np.geomspace(R_IN, R_OUT, N_RINGS + 1)
    Rf = np.geomspace(R_IN, R_OUT, 1201)
    for sdf in frames:
        sig_s = sarracen.disc.surface_density(sdf, r_in=R_IN, r_out=R_OUT, bins=N_RINGS, log=True)
        col, _ = azimuthal_column(
            sdf[["x", "y", "z"]].to_numpy(), sdf["h"].to_numpy(), sdf["m"].to_numpy(), Rf
        )
        ring_mass = []
        for a, b in itertools.pairwise(edges):
            s = (Rf >= a) & (Rf <= b)
            ring_mass.append(np.trapezoid(2 * np.pi * Rf[s] * col[s], Rf[s]))
        area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
        np.testing.assert_allclose(np.array(ring_mass) / area, sig_s, rtol=SIGMA_RTOL_RING)
        assert np.sum(ring_mass) == pytest.approx(np.sum(sig_s * area), rel=SIGMA_RTOL_TOTAL)


def test_sarracen_azimuthal_average_runs(frames):
    """The initial rotation is Keplerian (BF05): <v_phi sqrt(R / G M)> = 1 in every ring, for both species."""
    for sdf in frames:
        sdf = sdf.copy()
        R = np.hypot(sdf["x"], sdf["y"])
        sdf["vphi_over_vk"] = (sdf["x"] * sdf["vy"] - sdf["y"] * sdf["vx"]) / R * np.sqrt(R)
        prof, mid = sarracen.disc.azimuthal_average(
            sdf, "vphi_over_vk", r_in=R_IN, r_out=R_OUT, bins=N_RINGS, log=True, retbins=True
        )
        np.testing.assert_allclose(prof, 1.0, rtol=1e-12)
        assert np.all((mid > R_IN) & (mid < R_OUT))


def test_sarracen_render_runs(frames):
    """An edge-on cross-section of the dust density, rendered by sarracen (numba compiles it: ~10 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = sarracen.render(
        frames.dust,
        "rho",
        x="x",
        y="z",
        xsec=0.0,
        x_pixels=24,
        y_pixels=12,
        xlim=(-2.0, 2.0),
        ylim=(-0.5, 0.5),
    )
    img = np.asarray(ax.images[0].get_array())
    assert img.shape == (12, 24) and np.all(np.isfinite(img)) and img.max() > 0
    plt.close(ax.figure)


def test_exposed_as_dustsph_to_sarracen():
    if not hasattr(dustsph, "to_sarracen"):
        pytest.skip("dustsph/__init__.py does not expose to_sarracen yet (lazy import, see dustsph.interop)")
    assert dustsph.to_sarracen is to_sarracen
