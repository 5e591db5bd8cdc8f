"""Analysis: SPH interpolation onto grids, theory curves, and the reduction of snapshots to netCDF.

- :mod:`dustsph.analysis.interpolate`: kernel interpolation (points, slices, column maps, azimuthal averages);
- :mod:`dustsph.analysis.theory`: mu, Garaud v_z, Takeuchi & Lin drift and gas rotation;
- :mod:`dustsph.analysis.reduce`: ``reduce_snapshots`` -> xarray.Dataset, ``write_netcdf``, ``read_netcdf``;
- :mod:`dustsph.analysis.commands`: the ``dustsph reduce`` and ``dustsph plot`` sub-commands.
"""
