"""numba's on-disk cache made safe for processes that compile at the same time.

numba (checked with 0.68) saves a compiled signature by reading the function's cache index, taking the first
free data-file number, and writing the index and the data back, with no lock. Two processes that compile
different signatures of one function at once can both take the same number: the index then names one
signature and the data file holds the other's machine code, which a later process loads and runs on the
wrong types (wrong numbers or a crash, without an error). A study's concurrent jobs and the test suite's two
workers start from a cold cache on a fresh machine. :func:`lock_saves` makes every save hold an exclusive
``flock`` on a file beside the index, so that one process at a time reads and extends it.

Every module with cached kernels imports this one, which installs the lock (not ``dustsph/__init__``:
importing numba there would fix its thread count before a bench child sets ``NUMBA_NUM_THREADS``).
"""

from __future__ import annotations

try:
    import fcntl
except ImportError:  # not POSIX: numba's own saves, unlocked
    fcntl = None

from numba.core import caching


def _locked(save):
    def save_locked(self, key, data):
        index = getattr(self, "_index_path", None)
        if fcntl is None or index is None:
            return save(self, key, data)
        with open(f"{index}.lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed
            return save(self, key, data)

    save_locked.dustsph_locked = True
    return save_locked


def lock_saves() -> None:
    """Serialise numba's cache saves across processes (once per process)."""
    cls = caching.IndexDataCacheFile
    if not getattr(cls.save, "dustsph_locked", False):
        cls.save = _locked(cls.save)


lock_saves()
