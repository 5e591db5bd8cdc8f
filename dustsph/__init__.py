"""dustsph: two-fluid SPH for dust in protoplanetary discs (BF05 and beyond)."""

__version__ = "0.1.0"

from .interop import to_sarracen  # noqa: E402  (sarracen itself is imported only when to_sarracen is called)

__all__ = ["__version__", "to_sarracen"]
