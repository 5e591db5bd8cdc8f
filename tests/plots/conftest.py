"""A tiny study (four grain sizes, three output times each) reduced to netCDF once per session."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from dustsph import units

_spec = importlib.util.spec_from_file_location(
    "_analysis_conftest", Path(__file__).parent.parent / "analysis" / "conftest.py"
)
_analysis = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_analysis)
make_disc_snapshot = _analysis.make_disc_snapshot

# (grain size, [(time after injection [yr], settle, shrink)]): settling and migration made up for the test
TINY_STUDY = {
    "100um": [(0.0, 1.0, 1.0), (400.0, 0.8, 0.98), (800.0, 0.6, 0.95)],
    "1mm": [(0.0, 1.0, 1.0), (400.0, 0.5, 0.95), (800.0, 0.3, 0.9)],
    "1cm": [(0.0, 1.0, 1.0), (400.0, 0.4, 0.85), (800.0, 0.3, 0.7)],
    "10cm": [(0.0, 1.0, 1.0), (400.0, 0.8, 0.95), (800.0, 0.7, 0.9)],
}
T_INJECT_YR = 8000.0
TINY_GRID = dict(nR=32, nz=24, nxy=48, nz_edge=32, nz_vprof=41)


def build_tiny_study(root: Path, n: int = 2048) -> dict[str, Path]:
    """Write the snapshots of TINY_STUDY under ``root`` and reduce each run; returns {size: netCDF path}."""
    from dustsph.analysis.reduce import reduce_snapshots, write_netcdf

    out = {}
    for size, steps in TINY_STUDY.items():
        rundir = root / "runs" / size
        for i, (t, settle, shrink) in enumerate(steps):
            make_disc_snapshot(
                rundir / f"snap_{i:05d}.h5",
                n=n,
                grain=size,
                settle=settle,
                shrink=shrink,
                drift=1.0,
                time=units.yr_to_code(T_INJECT_YR + t),
            )
        ds = reduce_snapshots([rundir], **TINY_GRID)
        out[size] = write_netcdf(ds, root / "reduce" / f"{size}.nc")
    return out


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):
    return build_tiny_study(tmp_path_factory.mktemp("tiny_study"))


@pytest.fixture(scope="session")
def tiny_study_steps():
    """TINY_STUDY (what the tiny study's dust was made to do), for tests that check it is read back; a fixture
    because another directory's conftest module may be the one ``import conftest`` finds."""
    return TINY_STUDY
