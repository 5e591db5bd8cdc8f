"""The run driver: a run directory with snapshots at a fixed interval, resumable from the newest snapshot
(the restart data make the continuation bitwise identical), a log (standard :mod:`logging`: the run
directory's ``run.log`` and, optionally, the terminal) with progress lines and the disc diagnostics.

What a run survives (:mod:`dustsph.rundir` for the directory's files):

- SIGTERM or SIGINT (:mod:`dustsph.interrupt`): the run stops at the end of the step in progress (a
  synchronised state with a full evaluation), writes ``checkpoint.h5`` (not an output: it records the output
  index it continues) and raises :class:`~dustsph.errors.RunInterrupted` (exit code 75); a rerun resumes from
  the later of the newest output and the checkpoint, bitwise identically.
- Queues that kill without warning: ``checkpoint_every`` seconds of wall-clock time after the last output or
  checkpoint, the checkpoint is rewritten (atomically; only the newest is kept, and it is removed once an
  output supersedes it).
- A second writer: the run directory is locked (``run.lock``); a stale lock of a dead run is taken over.
- Damaged files: a snapshot that does not read back whole is moved aside and the newest good one resumed.
- A failed write (disk full, permissions): :class:`~dustsph.errors.OutputError` (exit code 74) after the
  partial file was removed; the snapshots already written are intact.

A step that stops with :class:`~dustsph.errors.SimulationError` (NaN/inf, h not converged) writes the last
state to ``snap_failed.h5`` first.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from . import __version__, diagnostics, units
from .atomic import file_sha256
from .config import Physics
from .drag import REGIME_NAMES
from .errors import OutputError, RunInterrupted, SimulationError
from .interrupt import StopSignals
from .io import list_snapshots, read_snapshot, snapshot_name, write_snapshot
from .particles import DUST, GAS
from .rundir import CHECKPOINT_NAME, RunLock, find_restart, remove_leftovers, stale_lock_message
from .simulation import Simulation

LOGGER = "dustsph.run"


class _LogFile(logging.FileHandler):
    """The run log's file handler: a failed write (disk full) is said once on stderr, in one line, instead of
    logging's traceback for every record; the run's own outputs report the error that matters."""

    failed = False

    def handleError(self, record) -> None:
        if not self.failed:
            self.failed = True
            err = sys.exc_info()[1]
            sys.stderr.write(f"dustsph: warning: cannot write to {self.baseFilename}: {err}\n")


def _open_log(path: Path, echo: bool) -> logging.Logger:
    """The run's logger, writing '[time] message' lines to ``path`` (appended) and, with ``echo``, stderr."""
    log = logging.getLogger(LOGGER)
    log.setLevel(logging.INFO)
    log.propagate = False
    fmt = logging.Formatter("[%(asctime)s] %(message)s", datefmt="%Y-%m-%d %H:%M:%S")
    try:
        handlers = [_LogFile(path, mode="a", encoding="utf-8")]
    except OSError as e:
        raise ValueError(f"cannot write the run log {path}: {e.strerror or e}") from None
    if echo:
        handlers.append(logging.StreamHandler(sys.stderr))
    for h in handlers:
        h.setFormatter(fmt)
        log.addHandler(h)
    return log


def _close_log(log: logging.Logger) -> None:
    for h in list(log.handlers):
        log.removeHandler(h)
        h.close()


def run(
    ic_path,
    rundir,
    tmax=None,
    dt_out=None,
    duration=None,
    physics_overrides: dict | None = None,
    echo: bool = True,
    progress_every: float = 10.0,
    checkpoint_every: float | None = None,
) -> Path:
    """Evolve the initial conditions ``ic_path`` into ``rundir`` until time ``tmax`` (code units; or for
    ``duration`` from the initial time).

    Resumes from the newest snapshot (or a later checkpoint) in ``rundir`` if there is one. Writes
    ``snap_NNNNN.h5`` every ``dt_out``, ``run.log``, and with ``checkpoint_every`` (wall-clock seconds)
    ``checkpoint.h5`` between outputs. Returns the path of the final snapshot.

    Raises
    ------
    RunLocked : another run writes to ``rundir`` (a ValueError).
    RunInterrupted : SIGTERM/SIGINT; the restart file is written.
    OutputError : a snapshot could not be written.
    SimulationError : the simulation cannot continue (``snap_failed.h5`` written).
    """
    rundir = Path(rundir)
    if checkpoint_every is not None and not (math.isfinite(checkpoint_every) and checkpoint_every > 0):
        raise ValueError(f"--checkpoint-every {checkpoint_every!r} must be a time > 0")
    try:
        rundir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create the run directory {rundir}: {e.strerror or e}") from None
    lock = RunLock(rundir)
    stale = lock.acquire()  # before the log: a refused second writer leaves no trace in run.log
    try:
        log = _open_log(rundir / "run.log", echo)
        try:
            if stale:
                log.info(stale_lock_message(stale))
            remove_leftovers(rundir, log.info)
            with StopSignals() as stop:
                return _run(
                    ic_path,
                    rundir,
                    tmax,
                    dt_out,
                    duration,
                    physics_overrides,
                    progress_every,
                    log.info,
                    stop,
                    checkpoint_every,
                )
        finally:
            _close_log(log)
    finally:
        lock.release()


