"""Reductions: dataset layout and CF attributes, values against the formulas, netCDF round trip, gas-only
snapshots, time axes and injection time, errors, and the `reduce` / `plot` sub-commands. Theory curves too."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import xarray as xr

from dustsph import __version__, units
from dustsph.analysis import theory
from dustsph.analysis.commands import register
from dustsph.analysis.reduce import (
    VARIABLES,
    combine_by_grain_size,
    read_netcdf,
    reduce_snapshots,
    write_netcdf,
)
from dustsph.io import read_snapshot

GRID = dict(nR=24, nz=16, nxy=32, nz_edge=20, nz_vprof=21)
T0_YR = 8000.0


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, disc_snapshot):
    d = tmp_path_factory.mktemp("run_1mm")
    for i, (t, settle) in enumerate([(0.0, 1.0), (400.0, 0.7), (800.0, 0.5)]):
        disc_snapshot(
            d / f"snap_{i:05d}.h5",
            n=2048,
            grain="1mm",
            time=units.yr_to_code(T0_YR + t),
            settle=settle,
            drift=1.0,
            accreted_dust=1e-7 * i,
        )
    return d


@pytest.fixture(scope="module")
def ds(run_dir):
    return reduce_snapshots([run_dir], **GRID)


def test_layout_units_and_attributes(ds, run_dir):
    assert ds.sizes == {"time": 3, "R": 24, "z": 16, "x": 32, "y": 32, "z_edge": 20, "z_vprof": 21}
    expected = {
        "time": "yr",
        "time_since_injection_yr": "yr",
        "R": "au",
        "z": "au",
        "x": "au",
        "y": "au",
        "z_edge": "au",
        "z_vprof": "au",
    }
    for c, u in expected.items():
        assert ds[c].attrs["units"] == u and ds[c].attrs["long_name"]
    for name, (dims, unit, _) in VARIABLES.items():
        assert ds[name].dims == dims
        assert ds[name].attrs["units"] == unit and ds[name].attrs["long_name"]
    assert ds["rho_dust"].attrs["units"] == "g cm-3" and ds["vz_dust"].attrs["units"] == "cm s-1"
    assert ds.attrs["grain_size_cm"] == pytest.approx(0.1)
    assert ds.attrs["grain_label"] == "1mm"
    assert ds.attrs["dustsph_version"] == __version__
    assert ds.attrs["dust_present"] == 1
    assert json.loads(ds.attrs["config"]) == read_snapshot(run_dir / "snap_00002.h5").config
    np.testing.assert_allclose(ds["time"], T0_YR + np.array([0.0, 400.0, 800.0]), rtol=1e-12)
    np.testing.assert_allclose(ds["time_since_injection_yr"], [0.0, 400.0, 800.0], atol=1e-8)
    assert ds["R"].values[0] == pytest.approx(10.0) and ds["R"].values[-1] == pytest.approx(300.0)
    np.testing.assert_allclose(ds["x"], ds["y"])
    # the slices reach beyond the gas kernels, so the gas surface (BF05 Fig. 2 contour) lies inside them
    edge = ds["rho_gas_edgeon"].isel(time=0).values
    border = np.concatenate([edge[0, :], edge[-1, :], edge[:, 0], edge[:, -1]])
    assert np.mean(border < 1.9e-22) > 0.9
    assert ds["rho_gas_edgeon"].max() > 1.9e-22
    assert ds["accreted_mass_dust"].values[2] == pytest.approx(2e-7)


def test_values_follow_the_formulas(ds):
    first = ds.isel(time=0)  # dust exactly on the gas (same h): epsilon = 0.01 wherever there is gas
    gas = first["rho_gas"].values > 0
    np.testing.assert_allclose(first["epsilon"].values[gas], 0.01, rtol=1e-10)
    np.testing.assert_allclose(first["epsilon_mid"].values, 0.01, rtol=1e-10)
    np.testing.assert_allclose(first["sigma_ratio"].values, 0.01, rtol=1e-10)
    assert np.all(np.isnan(first["epsilon"].values[~gas]))
    # mu = rho_g c_s / (Omega s rho_int) (BF05 21), cgs throughout; v_z = -Omega z / mu (BF05 22)
    e = ds.isel(time=-1)
    s_cm, rho_int = ds.attrs["grain_size_cm"], ds.attrs["grain_density_gcc"]
    mu = e["rho_gas"] * e["cs_mid"] / (e["Omega"] * s_cm * rho_int)
    np.testing.assert_allclose(e["mu"], mu.transpose("R", "z"), rtol=1e-10)
    z_cm = e["z"] * units.AU_CM
    ok = e["mu"].values > 0
    vz = (-e["Omega"] * z_cm / e["mu"]).transpose("R", "z").values
    np.testing.assert_allclose(e["vz_garaud"].values[ok], vz[ok], rtol=1e-10)
    # Takeuchi & Lin with the stored midplane Stokes number, eta and measured gas v_R
    v = theory.drift_velocity_takeuchi_lin(e["stokes_mid"], e["eta_TL"], e["v_K"], e["vR_gas_mean"])
    np.testing.assert_allclose(e["vR_dust_TL"], v, rtol=1e-10)
    # a Keplerian synthetic disc: the measured gas rotation is Keplerian, the dust drifts inwards
    np.testing.assert_allclose(e["vphi_gas_mid"], e["v_K"], rtol=0.05)
    assert np.nanmedian(e["vR_dust_mean"]) < 0 and np.all(np.abs(e["vR_gas_mean"]) < 1e-6)
    # the settled dust (heights x 0.5) is thinner than the gas, and falls (v_z opposite to z)
    assert np.all(e["H_dust"] < 0.85 * e["H_gas"])
    vzd = e["vz_dust"].values
    zz = np.broadcast_to(e["z"].values, vzd.shape)
    fin = np.isfinite(vzd) & (np.abs(zz) > 1.0)
    assert np.mean(np.sign(vzd[fin]) == -np.sign(zz[fin])) > 0.95
    # settling raises the midplane dust density at R = 150 au with time (BF05 Fig. 5)
    mid = ds["rho_dust_vprof"].isel(z_vprof=ds.sizes["z_vprof"] // 2).values
    assert mid[0] < mid[1] < mid[2]
    assert ds.attrs["profile_radius_au"] == pytest.approx(150.0)


def test_netcdf_round_trip(ds, tmp_path):
    path = write_netcdf(ds, tmp_path / "sub" / "r.nc")
    assert path.is_file() and not list(path.parent.glob(".*tmp*"))
    back = read_netcdf(path)
    xr.testing.assert_identical(back.drop_attrs(deep=False), ds.drop_attrs(deep=False))
    for k, v in ds.attrs.items():
        assert back.attrs[k] == v
    for name in list(ds.data_vars) + list(ds.coords):
        assert back[name].attrs == ds[name].attrs
    assert back.attrs["source_file"] == str(path)


def test_gas_only_snapshot_reduces_without_nan(tmp_path, disc_snapshot):
    p = disc_snapshot(tmp_path / "snap_00000.h5", n=1024, with_dust=False)
    g = reduce_snapshots([p], **GRID)
    assert g.attrs["dust_present"] == 0 and g.attrs["grain_label"] == "none"
    assert "filled with 0" in g.attrs["dust_fields"]
    for name in (
        "rho_dust",
        "epsilon",
        "vR_dust",
        "vz_dust",
        "sigma_dust",
        "sigma_ratio",
        "epsilon_mid",
        "H_dust",
        "vR_dust_mean",
        "rho_dust_faceon",
        "rho_dust_edgeon",
        "rho_dust_vprof",
        "mu",
        "vz_garaud",
        "vR_dust_TL",
    ):
        assert not np.any(np.isnan(g[name].values)), name
        assert np.all(g[name].values == 0), name
    assert g["rho_gas"].max() > 0
    assert combine_by_grain_size([g]) == {}  # nothing to draw


def test_times_last_injection_time_and_pieces(run_dir, tmp_path, disc_snapshot):
    last = reduce_snapshots([run_dir], times="last", **GRID)
    assert last.sizes["time"] == 1
    assert float(last["time_since_injection_yr"][0]) == pytest.approx(800.0)  # injection: first dust snapshot
    # injection time from the config wins
    p = disc_snapshot(
        tmp_path / "snap_00003.h5", n=1024, time=units.yr_to_code(9000.0), t_inject=units.yr_to_code(8500.0)
    )
    assert float(reduce_snapshots([p], **GRID)["time_since_injection_yr"][0]) == pytest.approx(500.0)
    # one run reduced in pieces is joined back along time
    pieces = [reduce_snapshots([run_dir / f"snap_{i:05d}.h5"], t_inject_yr=T0_YR, **GRID) for i in (2, 0, 1)]
    joined = combine_by_grain_size(pieces)["1mm"]
    np.testing.assert_allclose(joined["time_since_injection_yr"], [0.0, 400.0, 800.0], atol=1e-8)


def test_errors(run_dir, tmp_path, disc_snapshot):
    other = disc_snapshot(tmp_path / "snap_00009.h5", n=512, grain="1cm", time=units.yr_to_code(9500.0))
    with pytest.raises(ValueError, match="different grain sizes"):
        reduce_snapshots([run_dir / "snap_00000.h5", other], **GRID)
    with pytest.raises(ValueError, match="no such"):
        reduce_snapshots([tmp_path / "missing.h5"])
    with pytest.raises(ValueError, match="r_spacing = 'cubic' is not allowed: expected one of log, linear"):
        reduce_snapshots([run_dir], r_spacing="cubic")
    with pytest.raises(ValueError, match="allowed: all, last"):
        reduce_snapshots([run_dir], times="first")
    with pytest.raises(ValueError, match="nR"):
        reduce_snapshots([run_dir], nR=1)
    (tmp_path / "junk.nc").write_text("not netcdf")
    with pytest.raises(ValueError, match="junk.nc"):
        read_netcdf(tmp_path / "junk.nc")


def test_reduce_and_plot_commands(run_dir, tmp_path):
    parser = argparse.ArgumentParser(prog="dustsph")
    register(parser.add_subparsers(dest="command"))
    out = tmp_path / "r.nc"
    args = parser.parse_args(
        [
            "reduce",
            str(run_dir),
            "-o",
            str(out),
            "--nR",
            "16",
            "--nz",
            "12",
            "--nxy",
            "16",
            "--times",
            "last",
            "--r-spacing",
            "linear",
        ]
    )
    assert args.func(args) == 0
    r = read_netcdf(out)
    assert r.sizes["time"] == 1 and r.sizes["R"] == 16 and r.attrs["R_spacing"] == "linear"
    args = parser.parse_args(["plot", str(out), "--outdir", str(tmp_path / "figs"), "--figures", "4"])
    assert args.func(args) == 0
    assert (tmp_path / "figs" / "fig4_dust_to_gas.png").is_file()
    assert (tmp_path / "figs" / "fig4_dust_to_gas.pdf").is_file()
    args = parser.parse_args(["plot", str(out), "--outdir", str(tmp_path), "--figures", "9"])
    with pytest.raises(ValueError, match="allowed: 1, 2"):
        args.func(args)
    with pytest.raises(SystemExit):
        parser.parse_args(["reduce", str(run_dir)])  # -o is required


def test_reduction_uses_the_kernel_of_the_run(tmp_path):
    """A run made with kernel = M6 is reduced with M6 (support 3h): its face-on slice is the M6 interpolation
    of its particles, not the M4 one."""
    from dustsph import setups
    from dustsph.analysis.interpolate import slice_map
    from dustsph.driver import run
    from dustsph.io import write_snapshot

    snap = setups.make(
        "disc",
        ["N_gas=1500", "R_in_au=20", "r_acc_au=15", "H_over_R=0.1", "kernel=M6", "hfact=1.0", "seed=5"],
    )
    ic = write_snapshot(tmp_path / "ic.h5", snap)
    final = run(
        ic, tmp_path / "run", duration=units.yr_to_code(20.0), dt_out=units.yr_to_code(20.0), echo=False
    )
    r = reduce_snapshots([final], nR=12, nz=9, nxy=24, nz_edge=10, nz_vprof=11, times="last")
    assert r.attrs["kernel"] == "M6" and "M6" in r.attrs["interpolation"]
    s = read_snapshot(final)
    p = s.particles
    x = units.au_to_code(r["x"].values)
    for kernel, equal in (("M6", True), ("M4", False)):
        ref = units.code_to_gcc(slice_map(p.pos, p.h, p.mass, x, x, "xy", 0.0, kernel=kernel))
        got = r["rho_gas_faceon"].isel(time=0).values
        close = np.allclose(got, ref, rtol=1e-10, atol=1e-10 * ref.max())
        assert close == equal, kernel


# ------------------------------------------------------------------------------------------------------------
# theory
# ------------------------------------------------------------------------------------------------------------
def test_takeuchi_lin_limits_and_peak():
    eta, vk = 0.01, 1.0
    assert theory.drift_velocity_takeuchi_lin(1.0, eta, vk) == pytest.approx(-eta * vk / 2)  # St = 1
    assert theory.drift_velocity_takeuchi_lin(0.0, eta, vk, v_r_gas=-3e-4) == pytest.approx(-3e-4)
    assert abs(theory.drift_velocity_takeuchi_lin(1e6, eta, vk)) < 1e-7
    st = np.geomspace(1e-3, 1e3, 2001)
    assert st[np.argmin(theory.drift_velocity_takeuchi_lin(st, eta, vk))] == pytest.approx(1.0, rel=0.01)
    # BF05 disc: Sigma ∝ R^-1.5, c_s ∝ R^-3/8 -> TL exponents rho_mid ∝ R^-2.625, T ∝ R^-0.75
    p_tl, q_tl = theory.tl_exponents(1.5, 0.375)
    assert (p_tl, q_tl) == (pytest.approx(-2.625), pytest.approx(-0.75))
    assert theory.eta_takeuchi_lin(0.05, p_tl, q_tl) == pytest.approx(0.05**2 * 3.375)


def test_gas_rotation_is_radial_hydrostatic_balance():
    # midplane of a vertically isothermal disc: v_phi^2 / R = G M / R^2 + (1/rho) dP/dR, P = c_s^2 rho
    p_tl, q_tl = theory.tl_exponents(1.5, 0.375)
    R = np.array([0.5, 1.0, 2.0])
    dlnR = 1e-5

    def lnP(r):
        cs = 0.05 * r**-0.375
        return np.log(cs**2 * r**p_tl)

    dPdR_over_rho = 0.05**2 * R ** (-0.75) * (lnP(R * (1 + dlnR)) - lnP(R * (1 - dlnR))) / (2 * dlnR) / R
    v_exact = np.sqrt(R * (1.0 / R**2 + dPdR_over_rho))
    hr = 0.05 * R**-0.375 / theory.keplerian_velocity(R)
    np.testing.assert_allclose(
        theory.gas_rotation_velocity(theory.keplerian_velocity(R), hr, p_tl, q_tl), v_exact, rtol=1e-8
    )


def test_mu_and_garaud():
    omega, cs, rho, s, rint = 2.0, 0.05, 1e-3, 1e-4, 0.5
    ts = theory.stopping_time_epstein(rho, cs, s, rint)
    assert ts == pytest.approx(s * rint / (cs * rho))
    mu = theory.mu_parameter(rho, cs, omega, s, rint)
    assert mu == pytest.approx(1.0 / (omega * ts))
    assert theory.garaud_vz(0.1, omega, mu) == pytest.approx(-(omega**2) * ts * 0.1)
    assert np.isnan(theory.garaud_vz(0.1, omega, 0.0))
