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


def _per_size_results(root: Path, tiny_study: dict, sizes) -> Path:
    """A results folder as the workflow leaves it part-way: the reductions and per-size summaries of
    ``sizes``, the relaxed gas, a configuration naming all four sizes of the tiny study, no summary table."""
    from dustsph.summary import run_summary

    res = root / "results"
    for size in sizes:
        (res / "reduce").mkdir(parents=True, exist_ok=True)
        shutil.copy2(tiny_study[size], res / "reduce" / f"{size}.nc")
        (res / "summary" / "runs").mkdir(parents=True, exist_ok=True)
        one = run_summary([tiny_study[size].parent.parent / "runs" / size])
        (res / "summary" / "runs" / f"{size}.json").write_text(json.dumps(one))
    (res / "gas").mkdir(exist_ok=True)
    (res / "gas" / "relaxed.h5").write_bytes(b"the relaxed gas")
    (res / "config").mkdir(exist_ok=True)
    (res / "config" / "study.yaml").write_text(
        "disc: {N_gas: 2048}\ndust:\n  sizes: [100um, 1mm, 1cm, 10cm]\n  resources: {threads: 2}\n"
    )
    return res


def test_partial_set_seeded_and_completed(tiny_study, tmp_path):
    """A study done in pieces: a partial set records its missing size, `--seed` puts it back into a fresh
    results folder, and the set curated after the missing run is complete and says what it carried."""
    res = _per_size_results(tmp_path / "a", tiny_study, ["100um", "1mm", "1cm"])
    with pytest.raises(ValueError, match="grain sizes 10cm have no reduction"):
        reference.curate(res, tmp_path / "set")
    ref = reference.curate(res, tmp_path / "set", partial=True, command="the command")
    prov = reference.check(ref)
    assert prov["sizes_missing"] == ["10cm"] and set(prov["reductions"]) == {"100um", "1mm", "1cm"}
    assert {"gas/relaxed.h5", "summary/runs/1mm.json", "summary/run_summary.txt"} <= set(prov["files"])
    table = (ref / "summary" / "run_summary.txt").read_text()
    assert all(f"\n{size} " in table for size in ("100um", "1mm", "1cm")) and "10cm" not in table
    assert "Partial set" in (ref / "README.md").read_text()
    _redraw_matches(ref, tmp_path)
    r = subprocess.run(
        [sys.executable, "-m", "dustsph.cli", "reference", "--check", str(ref)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "partial, without 10cm" in r.stdout

    fresh = tmp_path / "b" / "results"
    (fresh / "config").mkdir(parents=True)
    (fresh / "config" / "study.yaml").write_text(
        "disc: {N_gas: 4096}\ndust:\n  sizes: [100um, 1mm, 1cm, 10cm]\n  resources: {threads: 2}\n"
    )
    with pytest.raises(ValueError, match="differs from .* beyond resources"):
        reference.seed(ref, fresh)
    (fresh / "config" / "study.yaml").write_text(
        "disc: {N_gas: 2048}\ndust:\n  sizes: [100um, 1mm, 1cm, 10cm]\n  resources: {threads: 16}\n"
    )
    written = reference.seed(ref, fresh)
    assert (fresh / "gas" / "relaxed.h5").read_bytes() == b"the relaxed gas"
    assert len(written) == 1 + 3 + 3  # relaxed gas, reductions, per-size summaries (the config was there)
    # the workflow's run of the missing size, then its summary table of all four
    shutil.copy2(tiny_study["10cm"], fresh / "reduce" / "10cm.nc")
    from dustsph.summary import format_summary, run_summary

    one = run_summary([tiny_study["10cm"].parent.parent / "runs" / "10cm"])
    (fresh / "summary" / "runs" / "10cm.json").write_text(json.dumps(one))
    table = run_summary(sorted((fresh / "summary" / "runs").glob("*.json")))
    (fresh / "summary" / "run_summary.txt").write_text(format_summary(table))
    (fresh / "summary" / "run_summary.json").write_text(json.dumps(table))
    done = reference.check(reference.curate(fresh, tmp_path / "set", command="the command"))
    assert done["sizes_missing"] == [] and set(done["reductions"]) == {"100um", "1mm", "1cm", "10cm"}
    assert done["carried"]["sizes"] == "100um, 1mm, 1cm"
    # the carried reductions are the partial set's (float32, thinned): curating them again changes nothing
    for size in ("100um", "1mm", "1cm"):
        a = read_netcdf(ref / "reduced" / f"{size}.nc")
        b = read_netcdf(tmp_path / "set" / "reduced" / f"{size}.nc")
        xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


@pytest.mark.parametrize("ref", SETS, ids=[p.name for p in SETS])
def test_sets_in_git_complete_and_redrawn(ref, tmp_path):
    reference.check(ref)
    _redraw_matches(ref, tmp_path)


@pytest.mark.parametrize("ref", SETS, ids=[p.name for p in SETS])
def test_sets_in_git_have_every_size(ref):
    """A set in git may be partial while its study is computed in pieces (one machine's session each); it
    is done when every grain size of its study is in it."""
    missing = json.loads((ref / "provenance.json").read_text()).get("sizes_missing") or []
    if missing:
        pytest.xfail(f"{ref.name}: partial set, without {', '.join(missing)}")
