"""dustsph: two-fluid SPH for dust in protoplanetary discs (BF05 and beyond)."""
__version__ = "0.1.0"
