"""The run directory around a run: its lock, its restart point and its damaged files.

A run directory holds the outputs ``snap_NNNNN.h5`` (one every ``dt_out``), at most one ``checkpoint.h5``
(a restart file written between outputs: on SIGTERM/SIGINT, or every ``--checkpoint-every`` of wall-clock
time; it is not an output and names the output index it continues), ``run.log`` and, while a run writes
there, ``run.lock``.

- :class:`RunLock`: one writer per run directory. The lock is an ``flock`` on ``run.lock`` (released by the
  kernel when its process dies, also on NFS, where Linux maps it to a POSIX lock), and the file names its
  holder (pid, host, start, command). A second writer is refused with :class:`RunLocked` naming the holder;
  a ``run.lock`` left by a process that died (its content is still there, its lock is gone) is taken over
  with a message. Where the file system has no locks the pid of the holder is checked on this host.
- :func:`find_restart`: the newest valid output, or the checkpoint if it is later and continues that output.
  A file that cannot be read back whole is moved aside to ``NAME.damaged`` (never deleted) with a warning
  naming it, and the next older one is tried; one of a newer schema version stops the run instead.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .io import SNAP_RE, SchemaVersionError, Snapshot, SnapshotError, list_snapshots, read_snapshot

LOCK_NAME = "run.lock"
CHECKPOINT_NAME = "checkpoint.h5"

__all__ = ["CHECKPOINT_NAME", "LOCK_NAME", "Restart", "RunLock", "RunLocked", "find_restart", "move_aside"]


class RunLocked(ValueError):
    """The run directory is held by another live run (a ValueError: the command line exits with code 2)."""


def _holder_text(info: dict) -> str:
    """'pid 123 on host node1 since 2026-12-19 00:40:12 (dustsph run ic.h5 -o r)' from a lock's content."""
    text = f"pid {info.get('pid', '?')} on host {info.get('host', '?')}"
    if info.get("started"):
        text += f" since {info['started']}"
    if info.get("command"):
        text += f" ({info['command']})"
    return text


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, ValueError, TypeError, OverflowError):
        return True  # exists but not ours, or unreadable: assume alive
    return True


class RunLock:
    """The lock of one run directory (``run.lock``); :meth:`acquire` before writing, :meth:`release` after.

    Parameters
    ----------
    rundir : the run directory (must exist).
    """

    def __init__(self, rundir):
        self.rundir = Path(rundir)
        self.path = self.rundir / LOCK_NAME
        self.fd = None

    def acquire(self) -> dict | None:
        """Take the lock. Returns the content of a stale lock that was taken over (the holder died without
        releasing it), else None.

        Raises
        ------
        RunLocked : another live run holds the directory (the message names it).
        ValueError : the directory cannot be written.
        """
        import fcntl

        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                why = e.strerror or e
                raise ValueError(f"cannot write to the run directory {self.rundir}: {why}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                have_flock = True
            except BlockingIOError:
                info = _read_info(fd)
                os.close(fd)
                raise RunLocked(self._refusal(info)) from None
            except OSError:  # a file system without locks (ENOLCK, EOPNOTSUPP): the pid decides below
                have_flock = False
            try:  # a releasing holder unlinks the file: lock the file that is at the path now
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = _read_info(fd)
        if (
            previous
            and not have_flock
            and (previous.get("host") != socket.gethostname() or _pid_alive(previous.get("pid")))
        ):
            os.close(fd)
            raise RunLocked(
                self._refusal(previous) + f"; this file system has no locks: if that run has ended, "
                f"delete {self.path}"
            )
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "command": " ".join(["dustsph", *sys.argv[1:]]) if sys.argv else "dustsph",
        }
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        except OSError as e:  # a full disk
            os.close(fd)
            raise ValueError(f"cannot write to the run directory {self.rundir}: {e.strerror or e}") from None
        self.fd = fd
        return previous or None

    def _refusal(self, info: dict) -> str:
        holder = _holder_text(info) if info else "holder unknown"
        return (
            f"{self.rundir} is in use by another dustsph run ({holder}); wait for it to end, or stop it "
            "(on SIGTERM it writes a restart file)"
        )

    def release(self) -> None:
        """Remove ``run.lock`` and drop the lock (an exiting process drops it anyway)."""
        if self.fd is None:
            return
        try:
            if os.path.samestat(os.fstat(self.fd), os.stat(self.path)):
                os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


