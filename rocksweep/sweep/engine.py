"""The sweep engine: a job's cells -> classifier -> atlas, serially or over MPI ranks.

This module owns MPI and nothing else does. ``mpi4py`` is imported only when the process runs
under an MPI launcher (``mpiexec -n N python -m mpi4py -m rocksweep run JOB.toml``), so that the
serial path works where mpi4py is absent.

With N > 1 ranks, rank 0 is the master and the others are workers of one
``mpi4py.futures.MPICommExecutor``: the master reads the atlas for the cells not computed yet,
hands out chunks of them (cells of one grid row; dynamic load balancing, since an overturning
cell ends in microseconds and a chaotic one runs the whole window), keeps a few chunks per worker
queued and writes results as they come back. It waits on futures (a condition variable) and the
executor's manager thread polls MPI with a sleeping backoff, so the master leaves its core to the
workers. Cells are independent and every result is written at its grid index, so the atlas is the
same, cell for cell, whatever the number of ranks or the order in which chunks finish (only
``cpu_seconds``, a measurement, differs).

A cell that raises is recorded as ``failed`` with its message; the sweep goes on (``retry_failed``
computes those cells again). SIGINT and SIGTERM stop a run between cells on every rank
(``rocksweep.sweep.interrupt``): what is done is written, the rest stays not computed, and the summary
says which signal stopped it. Before a new atlas is written its size is checked against a limit
and the free disk (``rocksweep.sweep.sizing``); the atlas's lock keeps a second run out.
"""
from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TextIO

import numpy as np

from rocksweep.sweep import sizing
from rocksweep.atlas.writer import AtlasWriter, CellResults, missing_value
from rocksweep.sweep.interrupt import STOP
from rocksweep.sweep.progress import Progress
from rocksweep.jobspec import JobSpec
from rocksweep.regimes import REGIMES

# Launchers set one of these in every rank's environment (MPICH/Hydra and PMI-based schedulers,
# Open MPI, PMIx): their presence is what makes `run` import mpi4py.
MPI_ENVIRONMENT = ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK")
MAX_CHUNK = 64            # cells per chunk at most, when the job does not set `sweep.chunk_size`
CHUNKS_PER_WORKER = 32    # at least this many chunks per worker: the last chunks finish close together
QUEUED_PER_WORKER = 2     # chunks submitted ahead per worker, so none waits for the master
MAX_PENDING_CELLS = 8192  # results held before a write even if `flush_seconds` has not passed
POLL_SECONDS = 0.2        # how often the MPI master looks at the interrupt flag while it waits
INTERRUPT_GRACE = 5.0     # seconds the master waits for chunks in progress after a signal; workers
                          # that got it too return within a cell, others are stopped by MPI_Abort


@dataclass(frozen=True)
class CellRecipe:
    """What a worker needs to compute any cell of a job: pickled with every chunk."""

    axes: tuple[tuple[str, tuple[float, ...]], ...]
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

    def kwargs(self, index: tuple[int, ...]) -> dict[str, Any]:
        kwargs = dict(self.fixed)
        for (name, values), i in zip(self.axes, index):
            kwargs[name] = values[i]
        kwargs.update(self.run)
        return kwargs


def record_fields(job: JobSpec | None = None, robust: bool | None = None) -> dict[str, tuple[str, str, str]]:
    """The classifier's record fields (name -> dtype, units, long_name), and the robustness fields
    when ``job`` has a ``[robustness]`` table (or, without a job, when ``robust``)."""
    from rocksweep.vocabulary import RECORD_FIELDS, ROBUSTNESS_FIELDS

    if robust is None:
        robust = job is not None and job.robustness is not None
    return {**RECORD_FIELDS, **(ROBUSTNESS_FIELDS if robust else {})}


