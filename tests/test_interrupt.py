"""Runs stopped by SIGTERM/SIGINT, and wall-clock checkpoints: the run stops at the end of the step in
progress, writes ``checkpoint.h5`` (not an output), exits with code 75, and the rerun ends in the same final
snapshot, bit for bit, as an uninterrupted run.

The disc runs cap the block-step cycle (``dt_max``) so that a run has many cycles between its two outputs and
a signal lands between outputs; their 1 um grains are carried by gas particles, whose restart data a
checkpoint must hold too.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time

import h5py
import pytest
from test_cli import ROOT, _same_snapshots, dustsph

from dustsph.errors import EXIT_INTERRUPTED
from dustsph.io import list_snapshots, read_snapshot
from dustsph.rundir import CHECKPOINT_NAME

DURATION, DT_OUT = "600yr", "300yr"
CAP = ["--set", "dt_max=0.01"]  # ~380 cycles of at most 0.01 code units


@pytest.fixture(scope="module")
def disc_ic(tmp_path_factory):
    d = tmp_path_factory.mktemp("disc")
    gas = d / "disc.h5"
    sets = [a for kv in ("N_gas=400", "R_in_au=20", "r_acc_au=15", "H_over_R=0.05") for a in ("--set", kv)]
    dustsph("setup", "disc", *sets, "-o", gas)
    dustsph("add-dust", gas, "--grain-size", "1um", "-o", d / "disc_1um.h5")
    return d / "disc_1um.h5"


@pytest.fixture(scope="module")
def reference(disc_ic, tmp_path_factory):
    """An uninterrupted run: (its final snapshot, the wall time of its stepping loop)."""
    rundir = tmp_path_factory.mktemp("reference") / "run"
    proc = _start(_run_args(disc_ic, rundir))
    t0 = _wait_for_start(rundir, proc)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return rundir / "snap_00002.h5", time.monotonic() - t0


def _run_args(ic, rundir, *extra):
    return ["run", ic, "--duration", DURATION, "--dt-out", DT_OUT, *CAP, "-o", rundir, "--quiet", *extra]


def _start(args) -> subprocess.Popen:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    return subprocess.Popen(
        [sys.executable, "-m", "dustsph.cli", *map(str, args)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_start(rundir, proc, timeout=120) -> float:
    """Wait until the run log says the run has started stepping; returns that moment (time.monotonic)."""
    deadline = time.monotonic() + timeout
    log = rundir / "run.log"
    while time.monotonic() < deadline:
        if log.exists() and "gas + " in log.read_text():
            return time.monotonic()
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("the run did not start")


def _output_times_are_multiples(rundir, dt_out):
    """Every snap_*.h5 is an output time: a checkpoint never becomes an output."""
    for k, p in enumerate(list_snapshots(rundir)):
        assert p.name == f"snap_{k:05d}.h5"
        assert abs(read_snapshot(p).time - k * dt_out) < 1e-9, p


def test_sigterm_at_three_random_moments_resumes_bitwise(disc_ic, reference, tmp_path):
    ic = disc_ic
    ref, loop_wall = reference
    dt_out = read_snapshot(ref).config["run"]["dt_out"]
    rng = random.Random(20261219)
    moments = [rng.uniform(a, a + 0.2) for a in (0.1, 0.3, 0.5)]  # spread; the load varies the speed
    for k, frac in enumerate(moments):
        rundir = tmp_path / f"term{k}"
        for _ in range(3):
            shutil.rmtree(rundir, ignore_errors=True)
            proc = _start(_run_args(ic, rundir))
            t0 = _wait_for_start(rundir, proc)
            time.sleep(frac * loop_wall)
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=300)
            done = proc.returncode == 0 and len(list_snapshots(rundir)) == 3
            if not done and proc.returncode != -signal.SIGTERM:
                break
            # the signal came after the stepping loop (the run ended, or the signal's default action killed
            # it after the loop had given the handler back): the reference's loop was slower than this one's
            # (it compiled kernels, or another process had the cores); time the loop again, from this run
            loop_wall = time.monotonic() - t0
            print(f"SIGTERM at {frac:.2f} came after the end; the loop takes {loop_wall:.2f} s now")
        print(f"SIGTERM at {frac:.2f} of the loop ({frac * loop_wall:.2f} s): exit {proc.returncode}", end="")
        assert proc.returncode == EXIT_INTERRUPTED, (frac, err)
        assert "SIGTERM received" in err and err.strip().splitlines()[-1].startswith("dustsph: interrupted: ")
        log = (rundir / "run.log").read_text()
        assert "SIGTERM: stopped at t=" in log
        assert not (rundir / "run.lock").exists()  # released on the way out
        ck = rundir / CHECKPOINT_NAME
        snaps = list_snapshots(rundir)
        assert len(snaps) < 3, "the run had ended before the signal"
        between = ck.exists()  # the usual case: stopped between two outputs
        print(", checkpoint written" if between else ", stopped at an output")
        if between:
            c = read_snapshot(ck, restart=True)
            assert c.config["run"]["checkpoint"]["output_index"] == len(snaps) - 1
            assert c.config["run"]["checkpoint"]["reason"] == "SIGTERM"
            assert c.time > read_snapshot(snaps[-1]).time and "h_guess" in c.extra
            assert f"restart in {CHECKPOINT_NAME}" in log
        _output_times_are_multiples(rundir, dt_out)
        r = dustsph(*_run_args(ic, rundir), threads=1)
        log = (rundir / "run.log").read_text()
        assert f"resuming from {CHECKPOINT_NAME if between else snaps[-1].name}" in log
        assert r.stdout.strip().endswith("snap_00002.h5")
        assert not ck.exists()  # superseded by the outputs written after it
        _output_times_are_multiples(rundir, dt_out)
        _same_snapshots(ref, rundir / "snap_00002.h5")
        _same_snapshots(ref.with_name("snap_00001.h5"), rundir / "snap_00001.h5")


def test_sigint_stops_like_sigterm(disc_ic, reference, tmp_path):
    """Ctrl-C: the same clean stop (exit 75, checkpoint), and the rerun finishes identically."""
    ic = disc_ic
    rundir = tmp_path / "int"
    proc = _start(_run_args(ic, rundir))
    _wait_for_start(rundir, proc)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "SIGINT: stopped at t=" in (rundir / "run.log").read_text()
    assert "Traceback" not in err
    dustsph(*_run_args(ic, rundir), threads=1)
    _same_snapshots(reference[0], rundir / "snap_00002.h5")


def test_wall_clock_checkpoints_survive_sigkill(disc_ic, reference, tmp_path):
    """--checkpoint-every: a restart file between outputs (only the newest kept, removed once an output
    supersedes it); a run killed without warning (SIGKILL) resumes from it, bitwise identically."""
    ic = disc_ic
    ref = reference[0]
    rundir = tmp_path / "ck"
    proc = _start(_run_args(ic, rundir, "--checkpoint-every", "0.2s"))
    _wait_for_start(rundir, proc)
    ck = rundir / CHECKPOINT_NAME
    deadline = time.monotonic() + 120
    seen = []
    while time.monotonic() < deadline and proc.poll() is None:  # two checkpoints after the first output
        if ck.exists() and len(list_snapshots(rundir)) == 2:
            try:
                with h5py.File(ck) as f:
                    t = float(f.attrs["time"])
            except OSError:  # replaced while opening
                continue
            if t not in seen:
                seen.append(t)
            if len(seen) >= 2:
                break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert len(seen) >= 2, "no two checkpoints between the outputs"
    assert len(list(rundir.glob("checkpoint*"))) == 1  # only the newest is kept
    assert len(list_snapshots(rundir)) == 2
    c = read_snapshot(ck)
    assert c.config["run"]["checkpoint"]["reason"] == "wall-clock"
    assert c.time >= max(seen)
    r = dustsph(*_run_args(ic, rundir, "--checkpoint-every", "0.2s"), threads=1)
    log = (rundir / "run.log").read_text()
    assert f"resuming from {CHECKPOINT_NAME} at t={c.time:.6g}" in log
    assert "took over the lock run.lock left by a run that ended without releasing it" in log
    assert r.stdout.strip().endswith("snap_00002.h5") and not ck.exists()
    _output_times_are_multiples(rundir, read_snapshot(ref).config["run"]["dt_out"])
    _same_snapshots(ref, rundir / "snap_00002.h5")
