"""dustsph.summary: Stokes numbers, mu = 1 radius, accretion/escape, resolution and alpha_SS per grain
size."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dustsph import units
from dustsph.analysis.interpolate import azimuthal_average
from dustsph.eos import sound_speed
from dustsph.io import read_snapshot
from dustsph.particles import DUST, GAS
from dustsph.summary import format_summary, main, run_summary

ST_RTOL = 1e-10  # Stokes numbers against a brute-force numpy evaluation of the same sums
MU_RTOL = 0.05  # mu at the reported mu = 1 radius (log mu interpolated linearly on a 64-point log grid)


def _w_m4(r, h):
    q = r / h
    w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
    return w / (np.pi * h**3)


def brute_force_stokes(snap):
    """St = Omega t_s, t_s = s rho_int / (rho_gas c_s), rho_gas = sum_gas m W(|r_d - r_g|, h_d) (numpy)."""
    p = snap.particles
    d, g = p.species == DUST, p.species == GAS
    pd, pg = p.pos[d], p.pos[g]
    rho = np.zeros(d.sum())
    for i0 in range(0, len(pd), 500):
        r = np.linalg.norm(pd[i0 : i0 + 500, None, :] - pg[None, :, :], axis=2)
        rho[i0 : i0 + 500] = (p.mass[g][None, :] * _w_m4(r, p.h[d][i0 : i0 + 500, None])).sum(axis=1)
    phys = snap.config["physics"]
    R = np.hypot(pd[:, 0], pd[:, 1])
    ts = (
        units.cm_to_code(snap.grain_size_cm)
        * units.gcc_to_code(snap.grain_density_gcc)
        / (rho * sound_speed(pd, phys))
    )
    return np.sqrt(phys["M_star"] / R**3) * ts


@pytest.fixture(scope="module")
def summary(snapshots):
    return run_summary([snapshots["gas"], snapshots["1um"], snapshots["1mm"].parent, snapshots["10m"]])


def test_one_entry_per_grain_size(summary):
    assert [r["grain_label"] for r in summary["runs"]] == ["gas only", "1um", "1mm", "10m"]
    json.dumps(summary)  # plain JSON, for the workflow report


def test_stokes_numbers(snapshots, summary):
    snap = read_snapshot(snapshots["1mm"])
    st = brute_force_stokes(snap)
    got = summary["runs"][2]["stokes"]
    assert got["min"] == pytest.approx(st.min(), rel=ST_RTOL)
    assert got["median"] == pytest.approx(np.median(st), rel=ST_RTOL)
    assert got["max"] == pytest.approx(st.max(), rel=ST_RTOL)
    # St scales with the grain size at fixed gas (same disc, dust on the same gas particles)
    st_um, st_10m = (summary["runs"][i]["stokes"]["median"] for i in (1, 3))
    assert st_um == pytest.approx(got["median"] * 1e-3, rel=1e-10)
    assert st_10m == pytest.approx(got["median"] * 1e4, rel=1e-10)
    assert summary["runs"][0]["stokes"]["min"] is None


def test_mu_one_radius(snapshots, summary):
    """At the reported radius the midplane mu = rho_gas c_s / (Omega s rho_int) is 1; mu > 1 inside it."""
    r = summary["runs"][2]
    assert r["mu_gt_1"] == "inside" and len(r["mu1_radius_au"]) == 1
    snap = read_snapshot(snapshots["1mm"])
    p = snap.particles
    g = p.species == GAS
    R1 = units.au_to_code(r["mu1_radius_au"][0])
    rho = azimuthal_average(p.pos[g], p.h[g], p.mass[g], np.array([R1]), np.zeros(1))[0, 0]
    phys = snap.config["physics"]
    cs = sound_speed(np.array([[R1, 0.0, 0.0]]), phys)[0]
    mu = rho * cs / (np.sqrt(phys["M_star"] / R1**3) * units.cm_to_code(0.1) * units.gcc_to_code(1.0))
    assert mu == pytest.approx(1.0, rel=MU_RTOL)
    assert summary["runs"][1]["mu_gt_1"] == "everywhere"  # 1 um: drag-dominated everywhere
    assert summary["runs"][3]["mu_gt_1"] == "nowhere"  # 10 m: nowhere


def test_accreted_and_escaped(summary):
    r = summary["runs"][2]
    acc, esc = r["accreted"], r["escaped"]
    assert (acc["count_gas"], acc["count_dust"]) == (3, 5)
    assert (esc["count_gas"], esc["count_dust"]) == (0, 2)
    assert acc["fraction_dust"] == pytest.approx(5 / 2007, rel=1e-12)
    assert r["mass_balance"] < 1e-12
    assert r["time_since_injection_yr"] == pytest.approx(units.code_to_yr(1.0), rel=1e-12)


def test_resolution_and_alpha(snapshots, summary):
    r = summary["runs"][2]["resolution"]
    snap = read_snapshot(snapshots["1mm"])
    p = snap.particles
    g = p.species == GAS
    R = np.hypot(p.pos[g, 0], p.pos[g, 1])
    H = sound_speed(p.pos[g], snap.config["physics"]) / np.sqrt(1.0 / R**3)
    assert r["unresolved_fraction"] == pytest.approx(np.mean(p.h[g] / H > 1), abs=1e-12)
    assert r["unresolved_fraction"] > 0.5  # 2000 particles do not resolve H/R = 0.05
    assert r["unresolved_R_au"][0] == pytest.approx(units.code_to_au(R.min()), rel=1e-9)
    for b in r["bins"]:
        assert b["alpha_ss"] == pytest.approx(0.1 * b["h_over_H"] / 10, rel=1e-12)
    assert r["alpha_ss_min"] <= r["alpha_ss_at_R0"] <= r["alpha_ss_max"]


def test_earlier_summaries_merge(snapshots, summary, tmp_path):
    """Runs summarised one at a time (the workflow's summarise_run, JSON) merge into the table of all of them,
    equal to summarising their snapshots together; a size summarised twice is an error naming both."""
    one = tmp_path / "1mm.json"
    one.write_text(json.dumps(run_summary([snapshots["1mm"].parent])))
    merged = run_summary([snapshots["10m"], one, snapshots["gas"], snapshots["1um"]])
    assert json.dumps(merged, sort_keys=True) == json.dumps(summary, sort_keys=True)
    with pytest.raises(ValueError, match=r"two summaries of the 1mm run: snapshots and .*1mm.json"):
        run_summary([snapshots["1mm"], one])
    (tmp_path / "bad.json").write_text('{"runs": 3}')
    with pytest.raises(ValueError, match="bad.json: not a dustsph summary"):
        run_summary([tmp_path / "bad.json"])


def test_flags_and_table(summary):
    runs = {r["grain_label"]: r for r in summary["runs"]}
    assert not summary["trustworthy"]
    assert any(f.startswith("unresolved") for f in runs["1mm"]["flags"])
    assert any(f.startswith("overdamped") for f in runs["1um"]["flags"])  # h > c_s t_s for small grains
    assert not any(f.startswith("overdamped") for f in runs["10m"]["flags"])
    text = format_summary(summary)
    lines = text.splitlines()
    assert lines[1].split()[:3] == ["size", "t-t_inj[yr]", "St"]
    for label in runs:
        assert any(ln.startswith(label) for ln in lines[3:]), label
    assert "flags:" in text and "1um: overdamped" in text


def test_tiny_run(tiny_study):
    """A run directory as the workflow leaves it: the latest snapshot is measured."""
    s = run_summary(tiny_study["rundir"])
    (r,) = s["runs"]
    assert r["grain_label"] == "1mm" and r["n_snapshots"] >= 2
    assert r["time_since_injection_yr"] == pytest.approx(100.0, rel=1e-6)
    assert r["stokes"]["min"] > 0 and r["mass_balance"] < 1e-10


def test_command_line(snapshots, tmp_path, capsys):
    assert main([str(snapshots["1mm"]), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"][0]["grain_label"] == "1mm"
    out = tmp_path / "summary.txt"
    assert main([str(snapshots["1mm"]), "-o", str(out), "--json-output", str(tmp_path / "s.json")]) == 0
    assert out.read_text().startswith("dustsph run summary")
    assert json.loads((tmp_path / "s.json").read_text())["runs"][0]["stokes"]["min"] > 0
    assert main([str(tmp_path / "missing.h5")]) == 2
    assert "no such" in capsys.readouterr().err


def test_carried_grains_are_not_flagged_overdamped(snapshots, tmp_path):
    """Grains carried by gas particles (restart data carrier_id >= 0, dustsph.attach) take no pair drag, so
    the overdamping flag (h > c_s t_s) counts only the others: none here, when every grain is carried."""
    from dustsph.io import write_snapshot

    snap = read_snapshot(snapshots["1um"], restart=True)
    p = snap.particles
    gas_ids = p.ids[p.species == GAS]
    snap.extra = {"carrier_id": np.where(p.species == DUST, gas_ids[0], -1).astype(np.int64)}
    path = write_snapshot(tmp_path / "run_1um" / "snap_00000.h5", snap)
    (r,) = run_summary([path])["runs"]
    assert r["stokes"]["overdamped_fraction"] == 0.0
    assert not any(f.startswith("overdamped") for f in r["flags"])


def test_dust_inside_gas_kernels_only_has_drag(snapshots, tmp_path):
    """A grain whose own (small) kernel holds no gas but which lies inside gas kernels takes pair drag (the
    pairs reach max(h_d, h_g)): its St uses the scatter estimate sum_g m_g W(r, h_g) (brute force here) and it
    is not counted as without gas; a grain beyond every gas kernel is."""
    from dustsph.diagnostics import sph_densities
    from dustsph.io import write_snapshot

    snap = read_snapshot(snapshots["1mm"])
    p = snap.particles
    g, d = np.nonzero(p.species == GAS)[0], np.nonzero(p.species == DUST)[0]
    inside, far = d[0], d[1]
    p.pos[inside] = p.pos[g[0]] + 0.3 * p.h[g[0]] * np.array([1.0, 0.0, 0.0])
    p.h[inside] = 1e-6 * p.h[g[0]]
    p.pos[far] = p.pos[g].max(axis=0) * 3.0
    p.h[far] = 1e-6
    rho_g, _, partners = sph_densities(snap, with_partners=True)
    r = np.linalg.norm(p.pos[g] - p.pos[inside], axis=1)
    assert rho_g[inside] == pytest.approx(np.sum(p.mass[g] * _w_m4(r, p.h[g])), rel=1e-12)
    assert partners[inside] >= 1 and partners[far] == 0 and rho_g[far] == 0.0
    path = write_snapshot(tmp_path / "run_1mm" / "snap_00000.h5", snap)
    (run,) = run_summary([path])["runs"]
    assert run["stokes"]["n_without_gas"] == 1
    assert any(
        "1 dust particle(s) have no gas within their kernel or any gas kernel" in f for f in run["flags"]
    )
