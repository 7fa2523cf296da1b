"""The run's progress on the master: cells done, cells per second and the time left, as a live bar
on a terminal or a log line every ``log_seconds``."""
from __future__ import annotations

import math
import sys
import time
from collections import deque
from typing import Any, Callable, Sequence, TextIO

import numpy as np


class Progress:
    """Cells done, cells per second and the time left: a live bar on a terminal, a log line every
    ``log_seconds`` otherwise.

    The time left is (CPU seconds of the cells left) / (CPU seconds of cells done per wall second so
    far, the workers' measured throughput). Cells differ in cost by decades (an overturning cell
    ends in microseconds, a chaotic one runs the whole window, an undecided one runs it longer) and
    are handed out in grid order, so the cost of the cells left goes by region, from three costs
    per cell:

    - ``recent``: the region just done, the last WINDOW_SHARE of the grid's cells (at least
      WINDOW_ROWS rows of its last axis, so that a region spans every value of that axis);
    - ``whole``: every cell done in this run;
    - ``prior``: the cost the run was sized with before any cell was done (``sizing.estimate``: a
      cell at the paper's settings, scaled by tau and Omega), when the engine gives it.

    The next WINDOW_ROWS rows cost ``recent`` per cell (the neighbours of the last cells); the
    farther cells a weighted geometric mean (costs spread over decades: the blend is made in the
    log) of ``whole`` and ``recent`` (weight RECENT_WEIGHT), itself drawn towards ``prior`` with the
    weight PRIOR_WEIGHT (1 - f)^2, f the share of the grid done: what is not seen yet weighs most
    while most of the grid is unseen, so that a costly region met late raises the estimate less.
    The range, shown while its ends differ by more than RANGE_SHOWN, takes the farther cells at the
    cheapest and at the dearest region of the run so far (the dearest at least ``prior`` until a
    region is done). Replayed on recorded costs in the order the engine hands cells out
    (``benchmarks/eta_replay.py``, the figures in docs/running.md), the estimate this one replaced
    (the cells left at the mean cost of every cell done) rose up to 4 times within a minute and 32
    times over a run as costly regions came in, and kept a costly first region's cost to the end;
    tests/sweep/test_progress.py holds bounds that this estimate meets and that one fails. What
    no estimate here can do is foresee a region not seen yet (docs/running.md says where it errs).

    The kernel's compilation or cache load is kept out of every cell's cost at the source
    (``engine.load_kernel``); the first chunk of each worker still carries the first calls' lazy
    imports, so it is left out of the costs per cell once other chunks are in, and kept in the
    throughput, since the workers did spend that CPU. No ETA is shown before MIN_CHUNKS chunks are in.
    """

    MIN_CHUNKS = 3
    WINDOW_SHARE = 0.05     # the region just done: this share of the grid's cells ...
    WINDOW_ROWS = 2         # ... and at least this many rows of its last axis
    PRIOR_WEIGHT = 0.5      # the a priori cost's weight (in the log) before any cell is done
    RECENT_WEIGHT = 0.25    # the last region's weight (in the log) against the whole run's
    RANGE_SHOWN = 1.5       # the range is shown while its ends differ by more than this factor

    def __init__(self, total: int, done: int, stream: TextIO | None = None, enabled: bool = True,
                 log_seconds: float = 10.0, workers: int = 1, clock: Callable[[], float] = time.monotonic,
                 shape: Sequence[int] | None = None, prior_seconds_per_cell: float | None = None) -> None:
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
        row = int(shape[-1]) if shape is not None and len(shape) >= 2 else max(1, math.isqrt(max(1, total)))
        self.near = max(1.0, self.WINDOW_ROWS * row)             # the next cells: the neighbours of the last
        self.window = max(self.near, self.WINDOW_SHARE * total)  # cells of a region
        prior = prior_seconds_per_cell
        self.prior = float(prior) if prior is not None and math.isfinite(prior) and prior > 0 else None
        self._first = [0, 0.0, 0]   # each worker's first chunk (a new process's warm-up): chunks, CPU s, cells
        # cumulative (cells, CPU seconds) of the other chunks in arrival order, back to one region ago
        self._trail: deque[tuple[float, float]] = deque([(0.0, 0.0)])
        self._regions = [math.inf, 0.0]   # the cheapest and dearest region so far, CPU s per cell
        self._cost_done = 0.0
        self._chunks = 0

    def _account(self, cells: int, costs: Any) -> None:
        if costs is None or cells == 0:
            return
        cost = float(np.nansum(np.asarray(costs, dtype=np.float64)))
        self._cost_done += cost   # warm-up is CPU the workers spent: it counts in the throughput
        if self._first[0] < self.workers:
            self._first = [self._first[0] + 1, self._first[1] + cost, self._first[2] + cells]
            return
        cells_so_far, cost_so_far = self._trail[-1]
        self._trail.append((cells_so_far + cells, cost_so_far + cost))
        while len(self._trail) > 2 and self._trail[1][0] <= self._trail[-1][0] - self.window:
            self._trail.popleft()   # what lies more than a region back is in the sums already
        if self._trail[-1][0] >= self.window:   # a whole region done: the cheapest and dearest so far
            recent = self._recent_cost()
            self._regions = [min(self._regions[0], recent), max(self._regions[1], recent)]

    def _recent_cost(self) -> float:
        """CPU seconds per cell of the last region (``window`` cells, or every cell there is)."""
        end_cells, end_cost = self._trail[-1]
        start = max(0.0, end_cells - self.window)
        (c0, s0), (c1, s1) = self._trail[0], self._trail[1] if len(self._trail) > 1 else self._trail[0]
        # the region's first cell falls within the oldest chunk kept: its cost prorated
        cost_at_start = s0 + (s1 - s0) * (start - c0) / (c1 - c0) if c1 > c0 else s0
        return (end_cost - cost_at_start) / (end_cells - start)

    def _costs_per_cell(self) -> tuple[float, float, float, float] | None:
        """(recent, far, cheapest region, dearest region): the CPU seconds per cell of the class
        docstring, or None before any chunk came in."""
        cells, cost = self._trail[-1]
        if cells <= 0:   # only first chunks so far: they are all there is
            if not self._first[2]:
                return None
            cells, cost = float(self._first[2]), self._first[1]
            recent = whole = cost / cells
        else:
            recent, whole = self._recent_cost(), cost / cells
        floor = 1e-12   # CPU seconds: a cost per cell of 0 has no logarithm
        log_far = ((1.0 - self.RECENT_WEIGHT) * math.log(max(whole, floor))
                   + self.RECENT_WEIGHT * math.log(max(recent, floor)))
        cheapest, dearest = min(self._regions[0], recent), max(self._regions[1], recent)
        if self.prior is not None:
            weight = self.PRIOR_WEIGHT * (1.0 - min(1.0, self.done / self.total)) ** 2 if self.total else 0.0
            log_far = (1.0 - weight) * log_far + weight * math.log(self.prior)
            if cells < self.window:
                dearest = max(dearest, self.prior)
        return recent, math.exp(log_far), cheapest, dearest

    def _cost_left(self, remaining: int, which: str = "estimate") -> float:
        """CPU seconds of the ``remaining`` cells: the estimate, or the range's ``low`` or ``high`` end."""
        costs = self._costs_per_cell()
        if costs is None:
            return math.nan
        recent, far, cheapest, dearest = costs
        near = min(float(remaining), self.near)
        per_cell = {"estimate": far, "low": min(cheapest, far), "high": max(dearest, far)}[which]
        return near * recent + (remaining - near) * per_cell

    def _throughput(self) -> float:
        elapsed = self.clock() - self.start
        if self._chunks < self.MIN_CHUNKS or elapsed <= 0.0:
            return math.nan
        return self._cost_done / elapsed if self._cost_done > 0.0 else math.nan   # CPU s of cells per wall s

    def eta_seconds(self) -> float:
        """Seconds left (NaN while unknown)."""
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0
        throughput = self._throughput()
        if math.isfinite(throughput):
            return self._cost_left(remaining) / throughput
        elapsed = self.clock() - self.start
        computed = self.done - self.done_before                          # no costs given: by count
        if self._chunks < self.MIN_CHUNKS or elapsed <= 0.0 or self._cost_done > 0.0 or not computed:
            return math.nan
        return remaining * elapsed / computed

    def eta_range(self) -> tuple[float, float]:
        """(low, high) seconds left: the cells far from the done ones at the cheapest and at the
        dearest region of the run so far (NaN while unknown; both the ETA without costs)."""
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0, 0.0
        throughput = self._throughput()
        if not math.isfinite(throughput):
            eta = self.eta_seconds()
            return eta, eta
        return self._cost_left(remaining, "low") / throughput, self._cost_left(remaining, "high") / throughput

    @classmethod
    def replayed(cls, costs: np.ndarray, total: int, shape: Sequence[int] | None = None,
                 workers: int = 1, prior_seconds_per_cell: float | None = None) -> "Progress":
        """A silent Progress that has seen ``costs`` (CPU seconds of the cells done, in the order
        the engine hands cells out: the grid's order) come back a row of the grid's last axis at a
        time: what ``rocksweep status`` estimates the cells left with, by the rule of the live bar."""
        bar = cls(total, 0, enabled=False, workers=workers, shape=shape,
                  prior_seconds_per_cell=prior_seconds_per_cell)
        costs = np.asarray(costs, dtype=np.float64).ravel()
        row = int(shape[-1]) if shape is not None and len(shape) >= 2 else max(1, math.isqrt(max(1, total)))
        for start in range(0, costs.size, row):
            chunk = costs[start:start + row]
            bar.update(chunk.size, chunk)
        return bar

    def cpu_seconds_left(self) -> tuple[float, float, float]:
        """(estimate, low, high) CPU seconds of the cells left, by the regions of the class
        docstring (NaN before any cost came in)."""
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0, 0.0, 0.0
        return (self._cost_left(remaining), self._cost_left(remaining, "low"),
                self._cost_left(remaining, "high"))

    def line(self) -> str:
        elapsed = self.clock() - self.start
        computed = self.done - self.done_before
        rate = computed / elapsed if elapsed > 0 else 0.0
        eta = self.eta_seconds()
        percent = 100.0 * self.done / self.total if self.total else 100.0
        eta_text = duration_text(eta) if math.isfinite(eta) else "?"
        low, high = self.eta_range()
        if math.isfinite(eta) and low > 0.0 and high > self.RANGE_SHOWN * low:
            eta_text += f" ({duration_text(low)} to {duration_text(high)})"
        return f"{self.done}/{self.total} cells ({percent:.1f} %), {rate:.1f} cells/s, ETA {eta_text}"

    def update(self, cells: int, costs: Any = None) -> None:
        """``cells`` more done; ``costs`` their CPU seconds (one per cell), for the ETA. Regions are
        taken in the order chunks come back: the grid's order, to within the chunks in flight."""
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
