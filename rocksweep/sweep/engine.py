"""The sweep engine: a job's cells -> classifier -> atlas, serially or over MPI ranks.

This module and ``rocksweep.sweep.transport`` (the messages) own MPI and nothing else does.
``mpi4py`` is imported only when the process runs under an MPI launcher (``mpiexec -n N python -m
mpi4py -m rocksweep run JOB.toml``), so that the serial path works where mpi4py is absent.

With N > 1 ranks, rank 0 is the master and the others are its workers, talking point to point
(``rocksweep.sweep.transport``: no executor thread, no pickle on the way of a chunk). The job's
``CellRecipe`` is broadcast to the workers once, before the first task; a task is then a few
int64 numbers (its number and the runs of its cells' flat indices), whatever the size of the grid.
The master reads the atlas for the cells not computed yet and hands out chunks of
them (consecutive cells in C order, across rows; dynamic load balancing, since an overturning
cell ends in microseconds and a chaotic one runs the whole window). The chunk size follows the
measured cost of the cells so far (``rocksweep.sweep.sizing.ChunkSizer``: a target time per
chunk, shorter chunks as the work runs out). Replies come back as one packed buffer a chunk (no
Python object per cell; the status as its code, free text only for a failed cell: a chunk's
distinct failure messages), received into buffers made once and taken as they complete
(``MPI.Request.Testsome``), so the master's cost per reply does not grow with the tasks in
flight; two chunks per worker are on the worker at a time, so that it finds its next chunk
waiting, and results are written in batches.

With more ranks than ``ranks_per_group`` (``resolve_ranks_per_group``) the ranks split into groups
(``COMM_WORLD.Split``), each with its own master and workers, and the atlas is written in parts,
one group's master writing each (``rocksweep.atlas.parts``); rank 0 decides the parts and tells
everyone, and gathers the groups' summaries at the end. Cells are independent and every
result is written at its grid index, so the atlas is the same, cell for cell, whatever the
number of ranks or the order in which chunks finish (only ``cpu_seconds``, a measurement, differs).

A cell that raises is recorded as ``failed`` with its message; the sweep goes on (``retry_failed``
computes those cells again). SIGINT and SIGTERM stop a run between cells on every rank
(``rocksweep.sweep.interrupt``): what is done is written, the rest stays not computed, and the summary
says which signal stopped it. Before a new atlas is written its size is checked against a limit
and the free disk (``rocksweep.sweep.sizing``); the atlas's lock keeps a second run out.
"""
from __future__ import annotations

import itertools
import math
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TextIO

import numpy as np

from rocksweep.sweep import sizing, transport
from rocksweep.atlas.writer import AtlasWriter, CellResults, missing_value
from rocksweep.sweep.interrupt import STOP
from rocksweep.sweep.progress import Progress
from rocksweep.jobspec import JobSpec
from rocksweep.regimes import REGIMES

# Launchers set one of these in every rank's environment (MPICH/Hydra and PMI-based schedulers,
# Open MPI, PMIx): their presence is what makes `run` import mpi4py.
MPI_ENVIRONMENT = ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK")
# Ranks per group (a master and its workers, writing one part of the atlas): with the master's
# measured costs, 64 keeps a master below its limit on 2.3 ms cells and each part's skeleton short
# (BENCHMARKS.md, "The master's ceiling": the model's efficiency at 10^3-10^5 ranks by group size)
DEFAULT_RANKS_PER_GROUP = 64
IN_FLIGHT_PER_WORKER = 2  # chunks on each worker at a time: one computing, the next one waiting
MAX_PENDING_CELLS = 1 << 14  # results held before a write even if `flush_seconds` has not passed
POLL_SECONDS = 0.2        # how often the MPI master looks at the interrupt flag while it waits
INTERRUPT_GRACE = 5.0     # seconds the master waits for chunks in progress after a signal; workers
                          # that got it too return within a cell, others are stopped by MPI_Abort
# seconds a master whose atlas failed waits for the chunks on its workers (they do not know, and
# end them): twice their compute time at the target size and the grace, then MPI_Abort
FAILURE_GRACE = INTERRUPT_GRACE + 2.0 * IN_FLIGHT_PER_WORKER * sizing.TARGET_CHUNK_SECONDS
# MPI_Abort can end the launcher's forwarding of a rank's output before it has read what the rank
# wrote just before (seen in CI: Hydra dropped the master's last lines, its own Abort line with
# them). The master waits this long after flushing, only on the way to MPI_Abort.
ABORT_FORWARD_SECONDS = 1.0


