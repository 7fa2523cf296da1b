"""How big a job is before anything is written: cells, skeleton bytes, CPU time, free disk.

Why: a grid step typed one digit short turns 10^5 cells into 10^7, a 2.2 GB skeleton written in
seconds and days of computing. Above ``DEFAULT_MAX_CELLS`` cells (or ``MAX_SKELETON_BYTES``) a
new atlas needs a confirmation, ``--yes`` or ``sweep.max_cells`` in the job (a job that means
it says so once, in the file). The free space of the atlas's file system is checked before the
skeleton is written, so that a full disk is a sentence, not a half-written file.
"""
from __future__ import annotations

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
        return (f"{self.cells} cells, a {byte_size(self.skeleton_bytes)} skeleton, about {hours(self.cpu_seconds)} of "
                f"CPU ({hours(wall)} on {workers} worker(s))")


def estimate(job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]]) -> Estimate:
    t_end = ClassifySettings(**dict(job.settings)).t_end
    omegas = [value for name, value in job.fixed if name in ("Omega", "Omega_v") and value is not None]
    omegas += [max(axis.values) for axis in job.axes if axis.name in ("Omega", "Omega_v")]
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
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
