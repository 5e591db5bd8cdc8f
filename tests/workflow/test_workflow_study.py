"""The Snakemake study: DAG shape, config validation, lint, the tiny study end to end (report, provenance)."""

from __future__ import annotations

import base64
import json
import re

import h5py
import pytest
from workflow_helpers import REPO, TINY, job_counts, run_snakemake

FIGURES = [
    "fig1_faceon",
    "fig2_edgeon",
    "fig3_mu_contours",
    "fig4_dust_to_gas",
    "fig5_vertical_profiles",
    "fig6_vz_contours",
    "fig7_radial_drift",
]


def expected_counts(n_sizes: int) -> dict[str, int]:
    return {
        "setup_gas": 1,
        "relax_gas": 1,
        "add_dust": n_sizes,
        "evolve_dust": n_sizes,
        "reduce_dust": n_sizes,
        "plot_figures": 1,
        "summarise_run": n_sizes,
        "summarise_runs": 1,
        "write_config": 1,
        "all": 1,
    }


# ------------------------------------------------------------------------------------------------ DAG
def test_dry_run_default_study(workdir):
    """config.yaml: one gas set-up, ONE relaxation, then one add/evolve/reduce per BF05 size, one plot job."""
    out = run_snakemake(workdir, "-n", "--cores", "2").stdout
    assert job_counts(out) == expected_counts(8)
    for size in ("1um", "10um", "100um", "1mm", "1cm", "10cm", "1m", "10m"):
        assert f"results/dust/{size}/final.h5" in out
        assert f"results/reduce/{size}.nc" in out


@pytest.mark.parametrize("preset, sizes", [("paper-lowres", 8), ("paper-highres", 4), ("fig56-80k", 2)])
def test_dry_run_presets(workdir, preset, sizes):
    out = run_snakemake(
        workdir, "-n", "--cores", "2", "--configfile", REPO / "workflow" / "presets" / f"{preset}.yaml"
    ).stdout
    assert job_counts(out) == expected_counts(sizes)
    assert f"results/{preset}/gas/relaxed.h5" in out


def test_dry_run_slurm_profile(workdir):
    """The SLURM profile parses (executor plugin installed) and scales the runtime with the attempt."""
    pytest.importorskip("snakemake_executor_plugin_slurm")
    out = run_snakemake(workdir, "-n", "--workflow-profile", REPO / "workflow" / "profiles" / "slurm").stdout
    assert job_counts(out) == expected_counts(8)


def test_wildcard_constraints(workdir):
    """Grain sizes are labels with a unit: a target without one matches no rule."""
    proc = run_snakemake(workdir, "-n", "--cores", "1", "results/dust/1/final.h5", check=False)
    assert proc.returncode != 0
    assert "MissingRuleException" in proc.stdout or "No rule to produce" in proc.stdout


PHANTOM_DATA = REPO / "tests" / "interop" / "data" / "phantom"


@pytest.mark.parametrize("with_infile", [False, True])
def test_dry_run_from_an_initial_gas_snapshot(workdir, with_infile):
    """initial_gas.file: import_gas (dustsph import --gas-only) makes the relaxed gas; setup_gas and relax_gas
    do not run, and the dust runs get run directories of their own (the gas is another)."""
    dump = "ext_00002" if with_infile else "disc_00002"
    cfg = workdir / "initial_gas.yaml"
    cfg.write_text(
        f"initial_gas:\n  file: {PHANTOM_DATA / dump}\n"
        + (f"  infile: {PHANTOM_DATA / 'ext.in'}\n" if with_infile else "")
    )
    out = run_snakemake(workdir, "-n", "-p", "--cores", "2", "--configfile", cfg).stdout
    counts = expected_counts(8)
    del counts["setup_gas"], counts["relax_gas"]
    assert job_counts(out) == {"import_gas": 1, **counts}
    cmd = next(ln for ln in out.splitlines() if "dustsph.cli import" in ln)
    assert f"import {PHANTOM_DATA / dump}" in cmd and "--gas-only" in cmd
    assert "-o results/gas/relaxed.h5" in cmd
    assert "--set zeta=0.1" in cmd and "--set av_switch=balsara" in cmd  # the study's disc viscosity
    assert ("--infile" in cmd) == with_infile
    default = run_snakemake(workdir, "-n", "-p", "--cores", "2").stdout
    rundirs = [set(re.findall(r"results/runs/dust/1mm-[0-9a-f]{10}", o)) for o in (out, default)]
    assert len(rundirs[0]) == len(rundirs[1]) == 1 and rundirs[0] != rundirs[1]