def empty_results(recipe: CellRecipe, lead: tuple[int, ...], cols: np.ndarray) -> CellResults:
    """Results for cells ``cols`` of row ``lead`` with every value missing and status "not computed"."""
    n = int(cols.size)
    columns = {name: np.full(n, missing_value(dtype), dtype=np.dtype("i1") if np.dtype(dtype).kind == "b"
                             else np.dtype(dtype))
               for name, (dtype, _, _) in record_fields(robust=bool(recipe.extra_starts)).items()}
    columns["regime"][:] = REGIMES["not_computed"]  # as in the skeleton: a cell left out stays to do
    columns["cpu_seconds"] = np.full(n, np.nan)
    k = recipe.strobe_points
    strobes = (np.full((n, k), np.nan), np.full((n, k), np.nan)) if k else (None, None)
    return CellResults(lead=tuple(lead), cols=np.asarray(cols, dtype=np.int64), columns=columns,
                       status=["not computed"] * n, strobe_theta=strobes[0], strobe_dtheta=strobes[1])


def failure_message(exc: BaseException) -> str:
    return f"failed: {type(exc).__name__}: {exc}"


def _last(points: np.ndarray, k: int) -> np.ndarray:
    """The last ``k`` points, NaN-padded in front when there are fewer."""
    points = np.asarray(points, dtype=np.float64).ravel()[-k:]
    if points.size < k:
        points = np.concatenate([np.full(k - points.size, np.nan), points])
    return points


def evaluate_chunk(recipe: CellRecipe, lead: tuple[int, ...], cols: np.ndarray) -> CellResults:
    """Classify cells ``cols`` of grid row ``lead``. Runs on a worker (or on the only rank)."""
    from rocksweep.analysis.classify import classify_cell

    out = empty_results(recipe, lead, cols)
    k = recipe.strobe_points
    for j, col in enumerate(out.cols):
        if STOP.requested:  # the rest of the chunk stays not computed, as in the skeleton
            break
        start = time.process_time()
        try:
            result = classify_cell(recipe.settings, **recipe.kwargs(tuple(lead) + (int(col),)))
            record = result.as_record()
            for name, column in out.columns.items():
                if name in record:
                    column[j] = record[name]
            out.status[j] = str(result.status)
            if k:
                out.strobe_theta[j] = _last(result.strobe_theta, k)
                out.strobe_dtheta[j] = _last(result.strobe_dtheta, k)
            if recipe.extra_starts:
                n_attractors, agreement = robustness(recipe, tuple(lead) + (int(col),), result)
                out.columns["n_attractors"][j] = n_attractors
                out.columns["label_agreement"][j] = agreement
        except Exception as exc:  # one cell's error is that cell's result, not the sweep's end
            for column in out.columns.values():  # drop what a half-finished record left
                column[j] = missing_value(column.dtype)
            if k:
                out.strobe_theta[j] = np.nan
                out.strobe_dtheta[j] = np.nan
            out.columns["regime"][j] = REGIMES["failed"]
            out.status[j] = failure_message(exc)
        out.columns["cpu_seconds"][j] = time.process_time() - start
    return out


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


def failed_chunk(recipe: CellRecipe, lead: tuple[int, ...], cols: np.ndarray, exc: BaseException) -> CellResults:
    """Every cell of a chunk whose evaluation raised as a whole (e.g. on a worker that lost its
    environment), recorded as failed with the message."""
    out = empty_results(recipe, lead, cols)
    out.columns["regime"][:] = REGIMES["failed"]
    out.status = [failure_message(exc)] * len(out)
    return out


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

    @property
    def cells_left(self) -> int:
        return self.cells_total - self.cells_done_before - self.cells_computed

    @property
    def exit_status(self) -> int:
        """0 when the run ended by itself, 128 + the signal's number when a signal stopped it."""
        return STOP.exit_status if self.interrupted and STOP.signum else (130 if self.interrupted else 0)

    @property
    def workers(self) -> int:
        return max(1, self.ranks - 1)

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


