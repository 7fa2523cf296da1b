"""How big a job is before anything is written: cells, skeleton bytes, CPU time, free disk.

Why: a grid step typed one digit short turns 10^5 cells into 10^7, a 2.2 GB skeleton written in
seconds and days of computing. Above ``DEFAULT_MAX_CELLS`` cells (or ``MAX_SKELETON_BYTES``) a
new atlas needs a confirmation, ``--yes`` or ``sweep.max_cells`` in the job (a job that means
it says so once, in the file). The free space of the atlas's file system is checked before the
skeleton is written, so that a full disk is a sentence, not a half-written file.
"""
from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from rocksweep.atlas.writer import AtlasWriteError, skeleton_bytes
from rocksweep.jobspec import JobError, JobSpec
from rocksweep.settings import ClassifySettings
from rocksweep.vocabulary import DEFAULT_T_END as PAPER_T_END, PAPER_OMEGA

DEFAULT_MAX_CELLS = 1_000_000       # ~220 MB of skeleton, ~9 h of one core at the paper's settings
MAX_SKELETON_BYTES = 4 << 30        # above this a confirmation is needed whatever the cell count
FREE_MARGIN = 16 << 20              # left free beside the skeleton: the provenance grows each run
# CPU seconds of one cell at the paper's settings (tau = 800, Omega = 15.708, exponent on): the
# benchmark of record (README, "Speed against error"). A cell's cost grows with its length and,
# roughly, with the forcing frequency (the steps per unit tau follow the forcing).
SECONDS_PER_PAPER_CELL = 0.031


class TooLarge(JobError):
    """A job above the size limit, not confirmed."""


@dataclass(frozen=True)
class Estimate:
    cells: int
    skeleton_bytes: int
    cpu_seconds: float

    def describe(self, workers: int = 1) -> str:
        wall = self.cpu_seconds / max(1, workers)
        return (f"{self.cells} cells, a {byte_size(self.skeleton_bytes)} skeleton, an estimated {hours(self.cpu_seconds)} of "
                f"CPU ({hours(wall)} on {workers} worker(s))")


def estimate(job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]]) -> Estimate:
    t_end = ClassifySettings(**dict(job.settings)).t_end
    omegas = [value for name, value in job.fixed if name in ("Omega", "Omega_v") and value is not None]
    omegas += [float(axis.values.max()) for axis in job.axes if axis.name in ("Omega", "Omega_v")]
    omega = max(omegas + [PAPER_OMEGA])
    per_cell = SECONDS_PER_PAPER_CELL * (t_end / PAPER_T_END) * (omega / PAPER_OMEGA)
    if job.robustness is not None:  # every extra start is one more run of the cell
        per_cell *= 1 + job.robustness.starts
    return Estimate(cells=job.n_cells, skeleton_bytes=skeleton_bytes(job, record_fields),
                    cpu_seconds=per_cell * job.n_cells)


def check_size(est: Estimate, job: JobSpec, confirmed: bool) -> None:
    """TooLarge above the limit unless ``confirmed`` (``--yes``) or the job's ``sweep.max_cells``
    allows its cells (the byte limit needs ``--yes``)."""
    if confirmed:
        return
    limit = job.sweep.max_cells if job.sweep.max_cells is not None else DEFAULT_MAX_CELLS
    if est.cells > limit:
        where = "`sweep.max_cells`" if job.sweep.max_cells is not None else "the default limit"
        raise TooLarge(f"{job.source}: the grid has {est.describe()}: above {where} of {limit} cells. Check the "
                       f"grid's steps; to run it, confirm with --yes or set `sweep.max_cells = {est.cells}` in the "
                       "job. Nothing was written")
    if est.skeleton_bytes > MAX_SKELETON_BYTES:
        raise TooLarge(f"{job.source}: the atlas would take {byte_size(est.skeleton_bytes)} ({est.describe()}), above "
                       f"{byte_size(MAX_SKELETON_BYTES)}: check `output.strobe_points` and the grid; to run it, confirm "
                       "with --yes. Nothing was written")


def check_disk(path: Path, est: Estimate) -> None:
    """AtlasWriteError when the file system of ``path`` has not room for the skeleton."""
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return  # no answer is not a refusal: the write itself will say
    needed = est.skeleton_bytes + FREE_MARGIN
    if free < needed:
        raise AtlasWriteError(f"{path}: no room for the atlas: its skeleton needs {byte_size(needed)} and "
                              f"{path.parent} has {byte_size(free)} free; free space or write elsewhere with --out. "
                              "Nothing was written")


