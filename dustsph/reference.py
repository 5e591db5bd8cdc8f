"""Curated reference sets of a study (``results/reference/NAME/``): what the figures read, small for git.

:func:`curate` turns a finished study (the workflow's results folder) into a set that holds

- ``reduced/SIZE.nc``: each grain size's reduction with every time, in float32; the fields on two-dimensional
  grids ((R, z), face-on and edge-on slices) are kept only at the times the figures read (the first, the one
  nearest :data:`~dustsph.plots.figures.FIG6_TIME_YR` after injection, the last) and are NaN elsewhere; the
  radial profiles, vertical profiles and masses are kept at every time (Fig. 5 reads every time);
- ``figures/*.png``: drawn by ``dustsph plot`` from those files (so the set redraws itself);
- ``summary/run_summary.txt`` and ``.json``, ``config/study.yaml``: copied from the study;
- ``provenance.json``: the code version, the regenerating command, the SHA-256 of the study's own reductions
  and of every file of the set, and the times kept; ``README.md``: the same in words.

:func:`check` verifies a set (every file present, hashes, readable netCDF, every figure). Both are the
``dustsph reference`` sub-command.
"""

from __future__ import annotations

import datetime as _dt
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .atomic import file_sha256 as _sha256

__all__ = ["MAX_MB", "check", "curate", "kept_times"]

MAX_MB = 30.0  # the size cap of a set in git
FORMAT = 1  # provenance.json's layout


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=Path(__file__).resolve().parent,
            text=True,
            capture_output=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def kept_times(ds) -> list[int]:
    """Indices of the times whose two-dimensional fields the figures read: the first, the one nearest
    FIG6_TIME_YR after injection (Fig. 6) and the last (Figs. 1-4, 7)."""
    from .plots.figures import FIG6_TIME_YR

    n = ds.sizes["time"]
    tsi = ds["time_since_injection_yr"].values
    return sorted({0, int(np.argmin(np.abs(tsi - FIG6_TIME_YR))), n - 1})


def _thin(ds):
    """The reduction ``ds`` as the set keeps it (see the module docstring), with the encoding to write."""
    keep = kept_times(ds)
    mask = np.ones(ds.sizes["time"], bool)
    mask[keep] = False
    out = ds.copy()
    enc = {}
    for name, var in ds.data_vars.items():
        if var.dtype.kind == "f":
            data = var.values.astype(np.float32)
            if var.dims[0] == "time" and var.ndim >= 3:  # (time, a, b): a two-dimensional field per time
                data[mask] = np.nan
            out[name] = (var.dims, data, var.attrs)
        enc[name] = {"zlib": True, "complevel": 9, "shuffle": True}
    tsi = ds["time_since_injection_yr"].values
    out.attrs["reference_fields_kept_at_yr"] = ", ".join(f"{tsi[k]:.0f}" for k in keep)
    out.attrs["reference_note"] = (
        "dustsph reference set: float32; the fields on two-dimensional grids are kept at the times since "
        "injection listed in reference_fields_kept_at_yr (NaN at the others); profiles and masses at every "
        "time"
    )
    return out, enc, keep


def _write_readme(out: Path, prov: dict) -> None:
    lines = [
        f"# Reference set: {prov['name']}",
        "",
        "Curated by `dustsph reference` from the study's results; regenerate with:",
        "",
        "```bash",
        prov["command"],
        "```",
        "",
        "- computed by: "
        + "; ".join(sorted({info["computed_by"] for info in prov["reductions"].values()}))
        + " (the reductions' workflow provenance)",
        f"- curated by: dustsph {prov['dustsph_version']}, git {prov['git_commit']}, {prov['created_utc']}",
        "- `reduced/SIZE.nc`: the study's reductions in float32 (profiles and masses at every time; the "
        "two-dimensional fields only at the times below, NaN elsewhere)",
        "- `figures/*.png`: `dustsph plot reduced/*.nc` (the set redraws them)",
        "- `summary/`: `dustsph summary` of the runs; `config/study.yaml`: the study's resolved "
        "configuration",
        "- `provenance.json`: versions, the SHA-256 of the study's reductions and of every file here",
        "",
        "| grain size | output times | fields kept at (yr since injection) |",
        "| --- | --- | --- |",
    ]
    for size, info in prov["reductions"].items():
        kept = ", ".join(f"{t:.0f}" for t in info["fields_kept_at_yr"])
        lines.append(f"| {size} | {info['n_times']} | {kept} |")
    (out / "README.md").write_text("\n".join(lines) + "\n")


