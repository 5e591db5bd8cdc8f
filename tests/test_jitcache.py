"""numba's cache saves are serialised across processes (dustsph.jitcache): without the lock, processes that
compile different signatures of one cached function at once can leave its index naming one signature and
the data file holding another's machine code, which a later load runs on the wrong types (how often, with
the four processes below: benchmarks/README.md)."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import textwrap
import threading
import time

from numba.core import caching

import dustsph.jitcache  # installs the lock


def test_a_save_waits_for_the_lock(tmp_path):
    cache = caching.IndexDataCacheFile(str(tmp_path), "f-1.py311", (0.0, 0))
    assert getattr(caching.IndexDataCacheFile.save, "dustsph_locked", False)
    done = threading.Event()
    with open(tmp_path / "f-1.py311.nbi.lock", "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        saver = threading.Thread(target=lambda: (cache.save(("sig", 1), b"code"), done.set()))
        saver.start()
        time.sleep(0.3)
        assert not done.is_set(), "the save did not wait for the lock"
        assert not (tmp_path / "f-1.py311.nbi").exists()
    saver.join(10)
    assert done.is_set()
    assert cache.load(("sig", 1)) == b"code"


MODULE = """
import numba as nb

@nb.njit(cache=True)
def weighted_sum(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * (i + 1)
    return s
"""
COMPILE = """
import sys, time
sys.path.insert(0, sys.argv[1])
import dustsph.jitcache
import numpy as np
import jc_mod
start = float(sys.argv[3])
while time.time() < start:
    pass
print(jc_mod.weighted_sum(np.arange(5, dtype=sys.argv[2])))
"""
DTYPES = ("int32", "float64", "int64", "float32")


def test_concurrent_compiles_of_four_signatures_load_right(tmp_path):
    """Four processes compile one cached function for four dtypes at the same moment, three rounds; a fresh
    process then loads every signature from the cache and must get each sum right."""
    (tmp_path / "jc_mod.py").write_text(MODULE)
    (tmp_path / "compile.py").write_text(COMPILE)
    check = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        import dustsph.jitcache
        import numpy as np
        import jc_mod
        print(*(jc_mod.weighted_sum(np.arange(5, dtype=d)) for d in {DTYPES!r}))
    """)
    for rnd in range(3):
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache{rnd}"))
        start = time.time() + 2.0
        procs = [
            subprocess.Popen(
                [sys.executable, str(tmp_path / "compile.py"), str(tmp_path), d, str(start)],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for d in DTYPES
        ]
        for p in procs:
            out, err = p.communicate(timeout=120)
            assert p.returncode == 0 and out.split() == ["40.0"], err[-2000:]
        cmd = [sys.executable, "-c", check]
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and r.stdout.split() == ["40.0"] * 4, (rnd, r.stdout, r.stderr[-2000:])


def test_every_module_with_cached_kernels_imports_the_lock():
    """The lock is installed by importing dustsph.jitcache; every module with ``cache=True`` kernels does, so
    no process compiles or loads a kernel before it."""
    from pathlib import Path

    root = Path(dustsph.jitcache.__file__).parent
    texts = {str(f.relative_to(root)): f.read_text() for f in sorted(root.rglob("*.py"))}
    missing = [f for f, t in texts.items() if "cache=True" in t and "jitcache" not in t]
    assert not missing, missing


def test_importing_dustsph_leaves_numba_unimported():
    """A bench child sets NUMBA_NUM_THREADS after importing dustsph and before numba: numba refuses a changed
    thread count once its threads run, and reads it again at the first compile."""
    r = subprocess.run(
        [sys.executable, "-c", "import sys, dustsph; print('numba' in sys.modules)"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.stdout.strip() == "False", r.stderr
