"""The C heap of a run (glibc): its free pages given back to the system before tree builds (``malloc_trim``),
and kept in the heap between those trims (``mallopt``).

Block steps allocate arrays of a new size on every substep (the active rows, their neighbour lists and pair
coefficients, many inside numba's threads); glibc keeps the freed space in its arenas, fragmented, so the
RSS of a long run grew with its substeps although nothing leaked. :class:`TrimPolicy` trims before a tree
build once ``TRIM_UPDATES`` x N particle updates have passed since the last trim: trimming at every build
costs page faults; this keeps the RSS flat at no measurable cost (benchmarks/README.md). Between those
trims glibc's own defaults gave pages back too (the heap's top beyond a threshold, and every array above
the mmap threshold on its own mapping), and each substep took them back as page faults, zeroed by the
kernel: :func:`keep_heap_pages` turns that off for a run.
"""

from __future__ import annotations

import ctypes

TRIM_UPDATES = 8  # the heap is trimmed before a tree build after TRIM_UPDATES x N particle updates
HEAP_KEEP = 1 << 30  # bytes: glibc's trim and mmap thresholds for a run (keep_heap_pages)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (malloc.h)


def _libc(name: str, *argtypes):
    """glibc's function ``name``, or None where the C library has none (macOS). Looked up among the symbols
    the process has loaded (dlopen(NULL)), which hold the C library's: no library search at import."""
    try:
        f = getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):
        return None
    f.argtypes = list(argtypes)
    f.restype = ctypes.c_int
    return f


_MALLOC_TRIM = _libc("malloc_trim", ctypes.c_size_t)
_MALLOPT = _libc("mallopt", ctypes.c_int, ctypes.c_int)
_kept = False  # keep_heap_pages has run in this process


def release_free_memory() -> None:
    """Give the C heap's free pages back to the system (glibc ``malloc_trim(0)``; nothing elsewhere)."""
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)


def keep_heap_pages() -> None:
    """Keep freed pages in the C heap until the next trim (once per process; nothing without glibc): no trim
    of the heap's top when memory is freed (M_TRIM_THRESHOLD), and arrays below HEAP_KEEP from the heap
    instead of a mapping of their own, which goes back to the system at free (M_MMAP_THRESHOLD). The RSS
    then holds the largest working set between two trims."""
    global _kept
    if _kept or _MALLOPT is None:
        return
    _MALLOPT(_M_TRIM_THRESHOLD, HEAP_KEEP)
    _MALLOPT(_M_MMAP_THRESHOLD, HEAP_KEEP)
    _kept = True


class TrimPolicy:
    """Trim the heap at a tree build when ``TRIM_UPDATES`` x N particle updates have passed since the last
    trim (and at the first build); between trims the heap keeps its pages (:func:`keep_heap_pages`)."""

    def __init__(self):
        self.updates_at_trim = None  # particle updates at the last trim (None: not yet)
        keep_heap_pages()

    def before_build(self, updates: int, n: int) -> None:
        last = self.updates_at_trim
        if last is None or updates - last >= TRIM_UPDATES * n:
            release_free_memory()
            self.updates_at_trim = updates
