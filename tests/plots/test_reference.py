"""Reference sets (issue 24): curated from a study's results, complete and verifiable, redrawn by
`dustsph plot` from the set alone; and every set kept in git (results/reference/*/) passes the same checks."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.image import imread

from dustsph import reference
from dustsph.analysis.reduce import read_netcdf, write_netcdf
from dustsph.plots.figures import FIGURES

REPO = Path(__file__).resolve().parents[2]
SETS = sorted(p for p in (REPO / "results" / "reference").glob("*") if (p / "provenance.json").is_file())


def _fake_results(root: Path, tiny_study: dict) -> Path:
    """A study's results folder: the tiny study's reductions (100 um with six times), a summary, a config."""
    res = root / "results"
    (res / "reduce").mkdir(parents=True)
    for size, path in tiny_study.items():
        ds = read_netcdf(path)
        if size == "100um":  # more output times than the figures read: three of them are thinned
            later = ds.assign_coords(
                time=ds["time"] + 1200.0, time_since_injection_yr=ds["time_since_injection_yr"] + 1200.0
            )
            ds = xr.concat(
                [ds, later],
                dim="time",
                data_vars="minimal",
                coords="minimal",
                compat="override",
                combine_attrs="override",
            )
        ds.attrs.pop("source_file", None)
        write_netcdf(ds, res / "reduce" / f"{size}.nc")
    (res / "summary").mkdir()
    (res / "summary" / "run_summary.txt").write_text("grain size ...\n")
    (res / "summary" / "run_summary.json").write_text("[]\n")
    (res / "config").mkdir()
    (res / "config" / "study.yaml").write_text("results: results\n")
    return res


def _redraw_matches(ref: Path, tmp_path: Path) -> None:
    """`dustsph plot reduced/*.nc` redraws every figure of the set, pixel for pixel."""
    out = tmp_path / "redrawn"
    cmd = [sys.executable, "-m", "dustsph.cli", "plot", *map(str, sorted((ref / "reduced").glob("*.nc")))]
    subprocess.run(cmd + ["--outdir", str(out)], check=True, capture_output=True, timeout=600)
    for name, _ in FIGURES.values():
        a, b = imread(ref / "figures" / f"{name}.png"), imread(out / f"{name}.png")
        assert a.shape == b.shape and np.array_equal(a, b), name


@pytest.fixture(scope="module")
def curated(tiny_study, tmp_path_factory):
    root = tmp_path_factory.mktemp("reference")
    res = _fake_results(root, tiny_study)
    return res, reference.curate(res, root / "reference" / "tiny", command="make it so")


def test_set_complete_thinned_and_redrawn(curated, tmp_path):
    res, ref = curated
    prov = reference.check(ref)
    assert prov["command"] == "make it so"
    assert {f"figures/{n}.png" for n, _ in FIGURES.values()} <= set(prov["files"])
    assert {"summary/run_summary.txt", "summary/run_summary.json", "config/study.yaml", "README.md"} <= set(
        prov["files"]
    )
    full, thin = read_netcdf(res / "reduce" / "100um.nc"), read_netcdf(ref / "reduced" / "100um.nc")
    np.testing.assert_allclose(
        prov["reductions"]["100um"]["fields_kept_at_yr"], [0.0, 400.0, 2000.0], atol=1e-6
    )
    assert thin.sizes["time"] == full.sizes["time"] == 6
    for k in range(6):
        kept = k in (0, 1, 5)
        assert np.isfinite(thin["rho_dust"].isel(time=k).values).any() == kept
        np.testing.assert_allclose(
            thin["rho_dust_vprof"].isel(time=k), full["rho_dust_vprof"].isel(time=k), 1e-6
        )
        np.testing.assert_allclose(thin["sigma_dust"].isel(time=k), full["sigma_dust"].isel(time=k), 1e-6)
        if kept:
            np.testing.assert_allclose(thin["rho_dust"].isel(time=k), full["rho_dust"].isel(time=k), 1e-6)
    assert prov["reductions"]["100um"]["source_sha256"] == reference._sha256(res / "reduce" / "100um.nc")
    _redraw_matches(ref, tmp_path)


def test_check_finds_a_changed_or_missing_file(curated, tmp_path):
    _, ref = curated
    copy = tmp_path / "copy"
    shutil.copytree(ref, copy)
    with open(copy / "summary" / "run_summary.txt", "a") as f:
        f.write("edited\n")
    with pytest.raises(ValueError, match="run_summary.txt: SHA-256 differs"):
        reference.check(copy)
    (copy / "figures" / "fig3_mu_contours.png").unlink()
    prov = json.loads((copy / "provenance.json").read_text())
    del prov["files"]["summary/run_summary.txt"]
    (copy / "provenance.json").write_text(json.dumps(prov))
    with pytest.raises(ValueError, match="fig3_mu_contours.png: listed in provenance.json but missing"):
        reference.check(copy)


def test_too_large_or_incomplete_leaves_the_old_set(curated, tmp_path):
    res, ref = curated
    before = (ref / "provenance.json").read_text()
    with pytest.raises(ValueError, match=r"MB, more than the 0.001 MB allowed"):
        reference.curate(res, ref, max_mb=0.001)
    assert (ref / "provenance.json").read_text() == before
    assert not list(ref.parent.glob(".tiny.*"))  # no temporary folder left
    partial = tmp_path / "partial"
    shutil.copytree(res, partial)
    (partial / "summary" / "run_summary.json").unlink()
    with pytest.raises(ValueError, match="run_summary.json: missing; run the whole study first"):
        reference.curate(partial, tmp_path / "ref")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "dustsph.cli",
            "reference",
            str(tmp_path / "empty"),
            "-o",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "no reductions" in r.stderr


@pytest.mark.parametrize("ref", SETS, ids=[p.name for p in SETS])
def test_sets_in_git_complete_and_redrawn(ref, tmp_path):
    reference.check(ref)
    _redraw_matches(ref, tmp_path)
