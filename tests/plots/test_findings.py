"""`dustsph findings` (issue 24's comparison): the numbers it reads back from the tiny study, whose dust was
made up with known migration and settling (tests/plots/conftest.py, TINY_STUDY: radii times `shrink`, heights
times `settle`, v_z = -z Omega / 3)."""

from __future__ import annotations

import json
import subprocess
import sys

import xarray as xr

from dustsph.analysis.findings import findings, markdown_table
from dustsph.analysis.netcdf import read_netcdf

FLARE = 1.125  # H ~ R^1.125 in the made-up disc (analysis/conftest.make_disc_snapshot)


def test_findings_recover_the_made_up_migration_and_settling(tiny_study, tiny_study_steps):
    data = {size: read_netcdf(path) for size, path in tiny_study.items()}
    rows = {size: findings(ds) for size, ds in data.items()}
    for size, steps in tiny_study_steps.items():
        r = rows[size]
        _, settle, shrink = steps[-1]
        print(size, {k: f"{v:.4g}" if isinstance(v, float) else v for k, v in r.items()})
        assert abs(r["t_end_yr"] - steps[-1][0]) < 1e-6
        moved = r["mean_R_end_au"] / r["mean_R_start_au"]
        if shrink >= 0.9:  # (at 0.7 part of the dust leaves the grid's inner edge)
            assert abs(moved / shrink - 1) < 0.05, (size, moved)
        else:
            assert moved < 0.85, (size, moved)
        # at the profile radius the dust came from R / shrink, where H was shrink^-FLARE times larger; the
        # kernel's smoothing widens the layer (h of the dust ~ its thickness here)
        expect = settle * shrink**-FLARE
        assert abs(r["H_ratio_start"] - 1) < 0.05
        assert expect - 0.02 < r["H_ratio_end"] < expect + 0.15, (size, r["H_ratio_end"], expect)
        assert r["lost_to_star"] == 0.0
        assert 0 < r["outer_fraction_end"] <= r["outer_fraction_start"]
        assert abs(r["eps_mid_start"] / 0.01 - 1) < 0.02
        assert r["eps_mid_end"] > r["eps_mid_start"]  # settled: the midplane ratio rises
    # Fig. 6's slope: only the cells where mu >= 5 within the band count (the others made to spoil it)
    ds = data["100um"].copy(deep=True)
    mu, vg = ds["mu"], ds["vz_garaud"]
    strong = (mu >= 5) & (ds["R"] >= 50) & (ds["R"] <= 250)
    ds["vz_dust"] = xr.where(strong, 2.0 * vg, -100.0 * vg)
    slope = findings(ds)["fig6_slope"]
    assert abs(slope - 2.0) < 1e-9, slope
    # Fig. 7: the column-mean v_R over Takeuchi & Lin's at its radii (the end state), here made half of it
    ds = data["1mm"].copy(deep=True)
    ds["vR_dust_mean"] = 0.5 * ds["vR_dust_TL"]
    got = findings(ds)
    for r in (30, 100, 200):
        assert abs(got[f"drift_over_TL_{r}au"] - 0.5) < 1e-9, (r, got[f"drift_over_TL_{r}au"])
        assert got[f"stokes_{r}au"] > 0
    table = markdown_table(list(rows.values()))
    assert table.count("\n") == len(rows) + 1 and "| 1cm |" in table


def test_findings_command_json(tiny_study):
    out = subprocess.run(
        [sys.executable, "-m", "dustsph.cli", "findings", "--json", *map(str, tiny_study.values())],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    ).stdout
    rows = json.loads(out)
    assert [r["grain"] for r in rows] == ["100um", "1mm", "1cm", "10cm"]  # ordered by grain size


def test_findings_refuses_a_file_without_the_fields(tiny_study, tmp_path):
    ds = read_netcdf(tiny_study["1mm"]).drop_vars(["sigma_dust", "H_dust"])
    bad = tmp_path / "gas_only.nc"
    ds.to_netcdf(bad)
    cmd = [sys.executable, "-m", "dustsph.cli", "findings", str(bad)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "missing sigma_dust, H_dust" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
