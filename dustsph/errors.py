"""Errors a run stops with, and the exit codes the command line maps them to.

==== ==========================================================================================
code meaning
==== ==========================================================================================
0    done
2    bad input (a value, a file that is not a snapshot, a run directory held by another run)
3    the simulation stopped (:class:`SimulationError`: NaN/inf, h not converged); ``snap_failed.h5``
74   an output could not be written (:class:`OutputError`: disk full, no permission); the snapshots
     already written are intact, a rerun resumes from the newest
75   interrupted by SIGTERM or SIGINT (:class:`RunInterrupted`): the run stopped at the end of a step and
     wrote its restart file; a rerun of the same command resumes bitwise identically (75 is
     ``EX_TEMPFAIL`` of sysexits.h: "try again later")
==== ==========================================================================================
"""

from __future__ import annotations

EXIT_INPUT = 2
EXIT_SIMULATION = 3
EXIT_OUTPUT = 74
EXIT_INTERRUPTED = 75


class SimulationError(RuntimeError):
    """The run cannot continue (non-finite values, h not converged, no particle left); exit code 3."""


class OutputError(RuntimeError):
    """An output of a run could not be written (disk full, permissions); exit code 74. Raised after the
    partial file was removed, so that every snapshot left in the run directory is complete."""


class RunInterrupted(Exception):
    """A run stopped on SIGTERM/SIGINT at a synchronised state after writing its restart file; exit code 75.

    ``signal_name`` is the signal's name ('SIGTERM'), ``restart`` the file a rerun resumes from."""

    def __init__(self, message: str, signal_name: str = "", restart=None):
        super().__init__(message)
        self.signal_name = signal_name
        self.restart = restart
