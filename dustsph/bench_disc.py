"""``dustsph bench disc``: time to solution on BF05's disc, the configuration of the production-code reference
in the speed issue (Phantom 2026.0.1 on this machine kind: two-fluid dust, explicit drag, individual steps):

25 000 gas + 25 000 dust particles (1 mm grains of 1 g/cm^3 on top of the gas), Sigma ~ R^-1.5 and c_s ~
R^-0.375, H/R = 0.05 at 100 au, M_disc = 0.01 M_sun with 1 % dust, R_out = 300 au, evolved from the set-up (no
relaxation)

- R_in = 5 au for 100 yr (reference: 113 s wall on 2 threads, 4.9 million particle updates, 22 500 updates per
  second per core, 12-14 time-step bins, 46 MB);
- R_in = 0.5 au, BF05's geometry (reference: 447 s wall per simulated year on 2 threads, its explicit drag
  limiting the step to ~t_s), for a few years: simulated years per wall hour.

A particle update is one particle receiving new density and forces at its own step. Each case runs in a fresh
process (so that its peak RSS is its own) after numba's compilation, done on a small disc first and reported
apart. Printed: wall time, particle updates, updates per second per core, the bins of the last cycle, peak RSS
(in runs longer than 100 yr also that after 100 yr), and the time split by phase; ``--json`` prints one JSON
object with the R_in = 5 au figures at the top level (``wall_s``, ``particle_updates``,
``updates_per_s_per_core``, ``threads``, ``peak_rss_mb``, ``simulated_yr``) and every case under ``cases``;
with 1 and more threads, ``machine_ceiling`` holds the parallel efficiency of a trivially parallel compute
loop and of a random gather on this machine (:func:`machine_ceiling`), the bound of any code's loops here.
Each case also gives the cost of one orbit at 100 au (``orbit_100au``: substeps, particle updates, wall time),
measured when the run covers 1000 yr and scaled from the run otherwise. With ``--repeat N`` every case runs N
times (the thread counts alternating) and the fastest run is reported, the walls of all under ``wall_s_runs``:
on a shared machine the fastest is the least disturbed. With ``--concurrent K`` K copies of each case then run
at once (``concurrent``: their walls and the largest against the fastest alone). The 2-thread cases are
compared with issue 23's targets (:data:`TARGETS`: BF05's high resolution, >= 160 000 gas particles inside 1
au, has its own rate and memory target, and beside them the rate per update that the 15 000 yr per wall hour
asks of the 25 000 + 25 000 disc; printed, and under ``targets`` in the JSON). ``openmp`` records the
spin setting of OpenMP's idle threads that the runs had (``GOMP_SPINCOUNT``, ``OMP_WAIT_POLICY``; see
:mod:`dustsph`).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import resource
import time

REFERENCE = {
    5.0: {
        "wall_s": 113.0,
        "particle_updates": 4.9e6,
        "updates_per_s_per_core": 22500.0,
        "simulated_yr": 100.0,
        "peak_rss_mb": 46.0,
    },
    0.5: {"wall_s_per_yr": 447.0},
}

# issue 23's targets for this configuration on 2 threads
TARGETS = {
    "updates_per_s_per_core": 90000.0,  # R_in >= 1 au
    "yr_per_wall_hour": 15000.0,  # R_in < 1 au, over >= 100 yr
    "concurrent_ratio": 3.0,  # each of two such runs at once on the same cores, against its wall alone
    "rss_end_over_100yr": 1.10,  # R_in < 1 au over >= 1000 yr: peak RSS at the end against after 100 yr
    "hires_n_gas": 160000,  # BF05's high resolution (R_in < 1 au, this many gas particles or more):
    "hires_yr_per_wall_hour": 1500.0,  # its own rate target instead of the one above (kept, printed)
    "hires_peak_rss_mb": 1500.0,
    # what the 1 500 meant, checked beside it: the rate per update that 15 000 yr per wall hour asks of the
    # 25 000 + 25 000 disc at R_in = 0.5 au (25 652 788 updates over 1 000 yr, 2 cores); 1 500 itself asks
    # more per update than the 90 000 at R_in = 5 au (its row's note; benchmarks/README.md)
    "hires_updates_per_s_per_core": 15000.0 * 25652.788 / 3600.0 / 2.0,
}


def _rss_mb() -> float:
    """This process's peak resident memory so far [MB]."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class _RssAt:
    """The peak RSS when the simulated time first reaches ``t`` (a thread that looks every 0.02 s; a cycle
    of block steps can span hundreds of years, so the run itself is not stopped there)."""

    def __init__(self, sim, t: float):
        import threading

        self.sim, self.t, self.mb = sim, t, None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while self.mb is None and not self._stop.wait(0.02):
            if self.sim.time >= self.t:
                self.mb = _rss_mb()

    def stop(self) -> float | None:
        self._stop.set()
        self._thread.join()
        return self.mb


