"""Stopping a run cleanly on SIGTERM and SIGINT.

SLURM sends SIGTERM at a time limit or a preemption (SIGKILL follows after the site's ``KillWait``), a user
SIGINT with Ctrl-C. :class:`StopSignals` turns the first of them into a request that the run driver honours at
the end of the step in progress, the first state at which every particle is synchronised and fully evaluated
(what the restart data need); a second one acts as usual (SIGINT raises KeyboardInterrupt, SIGTERM kills),
for a user who does not want to wait.
"""

from __future__ import annotations

import os
import signal
import threading

__all__ = ["StopSignals"]

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopSignals:
    """Context manager: while active, SIGTERM and SIGINT set :attr:`requested` (the signal's name) instead of
    stopping the process; the previous handlers are restored on exit. Outside the main thread (where Python
    cannot install handlers) it does nothing."""

    def __init__(self):
        self.requested: str | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        self.requested = name
        # write(2) directly: the logging machinery may be in the middle of a record in this very thread
        msg = (
            f"dustsph: {name} received: finishing the current step, then writing a restart file "
            f"(send {name} again to stop at once, without one)\n"
        )
        try:
            os.write(2, msg.encode())
        except OSError:
            pass
        for s in SIGNALS:  # a second signal acts as usual
            signal.signal(s, signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc):
        for s, h in self._previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)  # None: a handler not set from Python
        self._previous.clear()
