"""Giving the C heap's free pages back to the system before tree builds (glibc ``malloc_trim``).

Block steps allocate arrays of a new size on every substep (the active rows, their neighbour lists and pair
coefficients, many inside numba's threads); glibc keeps the freed space in its arenas, fragmented, so the
RSS of a long run grew with its substeps although nothing leaked. :class:`TrimPolicy` trims before a tree
build once ``TRIM_UPDATES`` x N particle updates have passed since the last trim: trimming at every build
costs page faults; this keeps the RSS flat at no measurable cost (benchmarks/README.md).
"""

from __future__ import annotations

TRIM_UPDATES = 8  # the heap is trimmed before a tree build after TRIM_UPDATES x N particle updates


def _libc_malloc_trim():
    """glibc's ``malloc_trim``, or None where the C library has none (macOS). Looked up among the symbols
    the process has loaded (dlopen(NULL)), which hold the C library's: no library search at import."""
    import ctypes

    try:
        f = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None
    f.argtypes = [ctypes.c_size_t]
    f.restype = ctypes.c_int
    return f


_MALLOC_TRIM = _libc_malloc_trim()


def release_free_memory() -> None:
    """Give the C heap's free pages back to the system (glibc ``malloc_trim(0)``; nothing elsewhere)."""
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)


class TrimPolicy:
    """Trim the heap at a tree build when ``TRIM_UPDATES`` x N particle updates have passed since the last
    trim (and at the first build)."""

    def __init__(self):
        self.updates_at_trim = None  # particle updates at the last trim (None: not yet)

    def before_build(self, updates: int, n: int) -> None:
        last = self.updates_at_trim
        if last is None or updates - last >= TRIM_UPDATES * n:
            release_free_memory()
            self.updates_at_trim = updates