def stale_lock_message(previous: dict) -> str:
    """The log line for a lock taken over from a run that ended without releasing it."""
    return (
        f"took over the lock {LOCK_NAME} left by a run that ended without releasing it "
        f"({_holder_text(previous)}; that process is gone)"
    )


def _read_info(fd) -> dict:
    """The holder recorded in an open lock file ({} if empty; pid '?' if unreadable)."""
    try:
        raw = os.pread(fd, 65536, 0)
    except OSError:
        return {"pid": "?"}
    try:
        info = json.loads(raw.decode() or "{}")
    except (ValueError, UnicodeDecodeError):
        return {"pid": "?"}
    return info if isinstance(info, dict) else {"pid": "?"}


@dataclass
class Restart:
    """Where a run continues: the snapshot ``snap`` read from ``path`` (with its restart data) and the index
    of the newest output ``snap_NNNNN.h5`` (the next output is ``index + 1``)."""

    snap: Snapshot
    index: int
    path: Path


def move_aside(path: Path, why: str, log, suffix: str = "damaged") -> Path:
    """Rename ``path`` to ``NAME.<suffix>`` (``NAME.<suffix>.1``, ... if taken) and log a warning naming
    both and ``why``; returns the new path."""
    path = Path(path)
    target = path.with_name(f"{path.name}.{suffix}")
    k = 0
    while target.exists():
        k += 1
        target = path.with_name(f"{path.name}.{suffix}.{k}")
    os.replace(path, target)
    log(f"WARNING: {path.name} {why}; moved aside to {target.name} (not deleted)")
    return target


def _read_whole(path: Path) -> tuple[Snapshot | None, str]:
    """The snapshot at ``path`` with its restart data, or (None, why) if it cannot be read back whole."""
    try:
        snap = read_snapshot(path, restart=True)
        snap.particles.validate()
    except SchemaVersionError as e:  # a newer dustsph's run: say so, leave it alone
        raise ValueError(f"{e}; resume this run with the dustsph that wrote it") from None
    except (SnapshotError, OSError, KeyError, ValueError, TypeError, IndexError) as e:
        text = str(e).replace(f"{path}: ", "").strip()
        return None, text.splitlines()[0][:200] if text else type(e).__name__
    return snap, ""


def index_of(path: Path) -> int:
    """The output index of ``snap_NNNNN.h5``."""
    return int(SNAP_RE.match(Path(path).name).group(1))


def find_restart(rundir, log) -> Restart | None:
    """The restart point of ``rundir``: the newest output that reads back whole, or ``checkpoint.h5`` where it
    is later than that output and continues it (its recorded output index); None for a fresh run.

    Damaged files are moved aside (:func:`move_aside`). A checkpoint older than the newest output (superseded)
    is removed; one that continues another output than the newest (outputs moved or deleted) is moved aside
    to ``checkpoint.h5.unused``.
    """
    rundir = Path(rundir)
    newest = None
    for path in reversed(list_snapshots(rundir)):
        snap, why = _read_whole(path)
        if snap is not None:
            newest = Restart(snap, index_of(path), path)
            break
        move_aside(path, f"is damaged ({why})", log)
    ck = rundir / CHECKPOINT_NAME
    if not ck.exists():
        return newest
    snap, why = _read_whole(ck)
    if snap is None:
        move_aside(ck, f"is damaged ({why})", log)
        return newest
    idx = (snap.config.get("run") or {}).get("checkpoint", {}).get("output_index")
    if newest is not None and idx == newest.index and snap.time > newest.snap.time:
        return Restart(snap, idx, ck)
    if newest is not None and snap.time <= newest.snap.time:
        ck.unlink()
        log(f"removed {CHECKPOINT_NAME} (t={snap.time:.6g}): superseded by {newest.path.name}")
    else:
        have = newest.path.name if newest else "no output"
        move_aside(ck, f"continues output {idx}, but the newest valid output is {have}", log, "unused")
    return newest


def remove_leftovers(rundir, log) -> None:
    """Remove the temporary files of killed writers (``.snap_*.h5.tmpPID``, ``.checkpoint.h5.tmpPID``); call
    with the lock held, when no other writer can be at work in ``rundir``."""
    for p in Path(rundir).glob(".*.h5.tmp*"):
        try:
            p.unlink()
        except OSError as e:
            if e.errno != errno.ENOENT:
                log(f"WARNING: cannot remove the leftover temporary file {p.name}: {e.strerror}")
            continue
        log(f"removed the leftover temporary file {p.name} of a writer that was killed")
