"""Fuzz tests of the command line and of the study configuration: bad inputs generated from the parameter
tables and the schema (seeded), each of which must give exit code 2 (a config: ValueError) and one line
naming what is wrong, never a traceback, and leave every file already written as it was.

The cases run in-process (``dustsph.cli.main`` with capsys, ``dustsph.study.validate_study``); a few of them
also through a real ``python -m dustsph.cli``, and through ``snakemake -n`` in
tests/workflow/test_workflow_study.py.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import random
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from dustsph import cli, setups
from dustsph.config import Physics
from dustsph.driver import run
from dustsph.io import write_snapshot
from dustsph.params import _kind
from dustsph.study import CONFIG_PATH, MANAGED, study_schema, validate_study

ROOT = Path(__file__).resolve().parents[1]
SEED = 22


# -------------------------------------------------------------------------------------------- bad values
def bad_values(f: dataclasses.Field) -> list[str]:
    """Values of ``--set`` that the table field ``f`` refuses: wrong type, not finite, out of range, not a
    choice (what '--set key=value' sees: text)."""
    m = f.metadata
    kind = _kind(f)
    out = ["", "abc"] if kind is not str else []
    if kind is bool:
        return out + ["maybe", "2", "-1"]
    if kind is str:
        return ["bogus", "M5 "] if m["choices"] else []
    if kind is tuple:
        return ["1,2", "a,b,c", "[1,2,3,4]", "nan,1,1", "1,inf,1"]
    if kind is int:
        out += ["1.5", "nan", "1e400", "0x10"]
    else:
        out += ["nan", "inf", "-inf", "1e400", "1,5"]
    for key, delta in (("gt", 0), ("ge", -1), ("lt", 0), ("le", 1)):
        bound = m[key]
        if bound is None:
            continue
        step = delta if kind is int else delta * max(1.0, abs(bound)) * 0.5
        v = bound + step if key in ("ge", "le") else bound
        out.append(str(int(v)) if kind is int else repr(float(v)))
    return out


def _settings_cases(rng) -> list[list[str]]:
    cases = []
    for problem in setups.PROBLEMS:
        params = setups.get(problem).Params
        for f in dataclasses.fields(params):
            for v in bad_values(f):
                cases.append(["setup", problem, "--set", f"{f.name}={v}", "-o", "OUT", "--force"])
        cases.append(["setup", problem, "--set", "no_such_key=1", "-o", "OUT", "--force"])
        cases.append(["setup", problem, "--set", "n_x", "-o", "OUT", "--force"])
        cases.append(["setup", problem, "-o", "OUT"])  # exists, no --force
    for f in dataclasses.fields(Physics):
        for v in bad_values(f):
            cases.append(
                ["setup", rng.choice(setups.PROBLEMS), "--set", f"{f.name}={v}", "-o", "OUT", "--force"]
            )
            cases.append(
                ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "--set", f"{f.name}={v}", "-o", "RUN"]
            )
    return cases


BAD_TIMES = ["", "abc", "-1", "0", "0yr", "nan", "inf", "-inf", "1e999yr", "5parsec", "orbits"]
BAD_SIZES = ["", "1parsec", "-1mm", "0mm", "abc", "nan", "infmm", "1e999m", "mm"]
BAD_FILES = ["JUNK", "OTHER", "TRUNC", "NAN", "MISSING", "DIR", "EMPTY"]


def _command_cases() -> list[list[str]]:
    cases = []
    for t in BAD_TIMES:
        cases += [
            ["run", "IC", "--tmax", t, "--dt-out", "0.1", "-o", "RUN"],
            ["run", "IC", "--duration", t, "--dt-out", "0.1", "-o", "RUN"],
            ["run", "IC", "--tmax", "1", "--dt-out", t, "-o", "RUN"],
            ["relax", "GAS", "--duration", t, "-o", "OUT"],
            ["relax", "GAS", "--dt-out", t, "-o", "OUT"],
        ]
    cases.append(["run", "IC", "--tmax", "1", "--dt-out", "1e-9", "-o", "RUN"])  # 1e9 snapshots
    for w in ["", "0s", "-5min", "abc", "30 mins", "nanh", "infs", "1y"]:
        cases.append(["run", "IC", "--tmax", "1", "--dt-out", "0.5", "--checkpoint-every", w, "-o", "RUN"])
        cases.append(["relax", "GAS", "--checkpoint-every", w, "-o", "OUT"])
    for f in BAD_FILES:
        cases += [
            ["run", f, "--tmax", "1", "--dt-out", "0.5", "-o", "RUN"],
            ["run", f, "--tmax", "1", "--dt-out", "0.5", "-o", "FRESH"],
            ["relax", f, "-o", "OUT"],
            ["add-dust", f, "--grain-size", "1mm", "-o", "OUT"],
        ]
    for f in sorted(set(BAD_FILES) - {"NAN"}):  # a snapshot with NaN in it can be described, not run
        cases += [
            ["info", f],
            ["info", "IC", f],
            ["summary", f],
            ["reduce", f, "-o", "OUT"],
            ["export", f, "-o", "OUT"],
            ["import", f, "-o", "OUT"],
        ]
    for s in BAD_SIZES:
        cases.append(["add-dust", "GAS", "--grain-size", s, "-o", "OUT"])
    for x in ["0", "1", "-0.5", "nan", "inf", "2", "abc"]:
        cases.append(["add-dust", "GAS", "--grain-size", "1mm", "--dust-fraction", x, "-o", "OUT"])
    for x in ["0", "-1", "nan", "inf", "-inf", "abc", "1e999"]:
        cases.append(["add-dust", "GAS", "--grain-size", "1mm", "--grain-density", x, "-o", "OUT"])
    cases += [
        ["add-dust", "IC", "--grain-size", "1mm", "-o", "OUT"],  # holds dust already
        ["relax", "IC", "-o", "OUT"],  # holds dust
        ["run", "OTHERIC", "--tmax", "1", "--dt-out", "0.5", "-o", "RUN"],  # RUN was started from IC
        ["run", "IC", "--tmax", "0.01", "--dt-out", "0.5", "-o", "RUN"],  # RUN has run past it
        ["run", "IC", "--duration", "1e-320", "--dt-out", "0.5", "-o", "RUN"],
        ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "-o", "OUT"],  # a file, not a folder
        ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "-o", "OUT/sub"],
        ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "--drag", "sideways", "-o", "RUN"],
        ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "--backreaction", "maybe", "-o", "RUN"],
        ["run", "IC", "--tmax", "1", "-o", "RUN"],  # no --dt-out
        ["run", "IC", "--dt-out", "1", "-o", "RUN"],  # neither --tmax nor --duration
        ["run", "--tmax", "1", "--dt-out", "1"],
        ["run", "IC", "--tmax", "1", "--dt-out", "0.5", "-o", "RUN", "--bogus"],
        ["setup", "nosuchproblem", "-o", "OUT", "--force"],
        ["setup", "box"],
        ["params", "nosuchproblem"],
        ["nosuchcommand"],
        [],
        ["--bogus"],
        ["bench", "nosuch"],
        ["bench", "disc", "--repeat", "x"],
        ["reduce", "IC", "-o", "OUT", "--nR", "1"],
        ["reduce", "IC", "-o", "OUT", "--r-spacing", "cubic"],
        ["plot", "JUNK", "-o", "FRESH", "--figures", "99"],
        ["export", "IC", "-o", "OUT", "--format", "gadget"],
        ["export", "IC", "-o", "OUT", "--star", "moon"],
        ["import", "IC", "-o", "OUT", "--m-star", "-1"],
        ["info"],
    ]
    return cases


# ------------------------------------------------------------------------------------------------ files
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Inputs of every kind and outputs already written (the run directory of a short run included)."""
    d = tmp_path_factory.mktemp("fuzz")
    f = {"DIR": d / "adir", "MISSING": d / "missing.h5", "OUT": d / "out.h5", "FRESH": d / "fresh"}
    f["DIR"].mkdir()
    f["IC"] = d / "ic.h5"
    write_snapshot(f["IC"], setups.make("dustybox", ["n_x=6", "dust_offset=0.5"]))
    f["OTHERIC"] = d / "other_ic.h5"
    write_snapshot(f["OTHERIC"], setups.make("dustybox", ["n_x=6", "vd0=0.5"]))
    f["GAS"] = d / "gas.h5"
    write_snapshot(f["GAS"], setups.make("box", ["n_x=6"]))
    f["JUNK"] = d / "junk.h5"
    f["JUNK"].write_text("not hdf5")
    f["EMPTY"] = d / "empty.h5"
    f["EMPTY"].write_bytes(b"")
    f["OTHER"] = d / "other.h5"
    with h5py.File(f["OTHER"], "w") as h:
        h["x"] = 1
    f["TRUNC"] = d / "trunc.h5"
    f["TRUNC"].write_bytes(f["IC"].read_bytes()[:3000])
    snap = setups.make("box", ["n_x=6"])
    snap.particles.vel[3, 1] = np.nan
    f["NAN"] = d / "nan.h5"
    write_snapshot(f["NAN"], snap)
    f["OUT"].write_text("keep me")
    f["RUN"] = d / "run"
    run(f["IC"], f["RUN"], tmax=0.05, dt_out=0.05, echo=False, physics_overrides={"dt_fixed": 0.025})
    return f


