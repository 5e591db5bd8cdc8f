"""``dustsph bench noise``: the velocity noise of the SPH gas on the disc of issue 26, tracked like the speed.

The disc: 25 000 gas + 25 000 dust particles of 10 m (1 g/cm^3, on top of the gas: drag plays no part),
R_in = 5 au, accretion radius 4 au, R_out = 300 au, H/R = 0.05 at 100 au, Sigma ~ R^-1.5, c_s ~ R^-0.375,
seed 42, evolved from the set-up (or from ``--ic``, a snapshot; a gas-only one gets the dust added) with
the disc's defaults and ``--set`` overrides (set-up or physics parameters). At each of ``--times`` (years
after the start) it prints the dispersion of the gas particles' v_R and v_z in units of the local c_s per
radial range 10-20, 20-40, 40-80, 80-160 au (:func:`dustsph.diagnostics.velocity_dispersion`): about the
mean of the range (the estimator of issue 26's table and of the run log; it includes coherent flows such as
the breathing of a disc started out of vertical equilibrium) and about the mean of axisymmetric (R, z) cells
of 1/16 of the range in ln R and 0.5 H in z (the noise alone). The reference row is Phantom 2026.0.1's,
measured in the issue on the same disc from Phantom's own set-up with the first estimator.
Wall time and particle updates are those of the run (numba's compilation done first, on a small disc).
``--json`` prints one JSON object.
"""

from __future__ import annotations

import json
import time

#: the disc of issue 26 (set-up parameters; the 10 m dust is added on top)
DISC = ("N_gas=25000", "R_in_au=5", "r_acc_au=4", "H_over_R=0.05", "seed=42")

#: Phantom 2026.0.1 (quintic, hfact 1.0, gas h from the gas) on the same disc, issue 26: (sigma_R, sigma_z)
#: per radial range at 100 and 200 yr, about the mean of each range
PHANTOM = {
    100.0: ((0.19, 0.17), (0.22, 0.20), (0.28, 0.31), (0.26, 0.28)),
    200.0: ((0.18, 0.16), (0.17, 0.16), (0.24, 0.20), (0.28, 0.32)),
}


def initial_conditions(settings, n_gas: int = 25000, grain_size: str | None = "10m", ic_path=None):
    """The issue's disc with ``settings`` (``key=value``; set-up keys go to the disc, the others to the
    physics), or the snapshot ``ic_path``; with ``grain_size`` dust of that size added on top of the gas
    where the snapshot holds none (None: gas only)."""
    from . import setups
    from .dust import add_dust
    from .io import read_snapshot
    from .particles import DUST

    if ic_path is not None:
        snap = read_snapshot(ic_path, restart=True)
    else:
        snap = setups.make("disc", [*DISC, f"N_gas={n_gas}", *settings])
    if grain_size and not snap.particles.count(DUST):
        snap = add_dust(snap, grain_size, dust_fraction=0.01, grain_density_gcc=1.0)
    return snap


def measure(sim) -> dict:
    """The dispersion table of the gas of ``sim`` (:func:`dustsph.diagnostics.velocity_dispersion`) per
    radial range of :data:`dustsph.diagnostics.NOISE_RANGES_AU`, keyed 'lo-hi' in au."""
    import numpy as np

    from . import diagnostics, units
    from .particles import GAS

    p = sim.state.p
    g = p.species == GAS
    R = np.hypot(p.pos[g, 0], p.pos[g, 1])
    omega = np.sqrt(float(sim.phys.M_star) / R**3)
    ranges = [(units.au_to_code(a), units.au_to_code(b)) for a, b in diagnostics.NOISE_RANGES_AU]
    rows = diagnostics.velocity_dispersion(p.pos[g], p.vel[g], sim.state.cs[g], omega, ranges)
    return {f"{a:g}-{b:g}": r for (a, b), r in zip(diagnostics.NOISE_RANGES_AU, rows.values())}


def viscous_alpha(sim) -> dict:
    """:func:`dustsph.diagnostics.viscous_alpha` per radial range of the noise table, keyed 'lo-hi' (au)."""
    from . import diagnostics, units

    ranges = [(units.au_to_code(a), units.au_to_code(b)) for a, b in diagnostics.NOISE_RANGES_AU]
    vals = diagnostics.viscous_alpha(sim, ranges)
    return {f"{a:g}-{b:g}": v for (a, b), v in zip(diagnostics.NOISE_RANGES_AU, vals)}


