"""Provenance and publishing helpers of the Snakemake workflow (no physics).

``stamp FILE... --info JSON [--sidecar OUT.json]``
    Record the workflow provenance (the stage's configuration, rule, wildcards, dustsph / Snakemake / Python
    versions, git commit, host, time) in each output: a root attribute ``workflow_provenance`` (JSON) of HDF5
    snapshots and netCDF files, a ``workflow_provenance`` text chunk of PNG files; with ``--sidecar`` also one
    JSON file listing every output with its SHA-256 (the only record for PDF files).
``publish RUNDIR --final-snapshot SNAP --final OUT.h5 --snapshots DIR --info JSON``
    At the end of a dust run: copy the final snapshot to OUT.h5 (stamped, renamed atomically) and hard-link
    (copy where links are impossible) the run's snapshots into DIR, built under a temporary name and renamed.
    The run directory itself is left alone, so deleting DIR (as Snakemake does for incomplete jobs) never
    deletes restart data.
``config --info JSON -o OUT.yaml``
    Write the resolved study configuration with the provenance header.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

from dustsph.atomic import atomic_path, atomic_write_text, file_sha256


def provenance(info: dict) -> dict:
    """The provenance record: ``info`` (rule, wildcards, config) plus versions, commit, host and time."""
    import dustsph

    try:
        import snakemake

        smk = snakemake.__version__
    except Exception:  # pragma: no cover
        smk = "?"
    here = Path(__file__).resolve().parent
    try:
        commit = (
            subprocess.run(
                ["git", "describe", "--always", "--dirty", "--tags"],
                cwd=here,
                text=True,
                capture_output=True,
                timeout=10,
            ).stdout.strip()
            or None
        )
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        **info,
        "dustsph_version": dustsph.__version__,
        "snakemake_version": smk,
        "python_version": platform.python_version(),
        "git_commit": commit,
        "host": platform.node(),
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def stamp_file(path: Path, text: str, suffix: str | None = None) -> bool:
    """Embed ``text`` (JSON) in ``path`` where its format (``suffix``, default the file's) allows it; returns
    whether it did."""
    suffix = (suffix or path.suffix).lower()
    if suffix == ".h5":
        import h5py

        with h5py.File(path, "a") as f:
            f.attrs["workflow_provenance"] = text
        return True
    if suffix == ".nc":
        import netCDF4

        with netCDF4.Dataset(path, "a") as ds:
            ds.setncattr("workflow_provenance", text)
        return True
    if suffix == ".png":
        from PIL import Image, PngImagePlugin

        with Image.open(path) as im:
            im.load()
            meta = PngImagePlugin.PngInfo()
            for k, v in (im.text or {}).items():
                if k != "workflow_provenance":
                    meta.add_text(k, v)
            meta.add_text("workflow_provenance", text)
            with atomic_path(path) as tmp:
                im.save(tmp, format="PNG", pnginfo=meta)
        return True
    return False


def cmd_stamp(args) -> None:
    rec = provenance(json.loads(args.info))
    text = json.dumps(rec, sort_keys=True)
    files = {}
    for name in args.files:
        p = Path(name)
        if args.sidecar and p == Path(args.sidecar):
            continue
        embedded = stamp_file(p, text)
        files[str(p)] = {"sha256": file_sha256(p), "provenance_embedded": embedded}
        how = "embedded" if embedded else "sidecar only" if args.sidecar else "not embedded"
        print(f"provenance: {p} ({how})")
    if args.sidecar:
        atomic_write_text(
            args.sidecar, json.dumps({**rec, "outputs": files}, indent=2, sort_keys=True) + "\n"
        )


def cmd_publish(args) -> None:
    rundir = Path(args.rundir)
    final_snap = Path(args.final_snapshot)
    if not final_snap.is_file():
        raise SystemExit(f"publish: final snapshot {final_snap} not found")
    snaps = sorted(rundir.glob("snap_[0-9][0-9][0-9][0-9][0-9]*.h5"))
    if final_snap.resolve() not in {s.resolve() for s in snaps}:
        raise SystemExit(f"publish: {final_snap} is not a snapshot of {rundir}")
    dest = Path(args.snapshots)
    tmpdir = dest.with_name(f".{dest.name}.tmp")
    shutil.rmtree(tmpdir, ignore_errors=True)
    tmpdir.mkdir(parents=True)
    for s in snaps:
        try:
            os.link(s, tmpdir / s.name)
        except OSError:
            shutil.copy2(s, tmpdir / s.name)
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(tmpdir, dest)
    final = Path(args.final)
    rec = provenance({**json.loads(args.info), "source": str(final_snap)})
    with atomic_path(final) as tmp:
        shutil.copyfile(final_snap, tmp)  # a copy, not a link: the stamp must not touch the run directory
        stamp_file(tmp, json.dumps(rec, sort_keys=True), suffix=final.suffix)
    print(f"published {len(snaps)} snapshots of {rundir} to {dest}; final state {final_snap.name} -> {final}")


def cmd_config(args) -> None:
    import yaml

    rec = provenance(json.loads(args.info))
    config = rec.pop("config")
    out = Path(args.output)
    head = "".join(f"# {k}: {v}\n" for k, v in sorted(rec.items()))
    atomic_write_text(
        out,
        "# dustsph study configuration as resolved by the workflow (defaults filled in)\n"
        + head
        + yaml.safe_dump(config, sort_keys=False, default_flow_style=None),
    )
    print(f"wrote {out}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="provenance.py", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("stamp")
    s.add_argument("files", nargs="+")
    s.add_argument("--info", required=True, help="JSON: rule, wildcards, config")
    s.add_argument("--sidecar")
    s.set_defaults(func=cmd_stamp)
    s = sub.add_parser("publish")
    s.add_argument("rundir")
    s.add_argument("--final-snapshot", required=True)
    s.add_argument("--final", required=True)
    s.add_argument("--snapshots", required=True)
    s.add_argument("--info", required=True)
    s.set_defaults(func=cmd_publish)
    s = sub.add_parser("config")
    s.add_argument("--info", required=True)
    s.add_argument("-o", "--output", required=True)
    s.set_defaults(func=cmd_config)
    args = ap.parse_args(argv)
    args.func(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
