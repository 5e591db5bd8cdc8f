"""Where the particle updates of a block-step run come from, from the step limits at the set-up.

    python benchmarks/update_budget.py [--n-gas 160000] [--r-in 0.5] [--rate 82000] [--courant-noise 0,0.25]
                                       [--json FILE]

Sets up the disc of ``dustsph bench disc`` (N gas + N dust of 1 mm, H/R = 0.05 at 100 au), evaluates it once
and takes every particle's step limit (:func:`dustsph.timestep.particle_timesteps`). With block steps a
particle whose limit is dt takes the step dt_min 2^k just below it, so it costs 1 / (dt_min 2^k) updates per
unit time. Printed: the share of those updates per radial band and per species, the updates per simulated year
and the simulated years per wall hour that ``--rate`` updates per second (both cores together) give, and the
updates with other shares of the noise viscosity's signal speed in the gas's Courant limit (``courant_noise``;
0: without it, the bound of that lever). A lower bound on the updates: the limiter that keeps neighbours
within one bin of each other and the wake-ups add some (the 160 000 + 160 000 bench made 2.6 million updates
in 3 yr where this predicts 2.2).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

BANDS_AU = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 1e9)


def _cost(lim: np.ndarray, lo: float) -> float:
    """Updates per unit time of particles with step limits ``lim`` on block steps dt_min 2^k <= lim."""
    if lim.size == 0:
        return 0.0
    k = np.floor(np.log2(lim / lo) + 1e-12)
    return float(np.sum(1.0 / (lo * 2.0**k)))


def budget(n_gas: int, r_in: float, rate: float, shares=(0.0,)) -> dict:
    """The update budget of the bench disc of ``n_gas`` + ``n_gas`` particles from ``r_in`` au (module
    docstring); ``shares``: the other values of courant_noise to count the updates for."""
    from dustsph import units
    from dustsph.bench_disc import _ic
    from dustsph.particles import GAS
    from dustsph.simulation import Simulation

    t0 = time.perf_counter()
    sim = Simulation(_ic(n_gas, r_in), {"time_stepping": "block"})
    ph, s, p = sim.phys, sim.state, sim.state.p
    dt = sim.particle_timesteps()
    lo = float(dt.min())
    gas = p.species == GAS
    r_au = np.hypot(p.pos[:, 0], p.pos[:, 1]) * (units.UDIST_CM / units.AU_CM)
    yr = 1.0 / units.UTIME_YR  # code time units per year
    total = _cost(dt, lo)
    # the gas's limits as the code takes them: Courant, force and dt_max (the bench's disc has implicit drag
    # and no dt_orbit, so no other limit applies); checked against the code's own limits
    visc = ph.zeta * s.cs + ph.av_beta * s.vsig
    acc = np.sqrt(np.sum(s.acc**2, axis=1))
    force = ph.force_factor * np.sqrt(p.h / np.where(acc > 0, acc, np.inf))
    now = np.minimum(ph.courant * p.h / (s.cs + 0.6 * (visc + ph.courant_noise * ph.av_noise * s.cs)), force)
    if ph.dt_max > 0:
        now = np.minimum(now, ph.dt_max)
    if ph.drag_scheme == "explicit" or ph.dt_orbit > 0 or not np.allclose(now[gas], dt[gas], rtol=1e-12):
        raise SystemExit("the gas step limits are not those this model knows (Courant, force, dt_max)")
    alternatives = {}
    for share in shares:  # the gas's limits with another courant_noise, the other limits as they are
        alt = dt.copy()
        cour = ph.courant * p.h[gas] / (s.cs[gas] + 0.6 * (visc[gas] + share * ph.av_noise * s.cs[gas]))
        alt[gas] = np.minimum(cour, force[gas])
        if ph.dt_max > 0:
            alt = np.minimum(alt, ph.dt_max)
        alternatives[f"{share:g}"] = {
            "updates_per_yr": _cost(alt, lo) * yr,
            "fewer_updates_factor": total / _cost(alt, lo),
        }
    bands = []
    for a, b in zip(BANDS_AU[:-1], BANDS_AU[1:]):
        m = (r_au >= a) & (r_au < b)
        bands.append(
            {
                "R_au": [a, b if b < 1e8 else None],
                "particles": int(m.sum()),
                "share_of_updates": _cost(dt[m], lo) / total,
                "median_step_yr": float(np.median(dt[m]) / yr) if m.any() else None,
            }
        )
    per_yr = total * yr
    return {
        "N_gas": n_gas,
        "R_in_au": r_in,
        "set_up_and_evaluation_s": time.perf_counter() - t0,
        "smallest_step_yr": lo / yr,
        "largest_step_yr": float(dt.max()) / yr,
        "share_gas": _cost(dt[gas], lo) / total,
        "share_dust": _cost(dt[~gas], lo) / total,
        "bands": bands,
        "updates_per_yr": per_yr,
        "rate_updates_per_s": rate,
        "yr_per_wall_hour": rate * 3600.0 / per_yr,
        "courant_noise": float(ph.courant_noise),
        "with_courant_noise": alternatives,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-gas", type=int, default=160000)
    ap.add_argument("--r-in", type=float, default=0.5, help="inner radius [au]")
    ap.add_argument("--rate", type=float, default=82000.0, help="updates per s of the run (both cores)")
    ap.add_argument("--courant-noise", default="0", help="other shares of a_n c in the gas's Courant limit")
    ap.add_argument("--json", help="also write the result here")
    a = ap.parse_args(argv)
    r = budget(a.n_gas, a.r_in, a.rate, [float(x) for x in a.courant_noise.split(",") if x])
    print(
        f"{a.n_gas} gas + {a.n_gas} dust, R_in = {a.r_in} au: steps {r['smallest_step_yr']:.3g}-"
        f"{r['largest_step_yr']:.3g} yr; gas {100 * r['share_gas']:.1f} % of the updates, dust "
        f"{100 * r['share_dust']:.1f} %"
    )
    for b in r["bands"]:
        hi = b["R_au"][1]
        med = b["median_step_yr"]
        print(
            f"  R {b['R_au'][0]:g}-{hi if hi else 'out'} au: {b['particles']} particles, "
            f"{100 * b['share_of_updates']:.1f} % of the updates"
            + (f", median step {med:.3g} yr" if med is not None else "")
        )
    print(
        f"  {r['updates_per_yr']:.4g} updates per yr: {r['yr_per_wall_hour']:.0f} yr per wall hour at "
        f"{a.rate:.0f} updates/s (courant_noise {r['courant_noise']:g})"
    )
    for share, g in r["with_courant_noise"].items():
        print(f"  courant_noise {share}: {g['fewer_updates_factor']:.2f}x fewer updates")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(r, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
