"""The C heap's free pages go back to the system before a tree build once 8 N particle updates have
passed since the last time (dustsph.memory, Simulation.new_tree): without it a long
block-step run's RSS grew with its substeps (glibc keeps the freed, fragmented space of the arrays allocated
per substep; measured 576 MB instead of 273 MB for 25 000 + 25 000 particles at R_in = 0.5 au over 1000 yr,
benchmarks/README.md). Between those trims a run keeps the freed pages in the heap (keep_heap_pages), so
that the next substep's arrays do not fault them in again."""

import numpy as np
import pytest

from dustsph import memory, setups, simulation
from dustsph.dust import add_dust
from dustsph.simulation import Simulation


def _rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024.0
    pytest.skip("no /proc/self/status")


@pytest.mark.parametrize("stepping,trim_updates", [("block", 8), ("global", 1)])
def test_heap_trimmed_before_tree_builds(monkeypatch, stepping, trim_updates):
    """A trim comes right before a tree build: at the first build and then at the first build after
    TRIM_UPDATES x N particle updates since the last trim, never more often."""
    monkeypatch.setattr(memory, "TRIM_UPDATES", trim_updates)
    builds = []  # (particle updates so far, trimmed just before, particles then)
    state = {"trimmed": False, "sim": None}
    tree_class = simulation.Tree

    def trim(pad):
        assert pad == 0 and not state["trimmed"], "two trims without a tree build between them"
        state["trimmed"] = True
        return 1

    def tree(*args, **kwargs):
        sim = state["sim"]
        builds.append((0 if sim is None else sim.updates, state["trimmed"], 0 if sim is None else sim.p.n))
        state["trimmed"] = False
        return tree_class(*args, **kwargs)

    monkeypatch.setattr(memory, "_MALLOC_TRIM", trim)
    monkeypatch.setattr(simulation, "Tree", tree)
    gas = setups.make("disc", ["N_gas=400", "R_in_au=5", "H_over_R=0.05", "seed=3"])
    sim = Simulation(add_dust(gas, "1mm", dust_fraction=0.01), {"time_stepping": stepping})
    state["sim"] = sim
    for _ in range(4 if stepping == "block" else 6):
        sim.advance(min(sim.timestep(), 0.5))
    assert builds and builds[0][1], "no trim before the first build"
    last = builds[0][0]
    for updates, trimmed, n in builds[1:]:  # N of the moment: accretion removes particles
        every = trim_updates * n
        assert trimmed == (updates - last >= every), (updates, last, every)
        if trimmed:
            last = updates
    assert sum(t for _, t, _ in builds) >= 3, builds


def test_release_without_malloc_trim_is_a_no_op(monkeypatch):
    monkeypatch.setattr(memory, "_MALLOC_TRIM", None)
    memory.release_free_memory()


@pytest.mark.skipif(memory._MALLOC_TRIM is None, reason="the C library has no malloc_trim")
def test_release_gives_fragmented_free_pages_back():
    """160 MB in 4 KB blocks (below glibc's mmap threshold, above numpy's small-block cache), of which one
    block in 32 is kept: no freed page can go back by shrinking the heap's top, only by malloc_trim."""
    memory.release_free_memory()
    base = _rss_mb()
    blocks = [np.ones(512) for _ in range(40_000)]
    kept = blocks[::32]
    del blocks
    fragmented = _rss_mb()
    memory.release_free_memory()
    trimmed = _rss_mb()
    assert fragmented - base > 120, (base, fragmented)
    assert fragmented - trimmed > 100, (base, fragmented, trimmed)
    assert len(kept) == 1250


_SECOND_BLOCK_FAULTS = """
import ctypes, resource, sys
from dustsph import memory

if sys.argv[1] == "keep":
    memory.keep_heap_pages()
libc = ctypes.CDLL(None)
libc.malloc.restype = ctypes.c_void_p
libc.free.argtypes = [ctypes.c_void_p]


def faults_of_a_block():
    # 64 MB, written whole, as numba's allocations (numpy's own ask the kernel for huge pages)
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    p = libc.malloc(64 << 20)
    ctypes.memset(p, 1, 64 << 20)
    libc.free(p)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0


faults_of_a_block()
print(faults_of_a_block())
"""


@pytest.mark.skipif(memory._MALLOPT is None, reason="the C library has no mallopt")
def test_kept_heap_pages_come_back_without_page_faults():
    """After keep_heap_pages a block freed and allocated again takes the heap's pages back: the second 64 MB
    block costs (almost) no page faults, where glibc's defaults map it anew and the kernel faults in and
    zeroes each of its 16 384 pages (what every block substep paid for its arrays at high resolution)."""
    import subprocess
    import sys

    def faults(mode):
        r = subprocess.run(
            [sys.executable, "-c", _SECOND_BLOCK_FAULTS, mode], capture_output=True, text=True, check=True
        )
        return int(r.stdout)

    default, kept = faults("default"), faults("keep")
    assert default > 8000, default
    assert kept < default / 20, (kept, default)


def test_keep_heap_pages_sets_both_thresholds_once(monkeypatch):
    """The trim and mmap thresholds, each to HEAP_KEEP, on the first call only."""
    calls = []
    monkeypatch.setattr(memory, "_MALLOPT", lambda param, value: calls.append((param, value)) or 1)
    monkeypatch.setattr(memory, "_kept", False)
    memory.keep_heap_pages()
    memory.keep_heap_pages()
    assert sorted(calls) == [(-3, memory.HEAP_KEEP), (-1, memory.HEAP_KEEP)]
