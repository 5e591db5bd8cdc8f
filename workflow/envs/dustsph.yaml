# Software of every rule, for `--sw-deployment-method conda` (the default runs use the Python that runs
# Snakemake, e.g. the project's .venv). The dustsph package itself is taken from this repository through
# PYTHONPATH (set in workflow/rules/common.smk), so the environment holds only its dependencies
# (pyproject.toml).
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python >=3.10
  - numpy >=1.24
  - numba >=0.59
  - h5py >=3.9
  - xarray >=2023.6
  - netcdf4 >=1.6
  - matplotlib-base >=3.7
  - pyyaml >=6.0
  - pillow