@dataclass(frozen=True, eq=False)   # identity: the workers keep one per run
class CellRecipe:
    """What a worker needs to compute any cell of a job: made once from the job, sent to each
    worker once (``run`` broadcasts it), immutable. Each axis's values are the job's read-only
    float64 array (8 bytes a value in the broadcast, not a pickled Python float each)."""

    axes: tuple[tuple[str, np.ndarray], ...]
    fixed: tuple[tuple[str, Any], ...]
    run: tuple[tuple[str, Any], ...]
    settings: Any                     # rocksweep.analysis.classify.ClassifySettings
    strobe_points: int
    extra_starts: tuple[tuple[float, float], ...] = ()   # [robustness]: (theta0, dtheta0) run in every cell

    @classmethod
    def from_job(cls, job: JobSpec) -> "CellRecipe":
        extra = () if job.robustness is None else tuple(
            (float(t), float(d)) for t, d in job.robustness.initial_conditions())
        return cls(axes=tuple((axis.name, axis.values) for axis in job.axes), fixed=job.fixed, run=job.run,
                   settings=job.classify_settings(), strobe_points=job.output.strobe_points, extra_starts=extra)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(values) for _, values in self.axes)

    def index(self, cell: int) -> tuple[int, ...]:
        """The grid index of the flat (C-order) cell number ``cell``."""
        if not 0 <= cell < math.prod(self.shape):
            raise ValueError(f"`cell` must be a flat index in [0, {math.prod(self.shape)}) (got {cell!r})")
        index = []
        cell = int(cell)
        for size in reversed(self.shape):    # in Python: np.unravel_index costs microseconds a cell
            cell, i = divmod(cell, size)
            index.append(i)
        return tuple(reversed(index))

    def kwargs(self, index: tuple[int, ...]) -> dict[str, Any]:
        kwargs = dict(self.fixed)
        for (name, values), i in zip(self.axes, index):
            kwargs[name] = float(values[i])
        kwargs.update(self.run)
        return kwargs


def record_fields(job: JobSpec | None = None, robust: bool | None = None) -> dict[str, tuple[str, str, str]]:
    """The classifier's record fields (name -> dtype, units, long_name), and the robustness fields
    when ``job`` has a ``[robustness]`` table (or, without a job, when ``robust``)."""
    from rocksweep.vocabulary import RECORD_FIELDS, ROBUSTNESS_FIELDS

    if robust is None:
        robust = job is not None and job.robustness is not None
    return {**RECORD_FIELDS, **(ROBUSTNESS_FIELDS if robust else {})}


def empty_results(recipe: CellRecipe, cells: np.ndarray) -> CellResults:
    """Results for the flat cells ``cells`` with every value missing, not computed."""
    n = int(np.asarray(cells).size)
    columns = {name: np.full(n, missing_value(dtype), dtype=np.dtype("i1") if np.dtype(dtype).kind == "b"
                             else np.dtype(dtype))
               for name, (dtype, _, _) in record_fields(robust=bool(recipe.extra_starts)).items()}
    columns["regime"][:] = REGIMES["not_computed"]  # as in the skeleton: a cell left out stays to do
    columns["cpu_seconds"] = np.full(n, np.nan, dtype=np.float32)
    columns["failure"] = np.full(n, -1, dtype=np.int32)   # a failed cell: the row of its message in `failures`
    k = recipe.strobe_points
    strobes = (np.full((n, k), np.nan), np.full((n, k), np.nan)) if k else (None, None)
    return CellResults(lead=None, cols=np.asarray(cells, dtype=np.int64), columns=columns,
                       strobe_theta=strobes[0], strobe_dtheta=strobes[1])


def failure_message(exc: BaseException) -> str:
    return f"failed: {type(exc).__name__}: {exc}"


def _last(points: np.ndarray, k: int) -> np.ndarray:
    """The last ``k`` points, NaN-padded in front when there are fewer."""
    points = np.asarray(points, dtype=np.float64).ravel()[-k:]
    if points.size < k:
        points = np.concatenate([np.full(k - points.size, np.nan), points])
    return points


_KERNEL_LOADED = False


def load_kernel() -> None:
    """Compile the kernel, or load it from numba's cache, once per process and before any cell is
    timed: the first cell a worker computed used to carry that second or so in its ``cpu_seconds``
    (against milliseconds for its neighbours), and with it an atlas's CPU sums and the time left."""
    global _KERNEL_LOADED
    if not _KERNEL_LOADED:
        from rocksweep.cell import simulate

        simulate(A_h=0.0, t_end=0.01)
        _KERNEL_LOADED = True