def run(settings, times_yr, n_gas: int = 25000, grain_size="10m", ic_path=None, threads: int = 2) -> dict:
    """Evolve the disc (:func:`initial_conditions`) and measure it at each of ``times_yr`` (years after
    the start, ascending); returns the rows, wall times and particle updates."""
    import numba

    from . import units
    from .bench_disc import warm_up
    from .config import apply_settings
    from .setups import disc
    from .simulation import Simulation

    numba.set_num_threads(threads)
    physics: dict = {}  # the physics keys of the settings (all of them with ic_path: no set-up there)
    apply_settings(list(settings), None if ic_path is not None else disc.Params, {}, physics)
    t0 = time.perf_counter()
    warm_up(5.0, physics)
    compile_s = time.perf_counter() - t0
    snap = initial_conditions(settings, n_gas, grain_size, ic_path)
    wall0 = time.perf_counter()
    sim = Simulation(snap, physics if ic_path is not None else None)
    t_start = sim.time
    out = []
    for yr in sorted(times_yr):
        t_end = t_start + yr / units.UTIME_YR
        while sim.time < t_end - 1e-12 * max(abs(t_end), 1.0):
            sim.advance(min(sim.timestep(), t_end - sim.time))
        out.append(
            {
                "yr": yr,
                "wall_s": time.perf_counter() - wall0,
                "particle_updates": int(sim.updates),
                "ranges": measure(sim),
                "alpha_ss": viscous_alpha(sim),
            }
        )
    return {
        "settings": list(settings),
        "n_gas": n_gas,
        "grain_size": grain_size,
        "ic": None if ic_path is None else str(ic_path),
        "threads": threads,
        "compile_or_cache_load_s": compile_s,
        "physics": sim.phys.to_dict(),
        "times": out,
    }


def _table(result: dict) -> str:
    """The noise table as text: one line per time, sigma_R / sigma_z per range (both estimators), and the
    Phantom reference where the issue has it."""
    from .diagnostics import NOISE_RANGES_AU

    head = " | ".join(f"{a:g}-{b:g} au" for a, b in NOISE_RANGES_AU)
    lines = [f"gas velocity dispersion / c_s, sigma_R / sigma_z per range: {head}"]
    for row in result["times"]:
        r = row["ranges"]

        def cell(key, suffix):
            a, b = r[key][f"sigma_R{suffix}"], r[key][f"sigma_z{suffix}"]
            return "-" if a is None else f"{a:.2f} / {b:.2f}"

        keys = list(r)
        lines.append(f"  {row['yr']:g} yr (wall {row['wall_s']:.1f} s, {row['particle_updates']:,} updates)")
        lines.append("    about the range mean: " + " | ".join(cell(k, "") for k in keys))
        lines.append("    about the cell mean:  " + " | ".join(cell(k, "_local") for k in keys))
        al = row.get("alpha_ss") or {}
        lines.append(
            "    alpha_SS of the AV:   "
            + " | ".join("-" if al.get(k) is None else f"{al[k]:.2g}" for k in keys)
        )
        ref = PHANTOM.get(float(row["yr"]))
        if ref and result["n_gas"] == 25000 and result["ic"] is None:
            lines.append("    Phantom (issue 26):   " + " | ".join(f"{a:.2f} / {b:.2f}" for a, b in ref))
    lines.append(f"  compile/cache load {result['compile_or_cache_load_s']:.1f} s (excluded)")
    return "\n".join(lines)


def main(args) -> None:
    times = [float(x) for x in str(args.times).split(",") if x.strip()]
    if not times or any(t < 0 for t in times):
        raise ValueError(f"--times {args.times!r}: years >= 0, comma-separated")
    threads = [int(t) for t in str(args.threads).split(",") if t]
    if len(threads) != 1:
        raise ValueError(f"--threads {args.threads!r}: noise takes one thread count")
    grain = None if args.no_dust else args.grain_size
    result = run(args.set or [], times, args.n_gas, grain, args.ic, threads[0])
    result["reference_phantom"] = {str(k): v for k, v in PHANTOM.items()}
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(_table(result))
