"""Resumable runs: a dust run killed with SIGKILL mid-way continues from its last snapshot after
`snakemake --rerun-incomplete`, without redoing the relaxation, and ends in the same final state as an
uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import psutil
from workflow_helpers import TINY, run_snakemake, snakemake_cmd

# one grain size, a run long enough (30 snapshots) to be killed in the middle
RESUME = """
dust:
  sizes: [1mm]
  duration: 3000yr
  dt_out: 100yr
"""
N_SNAPS = 31
TARGET = "results/dust/1mm/final.h5"


def _kill_tree(pid: int) -> None:
    """SIGKILL a process and all its descendants (Snakemake and the dustsph job it started)."""
    try:
        parent = psutil.Process(pid)
        procs = parent.children(recursive=True) + [parent]
    except psutil.NoSuchProcess:
        return
    for p in procs:
        try:
            p.send_signal(signal.SIGKILL)
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(procs, timeout=30)


def _state(path):
    with h5py.File(path) as f:
        out = {k: f.attrs[k] for k in ("time", "step", "accreted_mass", "accreted_count")}
        for g in ("gas", "dust"):
            for k in ("position", "velocity", "mass", "smoothing_length", "density", "id"):
                out[f"{g}/{k}"] = f[g][k][()]
    return out


def test_kill_and_resume(workdir):
    cfg = workdir / "resume.yaml"
    cfg.write_text(RESUME)
    # the gas stage and the dust initial conditions first
    run_snakemake(workdir, "results/dust/1mm/ic.h5", "--cores", "1", "--configfile", TINY, cfg)
    relaxed = workdir / "results" / "gas" / "relaxed.h5"
    relaxed_mtime = relaxed.stat().st_mtime_ns

    proc = subprocess.Popen(
        snakemake_cmd(TARGET, "--cores", "1", "--configfile", TINY, cfg),
        cwd=workdir,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 300
        snaps = []
        while time.time() < deadline and proc.poll() is None:
            snaps = sorted((workdir / "results" / "runs" / "dust").glob("1mm-*/snap_*.h5"))
            if len(snaps) >= 4:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed"
        assert len(snaps) >= 4, "the dust run did not write snapshots in time"
    finally:
        _kill_tree(proc.pid)
    rundir = snaps[0].parent
    before = sorted(rundir.glob("snap_*.h5"))
    assert 4 <= len(before) < N_SNAPS, "the kill did not land mid-way"
    assert not (workdir / TARGET).exists()
    mtimes = {p.name: p.stat().st_mtime_ns for p in before}

    # the killed Snakemake left its lock behind: unlock, then rerun the incomplete job
    run_snakemake(workdir, "--unlock", "--configfile", TINY, cfg)
    out = run_snakemake(
        workdir, TARGET, "--cores", "1", "--rerun-incomplete", "--configfile", TINY, cfg
    ).stdout
    assert "rule evolve_dust" in out
    assert "rule relax_gas" not in out and "rule setup_gas" not in out and "rule add_dust" not in out
    assert relaxed.stat().st_mtime_ns == relaxed_mtime, "the relaxation was redone"

    runlog = (rundir / "run.log").read_text()
    assert f"resuming from {before[-1].name}" in runlog, runlog[-2000:]
    after = sorted(rundir.glob("snap_*.h5"))
    assert len(after) == N_SNAPS
    for p in before:  # the restart dumps survived Snakemake's clean-up of the incomplete job's outputs
        assert p.stat().st_mtime_ns == mtimes[p.name]
    assert len(list((workdir / "results" / "dust" / "1mm" / "snapshots").glob("snap_*.h5"))) == N_SNAPS

    # an uninterrupted run of the same initial conditions ends in the identical state
    ref = workdir / "reference"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    cmd = [
        sys.executable,
        "-m",
        "dustsph.cli",
        "run",
        "results/dust/1mm/ic.h5",
        "--duration",
        "3000yr",
        "--dt-out",
        "100yr",
        "--drag",
        "implicit",
        "--backreaction",
        "off",
        "--quiet",
        "-o",
        str(ref),
    ]
    done = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    a = _state(workdir / TARGET)
    b = _state(done.stdout.strip().splitlines()[-1])
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