def evaluate_chunk(recipe: CellRecipe, cells: np.ndarray) -> CellResults:
    """Classify the flat (C-order) cells ``cells``. Runs on a worker (or on the only rank).

    This is the default of ``run(evaluate=...)``; any function of the same signature that returns
    a ``CellResults`` for exactly ``cells`` (``empty_results(recipe, cells)`` filled in) may take
    its place, e.g. a fake worker in a benchmark of the master."""
    from rocksweep.analysis.classify import classify_cell

    load_kernel()
    job_cells = _job_cells(recipe)
    out = empty_results(recipe, cells)
    k = recipe.strobe_points
    failures: dict[str, int] = {}   # the chunk's distinct failure messages, by their row
    for j, cell in enumerate(out.cols):
        if STOP.requested:  # the rest of the chunk stays not computed, as in the skeleton
            break
        start = time.process_time()
        try:
            index = recipe.index(cell)
            # the cell's values were checked once for the job (the keywords too: what wraps classify_cell sees)
            result = classify_cell(recipe.settings, cell=job_cells.cell(index), **recipe.kwargs(index))
            record = result.as_record()
            for name, column in out.columns.items():
                if name in record:
                    column[j] = record[name]
            if k:
                out.strobe_theta[j] = _last(result.strobe_theta, k)
                out.strobe_dtheta[j] = _last(result.strobe_dtheta, k)
            if recipe.extra_starts:
                n_attractors, agreement = robustness(recipe, index, result)
                out.columns["n_attractors"][j] = n_attractors
                out.columns["label_agreement"][j] = agreement
        except Exception as exc:  # one cell's error is that cell's result, not the sweep's end
            for column in out.columns.values():  # drop what a half-finished record left
                column[j] = missing_value(column.dtype)
            if k:
                out.strobe_theta[j] = np.nan
                out.strobe_dtheta[j] = np.nan
            out.columns["regime"][j] = REGIMES["failed"]
            out.columns["failure"][j] = failures.setdefault(failure_message(exc), len(failures))
        out.columns["cpu_seconds"][j] = time.process_time() - start
    out.failures = tuple(failures)   # the status of the others is their status_code
    return out


_JOB_CELLS: list = []   # [(recipe, its rocksweep.cell.JobCells)]: the last job this process computed


def _job_cells(recipe: CellRecipe) -> Any:
    """The ``rocksweep.cell.JobCells`` of ``recipe``: made (its values checked) once per job, not per chunk."""
    from rocksweep.cell import JobCells

    if not _JOB_CELLS or _JOB_CELLS[0][0] is not recipe:
        _JOB_CELLS[:] = [(recipe, JobCells(recipe.fixed, recipe.axes, recipe.run, recipe.settings))]
    return _JOB_CELLS[0][1]


def robustness(recipe: CellRecipe, index: tuple[int, ...], main: Any) -> tuple[int, float]:
    """(n_attractors, label_agreement) of the cell at ``index`` whose own run gave ``main``: the
    cell is run again from each of ``recipe.extra_starts`` with the same settings, and the runs are
    grouped by ``rocksweep.analysis.attractors``' rules (a cycle in any phase, overlapping clouds). The
    label is the regime and the period; an extra run that raises counts as ``failed``."""
    from rocksweep.analysis.attractors import Run, group_runs, run_from
    from rocksweep.vocabulary import PAPER_OMEGA

    cell = recipe.kwargs(index)
    cell.pop("theta0", None)
    cell.pop("dtheta0", None)
    extra = [run_from(recipe.settings, theta0, dtheta0, cell) for theta0, dtheta0 in recipe.extra_starts]
    runs = [Run.from_classification(c) for c in [main] + extra]
    attractors, _, _ = group_runs(runs, float(cell.get("Omega", PAPER_OMEGA)))
    same = sum(1 for c in extra if (c.regime, c.period) == (main.regime, main.period))
    return len(attractors), same / len(extra)


def failed_chunk(recipe: CellRecipe, cells: np.ndarray, exc: BaseException) -> CellResults:
    """Every cell of a chunk whose evaluation raised as a whole (e.g. on a worker that lost its
    environment), recorded as failed with the message."""
    out = empty_results(recipe, cells)
    out.columns["regime"][:] = REGIMES["failed"]
    out.columns["failure"][:] = 0
    out.failures = (failure_message(exc),)
    return out


# --- the recipe on the workers -------------------------------------------------------------------

# (evaluate, recipe) of the runs this worker serves, by key: set once per run by the broadcast
_SHARED: dict[str, tuple[Any, CellRecipe]] = {}
_RUN_KEYS = itertools.count()