def _ic(n_gas: int, r_in: float, seed: int = 42):
    from . import setups
    from .dust import add_dust

    gas = setups.make("disc", [f"N_gas={n_gas}", f"R_in_au={r_in}", "H_over_R=0.05", f"seed={seed}"])
    return add_dust(gas, "1mm", dust_fraction=0.01, grain_density_gcc=1.0)


def warm_up(r_in: float, physics: dict) -> None:
    """Compile (or load from numba's cache) every kernel that the timed run reaches, on a 400 + 400 particle
    disc, so that no compilation falls into the wall time: two cycles of a few bins (the substep kernels),
    the parallel finite checks (otherwise only for >= PARALLEL_MIN_ROWS rows) and the accretion path (a
    particle moved inside the accretion radius)."""
    import numpy as np

    from . import checks
    from .simulation import Simulation

    warm = Simulation(_ic(400, r_in, seed=1), physics)
    lo = float(warm.particle_timesteps().min())
    r_acc = float(warm.phys.r_acc) if warm.phys.gravity else 0.0
    if r_acc > 0:
        warm.p.pos[0] *= 0.5 * r_acc / float(np.linalg.norm(warm.p.pos[0]))
    saved = checks.PARALLEL_MIN_ROWS
    checks.PARALLEL_MIN_ROWS = 0
    try:
        for _ in range(2):
            warm.advance(min(warm.timestep(), 4.0 * lo))
    finally:
        checks.PARALLEL_MIN_ROWS = saved


def _case(n_gas: int, r_in: float, years: float, threads: int, stepping: str, queue, physics=None) -> None:
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba
    import numpy as np

    from . import units
    from .simulation import Simulation

    numba.set_num_threads(threads)
    t0 = time.perf_counter()
    physics = {"time_stepping": stepping, **(physics or {})}
    warm_up(r_in, physics)
    compile_s = time.perf_counter() - t0
    ic = _ic(n_gas, r_in)
    t_end = ic.time + years / units.UTIME_YR
    wall0 = time.perf_counter()
    sim = Simulation(ic, physics)
    rss_100 = _RssAt(sim, ic.time + 100.0 / units.UTIME_YR) if years > 100.0 else None
    cycles = 0
    bins_used = set()
    substeps = 0
    while sim.time < t_end - 1e-12 * t_end:
        sim.advance(min(sim.timestep(), t_end - sim.time))
        cycles += 1
        if stepping == "block":
            bins_used.update(np.unique(sim.state.bins).tolist())
            substeps += sim.blocks.substeps
    wall = time.perf_counter() - wall0
    rss_100 = rss_100.stop() if rss_100 is not None else None
    r = {
        "R_in_au": r_in,
        "N_gas": n_gas,
        "N_dust": n_gas,
        "time_stepping": stepping,
        "threads": threads,
        "simulated_yr": years,
        "wall_s": wall,
        "particle_updates": int(sim.updates),
        "updates_per_s_per_core": sim.updates / wall / threads,
        "cycles": cycles,
        "substeps": substeps,
        "yr_per_wall_hour": years / wall * 3600.0,
        "wall_s_per_yr": wall / years,
        "bins_used": sorted(bins_used),
        "n_bins": len(bins_used),
        "bin_histogram_last_cycle": np.bincount(sim.state.bins).tolist() if stepping == "block" else [],
        "phases_s": {k: round(v, 3) for k, v in sim.timers.items()},
        "woken": int(sim.stats.get("woken", 0)),
        "compile_or_cache_load_s": compile_s,
        "accreted": sim.snap.accreted_count.tolist(),
        "escaped": sim.snap.escaped_count.tolist(),
        "peak_rss_mb": _rss_mb(),
        "peak_rss_mb_at_100yr": rss_100,  # runs longer than 100 yr
        "physics": physics,
    }
    # one orbit at 100 au (1000 yr, BF05's unit of time): measured when the run covers it, else scaled
    scale = 1000.0 / years
    r["orbit_100au"] = {
        "substeps": substeps * scale if stepping == "block" else cycles * scale,
        "particle_updates": sim.updates * scale,
        "wall_s": wall * scale,
        "measured_over_yr": years,
        "scaled": years < 1000.0,
    }
    queue.put(r)


