"""The run's progress on the master: cells done, cells per second and the time left, as a live bar
on a terminal or a log line every ``log_seconds``."""
from __future__ import annotations

import math
import sys
import time
from collections import deque
from typing import Any, Callable, TextIO

import numpy as np


class Progress:
    """Cells done, cells per second and ETA: a live bar on a terminal, a log line every
    ``log_seconds`` otherwise.

    The ETA weights cells by what they cost, not by their count: cells differ by orders of
    magnitude (an overturning cell ends in microseconds, a chaotic one runs the whole window). It
    is (cells to do) x (the mean CPU seconds per cell of every cell done) / (CPU seconds of cells
    done per wall second so far, the workers' measured throughput); for the last cells, no more
    than the recent chunks held, the recent cost per cell replaces the mean (cells are handed out
    in grid order: the last ones are neighbours of the recent ones). Taking the recent cost for
    every cell left made the ETA of a 350 007-cell job leap from 1 h to 18 h and back within a
    minute, as chunks of chaotic cells came and went; the mean moves only by what those cells add
    to it (tests/sweep/test_progress.py: 3.9 times at most within a minute, against 38).
    The kernel's compilation or cache load is kept out of every cell's cost at the source
    (``engine.load_kernel``); the first chunk of each worker still carries the first calls' few
    milliseconds of lazy imports, so it is left out of the cost per cell once other chunks are in,
    and kept in the throughput, since the workers did spend that CPU. No ETA is shown before MIN_CHUNKS chunks are in.
    """

    MIN_CHUNKS = 3
    RECENT_CHUNKS = 16     # at least; twice the workers when there are more

    def __init__(self, total: int, done: int, stream: TextIO | None = None, enabled: bool = True,
                 log_seconds: float = 10.0, workers: int = 1, clock: Callable[[], float] = time.monotonic) -> None:
        self.total = total
        self.done_before = done
        self.done = done
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.log_seconds = log_seconds
        self.clock = clock
        self.start = clock()
        # the first log line after log_seconds, not at the first chunk (when nothing is known yet)
        self._last_draw = -math.inf if self.tty else self.start
        self.workers = max(1, workers)
        self._first: list[tuple[float, int]] = []   # each worker's first chunk (a new process's warm-up)
        self._recent: deque[tuple[float, int]] = deque(maxlen=max(self.RECENT_CHUNKS, 2 * workers))
        self._cost_done = 0.0
        self._chunks = 0
        self._steady = [0.0, 0]   # CPU seconds and cells of every chunk that was no worker's first

    def _account(self, cells: int, costs: Any) -> None:
        if costs is None or cells == 0:
            return
        cost = float(np.nansum(np.asarray(costs, dtype=np.float64)))
        self._cost_done += cost   # warm-up is CPU the workers spent: it counts in the throughput
        if len(self._first) < self.workers:
            self._first.append((cost, cells))
        else:
            self._recent.append((cost, cells))
            self._steady[0] += cost
            self._steady[1] += cells

    def _cost_left(self, remaining: int) -> float:
        """CPU seconds of the cells left: at the mean cost of every cell done, or, for the last
        cells (no more than the recent chunks held), at the recent cost (the first chunk of each
        worker counts only while there are no others)."""
        chunks = self._recent or self._first
        recent_cost, recent_cells = sum(c for c, _ in chunks), sum(n for _, n in chunks)
        steady_cost, steady_cells = self._steady if self._steady[1] else (recent_cost, recent_cells)
        if remaining <= recent_cells:   # the last cells: neighbours of the recent ones
            return remaining * recent_cost / recent_cells
        return remaining * steady_cost / steady_cells

    def eta_seconds(self) -> float:
        """Seconds left (NaN while unknown)."""
        elapsed = self.clock() - self.start
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0
        if self._chunks < self.MIN_CHUNKS or elapsed <= 0.0:
            return math.nan
        if self._cost_done > 0.0 and (self._recent or self._first):
            throughput = self._cost_done / elapsed                       # CPU s of cells per wall s
            return self._cost_left(remaining) / throughput
        computed = self.done - self.done_before                          # no costs given: by count
        return remaining * elapsed / computed if computed else math.nan

    def line(self) -> str:
        elapsed = self.clock() - self.start
        computed = self.done - self.done_before
        rate = computed / elapsed if elapsed > 0 else 0.0
        eta = self.eta_seconds()
        percent = 100.0 * self.done / self.total if self.total else 100.0
        eta_text = duration_text(eta) if math.isfinite(eta) else "?"
        return f"{self.done}/{self.total} cells ({percent:.1f} %), {rate:.1f} cells/s, ETA {eta_text}"

    def update(self, cells: int, costs: Any = None) -> None:
        """``cells`` more done; ``costs`` their CPU seconds (one per cell), for the ETA."""
        self.done += cells
        self._chunks += 1
        self._account(cells, costs)
        if not self.enabled:
            return
        now = self.clock()
        if self.tty and now - self._last_draw >= 0.2:
            width = 30
            filled = int(width * self.done / self.total) if self.total else width
            self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.line()}\033[K")
            self.stream.flush()
            self._last_draw = now
        elif not self.tty and now - self._last_draw >= self.log_seconds:
            self._log(self.line())
            self._last_draw = now

    def message(self, text: str) -> None:
        if self.enabled:
            if self.tty:
                self.stream.write("\r\033[K")
            self._log(text)

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\033[K")
        if self.total and self.done_before >= self.total:   # a rate of 0 cells/s would read as a stall
            self._log(f"already complete: all {self.total} cells were done before this run")
        else:
            self._log(self.line())

    def _log(self, text: str) -> None:
        stamp = time.strftime("%H:%M:%S")
        self.stream.write(f"[rocksweep {stamp}] {text}\n")
        self.stream.flush()


def duration_text(seconds: float) -> str:
    """A duration as 1h02m03s, or 2m03s under an hour."""
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"