def share_recipe(comm: Any, evaluate: "Evaluate", recipe: CellRecipe) -> str:
    """Broadcast ``(evaluate, recipe)`` from rank 0 of ``comm`` to every rank of it, once, and keep
    it under a key that the tasks carry instead of the recipe. Every rank calls it."""
    key = f"{os.getpid()}-{next(_RUN_KEYS)}" if comm.Get_rank() == 0 else None
    key, shared = comm.bcast((key, (evaluate, recipe)) if comm.Get_rank() == 0 else None, root=0)
    _SHARED[key] = shared
    return key


def reply_layout(recipe: CellRecipe) -> transport.ReplyLayout:
    """How a worker packs a chunk's results of ``recipe`` for the master (``rocksweep.sweep.transport``)."""
    return transport.ReplyLayout(empty_results(recipe, np.zeros(1, dtype=np.int64)), recipe.strobe_points)


def shared_chunk(key: str) -> Callable[[np.ndarray], CellResults]:
    """A worker's computation of a chunk of the run ``key`` (``share_recipe``): its results; a
    chunk that raised as a whole as failed cells; after a signal (``STOP``), a chunk not started
    answered at once with its cells not computed."""
    evaluate, recipe = _SHARED[key]

    def compute(chunk: np.ndarray) -> CellResults:
        if STOP.requested:
            return empty_results(recipe, chunk)
        try:
            return evaluate(recipe, chunk)
        except Exception as exc:
            return failed_chunk(recipe, chunk, exc)

    return compute




# --- the run ---------------------------------------------------------------------------------------

@dataclass
class RunSummary:
    """What a run did, as measured on the master."""

    path: Path
    cells_total: int
    cells_done_before: int
    cells_computed: int
    cells_failed: int
    chunks: int
    chunk_size: int
    ranks: int
    wall_seconds: float            # the whole run, skeleton and final flush included
    loop_seconds: float            # from the first chunk handed out to the last result written
    master_cpu_seconds: float      # process time of the master (all its threads) over the loop
    master_busy_seconds: float     # time the master spent handling results (buffer, write, progress)
    interrupted: str = ""          # the signal that stopped the run ("" if it ran to its end)
    cells_failed_total: int = 0    # failed cells in the atlas after the run (this run's and earlier ones)
    cells_retried: int = 0         # failed cells of earlier runs computed again (retry_failed)
    cells_repaired: int = 0        # damaged cells found on opening and computed again
    abandoned_chunks: int = 0      # chunks still on workers when an interrupted master stopped waiting
    groups: list["RunSummary"] = field(default_factory=list)   # a run in groups: each master's own
    worker_ranks: int = 0          # ranks that computed cells (0: ranks - 1, or 1 for a serial run)
    task_bytes: int = 0            # bytes of the first task sent to a worker (0: serial run)
    # CPU of the thread that ran the loop, over the loop: the loop, the batching, the writer and
    # the MPI sends and receives (rocksweep.sweep.transport), all in that thread; the rest of
    # master_cpu_seconds is other threads' (HDF5's, MPI's own if any). Two clock reads a run, so
    # that a benchmark can tell the two apart (benchmarks/master_ceiling.py)
    master_thread_cpu_seconds: float = 0.0

    @property
    def cells_left(self) -> int:
        return self.cells_total - self.cells_done_before - self.cells_computed

    @property
    def exit_status(self) -> int:
        """0 when the run ended by itself, 128 + the signal's number when a signal stopped it."""
        return STOP.exit_status if self.interrupted and STOP.signum else (130 if self.interrupted else 0)

    @property
    def workers(self) -> int:
        return self.worker_ranks or max(1, self.ranks - 1)

    @property
    def cells_per_second(self) -> float:
        return self.cells_computed / self.wall_seconds if self.wall_seconds > 0 else math.nan

    @property
    def master_seconds_per_chunk(self) -> float:
        return self.master_busy_seconds / self.chunks if self.chunks else math.nan

    @property
    def master_cpu_per_chunk(self) -> float:
        return self.master_cpu_seconds / self.chunks if self.chunks else math.nan

    @property
    def master_idle_fraction(self) -> float:
        """1 - master CPU / loop time: how much of its core the master left to others."""
        return 1.0 - self.master_cpu_seconds / self.loop_seconds if self.loop_seconds > 0 else math.nan