def auto_chunk_size(todo: int, workers: int) -> int:
    """Cells per chunk: at least CHUNKS_PER_WORKER chunks per worker, at most MAX_CHUNK cells."""
    return int(max(1, min(MAX_CHUNK, todo // max(1, workers * CHUNKS_PER_WORKER))))


Evaluate = Callable[[CellRecipe, tuple, np.ndarray], CellResults]


def run(job: JobSpec, out: str | Path | None = None, restart: bool = False, command: str | None = None,
        progress: bool = True, stream: TextIO | None = None, comm: Any = "auto",
        evaluate: Evaluate = evaluate_chunk, retry_failed: bool = False, yes: bool = False) -> RunSummary | None:
    """Compute every cell of ``job`` not yet in its atlas (``out`` overrides the job's path).

    ``comm="auto"``: MPI when launched by mpiexec with more than one rank, else serial; ``None``
    forces the serial path. Under MPI every rank calls ``run``: the master returns the summary,
    workers return None. Raises ``rocksweep.atlas.writer.AtlasMismatch`` (on the master) when the file
    at the path was made by another job, unless ``restart``; ``rocksweep.atlas.writer.AtlasBusy`` when
    another run writes it; ``rocksweep.sweep.sizing.TooLarge`` for a new atlas above the size limit
    unless ``yes``. ``retry_failed`` computes the failed cells again. SIGINT and SIGTERM stop the
    run between cells (``RunSummary.interrupted``; the master of an MPI run whose workers do not
    come back within INTERRUPT_GRACE seconds ends the job with MPI_Abort, after the atlas is closed).
    """
    path = Path(out if out is not None else job.output.path)
    command = command or " ".join(["rocksweep"] + sys.argv[1:])
    recipe = CellRecipe.from_job(job)
    world = mpi_world() if comm == "auto" else comm
    master = world is None or world.Get_rank() == 0
    options = dict(restart=restart, retry_failed=retry_failed, yes=yes, command=command)
    with STOP.install(announce=_announce if master and progress else None):
        if world is None or world.Get_size() == 1:
            return _master(job, path, 1, 1, recipe, progress, stream, options,
                           lambda chunks: _serial_map(evaluate, recipe, chunks))
        from mpi4py.futures import MPICommExecutor

        with MPICommExecutor(world, root=0) as executor:
            if executor is None:
                return None
            pool = _Pool(executor, evaluate, recipe, world.Get_size() - 1)
            summary = _master(job, path, world.Get_size(), pool.workers, recipe, progress, stream, options, pool.map)
            summary.abandoned_chunks = pool.abandoned
            if summary.abandoned_chunks:
                # the atlas is closed and sound; workers still computing would hold the job open
                sys.stdout.flush()
                sys.stderr.flush()
                world.Abort(summary.exit_status)
            return summary


def _announce(text: str) -> None:
    sys.stderr.write(f"\n[rocksweep {time.strftime('%H:%M:%S')}] {text}\n")
    sys.stderr.flush()


def _serial_map(evaluate: Evaluate, recipe: CellRecipe,
                chunks: Iterable[tuple[tuple[int, ...], np.ndarray]]) -> Iterator[CellResults]:
    for lead, cols in chunks:
        if STOP.requested:
            return
        try:
            yield evaluate(recipe, lead, cols)
        except Exception as exc:
            yield failed_chunk(recipe, lead, cols, exc)


class _Pool:
    """The MPI master's side of the executor: results as chunks finish, with QUEUED_PER_WORKER
    chunks per worker in flight (enough that no worker waits while the master writes, few enough
    that the master's memory does not grow with the job). ``abandoned`` counts the chunks still
    on workers when an interrupted run stopped waiting for them."""

    def __init__(self, executor: Any, evaluate: Evaluate, recipe: CellRecipe, workers: int) -> None:
        self.executor, self.evaluate, self.recipe, self.workers = executor, evaluate, recipe, workers
        self.abandoned = 0

    def map(self, chunks: Iterable[tuple[tuple[int, ...], np.ndarray]]) -> Iterator[CellResults]:
        source = iter(chunks)
        in_flight: dict[Any, tuple[tuple[int, ...], np.ndarray]] = {}

        def submit() -> None:
            if STOP.requested:
                return
            for lead, cols in source:
                in_flight[self.executor.submit(self.evaluate, self.recipe, lead, cols)] = (lead, cols)
                return

        for _ in range(QUEUED_PER_WORKER * self.workers + 1):
            submit()
        grace_end = math.inf
        while in_flight:
            # with a timeout, so that a signal is seen while every worker is busy
            done, _ = wait(tuple(in_flight), timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
            if STOP.requested and grace_end == math.inf:
                grace_end = time.monotonic() + INTERRUPT_GRACE
                for future in list(in_flight):
                    if future.cancel():  # not handed to a worker yet
                        in_flight.pop(future)
            for future in done:
                lead, cols = in_flight.pop(future)
                submit()
                try:
                    yield future.result()
                except Exception as exc:
                    yield failed_chunk(self.recipe, lead, cols, exc)
            if time.monotonic() > grace_end:
                self.abandoned = len(in_flight)
                return


def _master(job: JobSpec, path: Path, ranks: int, workers: int, recipe: CellRecipe, progress: bool,
            stream: TextIO | None, options: dict[str, Any],
            mapper: Callable[[Iterable[tuple[tuple[int, ...], np.ndarray]]], Iterator[CellResults]]) -> RunSummary:
    wall_start = time.perf_counter()
    fields = record_fields(job)
    est = sizing.estimate(job, fields)
    if options["restart"] or not Path(os.path.realpath(path)).exists():  # a new atlas: its size first
        sizing.check_size(est, job, confirmed=options["yes"])
    with AtlasWriter.open(path, job, fields, restart=options["restart"], retry_failed=options["retry_failed"],
                          command=options["command"], before_create=lambda p: sizing.check_disk(p, est)) as atlas:
        bar = Progress(job.n_cells, 0, stream=stream, enabled=progress, workers=workers)
        for note in atlas.notes:
            bar.message(f"{atlas.path}: {note}")
        if atlas.retried:
            bar.message(f"{atlas.path}: {atlas.retried} failed cell(s) of earlier runs to compute again")
        atlas.begin_run(options["command"], ranks)
        todo = atlas.count_todo()
        chunk_size = job.sweep.chunk_size or auto_chunk_size(todo, workers)
        bar.done_before = bar.done = job.n_cells - todo
        cpu_left = est.cpu_seconds * todo / max(1, job.n_cells)
        bar.message(f"{atlas.path}: {todo} of {job.n_cells} cells to compute on {workers} worker(s), "
                    f"{chunk_size} cells per chunk; about {sizing.hours(cpu_left)} of CPU")
        pending: list[CellResults] = []
        pending_cells = computed = failed = chunks = 0
        busy = 0.0
        interrupted = ""
        last_write = time.monotonic()
        loop_start, cpu_start = time.perf_counter(), time.process_time()
        try:
            for result in mapper(atlas.todo_chunks(chunk_size)):
                started = time.perf_counter()
                pending.append(result)
                regimes = result.columns["regime"]
                done = int(np.count_nonzero(regimes != REGIMES["not_computed"]))
                pending_cells += len(result)
                chunks += 1
                computed += done
                failed += int(np.count_nonzero(regimes == REGIMES["failed"]))
                if pending_cells >= MAX_PENDING_CELLS or time.monotonic() - last_write >= job.sweep.flush_seconds:
                    atlas.write(pending)
                    pending, pending_cells, last_write = [], 0, time.monotonic()
                bar.update(done, result.columns.get("cpu_seconds"))  # not-done cells are NaN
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
                interrupted = interrupted or STOP.name
                atlas.end_run(computed, interrupted=interrupted or None)
        bar.close()
        failed_total = atlas.count_failed()
    summary = RunSummary(path=atlas.path, cells_total=job.n_cells, cells_done_before=job.n_cells - todo,
                         cells_computed=computed, cells_failed=failed, chunks=chunks, chunk_size=chunk_size,
                         ranks=ranks, wall_seconds=time.perf_counter() - wall_start, loop_seconds=loop_seconds,
                         master_cpu_seconds=cpu_seconds, master_busy_seconds=busy, interrupted=interrupted,
                         cells_failed_total=failed_total, cells_retried=atlas.retried,
                         cells_repaired=atlas.repaired)
    if interrupted:
        bar.message(f"{atlas.path}: interrupted by {interrupted}: {computed} cell(s) computed, "
                    f"{summary.cells_left} left; run the same command again to resume")
    if failed_total:
        bar.message(f"{atlas.path}: {failed_total} cell(s) failed in all (messages in the `status` variable); "
                    "`rocksweep run JOB --retry_failed` computes them again")
    return summary
