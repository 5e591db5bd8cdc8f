"""The noise diagnostics of issue 26 (dustsph.diagnostics): the velocity dispersion's two estimators against
numpy on a field of known noise and breathing, the viscosity's alpha_SS from its torque against Lodato &
Price's estimate for the zeta term, the disc set-up's quasi-random placement, and ``dustsph bench noise``."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dustsph import diagnostics, setups, units
from dustsph.setups.disc import halton, normal_quantile
from dustsph.simulation import Simulation


def test_velocity_dispersion_estimators():
    """Gas in a ring with v_R noise 0.3 c_s and v_z = 0.2 c_s noise + a breathing 0.5 c_s z / H: about the
    range mean the dispersion holds the breathing, sqrt(0.2^2 + 0.5^2 <z^2/H^2>), about the (R, z) cell means
    only the noise (0.3, 0.2 within the cells' own scatter)."""
    rng = np.random.default_rng(4)
    n = 40000
    R = rng.uniform(1.0, 2.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    H = 0.05 * R
    z = H * rng.standard_normal(n)
    cs = np.full(n, 0.1)
    omega = cs / H
    vR = 0.3 * cs * rng.standard_normal(n)
    vz = 0.2 * cs * rng.standard_normal(n) + 0.5 * cs * z / H
    pos = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
    vel = np.stack([vR * np.cos(phi), vR * np.sin(phi), vz], axis=1)
    row = diagnostics.velocity_dispersion(pos, vel, cs, omega, [(1.0, 2.0)])[(1.0, 2.0)]
    assert row["n"] == n
    assert row["sigma_R"] == pytest.approx(np.std(vR / cs), rel=1e-12)
    assert row["sigma_z"] == pytest.approx(np.std(vz / cs), rel=1e-12)
    assert row["sigma_z"] == pytest.approx(np.hypot(0.2, 0.5), rel=0.03)
    assert row["sigma_R_local"] == pytest.approx(0.3, rel=0.03)
    assert row["sigma_z_local"] == pytest.approx(0.2, rel=0.1)  # the breathing's slope across a 0.5 H cell


def test_viscous_alpha_of_the_set_up_disc():
    """alpha_SS of the viscosity from its torque on the smooth set-up flow (Keplerian, no noise): the zeta
    term gives Lodato & Price's zeta h / (10 H) (measured 0.99-1.05 of it here, 0.8 at 25 000 particles),
    an unswitched beta = 2 13-20 times that, the noise viscosity av_noise = 5 (the disc's default) 1.8-2.5
    times (the Keplerian profile is not linear across a kernel: h/R ~ 0.1-0.2 at 6000 particles)."""
    ranges = [(units.au_to_code(a), units.au_to_code(b)) for a, b in ((20, 40), (40, 80), (80, 160))]
    alpha = {}
    for key, sets in (
        ("zeta", ["av_noise=0"]),
        ("noise", []),
        ("beta", ["av_noise=0", "av_beta=2", "av_switch=none"]),
    ):
        sim = Simulation(
            setups.make("disc", ["N_gas=6000", "R_in_au=5", "r_acc_au=4", "H_over_R=0.05", "seed=3", *sets])
        )
        alpha[key] = np.array(diagnostics.viscous_alpha(sim, ranges))
        if key == "zeta":
            p = sim.p
            R = np.hypot(p.pos[:, 0], p.pos[:, 1])
            h_over_H = p.h * np.sqrt(1 / R**3) / sim.state.cs
            est = [diagnostics.alpha_ss(0.1, np.median(h_over_H[(R >= a) & (R < b)])) for a, b in ranges]
            assert np.all((alpha["zeta"] / est > 0.7) & (alpha["zeta"] / est < 1.3)), alpha["zeta"] / est
    assert np.all(alpha["beta"] > 8 * alpha["zeta"])
    assert np.all((alpha["noise"] > alpha["zeta"]) & (alpha["noise"] < 3 * alpha["zeta"]))


def test_quasi_random_placement():
    """The Halton sequence is its radical inverse (base 2: 1/2, 1/4, 3/4, 1/8, ...), the normal quantile
    inverts the Gaussian's cumulative, and the disc placed with it samples the enclosed mass more evenly
    than random draws: the count in 64 equal-mass annuli scatters by far less than sqrt(N / 64)."""
    from math import erf, sqrt

    assert np.allclose(halton(4, (2,))[:, 0], [0.5, 0.25, 0.75, 0.125])
    assert np.allclose(halton(3, (3,))[:, 0], [1 / 3, 2 / 3, 1 / 9])
    u = np.array([0.01, 0.3, 0.5, 0.9])
    x = normal_quantile(u)
    assert np.allclose([0.5 * (1 + erf(v / sqrt(2))) for v in x], u, atol=1e-7)
    scatter = {}
    for placement in ("random", "quasi-random"):
        snap = setups.make(
            "disc", ["N_gas=6400", "R_in_au=5", "r_acc_au=4", "H_over_R=0.05", f"placement={placement}"]
        )
        R = np.hypot(snap.particles.pos[:, 0], snap.particles.pos[:, 1])
        a = 2.0 - 1.5
        r_in, r_out = units.au_to_code(5.0), units.au_to_code(300.0)
        frac = (R**a - r_in**a) / (r_out**a - r_in**a)
        counts = np.histogram(frac, 64, (0, 1))[0]
        scatter[placement] = counts.std()
    assert scatter["random"] > 5  # sqrt(100) = 10
    assert scatter["quasi-random"] < 0.2 * scatter["random"]


def test_bench_noise_json():
    """``dustsph bench noise --json`` on a small disc: the start has no dispersion (Keplerian, at rest
    vertically), the run some, every range has its alpha_SS."""
    out = subprocess.run(
        [sys.executable, "-m", "dustsph.cli", "bench", "noise", "--n-gas", "3000", "--times", "0,20"]
        + ["--threads", "1", "--json"],
        check=True,
        capture_output=True,
        text=True,
    )
    r = json.loads(out.stdout)
    assert [t["yr"] for t in r["times"]] == [0.0, 20.0]
    start, end = (t["ranges"]["10-20"] for t in r["times"])
    assert start["sigma_R"] < 1e-12 and start["sigma_z"] == 0.0  # round-off of v_R
    assert end["sigma_R"] > 0.01 and end["sigma_z_local"] > 0.01
    assert all(v is not None and v > 0 for v in r["times"][1]["alpha_ss"].values())
    assert r["physics"]["h_from"] == "species" and r["physics"]["av_noise"] == 5.0