def mpi_world() -> Any:
    """COMM_WORLD when this process is one of several MPI ranks, else None (mpi4py not imported)."""
    if "mpi4py" not in sys.modules and not any(name in os.environ for name in MPI_ENVIRONMENT):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        if any(name in os.environ for name in MPI_ENVIRONMENT):
            raise RuntimeError("running under an MPI launcher, but mpi4py is not installed: "
                               "pip install 'rocksweep[mpi]'") from None
        return None
    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def launcher_rank() -> int:
    """This process's rank as the MPI launcher set it (0 when not launched by one), read from the
    environment so that asking does not start MPI."""
    for name in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return 0


Evaluate = Callable[[CellRecipe, np.ndarray], CellResults]


def resolve_ranks_per_group(asked: int | None = None) -> int:
    """Ranks per group of an MPI run: ``asked``, else $ROCKSWEEP_RANKS_PER_GROUP, else
    DEFAULT_RANKS_PER_GROUP. A group is one master and its workers, writing its own part files."""
    if asked is None:
        text = os.environ.get("ROCKSWEEP_RANKS_PER_GROUP", "")
        if text:
            if not text.isdigit():
                raise ValueError(f"ROCKSWEEP_RANKS_PER_GROUP must be an integer >= 2 (got {text!r})")
            asked = int(text)
    value = DEFAULT_RANKS_PER_GROUP if asked is None else int(asked)
    if value < 2:
        raise ValueError(f"`ranks_per_group` must be >= 2: a master and at least one worker (got {value})")
    return value