def curate(
    results,
    out,
    *,
    reductions=None,
    name: str | None = None,
    command: str | None = None,
    max_mb: float = MAX_MB,
) -> Path:
    """Build the reference set of the study in ``results`` (the workflow's results folder) in ``out``, from
    ``reductions`` (default: every ``results/reduce/*.nc``).

    The set is built in a temporary folder beside ``out`` and renamed over it at the end, so a failure leaves
    any earlier set untouched. Raises ValueError when the study is incomplete (no reductions, no summary, no
    configuration) or the set exceeds ``max_mb``.
    """
    from .analysis.netcdf import read_netcdf
    from .plots.figures import FIGURES, draw_figures

    results, out = Path(results), Path(out)
    reductions = (
        sorted((results / "reduce").glob("*.nc")) if reductions is None else [Path(r) for r in reductions]
    )
    if not reductions:
        raise ValueError(f"{results}/reduce: no reductions (*.nc); run the study first")
    needed = [
        results / "summary" / "run_summary.txt",
        results / "summary" / "run_summary.json",
        results / "config" / "study.yaml",
    ]
    for f in needed:
        if not f.is_file():
            raise ValueError(f"{f}: missing; run the whole study first")
    name = name or out.name
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / "reduced").mkdir()
        info, datasets = {}, []
        for path in reductions:
            ds = read_netcdf(path)
            thin, enc, keep = _thin(ds)
            thin.attrs.pop("source_file", None)
            target = tmp / "reduced" / path.name
            thin.to_netcdf(target, engine="netcdf4", format="NETCDF4", encoding=enc)
            tsi = ds["time_since_injection_yr"].values
            try:
                wf = json.loads(ds.attrs.get("workflow_provenance", "{}"))
            except ValueError:
                wf = {}
            info[ds.attrs["grain_label"]] = {
                "grain_size_cm": float(ds.attrs["grain_size_cm"]),
                "computed_by": f"dustsph {ds.attrs['dustsph_version']}, git {wf.get('git_commit')}",
                "file": f"reduced/{path.name}",
                "source_sha256": _sha256(path),
                "n_times": int(ds.sizes["time"]),
                "time_since_injection_yr": [float(tsi[0]), float(tsi[-1])],
                "fields_kept_at_yr": [float(tsi[k]) for k in keep],
            }
            datasets.append(read_netcdf(target))
        info = dict(sorted(info.items(), key=lambda kv: kv[1]["grain_size_cm"]))
        with tempfile.TemporaryDirectory() as figs:
            draw_figures(datasets, figs)
            (tmp / "figures").mkdir()
            for fig, _ in FIGURES.values():
                shutil.copy2(Path(figs) / f"{fig}.png", tmp / "figures" / f"{fig}.png")
        for f in needed:
            dest = tmp / f.parent.name / f.name
            dest.parent.mkdir(exist_ok=True)
            shutil.copy2(f, dest)
        from . import __version__

        prov = {
            "format": FORMAT,
            "name": name,
            "command": command or f"dustsph reference {results} -o {out}",
            "dustsph_version": __version__,
            "git_commit": _git_commit(),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "source": str(results),
            "reductions": info,
        }
        _write_readme(tmp, prov)
        prov["files"] = {
            f.relative_to(tmp).as_posix(): _sha256(f) for f in sorted(tmp.rglob("*")) if f.is_file()
        }
        total = sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())
        prov["total_bytes"] = total
        (tmp / "provenance.json").write_text(json.dumps(prov, indent=1, sort_keys=True) + "\n")
        if total > max_mb * 1e6:
            raise ValueError(
                f"the reference set is {total / 1e6:.1f} MB, more than the {max_mb:g} MB allowed"
            )
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out


def check(path) -> dict:
    """Verify the reference set in ``path``: every file of provenance.json present with its hash, every
    reduction readable as a dustsph reduction of its grain size, every figure a PNG. Returns the provenance;
    raises ValueError naming the first problem."""
    from .analysis.netcdf import read_netcdf
    from .plots.figures import FIGURES

    path = Path(path)
    pfile = path / "provenance.json"
    if not pfile.is_file():
        raise ValueError(f"{pfile}: missing (not a reference set)")
    prov = json.loads(pfile.read_text())
    if prov.get("format") != FORMAT:
        raise ValueError(f"{pfile}: format {prov.get('format')!r}, this dustsph reads {FORMAT}")
    for rel, digest in prov["files"].items():
        f = path / rel
        if not f.is_file():
            raise ValueError(f"{f}: listed in provenance.json but missing")
        if _sha256(f) != digest:
            raise ValueError(f"{f}: SHA-256 differs from provenance.json (changed after curation)")
    for fig, _ in FIGURES.values():
        rel = f"figures/{fig}.png"
        f = path / rel
        if rel not in prov["files"]:
            raise ValueError(f"{f}: figure missing from the set")
        if f.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
            raise ValueError(f"{f}: not a PNG file")
    for label, info in prov["reductions"].items():
        ds = read_netcdf(path / info["file"])
        if ds.attrs["grain_label"] != label or ds.sizes["time"] != info["n_times"]:
            raise ValueError(
                f"{path / info['file']}: not the reduction of {label} with {info['n_times']} times"
            )
    return prov


def register(subparsers) -> None:
    """Add the ``reference`` sub-command."""
    p = subparsers.add_parser(
        "reference",
        help="curate a finished study into a small reference set (figures, thinned reductions, summary, "
        "provenance), or check one",
        description="Curate: RESULTS is the study's results folder (reduce/, summary/, config/); the set is "
        "written to -o. Check (--check DIR): verify an existing set.",
    )
    p.add_argument("results", nargs="?", help="the study's results folder")
    p.add_argument("-o", "--output", help="the reference set's folder (replaced atomically)")
    p.add_argument("--reductions", nargs="+", help="the reductions to keep (default: RESULTS/reduce/*.nc)")
    p.add_argument("--name", help="the set's name (default: the output folder's name)")
    p.add_argument("--command", help="the command that regenerates the set, recorded in it")
    p.add_argument("--max-mb", type=float, default=MAX_MB, help="size cap of the set [MB]")
    p.add_argument("--check", metavar="DIR", help="verify the reference set in DIR instead")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    if args.check:
        prov = check(args.check)
        print(f"{args.check}: complete ({len(prov['files'])} files, {prov['total_bytes'] / 1e6:.1f} MB)")
        return 0
    if not args.results or not args.output:
        raise ValueError("give the study's results folder and -o OUTDIR (or --check DIR)")
    out = curate(
        args.results,
        args.output,
        reductions=args.reductions,
        name=args.name,
        command=args.command,
        max_mb=args.max_mb,
    )
    total = json.loads((out / "provenance.json").read_text())["total_bytes"]
    print(f"dustsph reference: {out} ({total / 1e6:.1f} MB)", file=sys.stderr)
    return 0