@pytest.mark.parametrize(
    "text, key",
    [
        (
            "initial_gas:\n  file: no_such_dump_00000\n",
            "initial_gas.file = 'no_such_dump_00000': no such file",
        ),
        (
            f"initial_gas:\n  infile: {PHANTOM_DATA / 'ext.in'}\n",
            "initial_gas.infile is set but initial_gas.file",
        ),
    ],
)
def test_initial_gas_errors_fail_before_any_job(workdir, text, key):
    """A wrong path is a config error, not a quiet fall-back to setup_gas and relax_gas."""
    cfg = workdir / "bad.yaml"
    cfg.write_text(text)
    proc = run_snakemake(workdir, "--cores", "1", "--configfile", cfg, check=False, timeout=120)
    assert proc.returncode != 0 and "config error" in proc.stdout and key in proc.stdout, proc.stdout[-2000:]
    assert not (workdir / "results").exists()


def test_lint():
    proc = run_snakemake(REPO, "--lint")
    assert "Lints for" not in proc.stdout, proc.stdout
    assert "Congratulations" in proc.stdout


# ------------------------------------------------------------------------------------------------ bad config
BAD = {
    "negative size": ("dust:\n  sizes: [-1mm, 1cm]\n", "dust.sizes[0]"),
    "zero size": ("dust:\n  sizes: [0mm]\n", "dust.sizes[0]"),
    "size without unit": ("dust:\n  sizes: [1mm, '10']\n", "dust.sizes[1]"),
    "size as a number": ("dust:\n  sizes: [1]\n", "dust.sizes[0]"),
    "R_in >= R_out": ("disc:\n  R_in_au: 300.0\n  R_out_au: 300.0\n", "disc.R_in_au"),
    "r_acc >= R_in": ("disc:\n  R_in_au: 5.0\n  r_acc_au: 6.0\n", "disc.r_acc_au"),
    "unknown key": ("disc:\n  N_gass: 300\n", "N_gass"),
    "unknown section": ("plots: {dpi: 300}\n", "plots"),
    "unknown physics key": ("physics:\n  drag_kernal: W\n", "physics.drag_kernal"),
    "negative particle number": ("disc:\n  N_gas: -5\n", "disc.N_gas"),
    "bad time": ("dust:\n  duration: 8 orbits\n", "dust.duration"),
    "zero time": ("relax:\n  dt_out: 0yr\n", "relax.dt_out"),
    "bad drag scheme": ("dust:\n  drag: semi\n", "dust.drag"),
    "same size twice": ("dust:\n  sizes: [1mm, 1cm, 1000um]\n", "dust.sizes[2]"),
    # physics values are checked against dustsph's parameter table (type, range, choices)
    "unknown kernel": ("physics:\n  kernel: M5\n", "physics.kernel"),
    "negative hfact": ("physics:\n  hfact: -1\n", "physics.hfact"),
    "wrong type": ("physics:\n  gradh: 3\n", "physics.gradh"),
    "box of two lengths": ("physics:\n  box: [1.0, 1.0]\n", "physics.box"),
    "physics key set elsewhere": ("physics:\n  zeta: 0.5\n", "disc.zeta"),
    "bad reduce grid": ("reduce:\n  nR: 1\n", "reduce.nR"),
    "bad R spacing": ("reduce:\n  r_spacing: cubic\n", "reduce.r_spacing"),
    "reduce r_min >= r_max": ("reduce:\n  r_min_au: 50.0\n  r_max_au: 20.0\n", "reduce.r_min_au"),
    "escape inside the disc": ("disc:\n  r_escape_au: 100.0\n", "disc.r_escape_au"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_fails_before_any_job(workdir, case):
    text, key = BAD[case]
    cfg = workdir / "bad.yaml"
    cfg.write_text(text)
    proc = run_snakemake(workdir, "--cores", "1", "--configfile", cfg, check=False, timeout=120)
    assert proc.returncode != 0
    assert "config error" in proc.stdout and key in proc.stdout, proc.stdout[-2000:]
    assert not (workdir / "results").exists(), "a job ran despite the bad config"


@pytest.mark.parametrize(
    "text,key,allowed",
    [
        ("physics:\n  kernel: M5\n", "physics.kernel", "M4, M6"),
        ("physics:\n  hfact: -1\n", "physics.hfact", "0"),
    ],
)
def test_bad_physics_fails_in_a_dry_run(workdir, text, key, allowed):
    """`snakemake -n` already refuses a physics value the code would refuse inside a job, naming the key and
    what it allows."""
    cfg = workdir / "bad.yaml"
    cfg.write_text(text)
    proc = run_snakemake(workdir, "-n", "--configfile", cfg, check=False, timeout=120)
    assert proc.returncode != 0
    line = next(x for x in proc.stdout.splitlines() if "config error" in x)
    assert key in line and allowed in line, line


@pytest.mark.parametrize("k", range(3))
def test_fuzzed_configs_fail_in_a_dry_run(workdir, k):
    """Three of the generated bad configurations of tests/test_fuzz.py (each checked in-process there) through
    `snakemake -n`: stopped before any job, with the one line naming the key, no traceback."""
    import random

    import yaml
    from test_fuzz import SEED, _config_cases, _set

    from dustsph.study import CONFIG_PATH, study_schema

    cases = _config_cases(study_schema(), yaml.safe_load(CONFIG_PATH.read_text()))
    path, value = random.Random(SEED + k).choice(cases)
    overlay = {}
    _set(overlay, path, value)
    cfg = workdir / "bad.yaml"
    cfg.write_text(yaml.safe_dump(overlay))
    proc = run_snakemake(workdir, "-n", "--configfile", cfg, check=False, timeout=120)
    assert proc.returncode != 0
    line = next(x for x in proc.stdout.splitlines() if "config error" in x)
    assert any(str(k) in line for k in path[-2:]), (path, value, line)
    assert "Traceback" not in proc.stdout and not (workdir / "results").exists()


# ------------------------------------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    """The tiny study (tests/workflow/tiny.yaml) run to the end with `--cores 2`."""
    d = tmp_path_factory.mktemp("tiny") / "study"
    d.mkdir()
    proc = run_snakemake(d, "--cores", "2", "--configfile", TINY)
    return d, proc.stdout


def test_tiny_study_outputs(tiny_study):
    d, out = tiny_study
    counts = job_counts(out)
    assert counts == expected_counts(2)
    r = d / "results"
    for fig in FIGURES:
        for ext in ("png", "pdf"):
            f = r / "figures" / f"{fig}.{ext}"
            assert f.is_file() and f.stat().st_size > 1000, f
    for size in ("100um", "1mm"):
        nc = r / "reduce" / f"{size}.nc"
        assert nc.is_file()
        for name in ("evolve_dust.log", "evolve_dust.benchmark.tsv", "add_dust.log", "reduce_dust.log"):
            assert (r / "dust" / size / name).is_file(), name
        snaps = sorted((r / "dust" / size / "snapshots").glob("snap_*.h5"))
        assert len(snaps) == 6  # injection + 5 x 100 yr
    for name in ("setup_gas.log", "relax_gas.log", "relax_gas.benchmark.tsv"):
        assert (r / "gas" / name).is_file()
    assert (r / "config" / "study.yaml").is_file()
    assert (r / "logs" / "summarise_runs.log").is_file()
    # everything is up to date afterwards
    again = run_snakemake(d, "-n", "--cores", "2", "--configfile", TINY).stdout
    assert "Nothing to be done" in again


def test_tiny_study_reference_set(tiny_study):
    """`snakemake reference` curates the finished study (nothing else reruns) into a set that checks."""
    from dustsph import reference

    d, _ = tiny_study
    out = run_snakemake(d, "--cores", "1", "reference", "--configfile", TINY).stdout
    assert job_counts(out) == {"reference": 1}, out
    prov = reference.check(d / "results" / "reference" / "default")
    assert sorted(prov["reductions"]) == ["100um", "1mm"]
    assert prov["command"].startswith("snakemake --cores 2 reference --configfile ")


def test_tiny_study_netcdf(tiny_study):
    xr = pytest.importorskip("xarray")
    d, _ = tiny_study
    for size in ("100um", "1mm"):
        with xr.open_dataset(d / "results" / "reduce" / f"{size}.nc") as ds:
            assert ds.sizes["time"] == 6
            assert ds.attrs["grain_label"] == size
            assert "dustsph_version" in ds.attrs and "config" in ds.attrs
            prov = json.loads(ds.attrs["workflow_provenance"])
            assert prov["config"]["dust"]["size"] == size and prov["rule"] == "reduce_dust"


def test_tiny_study_provenance(tiny_study):
    """Every output records the configuration and the dustsph version."""
    from PIL import Image

    import dustsph

    d, _ = tiny_study
    r = d / "results"
    outputs = {
        "gas/disc_ic.h5": "setup_gas",
        "gas/relaxed.h5": "relax_gas",
        "dust/1mm/ic.h5": "add_dust",
        "dust/1mm/final.h5": "evolve_dust",
    }
    for name, rule in outputs.items():
        path = r / name
        with h5py.File(path) as f:
            assert f.attrs["dustsph_version"] == dustsph.__version__
            assert json.loads(f.attrs["config"])
            prov = json.loads(f.attrs["workflow_provenance"])
        assert prov["rule"] == rule and prov["dustsph_version"] == dustsph.__version__
        assert prov["config"]["disc"]["N_gas"] == 300
    with Image.open(r / "figures" / "fig1_faceon.png") as im:
        prov = json.loads(im.text["workflow_provenance"])
    assert prov["config"]["dust"]["sizes"] == ["100um", "1mm"]
    side = json.loads((r / "figures" / "provenance.json").read_text())
    assert side["dustsph_version"] == dustsph.__version__
    assert set(side["outputs"]) == {f"results/figures/{f}.{e}" for f in FIGURES for e in ("png", "pdf")}
    study = (r / "config" / "study.yaml").read_text()
    assert f"dustsph_version: {dustsph.__version__}" in study and "N_gas: 300" in study


def test_tiny_study_final_is_last_snapshot(tiny_study):
    """final.h5 holds the state of the run's last snapshot; the run directory is not a declared output."""
    import numpy as np

    d, _ = tiny_study
    r = d / "results"
    last = sorted((r / "dust" / "1mm" / "snapshots").glob("snap_*.h5"))[-1]
    with h5py.File(r / "dust" / "1mm" / "final.h5") as a, h5py.File(last) as b:
        assert a.attrs["time"] == b.attrs["time"]
        for g in ("gas", "dust"):
            for k in ("position", "velocity", "mass", "smoothing_length", "density", "id"):
                np.testing.assert_array_equal(a[g][k][()], b[g][k][()])
    assert list((r / "runs" / "dust").glob("1mm-*/snap_*.h5"))


def test_tiny_study_run_summary(tiny_study):
    """results/summary: the `dustsph summary` table and its JSON, one run per grain size, with provenance."""
    import dustsph

    d, _ = tiny_study
    r = d / "results" / "summary"
    text = (r / "run_summary.txt").read_text()
    assert text.startswith("dustsph run summary")
    rows = {
        line.split()[0]: line
        for line in text.splitlines()
        if line.split() and line.split()[0] in ("100um", "1mm")
    }
    assert set(rows) == {"100um", "1mm"}, text  # one table row per grain size
    for col in ("St min/median/max", "R(mu=1)[au]", "accreted dust", "escaped g/d", "h>H (gas)", "alpha_SS"):
        assert col in text
    summary = json.loads((r / "run_summary.json").read_text())
    assert [run["grain_label"] for run in summary["runs"]] == ["100um", "1mm"]
    for run in summary["runs"]:
        assert run["n_snapshots"] == 6 and run["time_since_injection_yr"] == pytest.approx(500.0, rel=1e-6)
        assert run["stokes"]["min"] > 0 and run["stokes"]["max"] >= run["stokes"]["min"]
        assert run["resolution"]["alpha_ss_max"] is not None
    side = json.loads((r / "provenance.json").read_text())
    assert side["rule"] == "summarise_runs" and side["dustsph_version"] == dustsph.__version__
    assert set(side["outputs"]) == {"results/summary/run_summary.txt", "results/summary/run_summary.json"}
    assert side["config"]["dust"]["sizes"] == ["100um", "1mm"] and "reduce" not in side["config"]


def test_tiny_study_report(tiny_study):
    d, _ = tiny_study
    run_snakemake(d, "--configfile", TINY, "--report", "report.html")
    html = (d / "report.html").read_text()
    for fig in FIGURES:
        assert f"{fig}.png" in html
    assert "BF05 Fig. 1" in html and "BF05 Fig. 6" in html  # captions
    assert "study.yaml" in html and "Configuration" in html  # the configuration
    assert "500yr after dust injection" in html  # captions are rendered with the study's config
    assert "run_summary.txt" in html and "run_summary.json" in html and "Run summary" in html
    assert "One row per grain size" in html and "(100um, 1mm; labelled by dustsph" in html  # its caption
    embedded = re.search(r"filename=run_summary\.txt;base64,([A-Za-z0-9+/=]+)", html)
    assert embedded, "the run summary is not embedded in the report"
    table = base64.b64decode(embedded.group(1)).decode()
    assert table == (d / "results" / "summary" / "run_summary.txt").read_text()


def test_rerun_after_config_change_reruns_only_dust(tiny_study, tmp_path):
    """Changing a dust parameter reruns the dust stage but not the gas relaxation."""
    d, _ = tiny_study
    extra = tmp_path / "density.yaml"
    extra.write_text("dust:\n  grain_density_gcc: 3.0\n")
    out = run_snakemake(d, "-n", "--cores", "2", "--configfile", TINY, extra).stdout
    counts = job_counts(out)
    assert "relax_gas" not in counts and "setup_gas" not in counts
    assert counts["evolve_dust"] == 2 and counts["summarise_run"] == 2 and counts["summarise_runs"] == 1


def test_rerun_after_reduce_change_keeps_the_summary(tiny_study, tmp_path):
    """The run summary reads the snapshots, not the reductions: a reduce setting leaves it alone."""
    d, _ = tiny_study
    extra = tmp_path / "grid.yaml"
    extra.write_text("reduce:\n  nR: 20\n")
    counts = job_counts(run_snakemake(d, "-n", "--cores", "2", "--configfile", TINY, extra).stdout)
    assert counts == {"reduce_dust": 2, "plot_figures": 1, "write_config": 1, "all": 1}