def run(job: JobSpec, out: str | Path | None = None, restart: bool = False, command: str | None = None,
        progress: bool = True, stream: TextIO | None = None, comm: Any = "auto",
        evaluate: Evaluate = evaluate_chunk, retry_failed: bool = False, yes: bool = False,
        ranks_per_group: int | None = None) -> RunSummary | None:
    """Compute every cell of ``job`` not yet in its atlas (``out`` overrides the job's path).

    ``comm="auto"``: MPI when launched by mpiexec with more than one rank, else serial; ``None``
    forces the serial path. Under MPI every rank calls ``run``: rank 0 returns the summary (of
    every group), the other ranks None. Raises ``rocksweep.atlas.writer.AtlasMismatch`` (on the master) when the file
    at the path was made by another job, unless ``restart``; ``rocksweep.atlas.writer.AtlasBusy`` when
    another run writes it; ``rocksweep.sweep.sizing.TooLarge`` for a new atlas above the size limit
    unless ``yes``. ``retry_failed`` computes the failed cells again. SIGINT and SIGTERM stop the
    run between cells (``RunSummary.interrupted``; the master of an MPI run whose workers do not
    come back within INTERRUPT_GRACE seconds ends the job with MPI_Abort, after the atlas is closed).

    ``evaluate(recipe, cells)`` computes a chunk (``evaluate_chunk``; a fake worker for a benchmark
    of the master may take its place). With more ranks than ``ranks_per_group`` (``resolve_ranks_per_group``)
    the ranks split into groups, each with its own master, and the atlas is written in parts
    (``rocksweep.atlas.parts``): one file per part beside an index file at the path, which readers
    open as the whole atlas. An atlas already in parts is resumed in parts, at any rank count.
    """
    path = Path(out if out is not None else job.output.path)
    command = command or " ".join(["rocksweep"] + sys.argv[1:])
    recipe = CellRecipe.from_job(job)
    world = mpi_world() if comm == "auto" else comm
    size = 1 if world is None else world.Get_size()
    rank = 0 if world is None else world.Get_rank()
    per_group = resolve_ranks_per_group(ranks_per_group) if size > 1 else 2
    groups = max(1, size // per_group) if size > 1 else 1
    options = dict(restart=restart, retry_failed=retry_failed, yes=yes, command=command)
    with STOP.install(announce=_announce if rank == 0 and progress else None):
        layout, refused = _layout(world, job, path, groups, options)
        if refused:  # rank 0 raised why (a job that does not match the atlas, a size refused ...)
            return None
        if world is None or size == 1:
            return _run_group(job, path, layout, 0, 1, 1, 1, recipe, progress, stream, options,
                              lambda cells, sizer: _serial_map(evaluate, recipe, cells, sizer))
        group = rank * groups // size  # contiguous groups whose sizes differ by one at most
        group_comm = world if groups == 1 else world.Split(color=group, key=rank)
        key = share_recipe(group_comm, evaluate, recipe)
        summary = error = None
        if group_comm.Get_rank() != 0:
            transport.serve(group_comm, shared_chunk(key), reply_layout(recipe))
        else:
            master = transport.Master(group_comm, reply_layout(recipe), group_comm.Get_size() - 1,
                                      IN_FLIGHT_PER_WORKER, INTERRUPT_GRACE)
            try:
                summary = _run_group(job, path, layout, group, groups, size, master.workers, recipe,
                                     progress and rank == 0, stream, options, master.map)
            except Exception as exc:  # the atlas failed (a full disk ...): its writer is closed
                error = exc
                if not master.drain(FAILURE_GRACE):   # the workers' replies, so that they can stop
                    _abort(world, 1, exc)
            finally:
                if not master.abandoned:
                    master.stop()
            if summary is not None:
                summary.abandoned_chunks = master.abandoned
                summary.task_bytes = master.task_bytes
                if summary.abandoned_chunks:
                    # the atlas is closed and sound; workers still computing would hold the job open
                    _abort(world, summary.exit_status)
        if groups == 1:
            if error is not None:
                raise error
            return summary
        # every group's master answers, also one that failed, or rank 0 would wait for it for ever
        everyone = world.gather(summary if error is None else GroupFailure(group, _one_line(error)), root=0)
        if error is not None and rank != 0:
            traceback.print_exception(error, file=sys.stderr)
        if rank != 0:
            return None
        if error is not None:
            raise error
        failures = [s for s in everyone if isinstance(s, GroupFailure)]
        if failures:
            raise RuntimeError(f"the master of group {failures[0].group} stopped: {failures[0].error}"
                               + (f" ({len(failures) - 1} other group(s) too)" if len(failures) > 1 else "")
                               + f"; the other groups' parts of {path} are complete and the failed one's "
                               "cells so far are kept: run the same command again to resume")
        summaries = [s for s in everyone if s is not None]
        return _merge_summaries(path, summaries, size, sum(s.workers for s in summaries))


@dataclass(frozen=True)
class GroupFailure:
    """What a group's master sends rank 0 in place of its summary when its part of the atlas failed."""
    group: int
    error: str


def _one_line(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}".splitlines()[0]


def _abort(world: Any, status: int, error: BaseException | None = None) -> None:
    """End every rank of the job with ``status`` (after printing ``error``, if any): workers still
    computing chunks the master no longer waits for would hold the job open."""
    if error is not None:
        traceback.print_exception(error, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    time.sleep(ABORT_FORWARD_SECONDS)
    world.Abort(status)


def _layout(world: Any, job: JobSpec, path: Path, groups: int, options: dict[str, Any]) -> tuple[Any, bool]:
    """(the parts of the atlas at ``path``, or None: one file; whether rank 0 refused the run),
    decided on rank 0 and told to all: an existing atlas in parts keeps its parts, a new one on
    several groups gets one per group. Rank 0 raises the refusal; the others are told of it."""
    from rocksweep.atlas import parts

    rank = 0 if world is None else world.Get_rank()
    layout, error = None, None
    if rank == 0:
        try:
            layout = parts.prepare(path, job, record_fields(job), groups, restart=options["restart"],
                                   before_create=lambda: _check_new_atlas(job, path, options))
        except Exception as exc:  # told to every rank, raised on rank 0
            error = exc
    refused = error is not None
    if world is not None and world.Get_size() > 1:
        layout, refused = world.bcast((layout, refused), root=0)
    if error is not None:
        raise error
    return layout, refused


def _check_new_atlas(job: JobSpec, path: Path, options: dict[str, Any]) -> None:
    est = sizing.estimate(job, record_fields(job))
    sizing.check_size(est, job, confirmed=options["yes"])
    sizing.check_disk(path, est)


def _merge_summaries(path: Path, summaries: list["RunSummary"], ranks: int, workers: int) -> "RunSummary":
    """One summary of a run in groups (or of a group's parts): cells summed, times the longest,
    the summaries merged kept in ``groups``."""
    first = summaries[0]
    merged = RunSummary(
        path=path, cells_total=sum(s.cells_total for s in summaries),
        cells_done_before=sum(s.cells_done_before for s in summaries),
        cells_computed=sum(s.cells_computed for s in summaries), cells_failed=sum(s.cells_failed for s in summaries),
        chunks=sum(s.chunks for s in summaries), chunk_size=max(s.chunk_size for s in summaries), ranks=ranks,
        wall_seconds=max(s.wall_seconds for s in summaries), loop_seconds=max(s.loop_seconds for s in summaries),
        master_cpu_seconds=sum(s.master_cpu_seconds for s in summaries),
        master_busy_seconds=sum(s.master_busy_seconds for s in summaries),
        master_thread_cpu_seconds=sum(s.master_thread_cpu_seconds for s in summaries),
        interrupted=next((s.interrupted for s in summaries if s.interrupted), ""),
        cells_failed_total=sum(s.cells_failed_total for s in summaries),
        cells_retried=sum(s.cells_retried for s in summaries), cells_repaired=sum(s.cells_repaired for s in summaries),
        abandoned_chunks=sum(s.abandoned_chunks for s in summaries), task_bytes=first.task_bytes,
        worker_ranks=workers)
    merged.groups = summaries
    return merged


def _announce(text: str) -> None:
    sys.stderr.write(f"\n[rocksweep {time.strftime('%H:%M:%S')}] {text}\n")
    sys.stderr.flush()


class _Cells:
    """The cells to do, as flat indices of the whole grid, handed out in chunks of the size asked
    at each moment (``rocksweep.sweep.sizing.ChunkSizer``)."""

    def __init__(self, slabs: Iterable[np.ndarray], todo: int, offset: int) -> None:
        self._slabs = iter(slabs)
        self._buffer = np.zeros(0, dtype=np.int64)
        self.left = todo
        self.offset = offset

    def take(self, n: int) -> np.ndarray | None:
        while self._buffer.size < n:
            slab = next(self._slabs, None)
            if slab is None:
                break
            self._buffer = np.concatenate([self._buffer, slab]) if self._buffer.size else slab
        if not self._buffer.size:
            return None
        chunk, self._buffer = self._buffer[:n], self._buffer[n:]
        self.left -= chunk.size
        return chunk + self.offset


def _serial_map(evaluate: Evaluate, recipe: CellRecipe, cells: _Cells,
                sizer: sizing.ChunkSizer) -> Iterator[CellResults]:
    while not STOP.requested:
        chunk = cells.take(sizer.next_size(cells.left))
        if chunk is None:
            return
        try:
            yield evaluate(recipe, chunk)
        except Exception as exc:
            yield failed_chunk(recipe, chunk, exc)


Mapper = Callable[[_Cells, sizing.ChunkSizer], Iterator[CellResults]]


def _run_group(job: JobSpec, path: Path, layout: Any, group: int, groups: int, ranks: int, workers: int,
               recipe: CellRecipe, progress: bool, stream: TextIO | None, options: dict[str, Any],
               mapper: Mapper) -> RunSummary:
    """The atlas at ``path`` (one file), or the parts of it this group computes, one after the other."""
    if layout is None and group == 0:
        return _master(job, path, ranks, workers, recipe, progress, stream, options, mapper, 0, check_new=True)
    summaries = []
    if layout is None:  # an atlas in one file has one writer: the first group's master
        return RunSummary(path=path, cells_total=0, cells_done_before=0, cells_computed=0, cells_failed=0,
                          chunks=0, chunk_size=0, ranks=ranks, wall_seconds=0.0, loop_seconds=0.0,
                          master_cpu_seconds=0.0, master_busy_seconds=0.0, worker_ranks=workers)
    for part in layout.parts[group::groups]:
        part_options = dict(options, restart=False)  # a restart made the parts anew already
        summaries.append(_master(part.job, part.path, ranks, workers, recipe, progress, stream, part_options,
                                 mapper, part.offset, check_new=False, first_row=part.first_row))
        if STOP.requested:
            break
    if not summaries:  # more groups than parts: nothing to do here
        return RunSummary(path=path, cells_total=0, cells_done_before=0, cells_computed=0, cells_failed=0,
                          chunks=0, chunk_size=0, ranks=ranks, wall_seconds=0.0, loop_seconds=0.0,
                          master_cpu_seconds=0.0, master_busy_seconds=0.0, worker_ranks=workers)
    return _merge_summaries(path, summaries, ranks, workers) if len(summaries) > 1 else summaries[0]


def _master(job: JobSpec, path: Path, ranks: int, workers: int, recipe: CellRecipe, progress: bool,
            stream: TextIO | None, options: dict[str, Any], mapper: Mapper, offset: int,
            check_new: bool, first_row: int = 0) -> RunSummary:
    """One master writing one atlas file (a whole atlas, or a part whose first cell is the whole
    grid's cell ``offset`` and whose failure table begins at the index's row ``first_row``)."""
    wall_start = time.perf_counter()
    fields = record_fields(job)
    est = sizing.estimate(job, fields)
    if check_new and (options["restart"] or not Path(os.path.realpath(path)).exists()):  # a new atlas: its size
        sizing.check_size(est, job, confirmed=options["yes"])
    with AtlasWriter.open(path, job, fields, restart=options["restart"], retry_failed=options["retry_failed"],
                          command=options["command"], before_create=lambda p: sizing.check_disk(p, est),
                          first_row=first_row) as atlas:
        bar = Progress(job.n_cells, 0, stream=stream, enabled=progress, workers=workers, shape=job.shape,
                       prior_seconds_per_cell=est.cpu_seconds / max(1, job.n_cells))   # the ETA's seed
        for note in atlas.notes:
            bar.message(f"{atlas.path}: {note}")
        if atlas.retried:
            bar.message(f"{atlas.path}: {atlas.retried} failed cell(s) of earlier runs to compute again")
        atlas.begin_run(options["command"], ranks)
        todo = atlas.count_todo()
        sizer = sizing.ChunkSizer(workers, job.sweep.chunk_size, in_flight=IN_FLIGHT_PER_WORKER if ranks > 1 else 1)
        bar.done_before = bar.done = job.n_cells - todo
        cpu_left = est.cpu_seconds * todo / max(1, job.n_cells)
        how = (f"{job.sweep.chunk_size} cells per chunk" if job.sweep.chunk_size else
               f"chunks of about {sizing.TARGET_CHUNK_SECONDS:g} s of CPU at the measured cost of the cells")
        bar.message(f"{atlas.path}: {todo} of {job.n_cells} cells to compute on {workers} worker(s), "
                    f"{how}; an estimated {sizing.hours(cpu_left)} of CPU if every cell ran its whole window "
                    "(cells that rest, fall or stop early on a confirmed orbit cost less)")
        pending: list[CellResults] = []
        pending_cells = computed = failed = chunks = 0
        busy = 0.0
        interrupted = ""
        last_write = time.monotonic()
        loop_start, cpu_start, thread_start = time.perf_counter(), time.process_time(), time.thread_time()
        cells = _Cells(atlas.todo_cells(), todo, offset)
        try:
            for result in mapper(cells, sizer):
                started = time.perf_counter()
                if offset:  # the whole grid's cells -> this part's
                    result.cols = result.cols - offset
                pending.append(result)
                regimes = result.columns["regime"]
                done = int(np.count_nonzero(regimes != REGIMES["not_computed"]))
                costs = result.columns.get("cpu_seconds")
                if costs is not None and done:
                    sizer.observe(done, float(np.nansum(costs)))
                pending_cells += len(result)
                chunks += 1
                computed += done
                failed += int(np.count_nonzero(regimes == REGIMES["failed"]))
                if pending_cells >= MAX_PENDING_CELLS or time.monotonic() - last_write >= job.sweep.flush_seconds:
                    atlas.write(pending)
                    pending, pending_cells, last_write = [], 0, time.monotonic()
                bar.update(done, costs)  # not-done cells are NaN
                busy += time.perf_counter() - started
                if done < len(result) and not interrupted:
                    interrupted = STOP.name or "a signal to a worker"  # a worker stopped mid-chunk
                if STOP.requested:
                    interrupted = STOP.name
                    if ranks == 1:
                        break
        finally:
            if not atlas.broken:
                started = time.perf_counter()
                atlas.write(pending)
                busy += time.perf_counter() - started
                loop_seconds, cpu_seconds = time.perf_counter() - loop_start, time.process_time() - cpu_start
                thread_seconds = time.thread_time() - thread_start
                interrupted = interrupted or STOP.name
                atlas.end_run(computed, interrupted=interrupted or None)
        bar.close()
        failed_total = atlas.count_failed()
    summary = RunSummary(path=atlas.path, cells_total=job.n_cells, cells_done_before=job.n_cells - todo,
                         cells_computed=computed, cells_failed=failed, chunks=chunks,
                         chunk_size=job.sweep.chunk_size or sizer.largest,
                         ranks=ranks, wall_seconds=time.perf_counter() - wall_start, loop_seconds=loop_seconds,
                         master_cpu_seconds=cpu_seconds, master_busy_seconds=busy, interrupted=interrupted,
                         master_thread_cpu_seconds=thread_seconds,
                         cells_failed_total=failed_total, cells_retried=atlas.retried,
                         cells_repaired=atlas.repaired, worker_ranks=workers)
    if interrupted:
        bar.message(f"{atlas.path}: interrupted by {interrupted}: {computed} cell(s) computed, "
                    f"{summary.cells_left} left; run the same command again to resume")
    if failed_total:
        bar.message(f"{atlas.path}: {failed_total} cell(s) failed in all (their messages: `ds.regimes.status()`); "
                    "`rocksweep run JOB --retry_failed` computes them again")
    return summary
