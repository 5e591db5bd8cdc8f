"""Phantom dumps: written with sarracen's writer, read back by sarracen.read_phantom (and SPLASH, if
installed)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

# pytest.importorskip, also for a sarracen that is installed but cannot import (e.g. without scikit-learn)
try:
    import sarracen
except ImportError as e:
    pytest.skip(f"sarracen is not importable ({e}); pip install 'dustsph[interop]'", allow_module_level=True)

from dustsph import phantom, units
from dustsph.cli import main
from dustsph.interop import IDUST, IGAS, write_phantom
from dustsph.io import read_snapshot, write_snapshot
from dustsph.particles import DUST, GAS

H_RTOL = 1.2e-7  # h is stored as real*4, as Phantom does (float32 rounding: 2^-24 ~ 6e-8)


def species(snap, code):
    p = snap.particles
    sel = p.species == code
    order = np.argsort(p.ids[sel])
    return {k: getattr(p, k)[sel][order] for k in ("pos", "vel", "mass", "h", "ids")}


def by_iorig(sdf):
    return sdf.sort_values("iorig").reset_index(drop=True)


@pytest.fixture(scope="module")
def dump(snapshots, tmp_path_factory):
    path = tmp_path_factory.mktemp("phantom") / "disc_00001"
    write_phantom(snapshots["1mm"], path)
    return path


def test_round_trip_keeps_particles(snapshots, dump):
    """Positions, velocities, masses, h, particle types and ids survive the round trip through sarracen."""
    snap = read_snapshot(snapshots["1mm"])
    frames = sarracen.read_phantom(str(dump), separate_types="all")
    assert len(frames) == 2  # gas, dust; no sinks with the default external star
    for sdf, code, itype in ((frames[0], GAS, IGAS), (frames[1], DUST, IDUST)):
        ref = species(snap, code)
        sdf = by_iorig(sdf)
        assert len(sdf) == len(ref["ids"])
        assert set(sdf["itype"].unique()) == {itype}
        np.testing.assert_array_equal(sdf["iorig"].to_numpy(), ref["ids"])
        np.testing.assert_array_equal(sdf[["x", "y", "z"]].to_numpy(), ref["pos"])
        np.testing.assert_array_equal(sdf[["vx", "vy", "vz"]].to_numpy(), ref["vel"])
        np.testing.assert_allclose(sdf["h"].to_numpy(), ref["h"], rtol=H_RTOL, atol=0)
        assert sdf.params["mass"] == ref["mass"][0]  # one mass per type, exactly
        assert np.all(sdf["rho"].to_numpy() > 0)
    # one frame with a mass column per particle, as sarracen builds it for mixed types
    sdf = sarracen.read_phantom(str(dump), separate_types=None)
    p = snap.particles
    assert len(sdf) == p.n
    for code, itype in ((GAS, IGAS), (DUST, IDUST)):
        np.testing.assert_array_equal(
            sdf.loc[sdf.itype == itype, "mass"].unique(), np.unique(p.mass[p.species == code])
        )


def test_header_units_grains_and_records(snapshots, dump):
    snap = read_snapshot(snapshots["1mm"])
    prm = sarracen.read_phantom(str(dump), separate_types="all")[1].params
    assert "Phantom" in prm["file_identifier"] and prm["file_identifier"].startswith("FT")
    # lengths and masses as dustsph's; the time unit from G = 1 with Phantom's constant (test_phantom.py)
    assert prm["udist"] == units.UDIST_CM and prm["umass"] == units.UMASS_G
    assert prm["utime"] == phantom.UTIME_S
    assert prm["time"] == snap.time
    assert prm["npartoftype"] == 2000 and prm["npartoftype_7"] == 2000 and prm["nparttot"] == 4000
    assert prm["ndustlarge"] == 1 and prm["ndustsmall"] == 0 and prm["idust"] == IDUST
    # grain size and density in code units, as Phantom stores them
    assert prm["grainsize"] * prm["udist"] == pytest.approx(snap.grain_size_cm, rel=1e-14)
    assert prm["graindens"] * prm["umass"] / prm["udist"] ** 3 == pytest.approx(
        snap.grain_density_gcc, rel=1e-14
    )
    phys = snap.config["physics"]
    assert prm["hfact"] == phys["hfact"] and prm["alpha"] == phys["zeta"]
    assert prm["ieos"] == 3 and prm["qfacdisc"] == phys["q"]
    assert prm["RK2"] == pytest.approx(1.5 * phys["cs0"] ** 2 * phys["R0"] ** (2 * phys["q"]), rel=1e-14)
    assert prm["iexternalforce"] == 1  # the star: Phantom's fixed point mass
    assert prm["maccr_dust"] == snap.accreted_mass[DUST] and prm["naccr_dust"] == 5 and prm["nesc_dust"] == 2


def test_star_as_sink_particle(snapshots, tmp_path):
    snap = read_snapshot(snapshots["1mm"])
    path = write_phantom(snap, tmp_path / "sink_00001", star="sink")
    gas, _, sinks = sarracen.read_phantom(str(path), separate_types="all")
    assert len(sinks) == 1
    phys = snap.config["physics"]
    assert sinks["m"].iloc[0] == phys["M_star"] and sinks["h"].iloc[0] == phys["r_acc"]
    assert sinks["maccreted"].iloc[0] == pytest.approx(snap.accreted_mass.sum())
    assert gas.params["nptmass"] == 1 and gas.params["iexternalforce"] == 0


def test_gas_only_snapshot(snapshots, tmp_path):
    path = write_phantom(snapshots["gas"], tmp_path / "gas_00000")
    sdf = sarracen.read_phantom(str(path))
    assert len(sdf) == 2000 and set(sdf["itype"].unique()) == {IGAS}
    assert sdf.params["ndustlarge"] == 0 and "grainsize" not in sdf.params


def test_unequal_masses_are_refused(snapshots, tmp_path):
    snap = read_snapshot(snapshots["gas"])
    snap.particles.mass[0] *= 1.5
    with pytest.raises(ValueError, match="one mass per particle type"):
        write_phantom(snap, tmp_path / "bad_00000")
    assert not (tmp_path / "bad_00000").exists()


def test_cli_export(snapshots, tmp_path, capsys):
    out = tmp_path / "cli_00001"
    assert main(["export", "--format", "phantom", str(snapshots["1mm"]), "-o", str(out)]) == 0
    assert out.is_file() and "itype 7" in capsys.readouterr().out
    assert len(sarracen.read_phantom(str(out), separate_types="all")) == 2
    assert main(["export", str(snapshots["1mm"]), "-o", str(out)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err
    assert main(["export", str(snapshots["1mm"]), "-o", str(out), "--force", "--star", "sink"]) == 0
    assert main(["export", "--format", "gadget", str(snapshots["1mm"]), "-o", str(tmp_path / "x")]) == 2
    assert "allowed: phantom" in capsys.readouterr().err
    notsnap = tmp_path / "notes.txt"
    notsnap.write_text("not a snapshot")
    assert main(["export", str(notsnap), "-o", str(tmp_path / "y")]) == 2
    assert "not a dustsph snapshot" in capsys.readouterr().err
    bad = read_snapshot(snapshots["gas"])
    bad.particles.mass[:10] *= 2
    write_snapshot(tmp_path / "bad.h5", bad)
    assert main(["export", str(tmp_path / "bad.h5"), "-o", str(tmp_path / "z")]) == 2
    assert "massoftype" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("splash") is None, reason="SPLASH is not installed (apt-get install splash)")
def test_splash_reads_the_dump(snapshots, dump, tmp_path):
    """SPLASH's own Phantom reader: the right particle types and the positions in its units."""
    local = tmp_path / dump.name
    shutil.copy(dump, local)
    proc = subprocess.run(
        ["splash", "to", "ascii", local.name, "-f", "phantom"],
        cwd=tmp_path,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "ERROR" not in proc.stdout, proc.stdout[-2000:]
    assert "n(gas) = 2000" in proc.stdout and "mm dust) = 2000" in proc.stdout
    lines = (tmp_path / f"{local.name}.ascii").read_text().splitlines()
    unit_row = next(i for i, ln in enumerate(lines) if ln.startswith("# units:")) + 1
    units_x = float(lines[unit_row].split()[1])
    labels = lines[unit_row + 3]
    assert "v_z" in labels and "h [" in labels
    data = np.array([[float(v) for v in ln.split()] for ln in lines if ln and not ln.startswith("#")])
    snap = read_snapshot(snapshots["1mm"])
    p = snap.particles
    order = np.argsort(p.species, kind="stable")  # gas first, then dust, as in the dump
    assert data.shape[0] == p.n
    np.testing.assert_allclose(data[:, 0] / units_x, p.pos[order, 0], rtol=1e-12)
    np.testing.assert_array_equal(
        data[:, -1], np.where(p.species[order] == GAS, 1, 8)
    )  # splash's type 8: dust 1
