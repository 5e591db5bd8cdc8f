"""The run driver when its outputs cannot be written: a disk that fills up or turns read-only during a run,
an output folder that cannot be made. The run stops with one clear line and exit code 74 (2 before the
run starts), every snapshot already written stays intact and readable, no partial file is left, and a rerun
with room again resumes and ends identically to an uninterrupted run.

The file-system cases use a small tmpfs and a read-only bind mount (mounting needs root and CAP_SYS_ADMIN;
skipped with the reason elsewhere); the faked ENOSPC runs everywhere.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
import uuid

import h5py
import pytest
from test_cli import ROOT, _same_snapshots, dustsph, mixture_ic  # noqa: F401 - mixture_ic is a fixture

from dustsph import cli
from dustsph.errors import EXIT_INPUT, EXIT_OUTPUT
from dustsph.io import list_snapshots, read_snapshot

ARGS = ["--tmax", "0.12", "--dt-out", "0.02"]  # 7 outputs of ~63 kB


@pytest.fixture(scope="module")
def reference(mixture_ic, tmp_path_factory):  # noqa: F811
    rundir = tmp_path_factory.mktemp("ref") / "run"
    dustsph("run", mixture_ic, *ARGS, "-o", rundir, "--quiet")
    return rundir


def _intact(rundir, before=None):
    """Every snapshot reads back whole (and, with ``before``, is byte for byte what it was); no temporary."""
    for p in list_snapshots(rundir):
        read_snapshot(p, restart=True)
        if before and p.name in before:
            assert p.read_bytes() == before[p.name], p
    assert not list(rundir.glob(".*.tmp*")), list(rundir.iterdir())


@pytest.fixture
def tmpfs(tmp_path):
    """A fresh tmpfs of 200 kB at a folder of its own; yields (mount point, remount(options))."""
    mnt = tmp_path / f"fs-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        why = r.stderr.decode().strip() or "not root"
        pytest.skip(f"cannot mount a tmpfs here ({why}); the faked ENOSPC test runs instead")

    def remount(opts):
        subprocess.run(["mount", "-o", f"remount,{opts}", str(mnt)], check=True, capture_output=True)

    try:
        yield mnt, remount
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_disk_full_stops_cleanly_and_resumes(mixture_ic, reference, tmpfs):  # noqa: F811
    """A 200 kB file system fills up after a few snapshots: exit 74, one line saying what and where, the
    snapshots before intact; with room again the rerun resumes and ends as the uninterrupted run."""
    mnt, remount = tmpfs
    rundir = mnt / "run"
    r = dustsph("run", mixture_ic, *ARGS, "-o", rundir, "--quiet", check=False)
    assert r.returncode == EXIT_OUTPUT, r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("dustsph: warning: ")]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"dustsph: error: cannot write {rundir}/snap_000")
    assert "No space left on device" in lines[0] and "rerun the same command to resume" in lines[0]
    written = list_snapshots(rundir)
    assert 1 <= len(written) < 7
    _intact(rundir)
    remount("size=2m")
    dustsph("run", mixture_ic, *ARGS, "-o", rundir, "--quiet")
    assert f"resuming from {written[-1].name}" in (rundir / "run.log").read_text()
    _same_snapshots(reference / "snap_00006.h5", rundir / "snap_00006.h5")


def test_read_only_during_a_run(mixture_ic, reference, tmp_path):  # noqa: F811
    """The run directory turns read-only between two snapshots (a read-only bind mount over it while the
    run is stopped): exit 74, the earlier snapshots intact; once writable again the rerun takes over the
    lock left behind and resumes."""
    rundir = tmp_path / "run"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "dustsph.cli", "run", str(mixture_ic), *ARGS, "-o", str(rundir), "--quiet"],
        cwd=ROOT,
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while len(list_snapshots(rundir)) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGSTOP)
    before = {p.name: p.read_bytes() for p in list_snapshots(rundir)}
    bind = subprocess.run(["mount", "--bind", str(rundir), str(rundir)], capture_output=True)
    if bind.returncode == 0:
        subprocess.run(["mount", "-o", "remount,bind,ro", str(rundir)], check=True, capture_output=True)
    proc.send_signal(signal.SIGCONT)
    if bind.returncode != 0:
        proc.kill()
        proc.communicate()
        pytest.skip(f"cannot bind-mount here ({bind.stderr.decode().strip() or 'not root'})")
    try:
        err = proc.communicate(timeout=300)[1]
        assert proc.returncode == EXIT_OUTPUT, err
        assert "Read-only file system" in err.strip().splitlines()[-1] and "Traceback" not in err
        _intact(rundir, before)
    finally:
        subprocess.run(["umount", str(rundir)], capture_output=True)
    dustsph("run", mixture_ic, *ARGS, "-o", rundir, "--quiet")
    log = (rundir / "run.log").read_text()
    assert "took over the lock run.lock" in log  # the read-only run could not remove it
    _same_snapshots(reference / "snap_00006.h5", rundir / "snap_00006.h5")


def test_output_folder_that_cannot_be_made(mixture_ic, tmp_path, tmpfs, capsys):  # noqa: F811
    """Before the run starts: one line and exit code 2 (a bad -o), nothing written."""
    mnt, remount = tmpfs
    remount("ro")
    assert cli.main(["run", str(mixture_ic), *ARGS, "-o", str(mnt / "run")]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert err.strip() == f"dustsph: error: cannot create the run directory {mnt}/run: Read-only file system"
    assert cli.main(["setup", "box", "-o", str(mnt / "box.h5")]) == EXIT_INPUT
    err = capsys.readouterr().err.strip()
    assert err.startswith("dustsph: error: ") and "Read-only file system" in err and "\n" not in err
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    assert cli.main(["run", str(mixture_ic), *ARGS, "-o", str(blocker / "run")]) == EXIT_INPUT
    assert "cannot create the run directory" in capsys.readouterr().err
    assert blocker.read_text() == "keep me"


def test_faked_enospc_at_the_third_snapshot(mixture_ic, reference, tmp_path, monkeypatch, capsys):  # noqa: F811
    """ENOSPC raised by HDF5 while the third output is written (where no file system can be mounted):
    exit 74, the partial file removed, the two before intact; the rerun resumes and ends identically."""
    import dustsph.io as io

    real = h5py.File
    count = {"n": 0}

    class FullDisk(real):
        def __init__(self, name, mode="r", *a, **k):
            super().__init__(name, mode, *a, **k)
            if mode == "w":
                count["n"] += 1
                if count["n"] == 3:
                    self.close()
                    raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(io.h5py, "File", FullDisk)
    rundir = tmp_path / "run"
    assert cli.main(["run", str(mixture_ic), *ARGS, "-o", str(rundir), "--quiet"]) == EXIT_OUTPUT
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"dustsph: error: cannot write {rundir}/snap_00002.h5: [Errno 28] No space left")
    assert "the outputs written before are intact (newest snap_00001.h5)" in err and "\n" not in err
    assert [p.name for p in list_snapshots(rundir)] == ["snap_00000.h5", "snap_00001.h5"]
    _intact(rundir)
    monkeypatch.setattr(io.h5py, "File", real)
    assert cli.main(["run", str(mixture_ic), *ARGS, "-o", str(rundir), "--quiet"]) == 0
    _same_snapshots(reference / "snap_00006.h5", rundir / "snap_00006.h5")


def test_superseded_checkpoint_on_a_read_only_directory(tmp_path):
    """Removing the superseded restart file where the directory turned read-only (EROFS, even with no file to
    remove) is an output error (exit 74) naming the file, not an unexpected one: the race that the read-only
    test above hits when the directory turns read-only between an output and that removal."""
    from dustsph.driver import _drop_checkpoint
    from dustsph.errors import OutputError

    bind = subprocess.run(["mount", "--bind", str(tmp_path), str(tmp_path)], capture_output=True)
    if bind.returncode != 0:
        pytest.skip(f"cannot bind-mount here ({bind.stderr.decode().strip() or 'not root'})")
    try:
        subprocess.run(["mount", "-o", "remount,bind,ro", str(tmp_path)], check=True, capture_output=True)
        with pytest.raises(OutputError, match=r"cannot remove .*checkpoint.h5: .*Read-only file system"):
            _drop_checkpoint(tmp_path)
    finally:
        subprocess.run(["umount", "-l", str(tmp_path)], capture_output=True)
    _drop_checkpoint(tmp_path)  # writable again: no file, nothing to do
