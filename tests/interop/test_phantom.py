"""dustsph.phantom: the units Phantom accepts, the .in file, Phantom dumps as dustsph snapshots (both ways).

Runs without Phantom: Phantom's G check is reproduced from its source (units.f90), and the dumps Phantom
itself wrote are small files in tests/interop/data/phantom (README there).
tests/interop/test_phantom_binary.py runs a real Phantom binary when one is on PATH.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

try:  # pytest.importorskip, also for a sarracen that is installed but cannot import (without scikit-learn)
    import sarracen
except ImportError as e:
    pytest.skip(f"sarracen is not importable ({e}); pip install 'dustsph[interop]'", allow_module_level=True)

from dustsph import phantom, setups, units
from dustsph.cli import main
from dustsph.config import check_physics
from dustsph.dust import add_dust
from dustsph.interop import _densities, phantom_header, write_phantom
from dustsph.io import read_snapshot, write_snapshot
from dustsph.particles import DUST, GAS
from dustsph.phantom import g_code, g_is_unity, infile_path, read_dump, read_infile

DATA = Path(__file__).resolve().parent / "data" / "phantom"
H_RTOL = 1.2e-7  # h goes through real*4 (float32 rounding 2^-24 ~ 6e-8)
CONV_RTOL = 1e-15  # a value through one unit conversion and back (cm -> code -> cm; polyk = 2/3 RK2 -> cs0)
AU_PHANTOM_CM, SOLARM_PHANTOM_G = 1.496e13, 1.9891e33  # Phantom physcon.f90: au, solarm
PHYSICS_KEYS = (
    "eos",
    "q",
    "R0",
    "gravity",
    "M_star",
    "r_acc",
    "zeta",
    "r_escape",
    "drag_mode",
    "backreaction",
)


def by_id(snap):
    p = snap.particles
    o = np.argsort(p.ids)
    return {k: getattr(p, k)[o] for k in ("pos", "vel", "mass", "h", "species", "ids", "rho")}


def write_dump(path, data: dict, header: dict, sinks: dict | None = None) -> Path:
    """A Phantom dump from columns and a header, with sarracen's writer (as the export does)."""
    sdf = sarracen.SarracenDataFrame({k: np.asarray(v) for k, v in data.items()}, params=header)
    sink = (
        None
        if sinks is None
        else sarracen.SarracenDataFrame(
            {k: np.asarray(v, dtype=np.float64) for k, v in sinks.items()}, params={}
        )
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        sarracen.write_phantom(str(path), sdf, sink)
    return Path(path)


def phantom_units_dump(
    snap,
    path,
    *,
    sink_at=(0.0, 0.0, 0.0),
    sink_vel=(0.0, 0.0, 0.0),
    n_sinks=1,
    header_changes=None,
    itype_changes=None,
    h_changes=None,
):
    """``snap`` as Phantom would hold it in its own disc units: au and M_sun of Phantom's physcon.f90, G = 1
    with Phantom's gg, the star a sink (moved to ``sink_at`` with ``sink_vel``, dustsph code units)."""
    lr = AU_PHANTOM_CM / units.UDIST_CM  # Phantom length unit in dustsph code lengths
    mr = SOLARM_PHANTOM_G / units.UMASS_G
    vr = math.sqrt(mr / lr)  # from G = 1 in both codes
    utime = math.sqrt(AU_PHANTOM_CM**3 / (phantom.GG_PHANTOM_CGS * SOLARM_PHANTOM_G))
    hdr = phantom_header(snap, star="sink")
    hdr.update(
        {
            "udist": np.float64(AU_PHANTOM_CM),
            "umass": np.float64(SOLARM_PHANTOM_G),
            "utime": np.float64(utime),
            "time": np.float64(snap.time / math.sqrt(lr**3 / mr)),
        }
    )
    for k in ("massoftype", "massoftype_7"):
        hdr[k] = np.float64(hdr[k] / mr)
    q = float(hdr["qfacdisc"])
    hdr["RK2"] = np.float64(hdr["RK2"] / vr**2 * lr ** (-2 * q))  # c_s^2 = polyk r^-2q in Phantom's units
    hdr["grainsize"] = np.float64(snap.grain_size_cm / AU_PHANTOM_CM)
    hdr["graindens"] = np.float64(snap.grain_density_gcc * AU_PHANTOM_CM**3 / SOLARM_PHANTOM_G)
    for k in (
        "maccr_gas",
        "maccr_dust",
        "mesc_gas",
        "mesc_dust",
        "naccr_gas",
        "naccr_dust",
        "nesc_gas",
        "nesc_dust",
    ):
        del hdr[k]  # a dump Phantom wrote has no dustsph records
    hdr["nptmass"] = np.int32(n_sinks)
    hdr.update(header_changes or {})
    p = snap.particles
    order = np.argsort(p.species, kind="stable")
    off, voff = np.asarray(sink_at), np.asarray(sink_vel)
    data = {
        "x": (p.pos[order, 0] + off[0]) / lr,
        "y": (p.pos[order, 1] + off[1]) / lr,
        "z": (p.pos[order, 2] + off[2]) / lr,
        "vx": (p.vel[order, 0] + voff[0]) / vr,
        "vy": (p.vel[order, 1] + voff[1]) / vr,
        "vz": (p.vel[order, 2] + voff[2]) / vr,
        "h": (p.h[order] / lr).astype(np.float32),
        "iorig": p.ids[order] + 1,
        "itype": np.where(p.species[order] == GAS, 1, 7).astype(np.int8),
    }
    for i, t in (itype_changes or {}).items():
        data["itype"][i] = t
    for i, h in (h_changes or {}).items():
        data["h"][i] = h
    phys = snap.config["physics"]
    sinks = {
        "x": [(off[0]) / lr] * n_sinks,
        "y": [off[1] / lr] * n_sinks,
        "z": [off[2] / lr] * n_sinks,
        "m": [phys["M_star"] / mr] * n_sinks,
        "h": [phys["r_acc"] / lr] * n_sinks,
        "hsoft": [0.0] * n_sinks,
        "maccreted": [0.0] * n_sinks,
        "spinx": [0.0] * n_sinks,
        "spiny": [0.0] * n_sinks,
        "spinz": [0.0] * n_sinks,
        "tlast": [0.0] * n_sinks,
        "vx": [voff[0] / vr] * n_sinks,
        "vy": [voff[1] / vr] * n_sinks,
        "vz": [voff[2] / vr] * n_sinks,
    }
    return write_dump(path, data, hdr, sinks if n_sinks else None)


@pytest.fixture(scope="module")
def snap1mm(snapshots):
    return read_snapshot(snapshots["1mm"])


# ------------------------------------------------------------------------------------------------ units
def test_export_passes_phantoms_G_check(snapshots, tmp_path):
    """Phantom's reader (units.f90 G_is_unity): |gg umass utime^2 / udist^3 - 1| < 1e-12 with its own gg."""
    dump = write_phantom(snapshots["1mm"], tmp_path / "disc_00001")
    prm = sarracen.read_phantom(str(dump), separate_types="all")[0].params
    G = g_code(prm["udist"], prm["umass"], prm["utime"])
    assert abs(G - 1.0) < 1e-12 and g_is_unity(prm["udist"], prm["umass"], prm["utime"])
    assert prm["udist"] == units.UDIST_CM and prm["umass"] == units.UMASS_G  # lengths, masses: dustsph's


def test_dustsph_time_unit_fails_phantoms_G_check():
    """What Phantom 2026.0.1 said of the old export: 'G = 9.997E-01' (external star), 'G = 0.99966' (sink)."""
    G = g_code(units.UDIST_CM, units.UMASS_G, units.UTIME_S)
    assert G == pytest.approx(0.99966, abs=5e-6) and f"{G:.3E}" == "9.997E-01"
    assert not g_is_unity(units.UDIST_CM, units.UMASS_G, units.UTIME_S)


def test_phantoms_own_units_pass_the_check():
    """The utime Phantom wrote for its disc units (au, solarm, G = 1; data/phantom/disc_00002) passes our copy
    of its check, and sets our copy of gg: Phantom computed that utime from its own gg."""
    prm = sarracen.read_phantom(str(DATA / "disc_00002"), separate_types="all")[0].params
    assert (prm["udist"], prm["umass"]) == (AU_PHANTOM_CM, SOLARM_PHANTOM_G)
    assert g_is_unity(prm["udist"], prm["umass"], prm["utime"])
    gg = prm["udist"] ** 3 / (prm["umass"] * prm["utime"] ** 2)
    assert gg == pytest.approx(phantom.GG_PHANTOM_CGS, rel=1e-14)


def test_time_ratio():
    assert phantom.TIME_RATIO == pytest.approx(math.sqrt(units.G_CGS / phantom.GG_PHANTOM_CGS), rel=1e-15)
    assert phantom.TIME_RATIO - 1 == pytest.approx(1.693e-4, rel=1e-3)


# ------------------------------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("star", ["external", "sink"])
def test_round_trip_dustsph_phantom_dustsph(snap1mm, tmp_path, star):
    """dustsph -> Phantom dump -> dustsph: equal, h to float32; the star from the .in file or the sink."""
    dump = write_phantom(snap1mm, tmp_path / "disc_00001", star=star)
    back = read_dump(dump, infile=infile_path(dump) if star == "external" else None)
    a, b = by_id(snap1mm), by_id(back)
    for k in ("ids", "species", "pos", "vel", "mass"):
        np.testing.assert_array_equal(b[k], a[k], err_msg=k)
    np.testing.assert_allclose(b["h"], a["h"], rtol=H_RTOL, atol=0)
    np.testing.assert_array_equal(b["rho"], _densities(snap1mm)[np.argsort(snap1mm.particles.ids)])
    assert back.time == snap1mm.time
    for k in ("accreted_mass", "escaped_mass", "accreted_count", "escaped_count", "initial_mass"):
        np.testing.assert_array_equal(getattr(back, k), getattr(snap1mm, k), err_msg=k)
    assert back.grain_size_cm == pytest.approx(snap1mm.grain_size_cm, rel=CONV_RTOL)
    assert back.grain_density_gcc == pytest.approx(snap1mm.grain_density_gcc, rel=CONV_RTOL)
    pa, pb = snap1mm.config["physics"], back.config["physics"]
    for k in PHYSICS_KEYS:
        assert pb[k] == pa[k], k
    assert pb["cs0"] == pytest.approx(pa["cs0"] * pa["R0"] ** pa["q"], rel=CONV_RTOL)  # R0 = 1 after import
    assert back.t_inject == snap1mm.t_inject
    assert back.config["setup"]["star"]["kind"] == star
    check_physics(pb)


def test_round_trip_gas_only(snapshots, tmp_path):
    snap = read_snapshot(snapshots["gas"])
    back = read_dump(write_phantom(snap, tmp_path / "gas_00000", star="sink"))
    assert back.particles.count(DUST) == 0 and back.grain_size_cm is None and "dust" not in back.config
    np.testing.assert_array_equal(by_id(back)["pos"], by_id(snap)["pos"])


def test_phantom_units_are_converted(snap1mm, tmp_path):
    """A disc in Phantom's own units (au, its solarm, G = 1 with its gg), the sink moved and moving: back in
    dustsph code units, in the star's frame, still Keplerian (times from G = 1 in both codes)."""
    shift, drift = np.array([0.01, -0.02, 0.003]), np.array([1e-3, 2e-3, -5e-4])
    dump = phantom_units_dump(snap1mm, tmp_path / "au_00000", sink_at=shift, sink_vel=drift)
    back = read_dump(dump)
    a, b = by_id(snap1mm), by_id(back)
    np.testing.assert_allclose(b["pos"], a["pos"], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(b["vel"], a["vel"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b["mass"], a["mass"], rtol=1e-14)
    np.testing.assert_array_equal(b["ids"], a["ids"] + 1)  # iorig, as Phantom numbers from 1
    phys = back.config["physics"]
    assert phys["M_star"] == pytest.approx(snap1mm.config["physics"]["M_star"], rel=1e-14)
    assert phys["r_acc"] == pytest.approx(snap1mm.config["physics"]["r_acc"], rel=1e-14)
    assert phys["cs0"] == pytest.approx(snap1mm.config["physics"]["cs0"], rel=1e-13)
    assert back.time == pytest.approx(snap1mm.time, rel=1e-14)
    assert back.grain_size_cm == pytest.approx(0.1, rel=1e-14)
    assert back.grain_density_gcc == pytest.approx(1.0, rel=1e-14)
    g = b["species"] == GAS
    R = np.hypot(b["pos"][g, 0], b["pos"][g, 1])
    vphi = (b["pos"][g, 0] * b["vel"][g, 1] - b["pos"][g, 1] * b["vel"][g, 0]) / R
    np.testing.assert_allclose(vphi * np.sqrt(R / phys["M_star"]), 1.0, rtol=1e-12)  # Keplerian, as set up
    assert back.config["setup"]["star"]["position"] == pytest.approx((shift).tolist(), rel=1e-13)


def test_accreted_and_killed_particles_go_to_the_records(snap1mm, tmp_path):
    """Phantom marks accreted particles with h < 0 and killed ones with h = 0 (part.F90)."""
    n_gas = snap1mm.particles.count(GAS)
    dump = phantom_units_dump(snap1mm, tmp_path / "dead_00000", h_changes={0: -0.5, 1: -0.3, n_gas: 0.0})
    back = read_dump(dump)
    p = back.particles
    m_g, m_d = (snap1mm.particles.mass[snap1mm.particles.species == s][0] for s in (GAS, DUST))
    assert p.count(GAS) == n_gas - 2 and p.count(DUST) == snap1mm.particles.count(DUST) - 1
    assert back.accreted_count.tolist() == [2, 0] and back.escaped_count.tolist() == [0, 1]
    assert back.accreted_mass == pytest.approx([2 * m_g, 0.0], rel=1e-14)
    assert back.escaped_mass == pytest.approx([0.0, m_d], rel=1e-14)
    assert back.initial_mass.sum() == pytest.approx(snap1mm.particles.mass.sum(), rel=1e-14)


# ------------------------------------------------------------------------------------------ Phantom's dumps
def test_import_phantoms_own_disc():
    """data/phantom/disc_00002: phantomsetup's dusty disc (sink star) after two Phantom steps, in au and
    Phantom's M_sun."""
    snap = read_dump(DATA / "disc_00002")
    p, phys, setup = snap.particles, snap.config["physics"], snap.config["setup"]
    assert (p.count(GAS), p.count(DUST)) == (200, 200)
    assert phys["M_star"] == pytest.approx(SOLARM_PHANTOM_G / units.MSUN_G, rel=1e-14)  # 1.000347
    assert setup["r_acc_au"] == pytest.approx(8.0 * AU_PHANTOM_CM / units.AU_CM, rel=1e-14)
    assert snap.time == pytest.approx(
        1.0 * math.sqrt((AU_PHANTOM_CM / units.UDIST_CM) ** 3 / (SOLARM_PHANTOM_G / units.UMASS_G)), rel=1e-14
    )
    assert setup["H_over_R"] == pytest.approx(0.05, rel=1e-5)  # disc.setup: H_R = 0.05 at R_ref = 100 au
    assert phys["eos"] == "power-law" and phys["q"] == 0.375 and phys["gravity"]
    assert snap.grain_size_cm == pytest.approx(0.1, rel=1e-12)
    assert snap.grain_density_gcc == pytest.approx(1.0, rel=1e-12)
    m = snap.species_mass()
    assert m[GAS] == pytest.approx(0.0099 * SOLARM_PHANTOM_G / units.MSUN_G, rel=1e-12)
    assert m[DUST] / m[GAS] == pytest.approx(0.01, rel=1e-12)
    assert 10.0 < setup["R_in_au"] < 20.0 and 250.0 < setup["R_out_au"] < 301.0
    g = p.species == GAS
    R = np.hypot(p.pos[g, 0], p.pos[g, 1])
    vphi = (p.pos[g, 0] * p.vel[g, 1] - p.pos[g, 1] * p.vel[g, 0]) / R
    ratio = np.median(vphi * np.sqrt(R / phys["M_star"]))
    assert 0.99 < ratio < 1.0  # Phantom's set-up: Keplerian less the pressure support (~0.5 % here)
    assert np.all(p.h > 0) and np.all(np.isfinite(p.pos))
    check_physics(phys)


def test_import_phantom_dump_of_an_export_with_its_infile(capsys, tmp_path):
    """data/phantom/ext_00002: Phantom's dump of an exported dustsph disc (external star, whose mass and
    accretion radius only the .in file holds)."""
    out = tmp_path / "ext.h5"
    assert main(["import", str(DATA / "ext_00002"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dustsph: error:") and "mass1" in err and "--infile" in err and not out.exists()
    assert main(["import", str(DATA / "ext_00002"), "--infile", str(DATA / "ext.in"), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "200 gas + 200 dust" in printed and "no accreted mass of its external star" in printed
    snap = read_snapshot(out)
    phys = snap.config["physics"]
    assert phys["M_star"] == 1.0 and phys["r_acc"] == 0.08 and phys["zeta"] == pytest.approx(0.1, rel=1e-6)
    assert phys["cs0"] == pytest.approx(0.05, rel=1e-14) and phys["q"] == 0.375
    assert snap.time == pytest.approx(0.002, rel=1e-12)
    assert snap.grain_size_cm == pytest.approx(0.1, rel=CONV_RTOL)
    assert snap.config["physics"]["drag_mode"] == "physical" and not phys["backreaction"]
    # the same with the star given by hand
    args = ["import", str(DATA / "ext_00002"), "--m-star", "1", "--r-acc", "8", "-o", str(out), "--force"]
    assert main(args) == 0
    assert read_snapshot(out).config["physics"]["r_acc"] == pytest.approx(0.08, rel=1e-14)


def test_imported_disc_takes_dust_and_runs(tmp_path):
    """A Phantom disc imported gas-only starts a dustsph run: add-dust, then a few steps of dustsph run."""
    from dustsph.driver import run

    gas = tmp_path / "gas.h5"
    assert main(["import", str(DATA / "disc_00002"), "--gas-only", "--set", "zeta=0.2", "-o", str(gas)]) == 0
    snap = read_snapshot(gas)
    assert snap.particles.count(DUST) == 0 and snap.config["physics"]["zeta"] == 0.2
    assert snap.accreted_mass[DUST] == 0.0 and snap.initial_mass[DUST] == 0.0
    ic = write_snapshot(tmp_path / "ic.h5", add_dust(snap, "1cm"))
    final = read_snapshot(run(ic, tmp_path / "run", duration=0.002, dt_out=0.002, echo=False))
    p0, p1 = by_id(read_snapshot(ic)), by_id(final)
    assert final.time == pytest.approx(snap.time + 0.002, rel=1e-12)
    np.testing.assert_array_equal(p1["ids"], p0["ids"])
    v = np.linalg.norm(p0["vel"], axis=1)
    moved = np.linalg.norm(p1["pos"] - p0["pos"], axis=1)
    np.testing.assert_allclose(moved, v * 0.002, rtol=0.05)  # on their orbits, a few steps on


# ------------------------------------------------------------------------------------------ the .in file
def test_infile_matches_the_dump(snap1mm, tmp_path):
    dump = write_phantom(snap1mm, tmp_path / "disc_00001")
    opts = read_infile(tmp_path / "disc.in")
    phys = snap1mm.config["physics"]
    assert opts["dumpfile"] == "disc_00001" and opts["logfile"] == "disc01.log"
    assert (opts["ieos"], opts["iexternalforce"], opts["idrag"], opts["nfulldump"]) == ("3", "1", "1", "1")
    assert float(opts["mass1"]) == phys["M_star"]
    assert float(opts["accradius1"]) == float(opts["accradius1_hard"]) == phys["r_acc"]
    assert float(opts["alpha"]) == float(opts["alphamax"]) == phys["zeta"] and opts["disc_viscosity"] == "T"
    assert float(opts["grainsize"]) == snap1mm.grain_size_cm and float(opts["graindens"]) == 1.0
    assert opts["icut_backreaction"] == "1"  # BF05: no backreaction
    assert float(opts["tmax"]) == snap1mm.time + 2 * math.pi and float(opts["dtmax"]) == 0.5  # run.dt_out
    assert float(opts["rkill"]) == phys["r_escape"] and float(opts["hfact"]) == 1.0  # quintic
    assert "irealvisc" not in opts  # Phantom reads it only without disc_viscosity (it warns otherwise)
    prm = sarracen.read_phantom(str(dump), separate_types="all")[0].params
    assert 2.0 / 3.0 * float(prm["RK2"]) == pytest.approx(phys["cs0"] ** 2, rel=1e-15)  # polyk, R0 = 1


def test_infile_sink_kernel_and_times(snap1mm, tmp_path):
    write_phantom(snap1mm, tmp_path / "sink_00001", star="sink", kernel="cubic", tmax=2.0, dtmax=0.25)
    opts = read_infile(tmp_path / "sink.in")
    assert opts["iexternalforce"] == "0" and "mass1" not in opts and float(opts["f_acc"]) == 1.0
    assert float(opts["hfact"]) == 1.2 and float(opts["tmax"]) == 2.0 and float(opts["dtmax"]) == 0.25
    assert "kernel = M4" not in (tmp_path / "sink.in").read_text()  # cubic is M4: nothing to warn of


def test_cli_export_writes_the_infile_and_refuses_to_overwrite(snapshots, tmp_path, capsys):
    dump = tmp_path / "disc_00001"
    assert main(["export", str(snapshots["1mm"]), "-o", str(dump), "--tmax", "2orbits"]) == 0
    out = capsys.readouterr().out
    assert "disc.in" in out and "phantom disc.in" in out
    assert float(read_infile(tmp_path / "disc.in")["tmax"]) == pytest.approx(4 * math.pi, rel=1e-15)
    dump.unlink()
    assert main(["export", str(snapshots["1mm"]), "-o", str(dump)]) == 2  # the .in exists
    assert "disc.in exists" in capsys.readouterr().err and not dump.exists()
    assert main(["export", str(snapshots["1mm"]), "-o", str(dump), "--no-infile"]) == 0
    assert main(["export", str(snapshots["1mm"]), "-o", str(tmp_path / "b_00000"), "--tmax", "0.5"]) == 2
    assert "tmax = 0.5 must be later" in capsys.readouterr().err and not (tmp_path / "b_00000").exists()
    assert main(["export", str(snapshots["1mm"]), "-o", str(tmp_path / "c_00000"), "--dtmax", "-1"]) == 2
    assert "dtmax = -1.0 must be > 0" in capsys.readouterr().err


def test_sink_needs_star_gravity(tmp_path):
    box = setups.make("box", ["n_x=4"])
    with pytest.raises(ValueError, match="no star gravity"):
        write_phantom(box, tmp_path / "box_00000", star="sink")
    write_phantom(box, tmp_path / "box_00000")  # 'external' without gravity: no star
    assert read_infile(tmp_path / "box.in")["iexternalforce"] == "0"
    assert "periodic" in (tmp_path / "box.in").read_text()  # said as not carried over


# ------------------------------------------------------------------------------------------------ bad input
def test_bad_dumps_are_refused_in_one_line(snap1mm, tmp_path, capsys):
    n_gas = snap1mm.particles.count(GAS)
    cases = {
        "two_sinks": ({"n_sinks": 2}, "2 sink particles"),
        "boundary": ({"itype_changes": {0: 3}}, "3 (boundary)"),
        "two_dust": (
            {"itype_changes": {n_gas: 8}, "header_changes": {"ntypes": np.int32(10)}},
            "2 dust species",
        ),
        "adiabatic": ({"header_changes": {"ieos": np.int32(2)}}, "ieos = 2"),
        "corotating": (
            {"n_sinks": 0, "header_changes": {"iexternalforce": np.int32(2)}},
            "iexternalforce = 2",
        ),
        "small": (
            {"header_changes": {"file_identifier": "ST:Phantom small dump"}},
            "not a full Phantom dump",
        ),
    }
    for name, (kw, msg) in cases.items():
        dump = phantom_units_dump(snap1mm, tmp_path / f"{name}_00000", **kw)
        out = tmp_path / f"{name}.h5"
        assert main(["import", str(dump), "-o", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith("dustsph: error:") and msg in err and err.count("\n") == 1, (name, err)
        assert not out.exists()
    junk = tmp_path / "junk_00000"
    junk.write_bytes(b"\x00" * 64)
    assert main(["import", str(junk), "-o", str(tmp_path / "j.h5")]) == 2
    assert "not a Phantom dump" in capsys.readouterr().err
    assert main(["import", str(tmp_path / "missing"), "-o", str(tmp_path / "m.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
    ok = phantom_units_dump(snap1mm, tmp_path / "ok_00000")
    assert main(["import", str(ok), "-o", str(tmp_path / "ok.h5")]) == 0
    assert main(["import", str(ok), "-o", str(tmp_path / "ok.h5")]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert main(["import", str(ok), "-o", str(tmp_path / "k.h5"), "--set", "nonsense=1"]) == 2
    assert "unknown parameter 'nonsense'" in capsys.readouterr().err


def test_import_of_a_dustsph_snapshot(snapshots, tmp_path, capsys):
    """A study can start from a dustsph snapshot too: checked, its dust left out with --gas-only."""
    out = tmp_path / "gas.h5"
    assert main(["import", str(snapshots["1mm"]), "--gas-only", "-o", str(out)]) == 0
    assert "2000 dust particles left out" in capsys.readouterr().out
    snap, ref = read_snapshot(out), read_snapshot(snapshots["1mm"])
    assert snap.particles.count(DUST) == 0 and snap.grain_size_cm is None and "dust" not in snap.config
    np.testing.assert_array_equal(snap.particles.pos, ref.particles.pos[ref.particles.species == GAS])
    assert snap.accreted_mass[GAS] == ref.accreted_mass[GAS] and snap.initial_mass[DUST] == 0.0
    assert main(["import", str(snapshots["1mm"]), "--infile", "x.in", "-o", str(tmp_path / "y.h5")]) == 2
    assert "Phantom dumps only" in capsys.readouterr().err


def test_data_files_are_phantoms():
    """The test data were written by Phantom 2026.0.1 itself (their file identifiers say so)."""
    for name in ("disc_00002", "ext_00002"):
        prm = sarracen.read_phantom(str(DATA / name), separate_types="all")[0].params
        assert prm["file_identifier"].startswith("FT:Phantom:2026.0.1"), name
