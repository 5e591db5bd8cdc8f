"""Fingerprints of the final states of four reference runs, to show that a change is bitwise neutral.

    python benchmarks/bitwise.py OUTDIR [--cases disc,tiny,dustybox,settling] [--json FILE] [--set K=V ...]

Runs, through the command line (stable across restructurings), from fresh initial conditions in OUTDIR:

- ``disc``: the configuration of ``dustsph bench disc`` (25 000 gas + 25 000 dust of 1 mm, R_in = 5 au,
  seed 42), 100 yr;
- ``tiny``: the workflow's tiny study (``tests/workflow/tiny.yaml``: relaxation and two grain sizes);
- ``dustybox``: DUSTYBOX with backreaction (constant K);
- ``settling``: a settling column of 100 um grains for 0.5 / Omega.

``--set KEY=VALUE`` (repeatable) adds a set-up or physics parameter to every case that has it (set-up keys
only to the set-ups that know them; for ``tiny`` through an overlay of the study's ``disc`` and ``physics``
blocks): to compare a branch whose defaults changed with its old choices selected against the old code.

Prints one SHA-256 per case over every particle dataset (gas, dust and restart arrays), the time and the
step of the final snapshot. Compare two code versions by running this with each on PYTHONPATH
(``PYTHONPATH=/path/to/other/checkout python benchmarks/bitwise.py OUT``); equal hashes mean bitwise equal
final states.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

CASES = ("disc", "tiny", "dustybox", "settling")
SETTINGS: list[str] = []  # --set KEY=VALUE of the command line


def _sets(problem: str) -> list[str]:
    """``--set`` arguments of SETTINGS for a ``dustsph setup`` of ``problem``: the keys of its own table, and
    the physics keys that no set-up table has (a set-up's viscosity keys are that set-up's choice)."""
    import dataclasses

    from dustsph import setups
    from dustsph.config import Physics

    def keys(table):
        return {f.name for f in dataclasses.fields(table)}

    own = keys(setups.get(problem).Params)
    anywhere = set().union(*(keys(setups.get(q).Params) for q in setups.PROBLEMS))
    phys = keys(Physics)
    out = []
    for item in SETTINGS:
        key = item.split("=", 1)[0]
        if key in own or (key in phys and key not in anywhere):
            out += ["--set", item]
    return out


def _study_overlay(path: Path) -> Path:
    """A config overlay with SETTINGS in the study's ``disc`` (the disc's keys) and ``physics`` blocks."""
    import dataclasses

    import yaml

    from dustsph.config import Physics, parse_setting
    from dustsph.setups import disc

    own = {f.name for f in dataclasses.fields(disc.Params)}
    blocks: dict = {"disc": {}, "physics": {}}
    for item in SETTINGS:
        key, text = item.split("=", 1)
        table = disc.Params if key in own else Physics
        blocks["disc" if key in own else "physics"][key] = parse_setting(table, key, text)
    path.write_text(yaml.safe_dump(blocks))
    return path


def fingerprint(path: Path) -> str:
    """SHA-256 over the time, step, mass records and every dataset of the snapshot, in a fixed order."""
    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        for key in ("time", "step", "accreted_mass", "escaped_mass", "accreted_count", "escaped_count"):
            h.update(np.asarray(f.attrs[key]).tobytes())
        names = []
        f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        for name in sorted(names):
            h.update(name.encode())
            h.update(np.ascontiguousarray(f[name][...]).tobytes())
    return h.hexdigest()


PHYSICS: list[str] = []  # --physics KEY=VALUE settings, given to every `dustsph run` and to the workflow


def _cli(*args, cwd=None, env=None):
    cmd = [sys.executable, "-m", "dustsph.cli", *map(str, args)]
    if args and args[0] == "run":
        cmd += [x for kv in PHYSICS for x in ("--set", kv)]
    subprocess.run(cmd, check=True, cwd=cwd, env=env, stdout=subprocess.DEVNULL)


def _final(rundir: Path) -> Path:
    return sorted(rundir.glob("snap_*.h5"))[-1]


def case_disc(out: Path) -> Path:
    _cli(
        "setup",
        "disc",
        "--set",
        "N_gas=25000",
        "--set",
        "R_in_au=5",
        "--set",
        "r_acc_au=4",
        "--set",
        "H_over_R=0.05",
        "--set",
        "seed=42",
        *_sets("disc"),
        "--force",
        "-o",
        out / "disc_gas.h5",
    )
    _cli("add-dust", out / "disc_gas.h5", "--grain-size", "1mm", "-o", out / "disc_ic.h5")
    _cli(
        "run",
        out / "disc_ic.h5",
        "--duration",
        "100yr",
        "--dt-out",
        "50yr",
        "--quiet",
        "-o",
        out / "disc_run",
    )
    return _final(out / "disc_run")


def case_tiny(out: Path) -> list[Path]:
    repo = Path(__file__).resolve().parent.parent
    work = out / "tiny"
    work.mkdir(exist_ok=True)
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--snakefile",
            str(repo / "Snakefile"),
            "--cores",
            "2",
            "--configfile",
            str(repo / "tests/workflow/tiny.yaml"),
            *([str(_study_overlay(out / "overlay.yaml"))] if SETTINGS else []),
            "--config",
            f"results={work}/results",
            *([f"physics={{{', '.join(kv.replace('=', ': ', 1) for kv in PHYSICS)}}}"] if PHYSICS else []),
            "--directory",
            str(work),
            "--quiet",
            "all",
        ],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return sorted((work / "results" / "dust").glob("*/final.h5"))


def case_dustybox(out: Path) -> Path:
    _cli(
        "setup",
        "dustybox",
        "--set",
        "n_x=8",
        "--set",
        "dust_to_gas=1",
        "--set",
        "K=2",
        *_sets("dustybox"),
        "--force",
        "-o",
        out / "box_ic.h5",
    )
    _cli(
        "run",
        out / "box_ic.h5",
        "--duration",
        "1.0",
        "--dt-out",
        "0.5",
        "--backreaction",
        "on",
        "--quiet",
        "-o",
        out / "box_run",
    )
    return _final(out / "box_run")


def case_settling(out: Path) -> Path:
    _cli(
        "setup",
        "settling",
        "--set",
        "grain_size_cm=0.01",
        "--set",
        "n_xy=12",
        *_sets("settling"),
        "--force",
        "-o",
        out / "settle_ic.h5",
    )
    # 0.5 / Omega at R0 = 100 au: Omega = 1 code unit
    _cli(
        "run",
        out / "settle_ic.h5",
        "--duration",
        "0.5",
        "--dt-out",
        "0.25",
        "--quiet",
        "-o",
        out / "settle_run",
    )
    return _final(out / "settle_run")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--json", help="also write the fingerprints to this file")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="see the docstring")
    ap.add_argument(
        "--physics",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a physics setting for every run (e.g. a new option at its old behaviour)",
    )
    args = ap.parse_args(argv)
    PHYSICS[:] = args.physics
    SETTINGS[:] = args.set
    out = Path(args.outdir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    result = {}
    for name in args.cases.split(","):
        if name not in CASES:
            raise SystemExit(f"unknown case {name!r}; allowed: {', '.join(CASES)}")
        sub = out / name
        if sub.exists():
            shutil.rmtree(sub)
        sub.mkdir()
        paths = globals()[f"case_{name}"](sub)
        for p in paths if isinstance(paths, list) else [paths]:
            key = name if not isinstance(paths, list) else f"{name}:{p.parent.name}"
            result[key] = {"sha256": fingerprint(p), "snapshot": str(p.relative_to(out))}
            print(f"{key:<16} {result[key]['sha256']}  {result[key]['snapshot']}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