def _digest(root: Path) -> dict:
    """sha256 of every file under ``root`` (what no bad input may change)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in root.rglob("*")
        if p.is_file()
    }


def _argv(case, files) -> list[str]:
    return [str(files[a]) if a in files else a.replace("OUT/", f"{files['OUT']}/") for a in case]


def _check_one_line(err: str, case) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, (case, err)
    assert lines[0].startswith("dustsph") and ": error: " in lines[0], (case, err)
    assert "Traceback" not in err


def test_cli_fuzz(files, capsys, monkeypatch):
    """At least 200 bad command lines: exit code 2, one line 'dustsph...: error: ...', nothing changed."""
    import dustsph.simulation

    def no_simulation(*a, **k):  # a bad input that got as far as a run fails here, at once
        raise AssertionError("a bad input was accepted: a simulation started")

    monkeypatch.setattr(dustsph.simulation.Simulation, "__init__", no_simulation)
    cases = _settings_cases(random.Random(SEED)) + _command_cases()
    assert len(cases) >= 200
    root = files["IC"].parent
    before = _digest(root)
    for case in cases:
        try:
            code = cli.main(_argv(case, files))
        except AssertionError as e:
            raise AssertionError(f"{case}: {e}") from None
        out, err = capsys.readouterr()
        assert code == 2, (case, code, err)
        _check_one_line(err, case)
        assert not files["FRESH"].exists(), case
    assert _digest(root) == before
    assert files["OUT"].read_text() == "keep me"
    print(f"{len(cases)} generated bad command lines")


def test_cli_fuzz_through_real_processes(files):
    """A handful of the generated cases through `python -m dustsph.cli`: the same one line and exit code."""
    rng = random.Random(SEED + 1)
    cases = rng.sample(_settings_cases(rng), 2) + rng.sample(_command_cases(), 3)
    root = files["IC"].parent
    before = _digest(root)
    for case in cases:
        r = subprocess.run(
            [sys.executable, "-m", "dustsph.cli", *_argv(case, files)],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert r.returncode == 2, (case, r.stderr)
        _check_one_line(r.stderr, case)
    assert _digest(root) == before


# ------------------------------------------------------------------------------------------------ config
WRONG_TYPES = {
    "number": ["abc", None, [], {}, True, float("nan"), float("inf")],
    "integer": [1.5, "3", None, [], True, float("nan")],
    "boolean": ["yes", 1, None, []],
    "string": [3, None, [], {"a": 1}, True],
    "object": [[], "x", 3, None],
    "array": ["1mm", 3, None, {}],
}


def _bad_for(node: dict, schema: dict) -> list:
    """Values the schema node refuses (or, past the schema, the checks behind it)."""
    while "$ref" in node:
        target = schema
        for part in node["$ref"][2:].split("/"):
            target = target[part]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    if "oneOf" in node:  # a time: a number > 0 or a pattern
        return ["abc", -1, 0, "0yr", "1e999yr", "-2orbits", "8 orbits", None, [], True, float("inf")]
    kinds = node.get("type")
    kinds = kinds if isinstance(kinds, list) else [kinds]
    out = []
    for k in kinds:
        if k != "null":
            out += [v for v in WRONG_TYPES.get(k, []) if not (v is None and "null" in kinds)]
    if "enum" in node:
        out += ["bogus"]
    if "pattern" in node:  # a grain size, a wall-clock time or a path
        pat = node["pattern"]
        out += ["1parsec", "-1mm", "10"] if "um" in pat else ["30 min", "5x", "-1h"] if "min" in pat else []
        out += ["with space", "a;b"]
    for key, delta in (("minimum", -1), ("exclusiveMinimum", 0), ("maximum", 1), ("exclusiveMaximum", 0)):
        if key in node and node.get("type") in ("integer", "number"):
            v = node[key] + delta
            out.append(int(v) if node["type"] == "integer" else float(v))
    return out


def _config_cases(schema: dict, base: dict) -> list[tuple[list, object]]:
    """(path, value) mutations of the default study, each refused."""
    cases = []

    def walk(node, path):
        props = node.get("properties", {})
        if path:
            cases.extend((path, v) for v in _bad_for(node, schema))
        if node.get("type") == "object" or props:
            cases.append((path + ["no_such_key"], 1))
        for k, sub in props.items():
            walk(sub, path + [k])

    walk(schema, [])
    sizes = ["dust", "sizes"]
    cases += [
        (sizes, []),
        (sizes, ["1mm", "1mm"]),
        (sizes, ["1mm", "1000um"]),
        (sizes, ["1mm", "0mm"]),
        (sizes, ["1mm", 1]),
        (["disc", "R_in_au"], 400.0),
        (["disc", "r_acc_au"], base["disc"]["R_in_au"] + 2.0),  # not inside R_in
        (["reduce", "r_min_au"], 1000.0),
        (["initial_gas", "file"], "no/such/dump_00010"),
        (["initial_gas", "infile"], "disc.in"),
        (["dust", "checkpoint_every"], "0min"),
        (["relax", "checkpoint_every"], "0.0h"),
        (["physics", "kernel"], "M5"),
        (["physics", "box"], [1.0, 1.0]),
        (["physics", "hfact"], -1),
    ]
    cases += [(["physics", k], v) for k, v in zip(MANAGED, (0.1, 1.0, "implicit", True, 0.5, 1.0, "none"))]
    return cases


def _set(cfg: dict, path: list, value) -> None:
    node = cfg
    for k in path[:-1]:
        node = node.setdefault(k, {})
    node[path[-1]] = copy.deepcopy(value)


def test_config_fuzz():
    """Every generated bad configuration (at least 200) is refused with one line 'config error: ...' naming
    the key, before anything runs."""
    schema = study_schema()
    base = yaml.safe_load(CONFIG_PATH.read_text())
    validate_study(copy.deepcopy(base), schema)  # the default study itself passes
    cases = _config_cases(schema, base)
    assert len(cases) >= 200, len(cases)
    for path, value in cases:
        cfg = copy.deepcopy(base)
        _set(cfg, path, value)
        try:
            validate_study(cfg, schema)
        except ValueError as e:
            msg = str(e)
        else:
            raise AssertionError(f"accepted: {path} = {value!r}")
        assert msg.startswith("config error") and "\n" not in msg, (path, value, msg)
        named = [k for k in path if isinstance(k, str)]
        key = MANAGED.get(named[-1], named[-1]) if named[0] == "physics" else named[-1]
        assert key.split(".")[-1] in msg or named[-2 if len(named) > 1 else -1] in msg, (path, value, msg)
    print(f"{len(cases)} generated bad configurations")
