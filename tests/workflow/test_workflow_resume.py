"""Resumable runs: a dust run killed with SIGKILL mid-way continues from its last snapshot after
`snakemake --rerun-incomplete`, without redoing the relaxation, and ends in the same final state as an
uninterrupted run; one stopped by SIGTERM writes its restart file, fails with exit code 75, and Snakemake's
retry resumes it (the SLURM profile's retries; the same through a real SLURM in test_workflow_slurm.py)."""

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


# many block-step cycles per output (dt_max), so that SIGTERM lands between outputs and writes a checkpoint:
# ~8 s of stepping after output 1, time for the signal to land mid-run on a loaded machine
SIGTERM_DT_MAX = "0.005"
SIGTERM_RUN = f"""
dust:
  sizes: [1mm]
  duration: 1000yr
  dt_out: 250yr
  checkpoint_every: 1h
physics:
  dt_max: {SIGTERM_DT_MAX}
"""


def wait_into_interval(snaps) -> None:
    """Sleep a quarter of the time between the first two snapshots (0.2-5 s), so that a signal sent next lands
    between outputs 1 and 2, not at output 1 (where the run stops without a checkpoint: its state is in that
    snapshot)."""
    gap = snaps[1].stat().st_mtime - snaps[0].stat().st_mtime
    time.sleep(min(max(0.25 * gap, 0.2), 5.0))


def _dustsph_run(pid: int):
    """The `dustsph.cli run` process among the descendants of ``pid``, or None."""
    try:
        procs = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return None
    for p in procs:
        try:
            cmd = p.cmdline()
        except psutil.Error:
            continue
        if "dustsph.cli" in cmd and "run" in cmd:
            return p
    return None


def reference_state(workdir, ic, duration, dt_out, *extra):
    """The final state of an uninterrupted `dustsph run` of ``ic`` (the rule's options) in ``workdir``."""
    cmd = [sys.executable, "-m", "dustsph.cli", "run", ic, "--duration", duration, "--dt-out", dt_out]
    cmd += ["--drag", "implicit", "--backreaction", "off", *extra, "--quiet"]
    cmd += ["-o", str(workdir / "reference")]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    done = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return _state(done.stdout.strip().splitlines()[-1])


def test_sigterm_then_retry_resumes(workdir):
    """SIGTERM to the running dust job: it writes checkpoint.h5 and exits with 75; Snakemake's retry
    (--retries 1) resumes from the checkpoint and the final state is the uninterrupted run's."""
    cfg = workdir / "term.yaml"
    cfg.write_text(SIGTERM_RUN)
    run_snakemake(workdir, "results/dust/1mm/ic.h5", "--cores", "1", "--configfile", TINY, cfg)
    proc = subprocess.Popen(
        snakemake_cmd(TARGET, "--cores", "1", "--retries", "1", "--configfile", TINY, cfg),
        cwd=workdir,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 300
        job = None
        while time.time() < deadline and proc.poll() is None:
            job = job or _dustsph_run(proc.pid)
            snaps = sorted((workdir / "results" / "runs" / "dust").glob("1mm-*/snap_*.h5"))
            if job is not None and len(snaps) >= 2:
                break
            time.sleep(0.02)
        assert job is not None and proc.poll() is None, "the dust run ended before it could be stopped"
        wait_into_interval(snaps)
        job.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=600)[0]
    finally:
        _kill_tree(proc.pid)
    assert proc.returncode == 0, out[-4000:]
    rundir = snaps[0].parent
    runlog = (rundir / "run.log").read_text()
    assert "SIGTERM: stopped at t=" in runlog and "restart in checkpoint.h5" in runlog, runlog[-3000:]
    assert "resuming from checkpoint.h5" in runlog
    rulelog = (workdir / "results" / "dust" / "1mm" / "evolve_dust.log").read_text()
    assert "resuming from checkpoint.h5" in rulelog  # the retry's log (Snakemake removed the first one's)
    assert "Error in rule evolve_dust" in out and "Trying to restart job" in out  # exit 75, then the retry
    assert not (rundir / "checkpoint.h5").exists()
    published = sorted((workdir / "results" / "dust" / "1mm" / "snapshots").glob("*.h5"))
    assert [p.name for p in published] == [f"snap_{k:05d}.h5" for k in range(5)]  # no checkpoint among them
    assert "--checkpoint-every 1h" in out  # the interval reaches the command line...
    cfg.write_text(SIGTERM_RUN.replace("checkpoint_every: 1h", "checkpoint_every: 20min"))
    dry = run_snakemake(workdir, TARGET, "-n", "--configfile", TINY, cfg).stdout
    assert "Nothing to be done" in dry, dry[-3000:]  # ...and changing it reruns nothing
    ref = reference_state(
        workdir, "results/dust/1mm/ic.h5", "1000yr", "250yr", "--set", f"dt_max={SIGTERM_DT_MAX}"
    )
    a = _state(workdir / TARGET)
    assert a.keys() == ref.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], ref[k], err_msg=k)