def byte_size(n: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def hours(seconds: float) -> str:
    """A rough duration for an estimate: "under 1 s", "40 s", "12 min", "3.5 h"."""
    if seconds < 0.5:
        return "under 1 s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


# --- the chunk size ------------------------------------------------------------------------------

TARGET_CHUNK_SECONDS = 2.0   # a chunk's compute time: the master's cost per chunk (~0.1-1 ms) and a
                             # round trip (~10 ms) are then well under 1 % of a worker's time
FIRST_CHUNK_CELLS = 4        # before a cost is known
MAX_CHUNK_CELLS = 4096       # bounds a reply's bytes (~300 B a cell: 1.2 MB) and the master's memory
MAX_CELLS_IN_FLIGHT = 1 << 17  # cells handed out and not yet written, over all workers: the replies a
                             # master may hold at once (~200 B a cell), so its memory does not grow with the ranks
TAIL_CHUNKS_PER_WORKER = 4   # the cells left are cut in at least this many chunks per worker, so that
                             # the last chunks end close together,
TAIL_MIN_CHUNK_SECONDS = 0.02  # but no tail chunk shorter than this at the measured cost (1 % of the
                             # target): cheaper ones end no closer together by a time that matters, and
                             # each costs the master ~0.1-0.5 ms (on 4e5 instant cells at 33 ranks the
                             # tail had cut 1337 chunks of 300 cells on average; BENCHMARKS.md)


class ChunkSizer:
    """Cells per chunk from the measured cost of the cells so far.

    The first chunk of each worker is small and does not count in the cost (its first cell pays
    the lazy imports of a new process; the kernel's own load is kept out by ``engine.load_kernel``); after that a chunk holds TARGET_CHUNK_SECONDS of CPU at
    the mean cost of the recent cells, at most MAX_CHUNK_CELLS, and at most the cells left over
    ``workers`` x TAIL_CHUNKS_PER_WORKER, so that chunks shrink as the work runs out and the tail
    stays short, down to TAIL_MIN_CHUNK_SECONDS of CPU (cells that cost nothing measurable: no
    shrinking); and at most MAX_CELLS_IN_FLIGHT over the ``in_flight`` chunks of every worker.
    ``fixed`` (the job's ``sweep.chunk_size``) overrides all of it."""

    RECENT_CELLS = 1 << 16   # the cost is a running mean over about this many cells

    def __init__(self, workers: int, fixed: int | None = None, in_flight: int = 2) -> None:
        self.workers = max(1, workers)
        self.fixed = fixed
        self.in_flight = max(1, in_flight)
        self._first_chunks = 0
        self._cells = 0.0
        self._seconds = 0.0
        self.largest = 0

    def observe(self, cells: int, cpu_seconds: float) -> None:
        """A chunk of ``cells`` cells came back having cost ``cpu_seconds`` of CPU."""
        if cells <= 0 or not math.isfinite(cpu_seconds):
            return
        if self._first_chunks < self.workers:
            self._first_chunks += 1
            return
        keep = min(1.0, self.RECENT_CELLS / max(1.0, self._cells + cells))
        self._cells = self._cells * keep + cells
        self._seconds = self._seconds * keep + cpu_seconds

    @property
    def seconds_per_cell(self) -> float:
        return self._seconds / self._cells if self._cells else math.nan

    def next_size(self, cells_left: int) -> int:
        if self.fixed:
            size = self.fixed
        elif not self._cells:
            size = FIRST_CHUNK_CELLS
        else:
            per_cell = self.seconds_per_cell
            size = MAX_CHUNK_CELLS if per_cell <= 0 else int(min(MAX_CHUNK_CELLS, TARGET_CHUNK_SECONDS / per_cell))
            tail = cells_left // (self.workers * TAIL_CHUNKS_PER_WORKER)
            shortest = math.inf if per_cell <= 0 else TAIL_MIN_CHUNK_SECONDS / per_cell
            size = min(size, max(tail, int(min(shortest, MAX_CHUNK_CELLS))),
                       MAX_CELLS_IN_FLIGHT // (self.workers * self.in_flight))
        size = max(1, size)
        self.largest = max(self.largest, size)
        return size
