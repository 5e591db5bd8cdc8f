"""Errors a run stops with (the command line maps them to exit codes)."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The run cannot continue (non-finite values, h not converged, no particle left); exit code 3."""