def run_case(
    n_gas: int,
    r_in: float,
    years: float,
    threads: int,
    stepping: str = "block",
    physics: dict | None = None,
    copies: int = 1,
):
    """One case in a fresh process; with ``copies`` > 1 that many processes of it at once (a machine shared
    with other runs), returning the list of their results."""
    ctx = mp.get_context("spawn")
    runs = []
    for _ in range(copies):
        q = ctx.Queue()
        proc = ctx.Process(target=_case, args=(n_gas, r_in, years, threads, stepping, q, physics))
        proc.start()
        runs.append((proc, q))
    out = []
    for proc, q in runs:
        r = None
        while r is None:
            try:
                r = q.get(timeout=1.0)
            except queue.Empty:
                if not proc.is_alive():
                    break
        proc.join()
        if r is None or proc.exitcode != 0:
            raise RuntimeError(f"benchmark case R_in={r_in} au failed (exit code {proc.exitcode})")
        out.append(r)
    return out[0] if copies == 1 else out


def targets(cases: list[dict]) -> list[dict]:
    """Each measured case against the targets of :data:`TARGETS` that apply to it (2 threads): a list of
    {case, quantity, target, value, met} (``note`` where the run is shorter than the target asks)."""
    rows = []
    for c in cases:
        if c["threads"] != 2:
            continue
        name = f"R_in = {c['R_in_au']:g} au"
        if c["R_in_au"] >= 1.0:
            v = c["updates_per_s_per_core"]
            rows.append(
                {
                    "case": name,
                    "quantity": "updates_per_s_per_core",
                    "target": ">= 90000",
                    "value": v,
                    "met": v >= TARGETS["updates_per_s_per_core"],
                }
            )
        else:
            hires = c["N_gas"] >= TARGETS["hires_n_gas"]
            key = "hires_yr_per_wall_hour" if hires else "yr_per_wall_hour"
            v = c["yr_per_wall_hour"]
            row = {
                "case": name + (f", {c['N_gas']} gas" if hires else ""),
                "quantity": "yr_per_wall_hour",
                "target": f">= {TARGETS[key]:g}",
                "value": v,
                "met": v >= TARGETS[key],
            }
            if c["simulated_yr"] < 100.0 and not hires:
                row["note"] = f"over {c['simulated_yr']:g} yr; the target is over >= 100 yr (--years-inner)"
            if hires and c.get("particle_updates") and c["simulated_yr"] > 0:
                need = TARGETS[key] * c["particle_updates"] / c["simulated_yr"] / 3600.0 / c["threads"]
                row["note"] = f"asks {need:,.0f} updates per s per core at this run's updates per yr"
            rows.append(row)
            if hires:
                v = c["updates_per_s_per_core"]
                rows.append(
                    {
                        "case": row["case"],
                        "quantity": "updates_per_s_per_core",
                        "target": f">= {TARGETS['hires_updates_per_s_per_core']:.0f}",
                        "value": v,
                        "met": v >= TARGETS["hires_updates_per_s_per_core"],
                        "note": "the rate per update that 15 000 yr per wall hour asks at 25 000 + 25 000",
                    }
                )
                v = c["peak_rss_mb"]
                rows.append(
                    {
                        "case": row["case"],
                        "quantity": "peak_rss_mb",
                        "target": f"<= {TARGETS['hires_peak_rss_mb']:g}",
                        "value": v,
                        "met": v <= TARGETS["hires_peak_rss_mb"],
                    }
                )
            if c["simulated_yr"] >= 1000.0 and c.get("peak_rss_mb_at_100yr"):
                v = c["peak_rss_mb"] / c["peak_rss_mb_at_100yr"]
                rows.append(
                    {
                        "case": row["case"],
                        "quantity": "rss_end_over_100yr",
                        "target": f"<= {TARGETS['rss_end_over_100yr']:g}",
                        "value": v,
                        "met": v <= TARGETS["rss_end_over_100yr"],
                    }
                )
        if "concurrent" in c:
            v = c["concurrent"]["ratio_to_solo"]
            rows.append(
                {
                    "case": name,
                    "quantity": "concurrent_ratio",
                    "target": "<= 3",
                    "value": v,
                    "met": v <= TARGETS["concurrent_ratio"],
                }
            )
    return rows


