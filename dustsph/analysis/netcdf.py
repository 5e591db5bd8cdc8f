"""Reductions on disk: netCDF4 files written atomically, read back, and joined by grain size for the
figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from .. import units
from ..atomic import atomic_path

__all__ = ["combine_by_grain_size", "read_netcdf", "write_netcdf"]


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` to netCDF4 (zlib-compressed) atomically: a temporary file in the same folder, renamed."""
    path = Path(path)
    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=enc)
    return path


def read_netcdf(path) -> xr.Dataset:
    """Load a reduction written by :func:`write_netcdf` into memory (file closed); ValueError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        ds = xr.load_dataset(path, engine="netcdf4")
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable netCDF file ({e})") from None
    if "grain_label" not in ds.attrs or "dustsph_version" not in ds.attrs:
        raise ValueError(f"{path}: not a dustsph reduction (no grain_label / dustsph_version attributes)")
    ds.attrs["source_file"] = str(path)
    return ds


def combine_by_grain_size(datasets) -> dict[str, xr.Dataset]:
    """Group reductions by grain size, sorted by size: {grain_label: Dataset}.

    Datasets of the same grain size and the same config (one run reduced in pieces) are joined along time;
    the same grain size with different configs raises ValueError (give one study at a time). Gas-only
    reductions (grain_label 'none') are dropped.
    """
    if isinstance(datasets, dict):
        datasets = list(datasets.values())
    groups: dict[float, list] = {}
    for ds in datasets:
        if not int(ds.attrs.get("dust_present", 1)) or ds.attrs.get("grain_label") == "none":
            continue
        groups.setdefault(float(ds.attrs["grain_size_cm"]), []).append(ds)
    out = {}
    for size in sorted(groups):
        dss = groups[size]
        cfgs = {d.attrs.get("config") for d in dss}
        if len(cfgs) > 1:
            names = ", ".join(str(d.attrs.get("source_file", "?")) for d in dss)
            raise ValueError(
                f"several runs of grain size {units.format_length_cm(size)} ({names}): "
                "give one run per grain size"
            )
        if len(dss) == 1:
            ds = dss[0]
        else:
            try:
                ds = xr.concat(
                    dss,
                    dim="time",
                    data_vars="minimal",
                    coords="minimal",
                    compat="override",
                    join="exact",
                    combine_attrs="override",
                )
            except ValueError:
                names = ", ".join(str(d.attrs.get("source_file", "?")) for d in dss)
                raise ValueError(
                    f"reductions of the {units.format_length_cm(size)} run on different grids ({names}): "
                    "reduce them with the same grid options"
                ) from None
            ds = ds.sortby("time")
            _, idx = np.unique(ds["time"].values, return_index=True)
            ds = ds.isel(time=np.sort(idx))
        out[ds.attrs["grain_label"]] = ds
    return out
