"""Command line, snapshots and runs: thread-count independence, atomic writes, resume, bad input."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dustsph import setups
from dustsph.io import SnapshotError, list_snapshots, read_snapshot, write_snapshot

ROOT = Path(__file__).resolve().parents[1]


def dustsph(*args, threads=None, check=True):
    env = dict(os.environ)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    r = subprocess.run(
        [sys.executable, "-m", "dustsph.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    if check and r.returncode != 0:
        raise AssertionError(f"dustsph {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


def _same_snapshots(a, b):
    with h5py.File(a) as fa, h5py.File(b) as fb:
        assert fa.attrs["time"] == fb.attrs["time"]
        for g in ("gas", "dust"):
            if g not in fa:
                continue
            for k in fa[g]:
                assert np.array_equal(fa[g][k][...], fb[g][k][...]), (g, k)


@pytest.fixture(scope="module")
def mixture_ic(tmp_path_factory):
    path = tmp_path_factory.mktemp("ic") / "ic.h5"
    dustsph(
        "setup",
        "dustybox",
        "--set",
        "n_x=6",
        "--set",
        "drag_mode=constant-ts",
        "--set",
        "drag_ts=0.05",
        "--set",
        "zeta=0.5",
        "--set",
        "backreaction=true",
        "--set",
        "vd0=0.3",
        "-o",
        path,
    )
    return path


def test_thread_count_independence(mixture_ic, tmp_path):
    for n in (1, 2):
        dustsph(
            "run", mixture_ic, "--tmax", 0.2, "--dt-out", 0.1, "-o", tmp_path / f"t{n}", "--quiet", threads=n
        )
    _same_snapshots(tmp_path / "t1" / "snap_00002.h5", tmp_path / "t2" / "snap_00002.h5")


def test_disc_thread_count_independence(tmp_path):
    ic = tmp_path / "disc.h5"
    dustsph("setup", "disc", "--set", "N_gas=800", "--set", "R_in_au=20", "--set", "H_over_R=0.05", "-o", ic)
    relaxed = tmp_path / "relaxed.h5"
    dustsph("relax", ic, "--duration", "0.05orbits", "--dt-out", "0.05orbits", "-o", relaxed, "--quiet")
    # the run log reports h/H, alpha_SS and the gas velocity dispersion per radius at the start and the end
    log = (tmp_path / "relaxed_run" / "run.log").read_text().splitlines()
    start = next(ln for ln in log if "] resolution (median h/H" in ln)
    end = next(ln for ln in log if "] at the end: resolution (median h/H" in ln)
    assert "sigma_R/c_s 0.00, sigma_z/c_s 0.00" in start  # the set-up: Keplerian, no vertical motion
    assert start.count("(measured: ") >= 4  # the viscosity's alpha_SS measured from its torque, per radius
    disp = [float(x.split(",")[0]) for x in end.split("sigma_R/c_s ")[1:]]
    assert len(disp) >= 4 and max(disp) > 0.01
    for grain in ("1mm", "1um"):  # 1 um: grains carried by gas particles (dustsph.attach)
        dic = tmp_path / f"dust_{grain}.h5"
        dustsph("add-dust", relaxed, "--grain-size", grain, "-o", dic)
        for n in (1, 2):
            dustsph(
                "run",
                dic,
                "--duration",
                "0.02orbits",
                "--dt-out",
                "0.02orbits",
                "-o",
                tmp_path / f"d{n}_{grain}",
                "--quiet",
                threads=n,
            )
        _same_snapshots(
            tmp_path / f"d1_{grain}" / "snap_00001.h5", tmp_path / f"d2_{grain}" / "snap_00001.h5"
        )
    log = (tmp_path / "d2_1um" / "run.log").read_text()
    carried = [
        int(x.split()[0]) for x in log.split("dust carried by gas particles (t_s << dt, drag_attach) ")[1:]
    ]
    assert carried and carried[-1] > 0


def test_resume_gives_identical_final_snapshot(mixture_ic, tmp_path):
    dustsph("run", mixture_ic, "--tmax", 0.3, "--dt-out", 0.1, "-o", tmp_path / "full", "--quiet")
    dustsph("run", mixture_ic, "--tmax", 0.1, "--dt-out", 0.1, "-o", tmp_path / "part", "--quiet")
    r = dustsph("run", mixture_ic, "--tmax", 0.3, "--dt-out", 0.1, "-o", tmp_path / "part", "--quiet")
    assert "resuming" in (tmp_path / "part" / "run.log").read_text()
    _same_snapshots(tmp_path / "full" / "snap_00003.h5", tmp_path / "part" / "snap_00003.h5")
    assert r.stdout.strip().endswith("snap_00003.h5")


def test_killed_run_resumes(mixture_ic, tmp_path):
    """SIGKILL in the middle of a run: every snapshot left is readable and the rerun finishes identically."""
    dustsph("run", mixture_ic, "--tmax", 0.6, "--dt-out", 0.05, "-o", tmp_path / "ref", "--quiet")
    env = dict(os.environ)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dustsph.cli",
            "run",
            str(mixture_ic),
            "--tmax",
            "0.6",
            "--dt-out",
            "0.05",
            "-o",
            str(tmp_path / "k"),
            "--quiet",
        ],
        cwd=ROOT,
        env=env,
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list_snapshots(tmp_path / "k")) < 4:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for f in list_snapshots(tmp_path / "k"):
        read_snapshot(f)
    dustsph("run", mixture_ic, "--tmax", 0.6, "--dt-out", 0.05, "-o", tmp_path / "k", "--quiet")
    _same_snapshots(tmp_path / "ref" / "snap_00012.h5", tmp_path / "k" / "snap_00012.h5")


def test_atomic_write_leaves_no_corrupt_file(tmp_path, monkeypatch):
    snap = setups.make("box", ["n_x=6"])
    target = tmp_path / "snap_00001.h5"
    write_snapshot(target, snap)
    before = target.read_bytes()
    import dustsph.atomic as atomic

    def boom(*a, **k):
        raise KeyboardInterrupt("killed during write")

    monkeypatch.setattr(atomic.os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        write_snapshot(target, snap)
    assert target.read_bytes() == before  # the old file is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["snap_00001.h5"]  # no temporary left behind
    # a truncated file (as a killed non-atomic writer would leave) is rejected, not half-read
    bad = tmp_path / "trunc.h5"
    bad.write_bytes(before[: len(before) // 2])
    with pytest.raises(SnapshotError):
        read_snapshot(bad)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["setup", "box", "--set", "nx=4"], "unknown parameter 'nx'"),
        (["setup", "box", "--set", "n_x=abc"], "--set n_x='abc': expected an integer >= 4"),
        (["setup", "box", "--set", "rho=-1"], "--set rho='-1' is not allowed: expected a number > 0"),
        (["setup", "disc", "--set", "R_in_au=400"], "R_in_au = 400 must be smaller than R_out_au = 300"),
        (
            ["setup", "disc", "--set", "av_switch=cullen"],
            "av_switch='cullen' is not allowed: expected one of balsara, none, reconstructed",
        ),
        (
            ["setup", "disc", "--set", "av_beta=-1"],
            "--set av_beta='-1' is not allowed: expected a number >= 0",
        ),
        (
            ["run", "IC", "--tmax", "1", "--dt-out", "1", "--set", "kernel=M5"],
            "kernel='M5' is not allowed: expected one of M4, M6",
        ),
        (["add-dust", "IC", "--grain-size", "1parsec"], "unknown unit"),
    ],
)
def test_bad_input_is_a_clear_one_line_error(tmp_path, args, needle):
    out = tmp_path / "out.h5"
    out.write_text("keep me")
    if "IC" in args:
        ic = tmp_path / "ic.h5"
        write_snapshot(ic, setups.make("box", ["n_x=4"]))
        args = [str(ic) if a == "IC" else a for a in args]
    if args[0] == "setup":
        r = dustsph(*args, "-o", out, "--force", check=False)
    elif args[0] == "run":
        r = dustsph(*args, "-o", tmp_path / "rundir", check=False)
        assert not (tmp_path / "rundir").exists()  # refused before the run directory is made
    else:
        r = dustsph(*args, "-o", out, check=False)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert out.read_text() == "keep me"


def test_not_a_snapshot_and_negative_values(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    r = dustsph("info", junk, check=False)
    assert r.returncode == 2 and "not a dustsph snapshot" in r.stderr
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    r = dustsph("run", other, "--tmax", 1, "--dt-out", 1, "-o", tmp_path / "r", check=False)
    assert r.returncode == 2 and "not a dustsph snapshot" in r.stderr and not (tmp_path / "r").exists()
    snap = setups.make("box", ["n_x=4"])
    snap.particles.mass[3] = -1.0
    neg = tmp_path / "neg.h5"
    write_snapshot(neg, snap)
    r = dustsph("run", neg, "--tmax", 1, "--dt-out", 1, "-o", tmp_path / "r2", check=False)
    assert r.returncode == 2 and "mass -1.0 must be > 0" in r.stderr
    snap.particles.mass[3] = 1.0
    snap.particles.h[2] = -0.1
    write_snapshot(neg, snap)
    r = dustsph("run", neg, "--tmax", 1, "--dt-out", 1, "-o", tmp_path / "r3", check=False)
    assert r.returncode == 2 and "smoothing_length -0.1 must be > 0" in r.stderr


def test_nan_in_input_is_rejected(tmp_path):
    snap = setups.make("box", ["n_x=6"])
    snap.particles.vel[5, 0] = np.nan
    ic = tmp_path / "nan.h5"
    write_snapshot(ic, snap)
    r = dustsph("run", ic, "--tmax", 1, "--dt-out", 1, "-o", tmp_path / "r", check=False)
    assert r.returncode == 2 and "particle 5: vel is not finite" in r.stderr


def test_nan_during_run_stops_with_last_snapshot(tmp_path, monkeypatch):
    import dustsph.integrate as integ
    from dustsph.driver import run
    from dustsph.errors import SimulationError

    snap = setups.make("box", ["n_x=6"])
    ic = tmp_path / "ic.h5"
    write_snapshot(ic, snap)
    calls = {"n": 0}
    real = integ.drift_free

    def poisoned(targets, pos, vel, dt, box):
        real(targets, pos, vel, dt, box)
        calls["n"] += 1
        if calls["n"] == 3:
            pos[7, 1] = np.inf

    monkeypatch.setattr(integ, "drift_free", poisoned)
    with pytest.raises(SimulationError, match=r"position of particle id \d+ is not finite after drift"):
        run(ic, tmp_path / "r", tmax=1.0, dt_out=0.5, echo=False)
    assert (tmp_path / "r" / "snap_failed.h5").exists()
    assert "ERROR" in (tmp_path / "r" / "run.log").read_text()


def test_info_prints_metadata(mixture_ic):
    r = dustsph("info", mixture_ic)
    assert "time" in r.stdout and "gas" in r.stdout and "dust" in r.stdout and "units" in r.stdout
    assert "config" in r.stdout


def test_resume_refuses_other_initial_conditions(mixture_ic, tmp_path):
    dustsph("run", mixture_ic, "--tmax", 0.1, "--dt-out", 0.1, "-o", tmp_path / "r", "--quiet")
    other = tmp_path / "other.h5"
    dustsph("setup", "dustybox", "--set", "n_x=6", "--set", "vd0=0.5", "-o", other)
    r = dustsph("run", other, "--tmax", 0.2, "--dt-out", 0.1, "-o", tmp_path / "r", "--quiet", check=False)
    assert r.returncode == 2 and "other initial conditions" in r.stderr


def test_bench_disc_reports_the_machine_ceiling():
    """With 1 and 2 threads the bench also measures what this machine allows any code: the parallel
    efficiency of a trivially parallel loop and of a random gather, each the 1-thread time over twice the
    2-thread time of its own runs. The bounds only catch garbage: on a shared virtual machine the ratio of
    two short timings scatters (the gather's read 1.30 and 1.47 in bench calls on 2026-12-17, and the old
    bound of 1.2 failed this test once that day)."""
    import json

    r = dustsph(
        "bench",
        "disc",
        "--n-gas",
        300,
        "--r-in",
        5,
        "--years",
        1,
        "--threads",
        "1,2",
        "--repeat",
        2,
        "--json",
    )
    out = json.loads(r.stdout)
    for case in out["cases"]:  # each case twice, the fastest reported
        assert len(case["wall_s_runs"]) == 2 and case["wall_s"] == min(case["wall_s_runs"])
    ceiling = out["machine_ceiling"]
    assert ceiling["threads"] == 2
    one, two = ceiling["runs"]
    assert one["threads"] == 1 and two["threads"] == 2
    for key in ("compute", "gather"):
        assert one[f"{key}_s"] > 0 and two[f"{key}_s"] > 0, ceiling
        assert ceiling[f"{key}_efficiency"] == one[f"{key}_s"] / (2 * two[f"{key}_s"]), (key, ceiling)
        assert 0.1 < ceiling[f"{key}_efficiency"] < 3.0, (key, ceiling)


@pytest.mark.parametrize(
    "given, expected",
    [
        ({}, ("10000", None)),  # dustsph's default: idle OpenMP threads spin briefly, then sleep
        ({"GOMP_SPINCOUNT": "300000"}, ("300000", None)),  # the user's value is kept
        ({"OMP_WAIT_POLICY": "PASSIVE"}, (None, "PASSIVE")),  # a wait policy alone decides
    ],
)
def test_openmp_spin_default(given, expected):
    """Importing dustsph sets libgomp's spin count before numba starts its threads, unless the user chose
    one or a wait policy (benchmarks/README.md: two 2-thread runs on 2 cores took 2.6-11.6 times their
    wall alone with libgomp's 300 000, 1.8-2.9 with 10 000)."""
    env = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    env.update(given)
    code = (
        "import os, dustsph, numba; numba.set_num_threads(1); "
        "print(os.environ.get('GOMP_SPINCOUNT'), os.environ.get('OMP_WAIT_POLICY'), numba.threading_layer())"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    spin, policy, layer = r.stdout.split()
    assert (None if spin == "None" else spin, None if policy == "None" else policy) == expected
    assert layer == "omp"  # the setting is libgomp's: the layer must be OpenMP for it to matter


def test_bench_disc_targets_per_case():
    """Each case is compared with the targets of issue 23 that name it: R_in >= 1 au the rate per core,
    R_in < 1 au the simulated years per wall hour (BF05's high resolution, >= 160 000 gas, its own 1 500 and
    1.5 GB, and the rate per update that the 15 000 asks of the 25 000 + 25 000 disc), runs of >= 1000 yr the
    peak RSS at the end against that after 100 yr."""
    from dustsph.bench_disc import targets

    base = {"threads": 2, "updates_per_s_per_core": 1.0, "peak_rss_mb": 330.0}
    cases = [
        {
            **base,
            "R_in_au": 0.5,
            "N_gas": 25000,
            "simulated_yr": 1000.0,
            "yr_per_wall_hour": 15203.0,
            "peak_rss_mb_at_100yr": 320.0,
        },
        {
            **base,
            "R_in_au": 0.5,
            "N_gas": 160000,
            "simulated_yr": 20.0,
            "yr_per_wall_hour": 429.0,
            "updates_per_s_per_core": 60000.0,
            "particle_updates": 13_500_000,
            "peak_rss_mb": 1002.0,
            "peak_rss_mb_at_100yr": None,
        },
        {
            **base,
            "R_in_au": 0.5,
            "N_gas": 25000,
            "simulated_yr": 1000.0,
            "yr_per_wall_hour": 16000.0,
            "peak_rss_mb": 400.0,
            "peak_rss_mb_at_100yr": 320.0,
        },
        {**base, "R_in_au": 5.0, "N_gas": 25000, "simulated_yr": 100.0, "threads": 1},  # 1 thread: none
    ]
    met = targets(cases)
    rows = [(t["case"], t["quantity"], t["target"], t["met"]) for t in met]
    assert rows == [
        ("R_in = 0.5 au", "yr_per_wall_hour", ">= 15000", True),
        ("R_in = 0.5 au", "rss_end_over_100yr", "<= 1.1", True),  # 330 / 320
        ("R_in = 0.5 au, 160000 gas", "yr_per_wall_hour", ">= 1500", False),
        ("R_in = 0.5 au, 160000 gas", "updates_per_s_per_core", ">= 53443", True),  # 60 000
        ("R_in = 0.5 au, 160000 gas", "peak_rss_mb", "<= 1500", True),
        ("R_in = 0.5 au", "yr_per_wall_hour", ">= 15000", True),
        ("R_in = 0.5 au", "rss_end_over_100yr", "<= 1.1", False),  # 400 / 320
    ]
    # the literal 1 500 says what it asks per core of this run's 675 000 updates per yr
    assert met[2]["note"] == "asks 140,625 updates per s per core at this run's updates per yr"


def test_bench_disc_peak_rss_after_100_yr():
    """A run longer than 100 yr also reports its peak RSS when the simulated time passed 100 yr."""
    import json

    r = dustsph("bench", "disc", "--n-gas", 300, "--r-in", 5, "--years", 400, "--threads", 1, "--json")
    case = json.loads(r.stdout)["cases"][0]
    assert 0 < case["peak_rss_mb_at_100yr"] <= case["peak_rss_mb"]


def test_update_budget_of_a_small_disc():
    """benchmarks/update_budget.py: its model of the gas's step limits equals the code's (else it stops), the
    shares add up to one, and a smaller share of a_n c in the Courant limit means fewer updates."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("update_budget", ROOT / "benchmarks" / "update_budget.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    r = mod.budget(400, 0.5, 82000.0, shares=(0.0, 0.25, 1.0))
    assert r["share_gas"] + r["share_dust"] == pytest.approx(1.0)
    assert sum(b["share_of_updates"] for b in r["bands"]) == pytest.approx(1.0)
    assert sum(b["particles"] for b in r["bands"]) == 800
    f = {k: v["fewer_updates_factor"] for k, v in r["with_courant_noise"].items()}
    assert f["1"] == pytest.approx(1.0) and f["0"] >= f["0.25"] > 1.0, f


def test_kernel_profile_of_a_small_disc(tmp_path):
    """benchmarks/kernel_profile.py: the timed run makes the updates of `dustsph bench disc` (the timers and
    the warm repeats change nothing), every timed function is reported, a child's time lies within its
    parent's and each level within the wall; a function renamed away stops it with its name; ``--set`` reaches
    the run as in the bench, and an unknown key stops it before any run."""
    import importlib.util
    import json
    import types

    args = ("--n-gas", "300", "--r-in", "5", "--years", "1", "--threads", "1", "--set", "courant_noise=0.5")
    out = tmp_path / "profile.json"
    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "kernel_profile.py"), *args, "--warm", "--json", str(out)],
        check=True,
        capture_output=True,
        text=True,
    )
    r = json.loads(out.read_text())
    bench = json.loads(dustsph("bench", "disc", *args, "--json").stdout)
    assert r["particle_updates"] == bench["particle_updates"] > 0
    assert r["physics"]["courant_noise"] == 0.5
    sub = r["substeps"]  # every block substep in one class by its active share, its time within the wall
    assert 0 < sum(c["updates"] for c in sub) <= r["particle_updates"]
    assert 0 < sum(c["s"] for c in sub) <= r["wall_s"] and sum(c["substeps"] for c in sub) >= 1
    bad = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "kernel_profile.py"), "--set", "no_such_key=1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "no_such_key" in bad.stderr
    spec = importlib.util.spec_from_file_location("kernel_profile", ROOT / "benchmarks" / "kernel_profile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    f = r["functions"]
    assert list(f) == [name for _, name, _ in mod.TIMED]
    assert f["evaluate"]["calls"] >= 2 and f["hydro_accel"]["warm_repeat_s"] > 0
    held = {"wall": 0.0}  # the seconds of the direct children of each parent
    parents = ["wall"]
    for _, name, depth in mod.TIMED:
        parents[depth + 1 :] = [name]
        held[parents[depth]] += f[name]["s"]
        held[name] = 0.0
    for parent, children in held.items():
        total = r["wall_s"] if parent == "wall" else f[parent]["s"]
        assert children <= total * (1 + 1e-9), parent
    assert [c["share_below"] for c in sub] == [*mod.SHARES, None]
    assert sum(c["substeps"] for c in sub) <= f["evaluate"]["calls"]
    with pytest.raises(SystemExit, match="no_such_kernel"):
        mod._wrap([types.ModuleType("dustsph.fake")], "no_such_kernel", {}, False, [0.0])


def test_bench_disc_refuses_no_repeat():
    r = dustsph("bench", "disc", "--n-gas", 300, "--years", 1, "--threads", 1, "--repeat", 0, check=False)
    assert r.returncode == 2 and "--repeat 0" in r.stderr


def test_bench_disc_json_keys():
    """dustsph bench disc --json: one JSON object with the keys the speed issue asks for (tiny run)."""
    import json

    r = dustsph("bench", "disc", "--n-gas", 300, "--r-in", 5, "--years", 2, "--threads", 1, "--json")
    out = json.loads(r.stdout)
    for key in (
        "wall_s",
        "particle_updates",
        "updates_per_s_per_core",
        "threads",
        "peak_rss_mb",
        "simulated_yr",
    ):
        assert key in out, key
    assert out["particle_updates"] >= 600 and out["simulated_yr"] == 2 and out["threads"] == 1
    assert out["cases"][0]["bin_histogram_last_cycle"] and out["cases"][0]["phases_s"]
    omp = ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")  # what the runs had (this process imported dustsph too)
    assert out["openmp"] == {k: os.environ.get(k) for k in omp}
    orbit = out["cases"][0]["orbit_100au"]  # the cost of one orbit at 100 au, scaled from the 2 yr run
    assert orbit["scaled"] and orbit["measured_over_yr"] == 2
    assert orbit["particle_updates"] == pytest.approx(500 * out["particle_updates"])
    assert orbit["wall_s"] == pytest.approx(500 * out["wall_s"])


def test_bench_disc_concurrent_and_targets():
    """--concurrent 2: two copies of the case at once, their walls against the one alone; the 2-thread
    cases are compared with the speed issue's targets (printed and in the JSON)."""
    import json

    args = ("bench", "disc", "--n-gas", 300, "--r-in", 5, "--years", 1, "--threads", 2, "--concurrent", 2)
    out = json.loads(dustsph(*args, "--json").stdout)
    cc = out["cases"][0]["concurrent"]
    assert cc["processes"] == 2 and len(cc["wall_s"]) == 2
    assert cc["ratio_to_solo"] == pytest.approx(max(cc["wall_s"]) / out["wall_s"])
    got = {t["quantity"]: t for t in out["targets"]}
    assert set(got) == {"updates_per_s_per_core", "concurrent_ratio"}
    assert got["updates_per_s_per_core"]["value"] == out["updates_per_s_per_core"]
    assert got["concurrent_ratio"]["met"] == (cc["ratio_to_solo"] <= 3.0)
    r = dustsph("bench", "disc", "--n-gas", 300, "--years", 1, "--threads", 1, "--concurrent", 0, check=False)
    assert r.returncode == 2 and "--concurrent 0" in r.stderr