def _ceiling_case(threads: int, queue) -> None:
    """Wall times of two loops that any code's parallel loops are bounded by, at ``threads``: a trivially
    parallel compute loop (no memory traffic) and a random gather (each iteration reads 60 scattered
    entries of a 16 MB array, like a neighbour loop with no locality)."""
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba
    import numpy as np

    numba.set_num_threads(threads)

    @numba.njit(parallel=True)
    def compute(n):
        s = np.zeros(n)
        for i in numba.prange(n):
            x = 0.0
            for k in range(2000):
                x += np.sqrt(k * 1.0 + i) * 1e-3
            s[i] = x
        return s.sum()

    @numba.njit(parallel=True)
    def gather(a, idx, out):
        n = idx.shape[0]
        for i in numba.prange(n):
            acc = 0.0
            for k in range(60):
                acc += a[idx[(i * 61 + k * 7919) % n]]
            out[i] = acc

    rng = np.random.default_rng(0)
    a = rng.random(2_000_000)
    idx = rng.integers(0, len(a), 500_000)
    out = np.zeros(len(idx))
    compute(1000)
    gather(a, idx[:1000], out[:1000])  # compile
    best = {"compute_s": np.inf, "gather_s": np.inf}
    for _ in range(3):
        t0 = time.perf_counter()
        compute(50_000)
        t1 = time.perf_counter()
        gather(a, idx, out)
        t2 = time.perf_counter()
        best["compute_s"] = min(best["compute_s"], t1 - t0)
        best["gather_s"] = min(best["gather_s"], t2 - t1)
    queue.put({"threads": threads, **best})


def machine_ceiling(threads: list[int]) -> dict | None:
    """Parallel efficiency 1 -> max(threads) of the two reference loops of :func:`_ceiling_case` (each thread
    count in its own process, best of three): what this machine allows any code, e.g. a virtual machine
    whose two vCPUs share a core or memory bandwidth with other tenants. None without 1 and more threads."""
    nt = max(threads)
    if 1 not in threads or nt < 2:
        return None
    ctx = mp.get_context("spawn")
    res = {}
    for t in (1, nt):
        q = ctx.Queue()
        proc = ctx.Process(target=_ceiling_case, args=(t, q))
        proc.start()
        res[t] = q.get(timeout=300)
        proc.join()
    return {
        "threads": nt,
        "compute_efficiency": res[1]["compute_s"] / (nt * res[nt]["compute_s"]),
        "gather_efficiency": res[1]["gather_s"] / (nt * res[nt]["gather_s"]),
        "runs": [res[1], res[nt]],
    }


def _describe(r: dict) -> str:
    ref = REFERENCE.get(r["R_in_au"], {})
    ph = ", ".join(f"{k} {v:.1f}" for k, v in r["phases_s"].items())
    o = r["orbit_100au"]
    block = r["time_stepping"] == "block"
    lines = [
        f"disc R_in = {r['R_in_au']:g} au, {r['N_gas']} gas + {r['N_dust']} dust, {r['simulated_yr']:g} yr, "
        f"{r['time_stepping']} steps, {r['threads']} threads:",
        f"  wall {r['wall_s']:.1f} s ({r['yr_per_wall_hour']:.0f} yr per wall hour), "
        f"{r['particle_updates']:,} particle updates, {r['updates_per_s_per_core']:,.0f} per s per core",
        f"  {r['cycles']} cycles, {r['substeps']} substeps, bins used {r['bins_used']} "
        f"(last cycle {r['bin_histogram_last_cycle']}), woken {r['woken']}",
        f"  one orbit at 100 au (1000 yr): {o['substeps']:,.0f} {'substeps' if block else 'steps'}, "
        f"{o['particle_updates']:,.0f} particle updates, {o['wall_s'] / 60:.1f} min wall"
        + (f" (scaled from {r['simulated_yr']:g} yr)" if o["scaled"] else ""),
        f"  phases [s]: {ph}",
        f"  peak RSS {r['peak_rss_mb']:.0f} MB"
        + (f" ({r['peak_rss_mb_at_100yr']:.0f} MB after 100 yr)" if r.get("peak_rss_mb_at_100yr") else "")
        + "; compile/cache load "
        f"{r['compile_or_cache_load_s']:.1f} s (excluded)",
    ]
    if "concurrent" in r:
        cc = r["concurrent"]
        lines.append(
            f"  {cc['processes']} such runs at once: "
            + ", ".join(f"{w:.1f}" for w in cc["wall_s"])
            + f" s, {cc['ratio_to_solo']:.2f} times the wall alone"
        )
    if len(r.get("wall_s_runs", [])) > 1:
        lines.insert(2, "  fastest of " + ", ".join(f"{w:.1f}" for w in r["wall_s_runs"]) + " s")
    if "wall_s" in ref:
        lines.append(
            f"  reference (Phantom, same machine kind, 2 threads): {ref['wall_s']:.0f} s, "
            f"{ref['particle_updates']:.2g} updates, {ref['updates_per_s_per_core']:,.0f} per s per core"
        )
    if "wall_s_per_yr" in ref:
        lines.append(
            f"  reference (Phantom): {ref['wall_s_per_yr']:.0f} s per simulated year "
            f"({3600 / ref['wall_s_per_yr']:.1f} yr per wall hour); here {r['wall_s_per_yr']:.2f} s"
        )
    return "\n".join(lines)


