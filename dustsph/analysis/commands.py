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


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 2:
        raise argparse.ArgumentTypeError(f"{v} must be >= 2")
    return v


def register(subparsers) -> None:
    """Add the ``reduce`` and ``plot`` sub-commands to an argparse sub-parsers object."""
    from .reduce import GRID_DEFAULTS, R_SPACINGS, TIMES, Z_SPACINGS

    d = GRID_DEFAULTS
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
    g = p.add_argument_group("grids")
    g.add_argument(
        "--nR", type=_positive_int, default=d["nR"], help="radii of the (R, z) grid (default %(default)s)"
    )
    g.add_argument(
        "--nz", type=_positive_int, default=d["nz"], help="heights of the (R, z) grid (default %(default)s)"
    )
    g.add_argument(
        "--nxy",
        type=_positive_int,
        default=d["nxy"],
        help="pixels per side of the face-on slice, and along x of the edge-on one (default %(default)s)",
    )
    g.add_argument(
        "--nz-edge",
        type=_positive_int,
        default=d["nz_edge"],
        help="pixels along z of the edge-on slice (default %(default)s)",
    )
    g.add_argument(
        "--nz-vprof",
        type=_positive_int,
        default=d["nz_vprof"],
        help="heights of the vertical profiles (default %(default)s)",
    )
    g.add_argument(
        "--r-spacing", choices=R_SPACINGS, default=d["r_spacing"], help="R spacing (default %(default)s)"
    )
    g.add_argument(
        "--z-spacing",
        choices=Z_SPACINGS,
        default=d["z_spacing"],
        help="z spacing; sinh is finer near the midplane (default %(default)s)",
    )
    g.add_argument("--r-min-au", type=float, default=None, help="smallest R [au] (default: the disc's R_in)")
    g.add_argument("--r-max-au", type=float, default=None, help="largest R [au] (default: the disc's R_out)")
    g.add_argument("--z-max-au", type=float, default=None, help="largest |z| [au] (default: 3.5 H(R_max))")
    g.add_argument(
        "--extent-au",
        type=float,
        default=None,
        help="half width of the slices [au] (default: R_max or the reach of the gas kernels)",
    )
    g.add_argument(
        "--z-edge-max-au",
        type=float,
        default=None,
        help="half height of the edge-on slice [au] (default: the reach of the gas kernels)",
    )
    g.add_argument(
        "--profile-radius-au",
        type=float,
        default=d["profile_radius_au"],
        help="radius of the vertical profiles [au] (default %(default)s, BF05 Fig. 5)",
    )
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
        help="dust injection time [yr] (default: the config's t_inject, else the first dust "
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
    from .reduce import reduce_snapshots, write_netcdf

    ds = reduce_snapshots(
        args.snapshots,
        nR=args.nR,
        nz=args.nz,
        nxy=args.nxy,
        nz_edge=args.nz_edge,
        nz_vprof=args.nz_vprof,
        r_spacing=args.r_spacing,
        z_spacing=args.z_spacing,
        r_min_au=args.r_min_au,
        r_max_au=args.r_max_au,
        z_max_au=args.z_max_au,
        extent_au=args.extent_au,
        z_edge_max_au=args.z_edge_max_au,
        profile_radius_au=args.profile_radius_au,
        times=args.times,
        t_inject_yr=args.t_inject_yr,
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
