"""The run directory: one writer at a time (run.lock), stale locks taken over, damaged snapshots and
checkpoints moved aside with the run resumed from the newest good file, bitwise identically."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import h5py
import pytest
from test_cli import ROOT, _same_snapshots, dustsph, mixture_ic  # noqa: F401 - mixture_ic is a fixture

from dustsph import cli
from dustsph.driver import run
from dustsph.io import list_snapshots, read_snapshot
from dustsph.rundir import CHECKPOINT_NAME, LOCK_NAME, RunLock, RunLocked


def _files(rundir) -> dict:
    """Every file of a run directory with its bytes (what must not change)."""
    return {p.name: p.read_bytes() for p in sorted(rundir.iterdir())} if rundir.exists() else {}


@pytest.fixture(scope="module")
def full_run(mixture_ic, tmp_path_factory):  # noqa: F811 - the fixture imported above
    """An uninterrupted run to t = 0.3, outputs every 0.1."""
    rundir = tmp_path_factory.mktemp("full") / "run"
    run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    return rundir


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# ------------------------------------------------------------------------------------------------- the lock
def test_second_writer_is_refused_naming_the_holder(mixture_ic, tmp_path, capsys):  # noqa: F811
    """A live run holds its directory: a second `dustsph run` exits with code 2 and one line naming the
    holder (pid, host), and writes nothing; the first run finishes normally."""
    rundir = tmp_path / "r"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    args = ["run", mixture_ic, "--tmax", "0.3", "--dt-out", "0.1", "-o", rundir, "--quiet"]
    first = subprocess.Popen(
        [sys.executable, "-m", "dustsph.cli", *map(str, args)], cwd=ROOT, env=env, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 120
        while not list_snapshots(rundir) and time.monotonic() < deadline:
            time.sleep(0.01)
        first.send_signal(signal.SIGSTOP)  # holds the lock while the second writer tries
        before = _files(rundir)
        info = json.loads((rundir / LOCK_NAME).read_text())
        assert info["pid"] == first.pid and info["host"] == socket.gethostname()
        assert cli.main([str(a) for a in args]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith(f"dustsph: error: {rundir} is in use by another dustsph run (pid {first.pid} ")
        assert f"host {socket.gethostname()}" in err
        assert _files(rundir) == before  # not even a line in run.log
        r = dustsph(*args, check=False)  # the same through a real second process
        assert r.returncode == 2 and f"(pid {first.pid} on host" in r.stderr
        assert _files(rundir) == before
    finally:
        first.send_signal(signal.SIGCONT)
    assert first.wait(timeout=300) == 0
    assert len(list_snapshots(rundir)) == 4 and not (rundir / LOCK_NAME).exists()


def test_stale_lock_of_a_dead_run_is_taken_over(mixture_ic, full_run, tmp_path):  # noqa: F811
    """run.lock left behind by a killed run (its content names a dead process): taken over with a message."""
    rundir = tmp_path / "r"
    rundir.mkdir()
    pid = _dead_pid()
    dead = {"pid": pid, "host": socket.gethostname(), "started": "2026-12-18 10:00", "command": "dustsph run"}
    (rundir / LOCK_NAME).write_text(json.dumps(dead))
    run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    log = (rundir / "run.log").read_text()
    assert "took over the lock run.lock left by a run that ended without releasing it" in log
    host = socket.gethostname()
    assert f"(pid {pid} on host {host} since 2026-12-18 10:00 (dustsph run); that process is gone)" in log
    assert not (rundir / LOCK_NAME).exists()
    _same_snapshots(full_run / "snap_00003.h5", rundir / "snap_00003.h5")


def test_lock_is_released_on_every_exit(mixture_ic, tmp_path):  # noqa: F811
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.1, dt_out=0.1, echo=False)
    assert not (rundir / LOCK_NAME).exists()
    with pytest.raises(ValueError, match="must be finite and later"):  # an error inside the run
        run(mixture_ic, rundir, tmax=float("inf"), dt_out=0.1, echo=False)
    assert not (rundir / LOCK_NAME).exists()
    with RunLock(rundir):  # and it can be taken again, in this process too
        with pytest.raises(RunLocked):
            RunLock(rundir).acquire()


def test_lock_without_file_system_locks(tmp_path, monkeypatch):
    """Where flock fails (ENOLCK), the pid in run.lock decides on this host; another host's lock is kept."""
    import fcntl

    def no_locks(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    host = socket.gethostname()
    lock = tmp_path / LOCK_NAME
    for holder, refused in (
        ({"pid": os.getppid(), "host": host}, True),  # alive here
        ({"pid": _dead_pid(), "host": host}, False),  # dead here: taken over
        ({"pid": 1, "host": "another-node"}, True),  # cannot be checked: kept, with what to do
    ):
        lock.write_text(json.dumps(holder))
        rl = RunLock(tmp_path)
        if refused:
            with pytest.raises(RunLocked, match=f"pid {holder['pid']} on host {holder['host']}"):
                rl.acquire()
            assert json.loads(lock.read_text()) == holder
        else:
            assert rl.acquire() == holder
            assert json.loads(lock.read_text())["pid"] == os.getpid()
            rl.release()
            assert not lock.exists()


# --------------------------------------------------------------------------------------- damaged files
def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage(path):
    path.write_bytes(b"\0" * path.stat().st_size)


def _missing_dataset(path):
    with h5py.File(path, "r+") as f:
        del f["gas"]["velocity"]


@pytest.mark.parametrize("damage", [_truncate, _garbage, _missing_dataset])
def test_damaged_newest_snapshot_is_moved_aside(mixture_ic, full_run, tmp_path, damage, capsys):  # noqa: F811
    """The newest snapshot does not read back whole (a truncated copy, zeroed blocks, a lost dataset): it is
    moved aside to NAME.damaged with a warning naming it, the run resumes from the one before and ends
    identically to an uninterrupted run."""
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.2, dt_out=0.1, echo=False)
    damage(rundir / "snap_00002.h5")
    bad = (rundir / "snap_00002.h5").read_bytes()
    args = ["run", str(mixture_ic), "--tmax", "0.3", "--dt-out", "0.1", "-o", str(rundir)]
    assert cli.main(args) == 0
    err = capsys.readouterr().err
    assert "WARNING: snap_00002.h5 is damaged (" in err
    assert "moved aside to snap_00002.h5.damaged (not deleted)" in err
    log = (rundir / "run.log").read_text()
    assert "WARNING: snap_00002.h5 is damaged" in log and "resuming from snap_00001.h5" in log
    assert (rundir / "snap_00002.h5.damaged").read_bytes() == bad
    assert [p.name for p in list_snapshots(rundir)] == [f"snap_0000{k}.h5" for k in range(4)]
    for k in (2, 3):
        _same_snapshots(full_run / f"snap_0000{k}.h5", rundir / f"snap_0000{k}.h5")