def _write(path: Path, snap, rundir: Path) -> Path:
    """write_snapshot, with a failed write (disk full, permissions) as an OutputError naming the file."""
    try:
        return write_snapshot(path, snap)
    except OSError as e:
        raise _output_error(f"cannot write {path}", e, rundir, "make room (or fix the permissions)") from None


def _output_error(what: str, e: OSError, rundir: Path, remedy: str) -> OutputError:
    """An OutputError saying what failed, why, which outputs are intact and how to resume."""
    why = " ".join(str(e).split())[:300]
    good = [p.name for p in list_snapshots(rundir)]
    kept = f"the outputs written before are intact (newest {good[-1]})" if good else "no output yet"
    return OutputError(f"{what}: {why}; {kept}; {remedy} and rerun the same command to resume")


def _checkpoint(sim, config: dict, rundir: Path, index: int, reason: str) -> Path:
    """Write ``checkpoint.h5``: the current state with its restart data and the output index it continues."""
    cfg = dict(config)
    cfg["run"] = {
        **config["run"],
        "checkpoint": {
            "output_index": index,
            "reason": reason,
            "written": _time.strftime("%Y-%m-%d %H:%M:%S"),
        },
    }
    return _write(rundir / CHECKPOINT_NAME, sim.snapshot(cfg), rundir)


def _drop_checkpoint(rundir: Path) -> None:
    """Remove ``checkpoint.h5`` once an output supersedes it (only the newest restart point is kept)."""
    path = rundir / CHECKPOINT_NAME
    try:
        path.unlink()
    except FileNotFoundError:
        pass
    except OSError as e:  # a read-only file system answers EROFS even where there is none to remove
        raise _output_error(f"cannot remove {path}", e, rundir, "fix the permissions") from None


MAX_OUTPUTS = 100_000  # more snapshots than this from one --dt-out is taken for a typing error


def check_times(t_ic: float, tmax, duration, dt_out) -> float:
    """The end time of a run from ``tmax`` or ``duration`` (code units), checked with ``dt_out``: finite,
    after the initial time ``t_ic``, at most MAX_OUTPUTS snapshots. Raises ValueError naming the option."""
    if tmax is None:
        if duration is None:
            raise ValueError("give --tmax or --duration")
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"--duration {duration!r} must be a finite time > 0")
        tmax = t_ic + float(duration)
    if dt_out is None or not (math.isfinite(dt_out) and dt_out > 0):
        raise ValueError(f"--dt-out {dt_out!r} must be a finite time > 0")
    if not (math.isfinite(tmax) and tmax > t_ic):
        raise ValueError(f"--tmax {tmax!r} must be finite and later than the initial time {t_ic!r}")
    if (tmax - t_ic) / dt_out > MAX_OUTPUTS:
        raise ValueError(
            f"--dt-out {dt_out!r} would write {(tmax - t_ic) / dt_out:.3g} snapshots "
            f"(more than {MAX_OUTPUTS})"
        )
    return tmax


