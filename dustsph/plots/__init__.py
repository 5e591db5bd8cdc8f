"""Figures from reductions (netCDF): one function per figure in :mod:`dustsph.plots.figures`, one shared style
in :mod:`dustsph.plots.style` (headless Agg canvas). ``dustsph plot`` draws them without any snapshot."""
