"""Where the wall time of a block-step run goes: each compiled kernel and integration step, timed inside it.

    python benchmarks/kernel_profile.py [--r-in 5] [--years 100] [--n-gas 25000] [--threads 2] [--warm]
                                        [--set KEY=VALUE ...] [--json FILE]

Runs the disc of ``dustsph bench disc`` (N gas + N dust of 1 mm; numba compilation first, on the bench's
small warm-up disc, and excluded; ``--set`` physics parameters as in ``dustsph bench disc``) with every
function of ``TIMED`` wrapped by a timer where its caller looks it up, and prints per function its calls,
its time per particle update and its share of the wall.
Nested entries are indented under the one that calls them (``evaluate`` holds the neighbour search,
the densities, the forces and the drag coefficients; ``drift`` the Kepler drift and its checks), so the
shares of one level add up to at most 100 %; what a parent holds beyond its children is untimed work
(in ``neighbours_and_h`` mostly the tree refits, outside ``evaluate`` the Python between the kernels).
With ``--warm`` the kernels that only write their outputs (``PURE``) run a second time at once with the
same arguments, and that time is printed beside (and left out of every timer and the wall): equal times
mean the first call did not wait on memory that another phase had evicted. Stops with a clear error where
a timed function no longer exists (the profile must not silently drop a kernel). It also prints the block
substeps in classes of their active share of N, with each class's wall per update: a substep also does
work on all N particles (the drift, the tree refits), which the small ones pay for with few updates.

The particle updates are those of ``dustsph bench disc`` with the same options (tested).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict

# (modules, function, depth): the function is wrapped in those modules' namespaces, where its callers find it
TIMED = (
    ("blocksteps simulation", "evaluate", 0),
    ("evaluation", "neighbours_and_h", 1),
    ("density", "group_candidates", 2),
    ("density", "_solve_h_groups", 2),
    ("density", "select_pairs", 2),
    ("density", "unsort_lists", 2),
    ("density", "leaf_groups", 2),
    ("density", "solve_h", 2),
    ("density", "grouped", 2),
    ("density", "_repair", 2),
    ("evaluation", "compute_densities", 1),
    ("evaluation", "_target_state", 1),
    ("evaluation", "hydro_accel", 1),
    ("evaluation", "pair_coefficients", 1),
    ("evaluation", "check_finite", 1),
    ("blocksteps", "drift", 0),
    ("integrate", "drift_kepler", 1),
    ("integrate", "scan_drifted", 1),
    ("blocksteps", "kick_block", 0),
    ("integrate", "implicit_dust", 1),
    ("blocksteps", "limit_bins", 0),
    ("blocksteps", "wake_bins", 0),
    ("blocksteps", "_predict", 0),
    ("blocksteps", "_predict_parallel", 0),
    ("blocksteps", "particle_timesteps", 0),
)
# substeps are classed by their active particles' share of N: below each bound, then the rest
SHARES = (0.003, 0.01, 0.03, 0.1, 0.3)
# the kernels whose second call with the same arguments writes the same outputs and changes nothing else
PURE = {"group_candidates", "_solve_h_groups", "select_pairs", "unsort_lists", "hydro_accel"}


def _wrap(modules: list, name: str, record: dict, warm: bool, repeats: list) -> None:
    """Time ``name`` where each of ``modules`` looks it up. ``repeats[0]``: the seconds of all warm repeats
    so far, left out of every enclosing timer (and of the wall)."""
    for m in modules:
        if not hasattr(m, name):
            raise SystemExit(f"kernel_profile: {m.__name__}.{name} no longer exists: update TIMED")
    f = getattr(modules[0], name)
    again = warm and name in PURE

    def timed(*args, **kwargs):
        before = repeats[0]
        t0 = time.perf_counter()
        out = f(*args, **kwargs)
        t1 = time.perf_counter()
        r = record[name]
        r[0] += 1
        r[1] += t1 - t0 - (repeats[0] - before)
        if again:
            f(*args, **kwargs)
            dt = time.perf_counter() - t1
            r[2] += dt
            repeats[0] += dt
        return out

    for m in modules:
        setattr(m, name, timed)


def profile(r_in: float, years: float, n_gas: int, threads: int, warm: bool, settings=()) -> dict:
    """The timed run (module docstring); returns wall, updates and per function its calls and seconds."""
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import importlib

    import numba

    from dustsph import bench_disc, units
    from dustsph.config import apply_settings
    from dustsph.simulation import Simulation

    numba.set_num_threads(threads)
    physics = {"time_stepping": "block"}
    apply_settings(list(settings), None, {}, physics)
    bench_disc.warm_up(r_in, physics)  # compiles with the real functions, untimed
    record: dict = defaultdict(lambda: [0, 0.0, 0.0])
    repeats = [0.0]
    for mods, name, _ in TIMED:
        _wrap([importlib.import_module(f"dustsph.{m}") for m in mods.split()], name, record, warm, repeats)
    marks: list = []  # (targets, N, clock less the warm repeats) at each block substep's evaluation
    blocks = importlib.import_module("dustsph.blocksteps")
    inner = blocks.evaluate

    def marked(s, *args, targets=None, **kwargs):
        n = s.state.n
        marks.append((n if targets is None else len(targets), n, time.perf_counter() - repeats[0]))
        return inner(s, *args, targets=targets, **kwargs)

    blocks.evaluate = marked
    ic = bench_disc._ic(n_gas, r_in)
    t_end = ic.time + years / units.UTIME_YR
    w0 = time.perf_counter()
    sim = Simulation(ic, physics)
    while sim.time < t_end - 1e-12 * t_end:
        sim.advance(min(sim.timestep(), t_end - sim.time))
    w1 = time.perf_counter() - repeats[0]
    wall = w1 - w0
    return {
        "R_in_au": r_in,
        "years": years,
        "N_gas": n_gas,
        "threads": threads,
        "physics": physics,
        "wall_s": wall,
        "particle_updates": int(sim.updates),
        "functions": {
            name: {"depth": d, "calls": c, "s": t, "warm_repeat_s": w}
            for (_, name, d), (c, t, w) in zip(TIMED, (record[n] for _, n, _ in TIMED))
        },
        "substeps": substep_classes(marks, w1),
    }


def substep_classes(marks: list, end: float) -> list:
    """Block substeps by their active share of N (``SHARES``): count, seconds and updates per class. A
    substep's time runs from its evaluation to the next one's (or to ``end``): its evaluation, kicks and
    bins, and the drift to the next, so the work every substep does on all N particles shows as a higher
    cost per update of the small ones."""
    out = [{"share_below": b, "substeps": 0, "s": 0.0, "updates": 0} for b in (*SHARES, float("inf"))]
    for k, (n, n_all, t) in enumerate(marks):
        c = next(c for c in out if n < c["share_below"] * n_all or c["share_below"] == float("inf"))
        c["substeps"] += 1
        c["s"] += (marks[k + 1][2] if k + 1 < len(marks) else end) - t
        c["updates"] += n
    return [c | {"share_below": None if c["share_below"] == float("inf") else c["share_below"]} for c in out]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--r-in", type=float, default=5.0, help="inner radius [au]")
    ap.add_argument("--years", type=float, default=100.0, help="simulated years")
    ap.add_argument("--n-gas", type=int, default=25_000, help="gas particles (as many dust)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--warm", action="store_true", help="time the pure kernels a second time at once")
    ap.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="physics parameter (repeatable)"
    )
    ap.add_argument("--json", help="also write the result to this file")
    a = ap.parse_args(argv)
    for key, v in (("--r-in", a.r_in), ("--years", a.years), ("--n-gas", a.n_gas), ("--threads", a.threads)):
        if not v > 0:
            ap.error(f"{key} {v}: must be > 0")
    from dustsph.config import apply_settings

    try:
        apply_settings(a.set, None, {}, {})  # an unknown key or bad value stops here, before any run
    except ValueError as e:
        ap.error(str(e))
    r = profile(a.r_in, a.years, a.n_gas, a.threads, a.warm, a.set)
    wall, upd = r["wall_s"], r["particle_updates"]
    print(
        f"R_in = {a.r_in:g} au, {a.n_gas} + {a.n_gas}, {a.years:g} yr, {a.threads} threads: "
        f"wall {wall:.2f} s, {upd:,} updates, {upd / wall / a.threads:,.0f} per s per core"
    )
    print(f"{'function':26s} {'calls':>7s} {'s':>8s} {'ns/update':>10s} {'of wall':>8s}")
    for name, f in r["functions"].items():
        line = (
            f"{'  ' * f['depth'] + name:26s} {f['calls']:7d} {f['s']:8.3f} "
            f"{1e9 * f['s'] / max(upd, 1):10.0f} {100 * f['s'] / wall:7.1f}%"
        )
        if f["warm_repeat_s"]:
            line += f"   repeated at once: {f['warm_repeat_s']:.3f} s"
        print(line)
    print("block substeps by active share of N: substeps, s, updates, us of wall per update")
    lo = 0.0
    for c in r["substeps"]:
        hi = c["share_below"]
        label = f"{100 * lo:g}-{100 * hi:g} %" if hi is not None else f">= {100 * lo:g} %"
        if c["substeps"]:
            print(
                f"  {label:12s} {c['substeps']:7d} {c['s']:8.3f} {c['updates']:10d} "
                f"{1e6 * c['s'] / c['updates']:9.2f}"
            )
        lo = hi if hi is not None else lo
    if a.json:
        from dustsph.atomic import atomic_write_text

        atomic_write_text(a.json, json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