def main(args) -> None:
    threads = [int(t) for t in str(args.threads).split(",") if t]
    radii = [float(x) for x in str(args.r_in).split(",") if x]
    for r_in in radii:
        if not r_in > 0:
            raise ValueError(f"--r-in {r_in!r}: radii must be > 0 au")
    from .config import apply_settings

    physics: dict = {}
    apply_settings(getattr(args, "set", None) or [], None, {}, physics)
    repeat = int(getattr(args, "repeat", 1))
    if repeat < 1:
        raise ValueError(f"--repeat {repeat}: must be >= 1")
    concurrent = int(getattr(args, "concurrent", 1))
    if concurrent < 1:
        raise ValueError(f"--concurrent {concurrent}: must be >= 1")
    cases = []
    for r_in in radii:
        years = args.years if r_in >= 1.0 else args.years_inner
        runs: dict = {nt: [] for nt in threads}
        for _ in range(repeat):  # thread counts alternate, so that a slow spell of the machine hits all alike
            for nt in threads:
                runs[nt].append(run_case(args.n_gas, r_in, years, nt, args.time_stepping, physics))
        for nt in threads:
            r = min(runs[nt], key=lambda c: c["wall_s"])  # the fastest: the least disturbed by other load
            r["wall_s_runs"] = [c["wall_s"] for c in runs[nt]]
            if concurrent > 1:
                walls = [
                    c["wall_s"]
                    for c in run_case(args.n_gas, r_in, years, nt, args.time_stepping, physics, concurrent)
                ]
                r["concurrent"] = {
                    "processes": concurrent,
                    "wall_s": walls,
                    "ratio_to_solo": max(walls) / r["wall_s"],
                }
            cases.append(r)
            if not args.json:
                print(_describe(r), flush=True)
    ceiling = machine_ceiling(threads)
    if len(threads) > 1 and not args.json:
        for r_in in radii:
            rows = [c for c in cases if c["R_in_au"] == r_in]
            one = [c for c in rows if c["threads"] == 1]
            for c in rows:
                if one and c["threads"] > 1:
                    eff = one[0]["wall_s"] / (c["wall_s"] * c["threads"])
                    print(
                        f"R_in = {r_in:g} au: parallel efficiency 1 -> {c['threads']} threads "
                        f"{100 * eff:.0f} %"
                    )
        if ceiling:
            print(
                f"this machine, 1 -> {ceiling['threads']} threads: a trivially parallel compute loop "
                f"{100 * ceiling['compute_efficiency']:.0f} %, a random gather "
                f"{100 * ceiling['gather_efficiency']:.0f} % (the ceiling of any code's parallel loops here)"
            )
    met = targets(cases)
    omp = {k: os.environ.get(k) for k in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}  # dustsph sets the first
    if not args.json:
        print("OpenMP idle threads: " + ", ".join(f"{k}={v}" for k, v in omp.items() if v is not None))
        for t in met:
            print(
                f"target {t['case']}, {t['quantity']} {t['target']}: {t['value']:,.2f} "
                f"{'met' if t['met'] else 'NOT met'}" + (f" ({t['note']})" if "note" in t else ""),
                flush=True,
            )
    if args.json:
        five = [c for c in cases if c["R_in_au"] == 5.0] or cases
        main_case = max(five, key=lambda c: c["threads"])  # the 2-thread figures of the targets
        out = {
            k: main_case[k]
            for k in (
                "wall_s",
                "particle_updates",
                "updates_per_s_per_core",
                "threads",
                "peak_rss_mb",
                "simulated_yr",
            )
        }
        out["cases"] = cases
        out["targets"] = met
        out["machine_ceiling"] = ceiling
        out["openmp"] = omp
        out["reference"] = {str(k): v for k, v in REFERENCE.items()}
        print(json.dumps(out, indent=1))
