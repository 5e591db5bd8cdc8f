"""Curated reference sets of a study (``results/reference/NAME/``): what the figures read, small for git.

:func:`curate` turns a finished study (the workflow's results folder) into a set that holds

- ``reduced/SIZE.nc``: each grain size's reduction with every time, in float32; the fields on two-dimensional
  grids ((R, z), face-on and edge-on slices) are kept only at the times the figures read (the first, the one
  nearest :data:`~dustsph.plots.figures.FIG6_TIME_YR` after injection, the last) and are NaN elsewhere; the
  radial profiles, vertical profiles and masses are kept at every time (Fig. 5 reads every time);
- ``figures/*.png``: drawn by ``dustsph plot`` from those files (so the set redraws itself);
- ``summary/run_summary.txt`` and ``.json``, ``config/study.yaml``: copied from the study; ``summary/runs/``:
  the summary of each grain size (the workflow's ``summarise_run``), where the study has them;
- ``gas/relaxed.h5``: the relaxed gas disc every dust run started from, where the study has it (so that more
  grain sizes can be run from the same disc);
- ``provenance.json``: the code version, the regenerating command, the SHA-256 of the study's own reductions
  and of every file of the set, the times kept, and the grain sizes of the study that the set lacks (a
  *partial* set, curated with ``partial=True``); ``README.md``: the same in words.

:func:`check` verifies a set (every file present, hashes, readable netCDF, every figure). :func:`seed` puts a
partial set's relaxed gas, reductions and per-size summaries back into a results folder, so that the workflow
runs only the grain sizes the set lacks (a study longer than one machine's session, completed in pieces). All
three are the ``dustsph reference`` sub-command.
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

__all__ = ["MAX_MB", "check", "curate", "kept_times", "seed"]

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


def _study_config(path: Path) -> dict:
    import yaml

    cfg = yaml.safe_load(path.read_text()) or {}
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: not a study configuration (a YAML mapping)")
    return cfg


def _physics_of(cfg: dict) -> dict:
    """The parts of a study configuration that change results: all but where it runs (resources,
    checkpoints) and where it writes."""

    def strip(d):
        if not isinstance(d, dict):
            return d
        return {k: strip(v) for k, v in d.items() if k not in ("resources", "checkpoint_every", "results")}

    return strip(cfg)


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
        "- `gas/relaxed.h5` (where present): the relaxed gas every dust run started from",
        "- `provenance.json`: versions, the SHA-256 of the study's reductions and of every file here",
        "",
        "| grain size | output times | fields kept at (yr since injection) |",
        "| --- | --- | --- |",
    ]
    for size, info in prov["reductions"].items():
        kept = ", ".join(f"{t:.0f}" for t in info["fields_kept_at_yr"])
        lines.append(f"| {size} | {info['n_times']} | {kept} |")
    if prov.get("sizes_missing"):
        lines += [
            "",
            f"**Partial set**: the study's grain sizes {', '.join(prov['sizes_missing'])} are not run "
            "yet. To complete it: `dustsph reference --seed DIR RESULTS` (this folder, the study's results "
            "folder) on a fresh clone, then the command above; the workflow runs only the missing sizes, "
            "from `gas/relaxed.h5`.",
        ]
    if prov.get("carried"):
        lines += [
            "",
            "Carried over from an earlier partial set (`dustsph reference --seed`): "
            + "; ".join(f"{k}: {v}" for k, v in prov["carried"].items()),
        ]
    (out / "README.md").write_text("\n".join(lines) + "\n")


def curate(
    results,
    out,
    *,
    reductions=None,
    name: str | None = None,
    command: str | None = None,
    max_mb: float = MAX_MB,
    partial: bool = False,
) -> Path:
    """Build the reference set of the study in ``results`` (the workflow's results folder) in ``out``, from
    ``reductions`` (default: every ``results/reduce/*.nc``).

    The set is built in a temporary folder beside ``out`` and renamed over it at the end, so a failure leaves
    any earlier set untouched. Raises ValueError when the study is incomplete (no reductions, no summary, no
    configuration, a grain size of the study's ``dust.sizes`` without its reduction) or the set exceeds
    ``max_mb``. With ``partial`` the missing sizes are recorded instead (``sizes_missing``) and the summary
    table is merged from ``summary/runs/*.json`` where the study's own is not written yet.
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
    if not needed[2].is_file():
        raise ValueError(f"{needed[2]}: missing; run the whole study first")
    from . import units

    sizes = (_study_config(needed[2]).get("dust") or {}).get("sizes") or []
    have = {round(float(read_netcdf(path).attrs["grain_size_cm"]), 12) for path in reductions}
    missing = [str(s) for s in sizes if round(units.parse_length_cm(str(s)), 12) not in have]
    if missing and not partial:
        raise ValueError(
            f"the study's grain sizes {', '.join(missing)} have no reduction among {len(reductions)} given; "
            "run the whole study first (or curate a partial set with --partial)"
        )
    per_size = sorted((results / "summary" / "runs").glob("*.json"))
    merge_summary = partial and per_size and not all(f.is_file() for f in needed[:2])
    for f in needed[2:] if merge_summary else needed:
        if not f.is_file():
            raise ValueError(f"{f}: missing; run the whole study first")
    relaxed = results / "gas" / "relaxed.h5"
    carried_file = results / "config" / "seeded.json"
    carried = json.loads(carried_file.read_text()) if carried_file.is_file() else None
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
        for f in needed[2:] if merge_summary else needed:
            dest = tmp / f.parent.name / f.name
            dest.parent.mkdir(exist_ok=True)
            shutil.copy2(f, dest)
        if merge_summary:
            from .atomic import atomic_write_text
            from .summary import format_summary, run_summary

            merged = run_summary(per_size)
            (tmp / "summary").mkdir(exist_ok=True)
            atomic_write_text(tmp / "summary" / "run_summary.txt", format_summary(merged) + "\n")
            atomic_write_text(tmp / "summary" / "run_summary.json", json.dumps(merged, indent=2) + "\n")
        if per_size:
            (tmp / "summary" / "runs").mkdir(parents=True)
            for f in per_size:
                shutil.copy2(f, tmp / "summary" / "runs" / f.name)
        if relaxed.is_file():
            (tmp / "gas").mkdir()
            shutil.copy2(relaxed, tmp / "gas" / relaxed.name)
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
            "sizes_missing": missing,
        }
        if carried:
            prov["carried"] = carried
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


def seed(path, results) -> list[str]:
    """Put the set in ``path`` back into the results folder ``results``: its relaxed gas
    (``gas/relaxed.h5``), reductions and per-size summaries, and its configuration, so that the workflow runs
    only the grain sizes the set lacks (Snakemake does not remake the missing inputs of outputs that exist).
    The set is verified first; an existing ``results/config/study.yaml`` must match the set's in everything
    but resources. Nothing already in ``results`` is overwritten. Returns the paths written."""
    path, results = Path(path), Path(results)
    prov = check(path)
    if not (path / "gas" / "relaxed.h5").is_file():
        raise ValueError(f"{path}: no gas/relaxed.h5; the missing sizes would start from another disc")
    mine = results / "config" / "study.yaml"
    if mine.is_file() and _physics_of(_study_config(mine)) != _physics_of(
        _study_config(path / "config" / "study.yaml")
    ):
        raise ValueError(
            f"{mine} differs from {path}/config/study.yaml beyond resources: the set is of another study"
        )
    pairs = [
        (path / "gas" / "relaxed.h5", results / "gas" / "relaxed.h5"),
        (path / "config" / "study.yaml", mine),
    ]
    pairs += [(f, results / "reduce" / f.name) for f in sorted((path / "reduced").glob("*.nc"))]
    pairs += [
        (f, results / "summary" / "runs" / f.name) for f in sorted((path / "summary" / "runs").glob("*.json"))
    ]
    written = []
    for src, dest in pairs:
        if dest.exists():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dest)
        written.append(str(dest))
    record = {
        "set": str(path),
        "git_commit": prov.get("git_commit"),
        "created_utc": prov.get("created_utc"),
        "sizes": ", ".join(sorted(prov["reductions"], key=lambda k: prov["reductions"][k]["grain_size_cm"])),
    }
    (results / "config" / "seeded.json").write_text(json.dumps(record, indent=1) + "\n")
    return written


def register(subparsers) -> None:
    """Add the ``reference`` sub-command."""
    p = subparsers.add_parser(
        "reference",
        help="curate a finished study into a small reference set (figures, thinned reductions, summary, "
        "provenance), or check one",
        description="Curate: RESULTS is the study's results folder (reduce/, summary/, config/); the set is "
        "written to -o. Check (--check DIR): verify an existing set. Seed (--seed DIR RESULTS): put a "
        "partial set back into a results folder so that the workflow runs only the sizes it lacks.",
    )
    p.add_argument("results", nargs="?", help="the study's results folder")
    p.add_argument("-o", "--output", help="the reference set's folder (replaced atomically)")
    p.add_argument("--reductions", nargs="+", help="the reductions to keep (default: RESULTS/reduce/*.nc)")
    p.add_argument("--name", help="the set's name (default: the output folder's name)")
    p.add_argument("--command", help="the command that regenerates the set, recorded in it")
    p.add_argument("--max-mb", type=float, default=MAX_MB, help="size cap of the set [MB]")
    p.add_argument("--check", metavar="DIR", help="verify the reference set in DIR instead")
    p.add_argument(
        "--partial",
        action="store_true",
        help="curate although grain sizes of the study have no reduction yet (recorded in the set)",
    )
    p.add_argument("--seed", metavar="DIR", help="put the set in DIR back into RESULTS (see above)")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    if args.check:
        prov = check(args.check)
        state = (
            f"partial, without {', '.join(prov['sizes_missing'])}"
            if prov.get("sizes_missing")
            else "complete"
        )
        print(f"{args.check}: {state} ({len(prov['files'])} files, {prov['total_bytes'] / 1e6:.1f} MB)")
        return 0
    if args.seed:
        if not args.results:
            raise ValueError("give the results folder to seed: dustsph reference --seed DIR RESULTS")
        written = seed(args.seed, args.results)
        print(
            f"dustsph reference: seeded {args.results} from {args.seed} ({len(written)} files)",
            file=sys.stderr,
        )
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
        partial=args.partial,
    )
    total = json.loads((out / "provenance.json").read_text())["total_bytes"]
    print(f"dustsph reference: {out} ({total / 1e6:.1f} MB)", file=sys.stderr)
    return 0