def _run(
    ic_path, rundir, tmax, dt_out, duration, physics_overrides, progress_every, log, stop, checkpoint_every
) -> Path:
    ic = read_snapshot(ic_path, restart=True)
    t_ic = ic.time
    tmax = check_times(t_ic, tmax, duration, dt_out)
    physics = dict(ic.config.get("physics", {}))
    physics.update(physics_overrides or {})
    ic_hash = file_sha256(ic_path)
    restart = find_restart(rundir, log)
    if restart is not None:
        snap = restart.snap
        recorded = snap.config.get("run", {}).get("ic_sha256")
        if recorded and recorded != ic_hash:
            raise ValueError(
                f"{rundir} holds a run started from other initial conditions than {ic_path} "
                "(sha256 differs); use another run directory"
            )
        if snap.time > tmax * (1 + 1e-12) + 1e-12:
            raise ValueError(
                f"{rundir} has run to t={snap.time:.6g} already, past --tmax {tmax:.6g}; give a later end "
                "time or another run directory"
            )
        index = restart.index
        how = ""
        if restart.path.name == CHECKPOINT_NAME:
            ck = snap.config["run"]["checkpoint"]
            how = f", written on {ck.get('reason', '?')} at {ck.get('written', '?')}, after output {index}"
        log(f"resuming from {restart.path.name} at t={snap.time:.6g} (step {snap.step}{how})")
        run_cfg = snap.config.get("run", {})
        if abs(run_cfg.get("t_start", t_ic) - t_ic) > 0 or run_cfg.get("dt_out", dt_out) != dt_out:
            log(
                "warning: run options differ from those recorded in the run directory; keeping dt_out "
                f"{run_cfg.get('dt_out', dt_out)}"
            )
            dt_out = run_cfg.get("dt_out", dt_out)
    else:
        snap = ic
        index = 0
    config = dict(ic.config)
    config["physics"] = Physics.from_dict(physics).to_dict()
    if ic.grain_size_cm is not None:
        config["physics"]["grain_size_cm"] = ic.grain_size_cm
        config["physics"]["grain_density_gcc"] = ic.grain_density_gcc
    config["run"] = {
        "ic": str(ic_path),
        "ic_sha256": ic_hash,
        "t_start": t_ic,
        "tmax": tmax,
        "dt_out": dt_out,
        "dustsph_version": __version__,
    }
    sim = Simulation(snap, physics)
    sim.snap.t_inject = ic.t_inject
    log(
        f"dustsph {__version__}: {sim.p.count(GAS)} gas + {sim.p.count(DUST)} dust particles, "
        f"t={sim.time:.6g} -> {tmax:.6g} (code units; {units.code_to_yr(tmax - sim.time):.4g} yr), "
        f"dt_out={dt_out:.6g}, drag={sim.phys.drag_scheme}, backreaction={sim.phys.backreaction}, "
        f"threads={os.environ.get('NUMBA_NUM_THREADS', 'default')}"
        + (f", checkpoint every {checkpoint_every:g} s" if checkpoint_every else "")
    )
    if restart is None:
        _write(rundir / snapshot_name(0), sim.snapshot(config), rundir)
        _drop_checkpoint(rundir)
    _report_resolution(sim, log)
    wall0 = _time.perf_counter()
    last_print = last_restart = wall0
    steps0 = sim.nstep
    t_run0 = sim.time
    next_out = t_ic + (index + 1) * dt_out
    eps = 1e-12 * max(1.0, abs(tmax))
    saved = rundir / snapshot_name(0) if restart is None else restart.path  # the file holding this state
    while sim.time < tmax - eps:
        if stop.requested:
            _stop(sim, config, rundir, index, saved, stop.requested, log)
        target = min(next_out, tmax)
        dt = sim.timestep()
        remaining = target - sim.time
        if dt >= remaining - eps:
            dt = remaining
        elif 2.0 * dt > remaining:
            dt = 0.5 * remaining
        try:
            sim.advance(dt)
        except SimulationError as e:
            path = rundir / "snap_failed.h5"
            try:
                write_snapshot(path, sim.snapshot(config))
            except Exception:  # pragma: no cover - the state may be unwritable
                pass
            log(f"ERROR: {e}; last state written to {path.name}")
            raise
        saved = None
        now = _time.perf_counter()
        if sim.time >= target - eps:
            sim.time = target
            if target >= next_out - eps:
                index += 1
                next_out = t_ic + (index + 1) * dt_out
                saved = _write(rundir / snapshot_name(index), sim.snapshot(config), rundir)
                _drop_checkpoint(rundir)
                _log_output(sim, log, index)
                last_restart = now
        if checkpoint_every and saved is None and now - last_restart >= checkpoint_every:
            if sim.time < tmax - eps:
                saved = _checkpoint(sim, config, rundir, index, "wall-clock")
                log(
                    f"checkpoint: t={sim.time:.6g} step {sim.nstep} in {CHECKPOINT_NAME} "
                    f"({now - last_restart:.0f} s after the last restart point; continues output {index})"
                )
                last_restart = now
        if now - last_print > progress_every:
            rate = (sim.nstep - steps0) / (now - wall0)
            frac = (sim.time - t_run0) / max(tmax - t_run0, 1e-300)
            eta = (now - wall0) * (1 - frac) / max(frac, 1e-12)
            log(
                f"t={sim.time:.6g} ({units.code_to_yr(sim.time):.1f} yr) step {sim.nstep} dt={dt:.3g} "
                f"{rate:.2f} steps/s ETA {eta:.0f} s"
            )
            last_print = now
    final = list_snapshots(rundir)[-1]
    if abs(read_snapshot(final).time - tmax) > eps:
        index += 1
        _write(rundir / snapshot_name(index), sim.snapshot(config), rundir)
        _drop_checkpoint(rundir)
        final = rundir / snapshot_name(index)
    if sim.p.count(DUST):
        try:  # a user can tell at a glance whether the run is trustworthy; never fails the run
            from .summary import format_summary, run_summary

            log(format_summary(run_summary([final])))
        except Exception as e:  # pragma: no cover
            log(f"run summary unavailable: {e}")
    wall = _time.perf_counter() - wall0
    log(
        f"done: t={sim.time:.6g}, {sim.nstep - steps0} steps ({sim.phys.time_stepping}: a block step is a "
        f"cycle of individual steps), {sim.updates} particle updates in {wall:.1f} s; phase times "
        + ", ".join(f"{k} {v:.2f} s" for k, v in sim.timers.items())
        + "; drag pairs by regime "
        + json.dumps(dict(zip(REGIME_NAMES, sim.regime_counts.tolist())))
    )
    _report_resolution(sim, log, "at the end: ")
    return final


