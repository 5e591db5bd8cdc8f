"""Snapshots for the interoperability, summary and documentation tests (small discs, no long simulation)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.io import write_snapshot
from dustsph.particles import DUST


def _disc(grain=None):
    snap = setups.make("disc", ["N_gas=2000", "R_in_au=10", "H_over_R=0.05"])
    return add_dust(snap, grain) if grain else snap


@pytest.fixture(scope="session")
def snapshots(tmp_path_factory):
    """Paths of disc snapshots (2000 gas particles, R_in = 10 au): 'gas' (gas only), '1mm' (dust on the gas,
    with a non-zero time, vertical velocities and accretion/escape records), '1um' and '10m' (as injected)."""
    d = tmp_path_factory.mktemp("interop")
    out = {}
    gas = _disc()
    out["gas"] = write_snapshot(d / "gas.h5", gas)
    snap = add_dust(gas, "1mm")
    rng = np.random.default_rng(7)
    p = snap.particles
    p.vel[:, 2] = 1e-3 * rng.standard_normal(p.n)  # so that the round trip checks all three components
    snap.time = 1.25
    snap.step = 321
    snap.accreted_mass = np.array([3.0, 5.0]) * p.mass[p.species == DUST][0]
    snap.accreted_count = np.array([3, 5])
    snap.escaped_mass = np.array([0.0, 2.0]) * p.mass[p.species == DUST][0]
    snap.escaped_count = np.array([0, 2])
    snap.initial_mass = snap.species_mass() + snap.accreted_mass + snap.escaped_mass
    snap.config["run"] = {"dt_out": 0.5}
    snap.t_inject = 0.25
    out["1mm"] = write_snapshot(d / "run_1mm" / "snap_00001.h5", snap)
    for g in ("1um", "10m"):
        out[g] = write_snapshot(d / f"run_{g}" / "snap_00000.h5", add_dust(gas, g))
    return out


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):
    """Outputs laid out as the tiny study's (tests/workflow/tiny.yaml: 300 gas particles, R_in = 20 au, 1mm
    dust, reduce grid 16 x 12 x 32), from a 100 yr run: {'results', 'rundir', 'netcdf'}.

    With DUSTSPH_TINY_STUDY=path/to/results (a finished `snakemake --configfile tests/workflow/tiny.yaml`),
    its outputs are used instead.
    """
    given = os.environ.get("DUSTSPH_TINY_STUDY")
    if given:
        res = Path(given)
        return {
            "results": res,
            "rundir": res / "dust" / "1mm" / "snapshots",
            "netcdf": res / "reduce" / "1mm.nc",
        }
    from dustsph.analysis.reduce import reduce_snapshots, write_netcdf
    from dustsph.driver import run
    from dustsph.units import parse_time

    res = tmp_path_factory.mktemp("tiny") / "results"
    gas = setups.make("disc", ["N_gas=300", "R_in_au=20", "r_acc_au=15", "H_over_R=0.05"])
    ic = write_snapshot(res / "dust" / "1mm" / "ic.h5", add_dust(gas, "1mm"))
    rundir = res / "runs" / "dust" / "1mm"
    run(ic, rundir, duration=parse_time("100yr"), dt_out=parse_time("50yr"), echo=False)
    ds = reduce_snapshots(rundir, nR=16, nz=12, nxy=32)
    nc = write_netcdf(ds, res / "reduce" / "1mm.nc")
    return {"results": res, "rundir": rundir, "netcdf": nc}
