"""A real Phantom binary continues a dustsph export for a few steps (skipped when ``phantom`` is not on PATH).

Build Phantom's two-fluid dusty-disc set-up as docs/phantom.md describes and put its ``bin/`` on PATH:
``PATH=/path/to/phantom/bin:$PATH pytest tests/interop/test_phantom_binary.py``. The disc is the interop
fixtures' 1 mm snapshot (2000 gas + 2000 dust particles, R_in = 10 au, t = 1.25, random v_z ~ 1e-3). Phantom
runs 0.002 code units (~0.3 yr; the innermost orbit takes ~30 yr), so the particles move by v dt on their
orbits: what comes back must be the same particles, masses, grains and star, a little further along.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from dustsph.interop import write_phantom
from dustsph.io import read_snapshot
from dustsph.particles import DUST, GAS
from dustsph.phantom import read_dump

PHANTOM = shutil.which("phantom")
pytestmark = pytest.mark.skipif(
    PHANTOM is None,
    reason="phantom is not on PATH: build Phantom's dusty-disc set-up (make "
    "SETUP=dustydisc, docs/phantom.md) and put its bin/ on PATH to run this test",
)
pytest.importorskip("sarracen", reason="sarracen writes and reads the dumps: pip install 'dustsph[interop]'")

DT = 0.002  # Phantom's run [code units, the same number in both codes]
# measured with Phantom v2026.0.1 (c524a12), both stars: the largest departure from the ballistic orbit in the
# star's field, |x - (x0 + v0 dt - x0 dt^2 / 2 r^3)| / (|v0| dt), is 0.027 (pressure and viscosity at the
# disc's inner edge), the median 2e-5; for velocities, |v - (v0 - x0 dt / r^3)| / |v0|: max 0.049, median 4e-5
X_MAX, X_MEDIAN = 0.15, 1e-3
V_MAX, V_MEDIAN = 0.25, 1e-3


def run_phantom(workdir, infile):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # a shared 2-core machine
    proc = subprocess.run(
        [PHANTOM, infile],
        cwd=workdir,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        timeout=600,
        check=False,
    )
    return proc.returncode, proc.stdout


def by_id(snap):
    p = snap.particles
    o = np.argsort(p.ids)
    return {k: getattr(p, k)[o] for k in ("pos", "vel", "mass", "species", "ids")}


@pytest.mark.parametrize("star", ["external", "sink"])
def test_phantom_continues_an_export(snapshots, tmp_path, star):
    snap = read_snapshot(snapshots["1mm"])
    t0 = snap.time
    write_phantom(snap, tmp_path / "disc_00000", star=star, tmax=t0 + DT, dtmax=DT / 2)
    rc, log = run_phantom(tmp_path, "disc.in")
    (tmp_path / "phantom.log").write_text(log)
    assert rc == 0, log[-3000:]
    for bad in (
        "assumes G=1",
        "G /= 1",
        "forcing code units",
        "FATAL",
        "ERROR",
        "incomplete",
        "unknown variable",
    ):
        assert bad not in log, (bad, log[-3000:])
    assert not re.search(r"sink particle \w+ not found", log)  # every sink property Phantom 2026 reads
    # Phantom's own account of what it read: code units, G, grains
    assert re.search(r"Length:\s+1\.496E\+15 cm", log) and re.search(r"Mass:\s+1\.988E\+33 g", log)
    assert re.search(r"G:\s+1\.000E\+00", log)
    assert re.search(r"Grain size =\s+0\.100\s+cm", log), log[-3000:]
    assert re.search(r"Grain density =\s+1\.00\s+g/cm\^3", log)
    assert "Locally isothermal eq of state" in log
    assert (tmp_path / "disc_00002").is_file(), sorted(p.name for p in tmp_path.iterdir())

    # the dump Phantom wrote, imported (the .in as Phantom rewrote it: the external star's mass is there)
    back = read_dump(tmp_path / "disc_00002", infile=tmp_path / "disc.in")
    assert back.time == pytest.approx(t0 + DT, rel=1e-12)
    a, b = by_id(snap), by_id(back)
    np.testing.assert_array_equal(b["ids"], a["ids"])
    np.testing.assert_array_equal(b["species"], a["species"])
    np.testing.assert_array_equal(b["mass"], a["mass"])
    assert back.grain_size_cm == pytest.approx(snap.grain_size_cm, rel=1e-15)
    assert back.grain_density_gcc == pytest.approx(snap.grain_density_gcc, rel=1e-15)
    pa, pb = snap.config["physics"], back.config["physics"]
    assert pb["M_star"] == pytest.approx(pa["M_star"], rel=1e-12)
    assert pb["r_acc"] == pytest.approx(pa["r_acc"], rel=1e-12)
    assert pb["cs0"] == pytest.approx(pa["cs0"], rel=1e-14) and pb["q"] == pa["q"]
    assert back.accreted_count.sum() == 0 and back.escaped_count.sum() == 0
    x0, v0 = a["pos"], a["vel"]
    r3 = np.linalg.norm(x0, axis=1)[:, None] ** 3
    vdt = np.linalg.norm(v0, axis=1) * DT
    dx = np.linalg.norm(b["pos"] - (x0 + v0 * DT - 0.5 * x0 / r3 * DT**2), axis=1) / vdt
    dv = np.linalg.norm(b["vel"] - (v0 - x0 / r3 * DT), axis=1) / np.linalg.norm(v0, axis=1)
    moved = np.linalg.norm(b["pos"] - x0, axis=1) / vdt
    print(
        f"star {star}: |x - ballistic| / (v dt) max {dx.max():.3g} median {np.median(dx):.3g}; "
        f"|v - ballistic| / v max {dv.max():.3g} median {np.median(dv):.3g}; moved / (v dt) median "
        f"{np.median(moved):.8f}"
    )
    assert np.median(moved) == pytest.approx(1.0, abs=1e-3)  # along their orbits, by v dt
    assert dx.max() < X_MAX and np.median(dx) < X_MEDIAN
    assert dv.max() < V_MAX and np.median(dv) < V_MEDIAN
    for code in (GAS, DUST):
        assert back.particles.count(code) == snap.particles.count(code)