def test_damaged_checkpoint_is_moved_aside(mixture_ic, full_run, tmp_path):  # noqa: F811
    """A damaged checkpoint.h5 is moved aside too; the run resumes from the newest output."""
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.15, dt_out=0.1, echo=False)  # ends at 0.15: snap_00002 is not on the grid
    (rundir / "snap_00002.h5").rename(rundir / CHECKPOINT_NAME)  # stands in for a checkpoint
    _truncate(rundir / CHECKPOINT_NAME)
    run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    log = (rundir / "run.log").read_text()
    assert "WARNING: checkpoint.h5 is damaged" in log and "moved aside to checkpoint.h5.damaged" in log
    assert "resuming from snap_00001.h5" in log
    _same_snapshots(full_run / "snap_00003.h5", rundir / "snap_00003.h5")


def test_every_snapshot_damaged_starts_afresh(mixture_ic, full_run, tmp_path):  # noqa: F811
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.1, dt_out=0.1, echo=False)
    for p in list_snapshots(rundir):
        _garbage(p)
    run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    moved = sorted(p.name for p in rundir.glob("*.damaged"))
    assert moved == ["snap_00000.h5.damaged", "snap_00001.h5.damaged"]
    assert "resuming" not in (rundir / "run.log").read_text()
    _same_snapshots(full_run / "snap_00003.h5", rundir / "snap_00003.h5")


def test_superseded_and_orphan_checkpoints(mixture_ic, full_run, tmp_path):  # noqa: F811
    """A checkpoint older than the newest output is removed; one that continues an output that is gone is
    moved aside as checkpoint.h5.unused; neither is resumed from."""
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.2, dt_out=0.1, echo=False)
    shutil.copy(rundir / "snap_00001.h5", rundir / CHECKPOINT_NAME)  # older than snap_00002
    run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    log = (rundir / "run.log").read_text()
    assert "removed checkpoint.h5 (t=0.1): superseded by snap_00002.h5" in log
    assert not (rundir / CHECKPOINT_NAME).exists()
    _same_snapshots(full_run / "snap_00003.h5", rundir / "snap_00003.h5")
    # a checkpoint that says it continues output 5, of which nothing is here
    snap = read_snapshot(rundir / "snap_00003.h5", restart=True)
    assert snap.time == pytest.approx(0.3)
    with h5py.File(rundir / "snap_00003.h5") as f:
        cfg = json.loads(f.attrs["config"])
    cfg["run"]["checkpoint"] = {"output_index": 5, "reason": "SIGTERM"}
    shutil.copy(rundir / "snap_00003.h5", rundir / CHECKPOINT_NAME)
    with h5py.File(rundir / CHECKPOINT_NAME, "r+") as f:
        f.attrs["config"] = json.dumps(cfg)
        f.attrs["time"] = 0.35
    run(mixture_ic, rundir, tmax=0.4, dt_out=0.1, echo=False)
    log = (rundir / "run.log").read_text()
    assert "checkpoint.h5 continues output 5, but the newest valid output is snap_00003.h5" in log
    assert (rundir / "checkpoint.h5.unused").exists() and "resuming from snap_00003.h5" in log


def test_newer_schema_is_not_damage(mixture_ic, tmp_path):  # noqa: F811
    """A snapshot of a schema version this dustsph does not read (a newer dustsph's run) is left alone: the
    run stops with a ValueError (exit code 2) saying so, instead of moving it aside and recomputing."""
    rundir = tmp_path / "r"
    run(mixture_ic, rundir, tmax=0.1, dt_out=0.1, echo=False)
    with h5py.File(rundir / "snap_00001.h5", "r+") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(ValueError, match="schema version 99.*resume this run with the dustsph that wrote it"):
        run(mixture_ic, rundir, tmax=0.3, dt_out=0.1, echo=False)
    assert [p.name for p in list_snapshots(rundir)] == ["snap_00000.h5", "snap_00001.h5"]
    assert not list(rundir.glob("*.damaged"))
