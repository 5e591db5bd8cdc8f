"""The ``dustsph`` command line. Every sub-command is registered in :func:`build_parser`: setup, params,
run, relax, add-dust, info, bench here; reduce and plot (:mod:`dustsph.analysis.commands`), summary
(:mod:`dustsph.summary`) and export (:mod:`dustsph.interop`).

Errors in the input (unknown parameter, bad value, a file that is not a snapshot, a run directory another
run holds) print one line ``dustsph: error: ...`` and exit with code 2, without touching existing outputs;
a run that stops on NaN/inf or an h that does not converge exits with code 3, one whose output cannot be
written (disk full) with 74, one stopped by SIGTERM/SIGINT after writing its restart file with 75
(:mod:`dustsph.errors`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from . import __version__, units


def _cmd_setup(args):
    from . import setups
    from .io import write_snapshot

    out = Path(args.output)
    if out.exists() and not args.force:
        raise ValueError(f"{out} exists; use --force to overwrite")
    snap = setups.make(args.problem, args.set)
    write_snapshot(out, snap)
    p = snap.particles
    print(f"{args.problem}: {p.count(0)} gas + {p.count(1)} dust particles -> {out}")


def _print_table(title: str, table) -> None:
    from .params import describe

    print(title)
    for row in describe(table):
        bf05 = f" (BF05: {row['bf05']})" if row["bf05"] is not None else ""
        print(
            f"  {row['name']:<20} {row['default']!r:<14} {row['doc']} [{row['unit']}; {row['allowed']}]{bf05}"
        )


def _cmd_list(args):
    from . import setups
    from .config import Physics

    if args.problem:
        _print_table(f"{args.problem} parameters:", setups.get(args.problem).Params)
    _print_table("physics parameters (settable with --set in setup and run):", Physics)


def _physics_overrides(args) -> dict:
    from .config import apply_settings

    phys: dict = {}
    apply_settings(args.set, None, {}, phys)
    if getattr(args, "drag", None):
        phys["drag_scheme"] = args.drag
    if getattr(args, "backreaction", None):
        phys["backreaction"] = args.backreaction == "on"
    return phys


def _time_arg(option: str, text, later_than: float | None = None) -> float:
    """The time of a command-line option (code units or with a unit), finite and > 0 (or > ``later_than``)."""
    import math

    from .units import parse_time

    t = parse_time(text)
    if later_than is None and not (math.isfinite(t) and t > 0):
        raise ValueError(f"{option} {text!r} must be a finite time > 0")
    if later_than is not None and not (math.isfinite(t) and t > later_than):
        raise ValueError(f"{option} {text!r} must be finite and later than the initial time {later_than!r}")
    return t


def _checkpoint_arg(args):
    from .units import parse_wall_time

    return parse_wall_time(args.checkpoint_every) if args.checkpoint_every is not None else None


def _cmd_run(args):
    from .driver import check_times, run
    from .io import read_snapshot

    ic = read_snapshot(args.ic)  # validates the file before anything is written
    ic.particles.validate()
    tmax = _time_arg("--tmax", args.tmax, ic.time) if args.tmax is not None else None
    duration = _time_arg("--duration", args.duration) if args.duration is not None else None
    if tmax is None and duration is None:
        raise ValueError("give --tmax (end time) or --duration")
    dt_out = _time_arg("--dt-out", args.dt_out)
    check_times(ic.time, tmax, duration, dt_out)  # before the run directory is made
    checkpoint = _checkpoint_arg(args)
    physics = _physics_overrides(args)
    del ic
    final = run(
        args.ic,
        args.output,
        tmax=tmax,
        dt_out=dt_out,
        duration=duration,
        physics_overrides=physics,
        echo=not args.quiet,
        checkpoint_every=checkpoint,
    )
    print(final)


def _cmd_relax(args):
    from .atomic import atomic_copy
    from .driver import check_times, run
    from .io import read_snapshot

    ic = read_snapshot(args.ic)  # validates the file before anything is written
    ic.particles.validate()
    if ic.particles.count(1):
        raise ValueError(f"{args.ic} holds dust; relax evolves a gas-only disc")
    out = Path(args.output)
    rundir = Path(args.rundir) if args.rundir else out.with_suffix("").with_name(out.stem + "_run")
    duration = _time_arg("--duration", args.duration)
    dt_out = _time_arg("--dt-out", args.dt_out)
    check_times(ic.time, None, duration, dt_out)
    checkpoint = _checkpoint_arg(args)
    physics = _physics_overrides(args)
    final = run(
        args.ic,
        rundir,
        duration=duration,
        dt_out=dt_out,
        physics_overrides=physics,
        echo=not args.quiet,
        checkpoint_every=checkpoint,
    )
    atomic_copy(final, out)
    print(out)


def _cmd_add_dust(args):
    from .dust import add_dust
    from .io import read_snapshot, write_snapshot

    out = Path(args.output)
    snap = read_snapshot(args.relaxed)
    snap.particles.validate()  # NaN or a non-positive mass would go on into the dust run
    new = add_dust(snap, args.grain_size, args.dust_fraction, args.grain_density)
    write_snapshot(out, new)
    print(
        f"added {new.particles.count(1)} dust particles of {new.config['dust']['grain_label']} "
        f"({new.grain_size_cm:g} cm) -> {out}"
    )


def _cmd_info(args):
    from .io import read_snapshot

    for path in args.files:
        s = read_snapshot(path)
        p = s.particles
        m = s.species_mass()
        print(f"{path}: dustsph snapshot (schema 1, written by dustsph {s.written_by})")
        print(f"  time      {s.time:.8g} code = {units.code_to_yr(s.time):.6g} yr   step {s.step}")
        print(f"  gas       {p.count(0):>9d} particles  mass {m[0]:.6g} M_sun")
        print(
            f"  dust      {p.count(1):>9d} particles  mass {m[1]:.6g} M_sun"
            + (
                f"  grain size {units.format_length_cm(s.grain_size_cm)} ({s.grain_size_cm:g} cm), "
                f"rho_int {s.grain_density_gcc:g} g/cm^3"
                if s.grain_size_cm
                else ""
            )
        )
        print(
            f"  accreted  {s.accreted_count.tolist()} particles, {s.accreted_mass.tolist()} M_sun (gas, dust)"
        )
        print(
            f"  escaped   {s.escaped_count.tolist()} particles, {s.escaped_mass.tolist()} M_sun (gas, dust)"
        )
        bal = np.abs(m + s.accreted_mass + s.escaped_mass - s.initial_mass).max()
        print(f"  mass balance |particles + accreted + escaped - initial| = {bal:.3e}")
        print(
            f"  units     mass {units.UMASS_G:.6e} g, length {units.UDIST_CM:.6e} cm, "
            f"time {units.UTIME_S:.6e} s "
            f"({units.UTIME_YR:.4f} yr)"
        )
        if args.config:
            print(
                "  config    "
                + json.dumps(s.config, indent=2, sort_keys=True).replace("\n", "\n            ")
            )
        else:
            print(f"  config    {json.dumps(s.config, sort_keys=True)[:400]}")


def _cmd_bench(args):
    if args.problem == "disc":
        from .bench_disc import main as bench_main

        args.threads = args.threads or "2"
    elif args.problem == "noise":
        from .bench_noise import main as bench_main

        args.threads = args.threads or "2"
    else:
        from .bench import main as bench_main

        args.threads = args.threads or "1,2"
    bench_main(args)


CHECKPOINT_HELP = (
    "write a restart file (RUNDIR/checkpoint.h5, only the newest kept; not an output) when this much "
    "wall-clock time has passed since the last snapshot or checkpoint, e.g. 30min, 2h (for queues that kill "
    "without warning; SIGTERM and SIGINT always write one)"
)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line ``dustsph CMD: error: ...`` (exit code 2), like every other
    input error, instead of the usage text and the message."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="dustsph", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"dustsph {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("setup", help="make initial conditions")
    s.add_argument("problem", help="sod, box, dustybox, dustywave, settling, disc")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a problem or physics parameter (see `dustsph params PROBLEM`)",
    )
    s.add_argument("-o", "--output", required=True)
    s.add_argument("--force", action="store_true", help="overwrite an existing output")
    s.set_defaults(func=_cmd_setup)

    s = sub.add_parser("params", help="list the parameters of a problem and the physics parameters")
    s.add_argument("problem", nargs="?")
    s.set_defaults(func=_cmd_list)

    s = sub.add_parser("run", help="evolve initial conditions; resumes from the newest snapshot in RUNDIR")
    s.add_argument("ic")
    s.add_argument("--tmax", help="end time: code units, or e.g. '8000yr', '16orbits'")
    s.add_argument("--duration", help="run length from the initial time (same units as --tmax)")
    s.add_argument("--dt-out", required=True, help="interval between snapshots (same units)")
    s.add_argument("-o", "--output", required=True, metavar="RUNDIR")
    s.add_argument("--drag", choices=["implicit", "explicit"])
    s.add_argument("--backreaction", choices=["on", "off"])
    s.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a physics parameter"
    )
    s.add_argument("--quiet", action="store_true", help="log to RUNDIR/run.log only")
    s.add_argument("--checkpoint-every", metavar="WALLTIME", help=CHECKPOINT_HELP)
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("relax", help="evolve a gas-only disc and write the relaxed state")
    s.add_argument("ic")
    s.add_argument(
        "--duration", default="8orbits", help="relaxation time (default 8orbits = 8 orbits at 100 au)"
    )
    s.add_argument("--dt-out", default="1orbit", help="snapshot interval in the run directory")
    s.add_argument("--rundir", help="where the relaxation snapshots go (default: OUTPUT stem + _run)")
    s.add_argument("-o", "--output", required=True, help="relaxed snapshot")
    s.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a physics parameter"
    )
    s.add_argument("--quiet", action="store_true")
    s.add_argument("--checkpoint-every", metavar="WALLTIME", help=CHECKPOINT_HELP)
    s.set_defaults(func=_cmd_relax)

    s = sub.add_parser("add-dust", help="put dust particles on top of the gas of a relaxed snapshot")
    s.add_argument("relaxed")
    s.add_argument(
        "--grain-size",
        required=True,
        help="grain radius with unit: 1um, 100um, 1mm, 10cm, 1m, 10m (a plain number is cm)",
    )
    s.add_argument("--dust-fraction", type=float, default=0.01, help="dust mass / total mass (BF05: 0.01)")
    s.add_argument("--grain-density", type=float, default=1.0, help="intrinsic grain density [g/cm^3]")
    s.add_argument("-o", "--output", required=True)
    s.set_defaults(func=_cmd_add_dust)

    s = sub.add_parser("info", help="describe snapshot files")
    s.add_argument("files", nargs="+")
    s.add_argument("--config", action="store_true", help="print the full stored configuration")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser(
        "bench",
        help="benchmark the SPH phases (core), the time to solution on BF05's disc (disc) or the gas "
        "particle noise (noise)",
        description="core: phase timings per step for a box and a disc, 1 and 2 threads. disc: the "
        "production-code reference configuration (25 000 gas + 25 000 dust, 1 mm), R_in = 5 au "
        "for 100 yr and R_in = 0.5 au for a few years, from the set-up. noise: the gas velocity "
        "dispersion per radius of issue 26's disc (25 000 + 25 000 of 10 m, R_in = 5 au) at --times.",
    )
    s.add_argument("problem", nargs="?", default="core", choices=["core", "disc", "noise"])
    s.add_argument("--sizes", default="25000,160000", help="core: particle numbers")
    s.add_argument("--threads", default=None, help="comma-separated thread counts (core: 1,2; disc: 2)")
    s.add_argument("--steps", type=int, default=3, help="core: steps per case")
    s.add_argument("--r-in", default="5,0.5", help="disc: inner radii [au]")
    s.add_argument("--years", type=float, default=100.0, help="disc: simulated years for R_in >= 1 au")
    s.add_argument("--years-inner", type=float, default=10.0, help="disc: simulated years for R_in < 1 au")
    s.add_argument("--n-gas", type=int, default=25000, help="disc, noise: gas particles (as many dust)")
    s.add_argument("--times", default="100,200", help="noise: years after the start to measure at")
    s.add_argument("--grain-size", default="10m", help="noise: the dust added on top of the gas")
    s.add_argument("--no-dust", action="store_true", help="noise: the gas alone")
    s.add_argument("--ic", help="noise: start from this snapshot instead of the set-up")
    s.add_argument("--time-stepping", default="block", choices=["block", "global"], help="disc: step scheme")
    s.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="disc: physics parameter for the runs (repeatable), e.g. dt_orbit=0.25; noise: also "
        "disc set-up parameters",
    )
    s.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="disc: runs per case, the fastest reported (a shared machine's load varies)",
    )
    s.add_argument(
        "--concurrent",
        type=int,
        default=1,
        help="disc: also run this many copies of each case at once (a machine shared with other runs) "
        "and report their walls against the one alone",
    )
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_bench)

    from . import interop, reference, summary
    from .analysis import commands, findings

    commands.register(sub)  # reduce, plot
    findings.register(sub)  # findings
    summary.register(sub)  # summary
    interop.register(sub)  # export
    reference.register(sub)  # reference
    return ap


def _one_line(e: BaseException) -> str:
    """An exception's message on one line (KeyError's quotes dropped)."""
    msg = " ".join(str(e).split()).strip("'\"")
    return msg or type(e).__name__


def main(argv=None) -> int:
    """Run the command line ``argv`` (default sys.argv[1:]); returns the exit code (:mod:`dustsph.errors`)."""
    from .errors import (
        EXIT_INPUT,
        EXIT_INTERRUPTED,
        EXIT_OUTPUT,
        EXIT_SIMULATION,
        OutputError,
        RunInterrupted,
        SimulationError,
    )

    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # --help, --version, or a usage error already printed
        return e.code if isinstance(e.code, int) else EXIT_INPUT
    try:
        args.func(args)
    except RunInterrupted as e:
        print(f"dustsph: interrupted: {_one_line(e)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OutputError as e:
        print(f"dustsph: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_OUTPUT
    except SimulationError as e:
        print(f"dustsph: simulation stopped: {_one_line(e)}", file=sys.stderr)
        return EXIT_SIMULATION
    except (ValueError, KeyError, OSError) as e:  # OSError: a file that cannot be read or written
        if isinstance(e, BrokenPipeError):  # output piped into head & co.
            sys.stderr.close()
            return 0
        print(f"dustsph: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INPUT
    except MemoryError as e:
        print(f"dustsph: error: not enough memory ({_one_line(e)})", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("dustsph: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
