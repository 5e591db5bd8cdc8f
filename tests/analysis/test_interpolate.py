"""SPH kernel interpolation: exactness against brute force, an analytic disc, mass conservation, determinism.

Tolerances (named per quantity):
- ring quadrature against a 4096-point phi average: 1e-6 relative;
- column kernel against a fine z integral of the 3D field: 1e-4 relative;
- analytic disc, azimuthal average of rho where resolved (h < H/2, |z| < 1.5 H, 4 h from the edges): 3 %;
- analytic disc, Sigma(R) where resolved: 1 %; rms height against sqrt(H^2 + 0.3 h^2) (M4 variance): 3 %;
- column integral of the gridded fields against the particle mass: 1 %.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from dustsph.analysis import interpolate as I

RING_RTOL = 1e-6
COLUMN_RTOL = 1e-4
DISC_RHO_TOL = 0.03
DISC_SIGMA_TOL = 0.01
DISC_HRMS_TOL = 0.03
MASS_TOL = 0.01


@pytest.fixture(scope="module")
def blob():
    rng = np.random.default_rng(42)
    n = 400
    pos = rng.normal(size=(n, 3))
    h = rng.uniform(0.2, 0.6, n)
    m = rng.uniform(0.5, 1.5, n)
    return pos, h, m


@pytest.fixture(scope="module")
def disc(analytic_disc):
    return analytic_disc(2**16, seed=7)


KERNELS = ["M4", "M6"]


@pytest.mark.parametrize("kernel", KERNELS)
def test_ring_average_matches_brute_force_phi_average(blob, kernel):
    pos, h, m = blob
    R = np.array([0.0, 0.05, 0.4, 1.1, 2.5])
    z = np.array([-0.7, 0.0, 0.3])
    w = np.stack([m, m * pos[:, 0]], axis=1)
    got = I.azimuthal_average(pos, h, w, R, z, kernel=kernel)
    assert got.shape == (5, 3, 2)
    phi = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    for i, r in enumerate(R):
        for j, zz in enumerate(z):
            pts = np.stack([r * np.cos(phi), r * np.sin(phi), np.full_like(phi, zz)], axis=1)
            ref = I.interpolate_points(pos, h, w, pts, kernel=kernel).mean(axis=0)
            np.testing.assert_allclose(got[i, j], ref, rtol=RING_RTOL, atol=1e-12 * abs(ref[0]))


def test_points_match_direct_sum(blob):
    pos, h, m = blob
    pts = np.array([[0.1, -0.2, 0.3], [1.5, 0.0, -0.4], [5.0, 5.0, 5.0]])
    d = np.linalg.norm(pts[:, None, :] - pos[None], axis=2)
    q = d / h[None]
    w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
    ref = (m[None] * w / (np.pi * h[None] ** 3)).sum(axis=1)
    np.testing.assert_allclose(I.interpolate_points(pos, h, m, pts), ref, rtol=1e-12, atol=1e-300)
    assert I.interpolate_points(pos, h, m, pts)[2] == 0.0
    # the quintic M6 (support 3h), written out: W = ((3-q)^5 - 6 (2-q)^5 + 15 (1-q)^5) / (120 pi h^3)
    t = [np.clip(k - q, 0, None) ** 5 for k in (3.0, 2.0, 1.0)]
    ref6 = (m[None] * (t[0] - 6 * t[1] + 15 * t[2]) / (120 * np.pi * h[None] ** 3)).sum(axis=1)
    np.testing.assert_allclose(
        I.interpolate_points(pos, h, m, pts, kernel="M6"), ref6, rtol=1e-12, atol=1e-300
    )
    assert (d < 3 * h[None]).sum() > (d < 2 * h[None]).sum()  # the wider support is exercised


@pytest.mark.parametrize("kernel", KERNELS)
def test_column_kernel_is_the_z_integral_of_the_3d_field(blob, kernel):
    pos, h, m = blob
    R = np.linspace(0.0, 3.0, 13)
    col, colz2 = I.azimuthal_column(pos, h, m, R, kernel=kernel)
    zf = np.linspace(-6.0, 6.0, 6001)
    rho = I.azimuthal_average(pos, h, m, R, zf, kernel=kernel)
    np.testing.assert_allclose(col, np.trapezoid(rho, zf, axis=1), rtol=COLUMN_RTOL)
    np.testing.assert_allclose(colz2, np.trapezoid(rho * zf**2, zf, axis=1), rtol=COLUMN_RTOL)
    # the dimensionless column kernel integrates to the 3D kernel's normalisation (int W d^3r = 1)
    q = np.linspace(0, 3, 30001)
    assert np.trapezoid(I.column_kernel(q, kernel) * 2 * np.pi * q, q) == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("kernel", KERNELS)
def test_slice_and_column_maps(blob, kernel):
    pos, h, m = blob
    x = np.linspace(-3, 3, 31)
    y = np.linspace(-2.5, 2.5, 27)
    s = I.slice_map(pos, h, m, x, y, "xy", offset=0.2, kernel=kernel)
    X, Y = np.meshgrid(x, y, indexing="ij")
    ref = I.interpolate_points(
        pos, h, m, np.stack([X.ravel(), Y.ravel(), np.full(X.size, 0.2)], 1), kernel=kernel
    )
    np.testing.assert_allclose(s, ref.reshape(X.shape), rtol=1e-12, atol=1e-14)
    e = I.slice_map(pos, h, m, x, y, "xz", offset=-0.1, kernel=kernel)  # edge-on: (x, z) at y = -0.1
    ref = I.interpolate_points(
        pos, h, m, np.stack([X.ravel(), np.full(X.size, -0.1), Y.ravel()], 1), kernel=kernel
    )
    np.testing.assert_allclose(e, ref.reshape(X.shape), rtol=1e-12, atol=1e-14)
    c = I.column_map(pos, h, m, x, y, "xy", kernel=kernel)
    zf = np.linspace(-6, 6, 401)
    stack = np.stack([I.slice_map(pos, h, m, x, y, "xy", offset=zz, kernel=kernel) for zz in zf])
    np.testing.assert_allclose(c, np.trapezoid(stack, zf, axis=0), rtol=COLUMN_RTOL, atol=1e-6 * c.max())


def test_analytic_disc_azimuthal_average_within_3_percent(disc):
    R = np.linspace(0.4, 2.1, 60)
    z = np.linspace(-0.5, 0.5, 61)
    got = I.azimuthal_average(disc.pos, disc.h, disc.m, R, z)
    RR, ZZ = np.meshgrid(R, z, indexing="ij")
    H = disc.H(RR)
    hm = disc.h_mid(RR)
    resolved = (
        (RR > disc.R_in + 4 * hm) & (RR < disc.R_out - 4 * hm) & (np.abs(ZZ) < 1.5 * H) & (hm < 0.5 * H)
    )
    assert resolved.sum() > 500
    err = np.abs(got[resolved] / disc.rho(RR, ZZ)[resolved] - 1.0)
    assert err.max() < DISC_RHO_TOL, f"max relative error {err.max():.4f}"


def test_analytic_disc_surface_density_and_height(disc):
    R = np.linspace(0.4, 2.1, 60)
    col, colz2 = I.azimuthal_column(disc.pos, disc.h, disc.m, R)
    hm = disc.h_mid(R)
    ok = (R > disc.R_in + 4 * hm) & (R < disc.R_out - 4 * hm)
    assert ok.sum() > 30
    np.testing.assert_allclose(col[ok], disc.sigma(R[ok]), rtol=DISC_SIGMA_TOL)
    hrms = np.sqrt(colz2[ok] / col[ok])
    np.testing.assert_allclose(hrms, np.sqrt(disc.H(R[ok]) ** 2 + 0.3 * hm[ok] ** 2), rtol=DISC_HRMS_TOL)


def test_grid_column_integral_recovers_particle_mass(disc):
    mass = disc.m.sum()
    Rf = np.linspace(0.0, 2.4, 400)
    col, _ = I.azimuthal_column(disc.pos, disc.h, disc.m, Rf)
    assert np.trapezoid(2 * np.pi * Rf * col, Rf) == pytest.approx(mass, rel=MASS_TOL)
    R = np.linspace(0.0, 2.4, 100)  # spacing ~ h: fine enough for the integral
    z = np.linspace(-1.0, 1.0, 101)
    rho = I.azimuthal_average(disc.pos, disc.h, disc.m, R, z)
    assert np.trapezoid(np.trapezoid(rho, z, axis=1) * 2 * np.pi * R, R) == pytest.approx(mass, rel=MASS_TOL)


def test_results_do_not_depend_on_thread_count(blob):
    pos, h, m = blob
    R = np.linspace(0, 3, 17)
    z = np.linspace(-2, 2, 9)
    x = np.linspace(-3, 3, 21)
    nmax = numba.get_num_threads()
    outs = []
    try:
        for nt in sorted({1, nmax}):
            numba.set_num_threads(nt)
            outs.append(
                (
                    I.azimuthal_average(pos, h, m, R, z),
                    I.azimuthal_column(pos, h, m, R)[0],
                    I.slice_map(pos, h, m, x, x),
                    I.column_map(pos, h, m, x, x, "xz"),
                )
            )
    finally:
        numba.set_num_threads(nmax)
    for a, b in zip(outs[0], outs[-1], strict=True):
        assert np.array_equal(a, b)


def test_input_errors(blob):
    pos, h, m = blob
    with pytest.raises(ValueError, match="shape"):
        I.azimuthal_average(pos[:, :2], h, m, [1.0], [0.0])
    with pytest.raises(ValueError, match="increasing"):
        I.azimuthal_average(pos, h, m, [1.0, 0.5], [0.0])
    with pytest.raises(ValueError, match="positive"):
        I.slice_map(pos, -h, m, [0.0], [0.0])
    with pytest.raises(ValueError, match="allowed"):
        I.slice_map(pos, h, m, [0.0], [0.0], axes="xx")
    with pytest.raises(ValueError, match="allowed: azimuthal"):
        I.get_interpolator("splash")
    with pytest.raises(ValueError, match="kernel 'M5' unknown; allowed: M4, M6"):
        I.slice_map(pos, h, m, [0.0], [0.0], kernel="M5")
    assert I.get_interpolator("slice") is I.slice_map
    # no particles: zeros, no crash
    empty = I.azimuthal_average(np.zeros((0, 3)), np.zeros(0), np.zeros(0), [1.0], [0.0])
    assert empty.shape == (1, 1) and empty[0, 0] == 0.0
