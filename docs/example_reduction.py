# %% [markdown]
# # Example: open a reduction with xarray and plot it
#
# A notebook in the "percent" format (`# %%` cells): open it in JupyterLab/VS Code as a notebook
# (jupytext), or run it as a script:
#
#     python docs/example_reduction.py results/reduce/1mm.nc -o example.png
#
# `dustsph reduce` (the `reduce_dust` rule of the study) writes one netCDF file per grain size,
# `results/reduce/<size>.nc`: azimuthal averages on an (R, z) grid, radial profiles and slices, in
# physical units (au, yr, g cm^-3, g cm^-2, cm s^-1) with CF attributes; see docs/formats.md.
# Any netCDF tool reads it; here plain xarray and matplotlib.

# %%
import argparse
import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")  # headless; drop this line in a notebook
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

ap = argparse.ArgumentParser(description="plot a dustsph reduction")
ap.add_argument(
    "netcdf", nargs="?", default="results/reduce/1mm.nc", help="a reduction (results/reduce/SIZE.nc)"
)
ap.add_argument("-o", "--output", default="example_reduction.png", help="the figure to write")
args = ap.parse_args(sys.argv[1:] if __name__ == "__main__" else [])

# %% [markdown]
# ## Open the file
# The variables carry `units` and `long_name`; the global attributes hold the grain size, the run's
# configuration (JSON) and the dust injection time.

# %%
ds = xr.open_dataset(args.netcdf)
print(ds.attrs["title"], "| grain", ds.attrs["grain_label"], "| H/R =", ds.attrs["H_over_R"])
print("times [yr since injection]:", ds["time_since_injection_yr"].values)
print(ds["sigma_dust"])

# %% [markdown]
# ## Surface densities and the volume dust-to-gas ratio in the midplane
# `sigma_*` are column integrals of the SPH kernel interpolant, averaged in azimuth; `epsilon_mid` is the
# midplane rho_dust / rho_gas (BF05 Fig. 4: it can rise where the surface-density ratio does not).

# %%
first, last = ds.isel(time=0), ds.isel(time=-1)
fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
ax = axes[0]
for sel, style in ((first, "--"), (last, "-")):
    t = float(sel["time_since_injection_yr"])
    ax.loglog(ds["R"], sel["sigma_gas"], "C0" + style, label=f"gas, {t:.0f} yr")
    ax.loglog(ds["R"], 100 * sel["sigma_dust"], "C1" + style, label=f"100 x dust, {t:.0f} yr")
ax.set(xlabel=f"R [{ds['R'].units}]", ylabel=f"Sigma [{ds['sigma_gas'].units}]", title="surface density")
ax.legend(fontsize="small")

ax = axes[1]
ax.semilogx(ds["R"], first["epsilon_mid"], "k--", label="midplane, injection")
ax.semilogx(ds["R"], last["epsilon_mid"], "k-", label="midplane, last")
ax.semilogx(ds["R"], last["sigma_ratio"], "C3-", label="Sigma_d / Sigma_g, last")
ax.set(xlabel="R [au]", ylabel="dust-to-gas ratio", title="dust-to-gas ratio")
ax.legend(fontsize="small")

# %% [markdown]
# ## The meridional dust density with the mu = 1 contour
# `mu = 1/(Omega t_s)` (BF05 eq. 21): mu > 1 is the drag-dominated region (BF05 Fig. 3).

# %%
ax = axes[2]
rho = last["rho_dust"].where(last["rho_dust"] > 0)
mesh = ax.pcolormesh(ds["R"], ds["z"], np.log10(rho).T, shading="auto", cmap="magma")
fig.colorbar(mesh, ax=ax, label="log10 rho_dust [g cm-3]")
mu = last["mu"]
if float(mu.min()) < 1 < float(mu.max()):
    ax.contour(ds["R"], ds["z"], mu.T, levels=[1.0], colors="c")
ax.set(xscale="log", xlabel="R [au]", ylabel="z [au]", title=f"rho_dust at {float(last['time']):.0f} yr")

for ax in axes:
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # no crowded minor labels on log axes
out = Path(args.output)
fig.savefig(out, dpi=100)
print("wrote", out)
ds.close()
