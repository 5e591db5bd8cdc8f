"""``dustsph bench``: time of each phase per step (neighbours, density, forces, drag, gravity), particle
updates per second and neighbour pairs per second, for a uniform box and a BF05-like disc (Sigma ~ R^-1.5 from
0.5 to 300 au, h spanning a factor ~1000), at 1 and 2 threads. numba compilation is done first on a small
problem and reported apart, so it never enters the timings.
"""

from __future__ import annotations

import json
import math
import resource
import time

import numba

from . import setups
from .simulation import Simulation


def _problem(kind: str, n: int):
    if kind == "box":
        nx = max(4, int(round(n ** (1 / 3))))
        return setups.make("box", [f"n_x={nx}", "jitter=0.3"])
    return setups.make("disc", [f"N_gas={n}", "R_in_au=0.5", "H_over_R=0.05"])


def _time_steps(snap, steps: int) -> dict:
    sim = Simulation(
        snap, {"time_stepping": "global"}
    )  # per-step phase costs of full evaluations (BF05 step)
    for k in sim.timers:
        sim.timers[k] = 0.0
    dt = sim.timestep()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.advance(dt)
    wall = time.perf_counter() - t0
    n = sim.p.n
    pairs = len(sim.nbr)
    h = sim.p.h
    out = {}
    if sim.phys.gravity:  # cost of one orbit at 100 au with the global (BF05) step
        steps_orbit = 2 * math.pi / dt
        out = {"dt": dt, "steps_per_orbit_100au": steps_orbit, "wall_per_orbit_s": steps_orbit * wall / steps}
    return {
        **out,
        "N": n,
        "steps": steps,
        "wall_per_step_s": wall / steps,
        "phases_per_step_s": {k: v / steps for k, v in sim.timers.items()},
        "particle_updates_per_s": n * steps / wall,
        "pairs_per_s": pairs * steps / wall,
        "neighbours_mean": pairs / n,
        "h_max_over_min": float(h.max() / h.min()),
    }


def main(args) -> None:
    sizes = [int(s) for s in str(args.sizes).split(",") if s]
    threads = [int(t) for t in str(args.threads).split(",") if t]
    maxthreads = numba.config.NUMBA_NUM_THREADS
    t0 = time.perf_counter()
    for kind in ("box", "disc"):  # compile (or load from cache) every kernel once
        Simulation(_problem(kind, 500)).advance(1e-6)
    compile_s = time.perf_counter() - t0
    out = {"compile_or_cache_load_s": compile_s, "numba_max_threads": maxthreads, "runs": []}
    if not args.json:
        print(f"numba compile / cache load: {compile_s:.1f} s (excluded below); max threads {maxthreads}")
    for kind in ("box", "disc"):
        for n in sizes:
            snap = _problem(kind, n)
            for nt in threads:
                if nt > maxthreads:
                    continue
                numba.set_num_threads(nt)
                r = _time_steps(snap.__class__(snap.particles.copy(), config=snap.config), args.steps)
                r.update(problem=kind, threads=nt)
                out["runs"].append(r)
                if not args.json:
                    ph = " ".join(f"{k} {1e3 * v:.1f}" for k, v in r["phases_per_step_s"].items())
                    print(
                        f"{kind:4s} N={r['N']:>7d} threads={nt}: {1e3 * r['wall_per_step_s']:8.1f} ms/step "
                        f"[{ph} ms] {r['particle_updates_per_s']:9.0f} updates/s "
                        f"{r['pairs_per_s']:.3g} pairs/s, {r['neighbours_mean']:.0f} nbrs, "
                        f"h max/min {r['h_max_over_min']:.0f}"
                        + (
                            f"; one orbit at 100 au = {r['steps_per_orbit_100au']:.0f} global steps "
                            f"~ {r['wall_per_orbit_s'] / 3600:.2f} h"
                            if "dt" in r
                            else ""
                        ),
                        flush=True,
                    )
    numba.set_num_threads(maxthreads)
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"peak RSS {out['peak_rss_mb']:.0f} MB")
