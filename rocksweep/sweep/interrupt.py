"""Ctrl-C and SIGTERM during a sweep: stop between cells, keep what is done, say so in the exit status.

Why not Python's default: SIGINT raises KeyboardInterrupt wherever the main thread is. Inside a
numba-compiled call the dispatcher turns it into "SystemError: CPUDispatcher(...) returned a
result with an exception set", which the sweep caught as that cell's failure (a resume never
recomputes a failed cell), and the run went on. Here the handler only sets a flag; the sweep
looks at it between cells and between chunks, writes what it has and ends with the status 128 +
the signal's number, as a shell reports a process the signal stopped (130 for SIGINT, 143 for
SIGTERM). A second signal stops at once with the signal's default action, as ``kill`` does,
which the atlas survives (see atlas.py).

``mpiexec`` (MPICH's Hydra) passes SIGINT and SIGTERM on to every rank, and a scheduler that
cancels a job signals every task: workers set the same flag, finish the cell in hand and return
the rest of their chunk not computed, which tells the master too.
"""
from __future__ import annotations

import signal
import threading
from typing import Any, Callable

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """The first SIGINT or SIGTERM since ``install``; ``signum`` is None until one arrives."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}
        self.announce: Callable[[str], None] | None = None

    def install(self, announce: Callable[[str], None] | None = None) -> "Interrupts":
        """Catch the signals (main thread only: elsewhere Python cannot, and the default stays)."""
        self.signum = None
        self.announce = announce
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum
        signal.signal(signum, signal.SIG_DFL)  # the next one stops at once
        if self.announce is not None:
            self.announce(f"{self.name}: stopping after the cells in progress, keeping every cell done "
                          "(send it again to stop at once; a resume is exact either way)")

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_status(self) -> int:
        return 128 + int(self.signum or 0)

    def __enter__(self) -> "Interrupts":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.restore()


# The process's one set of flags: evaluate_chunk reads it between cells on every rank.
STOP = Interrupts()
