"""dustsph: two-fluid SPH for dust in protoplanetary discs (BF05 and beyond)."""

import os as _os

__version__ = "0.1.0"

# libgomp (numba's OpenMP threading layer) lets an idle thread spin 300 000 times before it sleeps: where
# other programs share the cores, that spinning takes their time (measured in benchmarks/README.md). It is
# read once, when numba first starts its threads; a spin count or wait policy the user set is kept.
OMP_SPINCOUNT_DEFAULT = "10000"
if "GOMP_SPINCOUNT" not in _os.environ and "OMP_WAIT_POLICY" not in _os.environ:
    _os.environ["GOMP_SPINCOUNT"] = OMP_SPINCOUNT_DEFAULT

from .interop import to_sarracen  # noqa: E402  (sarracen itself is imported only when to_sarracen is called)

__all__ = ["OMP_SPINCOUNT_DEFAULT", "__version__", "to_sarracen"]