def _stop(sim, config: dict, rundir: Path, index: int, saved: Path | None, signame: str, log) -> None:
    """Honour a SIGTERM/SIGINT at a step boundary: write the checkpoint unless the state is in a file
    already (``saved``: the output just written, or the file the run resumed from), log, raise
    RunInterrupted."""
    restart = saved if saved is not None else _checkpoint(sim, config, rundir, index, signame)
    msg = (
        f"{signame}: stopped at t={sim.time:.6g} (step {sim.nstep}) at the end of the step in progress; "
        f"restart in {restart.name}; rerun the same command to resume"
    )
    log(msg)
    raise RunInterrupted(msg, signame, restart)


def _log_output(sim: Simulation, log, index: int) -> None:
    s = sim.snap
    d = sim.diagnostics()
    msg = (
        f"snapshot {index}: t={sim.time:.6g} ({units.code_to_yr(sim.time):.1f} yr) step {sim.nstep}; "
        f"N gas {sim.p.count(GAS)} dust {sim.p.count(DUST)}; accreted {s.accreted_count.tolist()} "
        f"({s.accreted_mass.tolist()} M_sun), escaped {s.escaped_count.tolist()}; "
        f"mass balance error "
        f"{np.abs(d['mass'] + s.accreted_mass + s.escaped_mass - s.initial_mass).max():.2e}"
    )
    if sim.has_drag:
        msg += (
            f"; drag pairs by regime (last step) {dict(zip(REGIME_NAMES, sim.last_regimes.tolist()))}, "
            f"drag substeps {sim.stats['drag_substeps']}, t_s,min {sim.ts_min():.3g}"
        )
        if sim.carriers.on:
            carried = int(np.count_nonzero(sim.state.carrier_row >= 0))
            msg += f"; dust carried by gas particles (t_s << dt, drag_attach) {carried}"
        _warn_overdamping(sim, log)
    log(msg)


