"""The ``dustsph reduce`` and ``dustsph plot`` sub-commands.

``dustsph.cli`` calls :func:`register` on its argparse sub-parsers and then ``args.func(args)``. Errors are
raised as ValueError with a one-line message (the CLI prints it and exits with code 2).
"""

from __future__ import annotations

import argparse
import sys

REDUCE_EPILOG = """\
The snapshots must belong to ONE run (one grain size); several snapshots give a time axis.
A directory stands for all its snap_NNNNN.h5 files. Output: an xarray/netCDF4 file in physical units
(au, yr, g cm-3, g cm-2, cm s-1) with CF attributes: azimuthal averages on an (R, z) grid (rho_gas,
rho_dust, epsilon, v_R, v_z, v_phi, mu, Garaud -z/mu), face-on (z = 0) and edge-on (y = 0) density slices,
radial profiles (Sigma, ratios, midplane ratio, dust scale height, mean v_R against Takeuchi & Lin 2002) and
vertical profiles at --profile-radius-au. All values are SPH kernel interpolations, not particle counts.
Defaults come from the run's config: R from the disc's R_in to R_out (log-spaced), |z| up to 3.5 H(R_out).

examples:
  dustsph reduce results/dust/1mm/ -o results/reduce/1mm.nc
  dustsph reduce results/dust/1mm/snap_00040.h5 -o end.nc --nR 96 --nz 64 --nxy 256
"""

PLOT_EPILOG = """\
Figures (PNG and PDF, written as DIR/figN_name.png and .pdf), from the netCDF files alone:
  1 fig1_faceon             face-on dust density per grain size (shared log scale, g cm-3)
  2 fig2_edgeon             edge-on dust density per size with the rho_gas = 1.9e-22 g cm-3 contour
  3 fig3_mu_contours        mu = 1 contours for 100 um, 1 mm, 1 cm (mu = 0.5 for 10 cm)
  4 fig4_dust_to_gas        midplane volume dust-to-gas ratio and Sigma_d/Sigma_g against R
  5 fig5_vertical_profiles  rho_dust(z) at R = 150 au for 100 um, one curve per time
  6 fig6_vz_contours        v_z for 1 mm and 100 um 400 yr after injection, simulation beside -z/mu
  7 fig7_radial_drift       dust v_R against grain size at several radii, with Takeuchi & Lin (2002)
Give one reduction per grain size (several files of one run are joined along time). Sizes a figure wants
but the study lacks are left out and named in a note on the figure.

example:
  dustsph plot results/reduce/*.nc --outdir results/figures --figures 1,2,4
"""


def register(subparsers) -> None:
    """Add the ``reduce`` and ``plot`` sub-commands to an argparse sub-parsers object."""
    from .grid import GridSpec
    from .reduce import TIMES

    p = subparsers.add_parser(
        "reduce",
        help="interpolate the snapshots of one run onto grids and write a netCDF file",
        description="Reduce dustsph snapshots of one run to azimuthally averaged fields, slices and profiles "
        "(SPH kernel interpolation) in a netCDF4 file.",
        epilog=REDUCE_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "snapshots",
        nargs="+",
        metavar="SNAPSHOT",
        help="snapshot files (snap_NNNNN.h5) or run directories of one run",
    )
    p.add_argument(
        "-o", "--output", required=True, metavar="FILE.nc", help="netCDF file to write (atomically)"
    )
    GridSpec.add_arguments(p.add_argument_group("grids (dustsph.analysis.grid.GridSpec)"))
    p.add_argument(
        "--times",
        choices=TIMES,
        default="all",
        help="'all': one time per snapshot (default); 'last': the latest snapshot only",
    )
    p.add_argument(
        "--t-inject-yr",
        type=float,
        default=None,
        help="dust injection time [yr] (default: the snapshot's t_inject, else the first dust "
        "snapshot of the run directory)",
    )
    p.set_defaults(func=run_reduce)

    q = subparsers.add_parser(
        "plot",
        help="draw the BF05 figures (and Fig. 7) from reduced netCDF files",
        description="Draw figures from `dustsph reduce` netCDF files (no snapshot needed).",
        epilog=PLOT_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    q.add_argument("netcdf", nargs="+", metavar="NC", help="reductions, one run per grain size")
    q.add_argument("-o", "--outdir", required=True, metavar="DIR", help="folder for the PNG and PDF files")
    q.add_argument(
        "--figures",
        default="all",
        metavar="LIST",
        help="comma-separated figure numbers or names, or 'all' (default)",
    )
    q.set_defaults(func=run_plot)


def run_reduce(args) -> int:
    from .grid import GridSpec
    from .reduce import reduce_snapshots, write_netcdf

    ds = reduce_snapshots(
        args.snapshots, GridSpec.from_args(args), times=args.times, t_inject_yr=args.t_inject_yr
    )
    path = write_netcdf(ds, args.output)
    t = ds["time"].values
    print(
        f"dustsph reduce: {ds.sizes['time']} snapshot(s), grain size {ds.attrs['grain_label']}, "
        f"t = {t.min():.6g}-{t.max():.6g} yr -> {path}",
        file=sys.stderr,
    )
    return 0


def run_plot(args) -> int:
    from ..plots.figures import draw_figures, parse_figure_list
    from .reduce import read_netcdf

    keys = parse_figure_list(args.figures)
    datasets = [read_netcdf(p) for p in args.netcdf]
    written = draw_figures(datasets, args.outdir, keys)
    for w in written:
        print(w)
    return 0