def _warn_overdamping(sim: Simulation, log) -> None:
    """Laibe & Price 2012: two-fluid SPH overdamps where h > c_s t_s. Without the velocity reconstruction:
    warn with the fraction of gas affected (with carried grains, dustsph.attach: of the dust the pair drag
    acts on, the grains not carried). With it, the pairs it corrects are not overdamped: warn with the
    fraction of the pair-drag dust's pairs that are overdamped and that its limiter leaves uncorrected."""
    ph = sim.phys
    s = sim.state
    p = s.p
    if sim.c.recon > 0 and s.drag_uncovered is not None:
        rows = np.nonzero((p.species == DUST) & (sim.carriers.carrier_id < 0))[0]
        if not len(rows):
            return
        ts = diagnostics.stopping_times(ph, sim.c, s.rho_gas_at[rows], s.rho_dust_at[rows], s.cs[rows])
        over = diagnostics.overdamped(p.h[rows], s.cs[rows], ts)
        frac = float(np.mean(over * s.drag_uncovered[rows]))
        if frac > ph.h_over_cs_ts_warn:
            log(
                f"WARNING: {100 * frac:.1f} % of the drag pairs of the dust under pair drag have h > c_s t_s "
                "and are not corrected by the velocity reconstruction (slopes of opposite sign, left out by "
                f"its limiter; h > c_s t_s for {100 * float(np.mean(over)):.1f} % of these grains): "
                "two-fluid SPH overdamps the dust there (Laibe & Price 2012); raise the resolution"
            )
        return
    if sim.carriers.on:
        rows = np.nonzero((p.species == DUST) & (sim.carriers.carrier_id < 0))[0]
        rho_g = s.rho_gas_at[rows]
        what = "of the dust not carried by gas particles"
    else:
        rows = np.nonzero(p.species == GAS)[0]
        rho_g = p.rho[rows]
        what = "of gas particles"
    if not len(rows):
        return
    ts = diagnostics.stopping_times(ph, sim.c, rho_g, s.rho_dust_at[rows], s.cs[rows])
    frac = float(np.mean(diagnostics.overdamped(p.h[rows], s.cs[rows], ts)))
    if frac > ph.h_over_cs_ts_warn:
        log(
            f"WARNING: h > c_s t_s for {100 * frac:.1f} % {what}: two-fluid SPH overdamps the dust "
            "there (Laibe & Price 2012); raise the resolution or treat these grains as tightly coupled"
        )


def _report_resolution(sim: Simulation, log, prefix: str = "") -> None:
    """For discs: h/H per radial bin, where the disc is unresolved (h > H), alpha_SS ~ zeta h / (10 H) (plus,
    with beta > 0, the beta term's ~ 9 / (70 pi) beta <f> (h/H)^2 of Lodato & Price 2010, f the switch) and
    the alpha_SS of the whole artificial viscosity measured from its torque
    (:func:`dustsph.diagnostics.viscous_alpha`), and the
    velocity dispersion of the gas particles, radial and vertical, in units of c_s (a relaxed low-resolution
    SPH disc is hot: its particle noise adds support and a noise viscosity; see docs/physics.md)."""
    ph = sim.phys
    s = sim.state
    p = s.p
    if not ph.gravity or ph.eos != "power-law":
        return
    gas = p.species == GAS
    R = np.hypot(p.pos[gas, 0], p.pos[gas, 1])
    if len(R) < 10:
        return
    omega = np.sqrt(ph.M_star / R**3)
    H = s.cs[gas] / omega
    ratio = p.h[gas] / H
    vR = (p.pos[gas, 0] * p.vel[gas, 0] + p.pos[gas, 1] * p.vel[gas, 1]) / R
    sR = vR / s.cs[gas]
    sz = p.vel[gas, 2] / s.cs[gas]
    fsw = s.fsw[gas]
    rows = []
    bins = diagnostics.radial_bins(R)
    measured = diagnostics.viscous_alpha(sim, [(a, b) for a, b, _ in bins])
    for (a, b, sel), am in zip(bins, measured):
        hh = float(np.median(ratio[sel]))
        beta = ""
        if ph.av_beta > 0:
            f = float(np.mean(fsw[sel]))
            beta = f" + {diagnostics.alpha_ss_beta(ph.av_beta, f, hh):.2g} (beta, switch {f:.2f})"
        rows.append(
            f"R {units.code_to_au(a):.3g}-{units.code_to_au(b):.3g} au: h/H {hh:.2f}, "
            f"alpha_SS {diagnostics.alpha_ss(ph.zeta, hh):.2g}{beta}"
            + ("" if am is None else f" (measured: {am:.2g})")
            + f", sigma_R/c_s {np.std(sR[sel]):.2f}, "
            f"sigma_z/c_s {np.std(sz[sel]):.2f}{' UNRESOLVED' if hh > 1 else ''}"
        )
    unres = R[ratio > 1]
    log(prefix + "resolution (median h/H per radius; gas velocity dispersion): " + "; ".join(rows))
    if len(unres):
        log(
            prefix + f"disc unresolved (h > H) for {100 * len(unres) / len(R):.1f} % of gas, out to R = "
            f"{units.code_to_au(np.percentile(unres, 90)):.3g} au (90th percentile)"
        )
