"""The regime atlas: one netCDF-4 file (through h5netcdf) per job.

This module, ``check`` and ``files`` write an atlas, ``parts`` the index of an atlas in parts and
``compact`` its compressed copy (``basins`` writes the basins file derived from one); readers go
through ``reader``; both take a cell's status text and the failure table's layout from
``status_text``.

Layout: one dimension per job axis (its coordinate variable carries units and long_name), the
fixed parameters as scalar coordinates, one variable per classifier record field (``regime`` is
int8 with CF ``flag_values`` / ``flag_meanings``; 0 = ``not_computed``), ``cpu_seconds``, the
failures (below) and, when the job keeps them, ``strobe_theta`` / ``strobe_dtheta`` on an extra
``strobe`` dimension. The global attributes hold the provenance: the job file's text and
fingerprint, software versions, command, start and end times and ranks of every run, and the
job's canonical form (``rocksweep_job_canonical``), in which an axis given by a recipe (``{start,
stop, num}`` or ``{start, stop, step}``, with ``rows`` in a part) is that recipe and not its every
value (atlases made before list the values; both are read: ``jobspec.stored_axis_values``).

The status of a cell (atlas format 3) is its ``status_code`` (int8), whose attributes hold the
code table: CF ``flag_values`` / ``flag_meanings`` and the full texts in ``comment``. Its text is
a function of the record (``rocksweep.status.cell_status``; ``reader.read_status`` and
``ds.regimes.status()`` give it): the code's message, and for an early stop the stop time and the
orbit from the record's fields. Only a failed cell has free text, an exception's message: those
are kept in ``failure_message``, a table of FAILURE_LENGTH-byte rows (``failure_rows``: 1 per 256
cells, between 16 and 4096 rows), one row per distinct message, and a failed cell's ``failure``
(int32) is its row (-1: not failed). Why a table of distinct messages and not a text per cell:
128 of the 302 bytes a cell were the status text, in cells that almost all end with one of a
dozen messages, and the failures of a sweep are few and mostly alike (one bug, one message). Why
a fixed table and not a growing one: a dataset that grows changes HDF5 metadata at every write,
and the file would no longer survive SIGKILL (below); the table is allocated with the skeleton
and a new message is raw data written into its next empty row, before the cells that name it.
When the table is full, a new message is not kept: the cell points at the last row, which says
so (the cell's parameters rerun by ``rocksweep cell`` give the message again). An atlas in parts
(``parts``) keeps a table in each part; the rows a part's cells name count from the part's
``rocksweep_first_row``, so that the index's virtual table (the parts' tables one after the
other) and its virtual ``failure`` agree, and a compacted atlas is one table.

Why the file stays readable at every moment, and survives SIGKILL:
- the skeleton is written in full (every cell at its fill value, so every chunk of every variable
  is allocated) into a temporary file that is renamed into place; after that a run changes no
  HDF5 metadata, only raw data at fixed offsets, apart from the provenance attributes written
  once when a run begins and once when it ends. Chunks carry a Fletcher-32 checksum, which keeps
  a chunk's size fixed (its bytes + 4), so a rewritten chunk stays where it was;
- results are committed in two phases: all values of a batch of cells, flush, then their
  ``regime`` codes, flush. A cell counts as done when its regime is not 0, so a kill between the
  phases only loses the batch, which the next run computes again;
- the writer opens the file without HDF5 file locking, so that readers (``xarray.open_dataset``,
  ``open_atlas``) can open it while a sweep runs; one writer at a time is ``atlas_lock``'s job.

The skeleton (and a repair) is written by a forked child, so that a full disk is an error and
not a segfault: ``atlas_files``, with the paths, leftovers and one-line errors.

Damage (bytes changed on disk) is found and repaired by ``atlas_check``; ``atlas_lock`` (one
writer at a time) and ``sizing`` (the size guard) do not touch HDF5.
"""
from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import math
import os
import platform
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import h5netcdf
import h5py
import numpy as np

from rocksweep.atlas import check as atlas_check
from rocksweep.atlas.files import (AtlasError, AtlasWriteError, in_child, open_h5, os_cause, remove_leftover_skeletons,
                                   skeleton_name, writable_path)
from rocksweep.atlas.lock import WriterLock
from rocksweep.atlas.status_text import (FAILURE_DIM, FAILURE_LENGTH, FAILURE_TABLE, FIRST_ROW_ATTRIBUTE,  # noqa: F401
                                         MESSAGE_DIM, STATUS_LENGTH, decode_status, encode_status, status_texts)
from rocksweep.atlas.reader import (AtlasDamaged, _register_accessor, atlas_attrs as _atlas_attrs, check_regime,  # noqa: F401
                                    open_atlas, regime_mask, scalar as _scalar, text as _text)
from rocksweep.jobspec import JobError, JobSpec, stored_axis_values
from rocksweep.regimes import REGIME_DESCRIPTIONS, REGIMES, REGIME_NAMES
from rocksweep.status import STATUS_MESSAGES, STATUS_NONE, STATUS_WORDS
from rocksweep.vocabulary import BLOCK_PARAMETERS, PARAMETERS

COMPACTED_ATTRIBUTE = "rocksweep_compacted"  # set by rocksweep.atlas.compact: chunks compressed
# set by `compact --single_precision`: the float64 cell fields rounded to float32, so no run resumes it
SINGLE_PRECISION_ATTRIBUTE = "rocksweep_single_precision"
ATLAS_FORMAT = 3             # 3: the status as a code, failures in a table; 2: the status a 128-byte
                             # text per cell; 1: contiguous, no checksums
STROBE_DIM = "strobe"
SLAB_BYTES = 1 << 20         # largest block written or read at once: keeps the master's memory flat
CHECKSUM = {"fletcher32": True}  # HDF5's filter on every chunk of every variable but the scalars
# HDF5's chunk cache per dataset of the writer: it writes runs of cells in order, so a few chunks
# suffice, and the master's memory stays flat (a cache per dataset, ~28 datasets, is most of it)
WRITER_CHUNK_CACHE = 1 << 18
WRITER_METADATA_CACHE = 4 << 20
TODO_SLAB_CELLS = 1 << 17    # cells of the regime read at once when listing the cells to do
CHUNK_BYTES = 1 << 16        # target size of a chunk: a checksum covers this much, a repair recomputes
                             # its cells, and HDF5's default chunk cache (1 MiB) holds 16 of them


class AtlasMismatch(AtlasError):
    """An atlas made by a different job than the one asked to resume it."""


@dataclass
class CellResults:
    """Results for a set of cells, packed: one array per record field (the status as
    ``status_code``), ``cpu_seconds``, ``failure`` and the kept strobe points. A failed cell's
    ``failure`` is the row of its message in ``failures``, the distinct messages of these cells
    (-1: not failed); the writer turns it into the row of the atlas's table.

    The cells are ``cols`` (increasing) of the grid row ``lead`` (indices of all axes but the
    last), or, with ``lead=None``, the flat C-order indices ``cols`` of the whole grid (what the
    sweep hands out: a chunk may span rows)."""

    lead: tuple[int, ...] | None
    cols: np.ndarray
    columns: dict[str, np.ndarray]
    failures: tuple[str, ...] = ()
    strobe_theta: np.ndarray | None = None   # (n, strobe_points)
    strobe_dtheta: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.cols.size)

    def status_text(self) -> list[str]:
        """Every cell's status text (``rocksweep.status.cell_status``; a failed cell's message)."""
        return status_texts(self.columns, self.failures, self.columns["failure"])

    def flat_cells(self, shape: tuple[int, ...]) -> np.ndarray:
        """The flat C-order indices of the cells in a grid of ``shape``."""
        cols = np.asarray(self.cols, dtype=np.int64)
        if self.lead is None:
            return cols
        if len(self.lead) + 1 != len(shape):
            raise AtlasError(f"results for row {self.lead} do not fit a grid of shape {shape}")
        return int(np.ravel_multi_index(tuple(self.lead) + (0,), shape)) + cols


def missing_value(dtype: str | np.dtype) -> Any:
    """What a value not computed (or lost to a failure) is stored as: NaN for floats, -1 for signed
    integers, the largest value for unsigned ones."""
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return np.nan
    if dtype.kind == "i":
        return -1
    if dtype.kind == "u":
        return np.iinfo(dtype).max
    if dtype.kind == "b":
        return -1
    raise AtlasError(f"record field dtype {dtype} has no missing value (expected float or integer)")


def _storage_dtype(dtype: str | np.dtype) -> np.dtype:
    dtype = np.dtype(dtype)
    return np.dtype("i1") if dtype.kind == "b" else dtype


@dataclass(frozen=True)
class VariableSpec:
    """One cell-wise variable: name, on-disk dtype, fill, trailing dims, attributes."""

    name: str
    dtype: np.dtype
    fill: Any
    trailing: tuple[str, ...] = ()
    attrs: dict[str, Any] = field(default_factory=dict)


def cell_variables(record_fields: Mapping[str, tuple[str, str, str]], strobe_points: int) -> list[VariableSpec]:
    """The cell-wise variables of an atlas for the classifier's ``record_fields``."""
    if "regime" not in record_fields:
        raise AtlasError("the classifier's RECORD_FIELDS has no `regime` field")
    variables = []
    for name, (dtype, units, long_name) in record_fields.items():
        if name == "regime":
            codes = sorted(REGIME_NAMES)
            attrs = {"units": "1", "long_name": long_name,
                     "flag_values": np.array(codes, dtype="i1"),
                     "flag_meanings": " ".join(REGIME_NAMES[c] for c in codes),
                     "comment": "; ".join(f"{REGIME_NAMES[c]}: {REGIME_DESCRIPTIONS[REGIME_NAMES[c]]}"
                                          for c in codes)}
            variables.append(VariableSpec("regime", np.dtype("i1"), REGIMES["not_computed"], (), attrs))
            continue
        storage = _storage_dtype(dtype)
        fill = missing_value(dtype)
        attrs = {"units": units, "long_name": long_name}
        if name == "status_code":
            attrs.update(status_code_attrs())
        if np.dtype(dtype).kind == "b":
            attrs.update(flag_values=np.array([0, 1], dtype="i1"), flag_meanings="false true")
        variables.append(VariableSpec(name, storage, fill, (), attrs))
    variables.append(VariableSpec("failure", np.dtype("i4"), -1, (), {
        "units": "1", "long_name": f"row of {FAILURE_TABLE} that says why the cell failed (-1: it did not fail)"}))
    # a measurement: its own noise (ms) is far above float32's 6e-8 relative
    variables.append(VariableSpec("cpu_seconds", np.dtype("f4"), np.nan, (), {
        "units": "s", "long_name": "CPU time the cell took on its rank (a measurement, not a result)"}))
    if strobe_points:
        for name, what in (("strobe_theta", "Theta"), ("strobe_dtheta", "dTheta/dtau")):
            variables.append(VariableSpec(name, np.dtype("f8"), np.nan, (STROBE_DIM,), {
                "units": "1", "long_name": f"{what} at the last {strobe_points} strobe times of the window "
                                           "(NaN after overturning or lift-off)"}))
    return variables


def status_code_attrs() -> dict[str, Any]:
    """The code table of ``status_code`` as CF attributes: a plain netCDF reader finds every code,
    its word and its full text (an early stop's text adds the stop time and the orbit, from the
    record's fields: rocksweep.status.early_stop_message)."""
    codes = [STATUS_NONE] + list(range(len(STATUS_MESSAGES)))
    words = ["failed_or_not_computed"] + list(STATUS_WORDS)
    texts = [f"{STATUS_NONE}: the cell failed (its message: {FAILURE_TABLE}[failure]) or is not computed yet "
             "(regime 0)"] + [f"{code}: {message}" for code, message in enumerate(STATUS_MESSAGES)]
    return {"flag_values": np.array(codes, dtype="i1"), "flag_meanings": " ".join(words), "comment": "; ".join(texts)}


def failure_rows(n_cells: int) -> int:
    """Rows of the failure table of an atlas (or part) of ``n_cells`` cells: one per 256 cells,
    between 16 and 4096 (16 KiB to 1 MiB; under a byte a cell from 4096 cells on)."""
    return int(min(4096, max(16, n_cells // 256)))


def overflow_message(rows: int) -> str:
    """What the last row of a full failure table says."""
    return (f"failed: the atlas's table of failure messages is full ({rows - 1} distinct ones), this cell's was "
            "not kept; `rocksweep cell` with the cell's parameters shows it")


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _version(distribution: str) -> str:
    """A package's installed version, read from its metadata without importing it (importing numba
    would load LLVM into the MPI master, which never runs a cell)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(distribution)
    except PackageNotFoundError:
        return "not installed"


def software_versions() -> str:
    """The versions that made the numbers, for the ``source`` attribute."""
    parts = [f"rocksweep {_version('rocksweep')}", f"python {platform.python_version()}",
             f"numpy {np.__version__}", f"numba {_version('numba')}", f"scipy {_version('scipy')}",
             f"h5netcdf {h5netcdf.__version__}", f"h5py {h5py.__version__}",
             f"HDF5 {h5py.version.hdf5_version}"]
    if "mpi4py" in sys.modules:
        mpi4py = sys.modules["mpi4py"]
        parts.append(f"mpi4py {mpi4py.__version__}")
        try:
            from mpi4py import MPI

            parts.append(MPI.Get_library_version().splitlines()[0].strip())
        except Exception:  # the version string is provenance, not a reason to stop
            pass
    return "; ".join(parts)


def chunk_shape(shape: tuple[int, ...], cell_bytes: int) -> tuple[int, ...]:
    """Chunks of about CHUNK_BYTES over the grid ``shape``, whole along the last axes first, so
    that a row of cells (what a batch writes) touches as few chunks as it can."""
    chunks = [1] * len(shape)
    budget = max(1, CHUNK_BYTES // max(1, cell_bytes))
    for axis in reversed(range(len(shape))):
        take = max(1, min(shape[axis], budget))
        chunks[axis] = take
        budget //= take
        if budget <= 1:
            break
    return tuple(chunks)


def _chunks(shape: tuple[int, ...], cell_bytes: int, trailing: tuple[int, ...] = ()) -> tuple[int, ...] | None:
    grid = chunk_shape(shape, cell_bytes)
    return None if grid is None else grid + trailing  # None: contiguous (atlas format 1, in a test)


def skeleton_bytes(job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]]) -> int:
    """Bytes of ``job``'s skeleton on disk: every cell's variables (a few KiB of metadata aside)."""
    per_cell = sum(spec.dtype.itemsize * (job.output.strobe_points if spec.trailing else 1)
                   for spec in cell_variables(record_fields, job.output.strobe_points))
    data = job.n_cells * per_cell + failure_rows(job.n_cells) * FAILURE_LENGTH
    return data + data // 64 + (1 << 20)  # chunk index and checksums (~1.5 %), metadata


def _slabs(shape: tuple[int, ...], cell_bytes: int) -> Iterator[tuple[slice | int, ...]]:
    """Index tuples covering an array of ``shape`` in C order, each block at most SLAB_BYTES."""
    if not shape:
        yield ()
        return
    inner = math.prod(shape[1:]) * cell_bytes
    if inner <= SLAB_BYTES or len(shape) == 1:
        rows = max(1, SLAB_BYTES // max(inner, 1))
        for start in range(0, shape[0], rows):
            yield (slice(start, min(start + rows, shape[0])),)
        return
    for i in range(shape[0]):
        for rest in _slabs(shape[1:], cell_bytes):
            yield (i,) + rest


def _flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict):
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: tree}


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.size <= 4 else value
    if isinstance(value, (list, np.ndarray)) and len(value) > 4:
        return f"{len(value)} values from {float(value[0])!r} to {float(value[-1])!r}"
    return repr(value)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            return np.array_equal(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
        except (TypeError, ValueError):
            return False
    return a == b


def job_differences(stored: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    """The canonical keys in which two jobs differ, each with both values (an axis's values as
    arrays or lists: compared as float64 values)."""
    a, b = _flatten(stored), _flatten(wanted)
    lines = []
    for key in sorted(set(a) | set(b)):
        if not _same(a.get(key, "<absent>"), b.get(key, "<absent>")):
            lines.append(f"{key}: atlas {_describe(a.get(key, '<absent>'))}, job {_describe(b.get(key, '<absent>'))}")
    return lines


class AtlasWriter:
    """The master's handle on an atlas during a run. Create or resume with ``AtlasWriter.open``."""

    def __init__(self, path: Path, h5: h5py.File, nc: h5netcdf.File, job: JobSpec, lock: WriterLock | None) -> None:
        self.path = path
        self._h5 = h5
        self._nc = nc
        self.job = job
        self.shape = job.shape
        self.lock = lock
        self.notes: list[str] = []      # what opening did besides opening (repairs, leftovers, takeover)
        self.repaired = 0               # cells found damaged and reset to not computed
        self.retried = 0                # failed cells reset to not computed by retry_failed
        self._broken = False
        # raw data goes straight to the h5py datasets: h5netcdf's checks cost milliseconds a write
        self._variables = {name: h5[name] for name in nc.variables}
        # the failure table: its messages, their rows, the next empty row (rows fill in order)
        table = self._variables[FAILURE_TABLE]
        self._table_rows = int(table.shape[0])
        self._first_row = int(_scalar(h5["failure"].attrs.get(FIRST_ROW_ATTRIBUTE, 0)))
        self._rows = {text: row for row, text in enumerate(decode_status(np.asarray(table[...]))) if text}
        self._next_row = next((row for row in range(self._table_rows - 1) if row not in self._rows.values()),
                              self._table_rows - 1)

    # --- opening ---------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]],
             restart: bool = False, retry_failed: bool = False, command: str = "",
             before_create: Any = None, first_row: int = 0) -> "AtlasWriter":
        """Resume the atlas at ``path`` if it exists and was made by ``job`` (AtlasMismatch if it
        was not); create its skeleton if it does not exist, or when ``restart`` is set.

        The writer holds the atlas's lock until ``close`` (AtlasBusy if another run holds it).
        Leftover skeletons of killed runs are removed; damaged cells are reset to not computed
        (by a rebuild, ``atlas_check``); with ``retry_failed`` the failed cells are too.
        ``before_create(path)`` runs just before a skeleton is written (the size and disk checks).
        ``first_row``: the row of the index's failure table the first row of this part's is (a part
        of an atlas in parts; 0 for an atlas in one file).
        """
        path = writable_path(Path(path))
        lock = WriterLock(path, command)
        try:
            lock.acquire()
        except OSError as err:
            raise AtlasWriteError(f"{lock.path}: cannot create the atlas's lock file: {os_cause(err)}") from None
        notes = [f"took over the lock of a run that is gone ({lock.taken_over})"] if lock.taken_over else []
        try:
            notes += remove_leftover_skeletons(path)
            repaired = 0
            if restart or not path.exists():
                if before_create is not None:
                    before_create(path)
                create_skeleton(path, job, record_fields, first_row)
            else:
                fmt = check_matches(path, job)
                existing = _atlas_attrs(path)
                if SINGLE_PRECISION_ATTRIBUTE in existing:
                    raise AtlasError(f"{path}: compacted with --single_precision (its float64 fields rounded to "
                                     "float32), so a run cannot add cells to it: resume the full-precision atlas, "
                                     "or start again with --restart")
                compacted = COMPACTED_ATTRIBUTE in existing  # compressed chunks move as they change
                repaired, note = _repair(path, job, record_fields, upgrade=fmt != ATLAS_FORMAT or compacted)
                notes += note
            h5 = open_h5(path, "r+", rdcc_nbytes=WRITER_CHUNK_CACHE)
            _bound_metadata_cache(h5)
            nc = h5netcdf.File(h5, "r+")
        except BaseException:
            lock.release()
            raise
        writer = cls(path, h5, nc, job, lock)
        writer.notes, writer.repaired = notes, repaired
        if retry_failed:
            writer.retried = writer._reset_failed()
        return writer

    def begin_run(self, command: str, ranks: int) -> None:
        """Record a run's start in the provenance (one metadata write, flushed at once)."""
        with self._guard("record the run's start in"):
            attrs = self._nc.attrs
            start = _now()
            runs = int(_scalar(attrs.get("rocksweep_runs", 0))) + 1
            attrs["rocksweep_runs"] = runs
            attrs["rocksweep_command"] = command
            attrs["rocksweep_ranks"] = int(ranks)
            attrs["rocksweep_start_time"] = start
            attrs["rocksweep_end_time"] = "running"
            attrs["source"] = software_versions()
            attrs["history"] = f"{attrs.get('history', '')}{start} run {runs}: {command} ({ranks} rank(s))\n"
            if self.notes:
                attrs["history"] = f"{attrs['history']}{start} run {runs}: " + "; ".join(self.notes) + "\n"
            self._h5.flush()

    def end_run(self, cells_done: int, interrupted: str | None = None) -> None:
        """Record a run's end; the file is complete when ``cells_not_computed`` is 0."""
        with self._guard("record the run's end in"):
            attrs = self._nc.attrs
            end = _now()
            remaining = self.count_todo()
            how = f"interrupted by {interrupted}" if interrupted else "ended"
            attrs["rocksweep_end_time"] = end
            attrs["history"] = (f"{attrs.get('history', '')}{end} run {_scalar(attrs.get('rocksweep_runs', 1))} {how}: "
                                f"{cells_done} cell(s) computed, {remaining} not computed\n")
            self._h5.flush()

    def close(self) -> None:
        try:
            if not self._broken and self._h5.id.valid:
                self._nc.close()
                self._h5.close()
        finally:
            if self.lock is not None:
                self.lock.release()
                self.lock = None

    @property
    def broken(self) -> bool:
        """True after a write the file system refused: HDF5 cannot close such a file, the process
        should end without closing it (the atlas is then as a SIGKILL leaves it: sound)."""
        return self._broken

    def __enter__(self) -> "AtlasWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @contextlib.contextmanager
    def _guard(self, what: str) -> Iterator[None]:
        """An OSError of HDF5 (disk full, file system gone read-only) as one line naming the path and
        the cause; the writer is ``broken`` after it."""
        try:
            yield
        except AtlasError:
            raise
        except OSError as err:
            self._broken = True
            error = AtlasWriteError(f"{self.path}: cannot {what} the atlas: {os_cause(err)}; the cells written "
                                    "before are kept, run again to resume")
            error.hdf5_open = True
            raise error from None

    def count_failed(self) -> int:
        """Cells whose regime is ``failed``."""
        return self._count_regime(REGIMES["failed"])

    def _count_regime(self, code: int) -> int:
        """Cells whose regime is ``code``, counted slab by slab (not row by row in Python: a grid of
        10^6 short rows took seconds at the start and the end of every run)."""
        regime = self._variables["regime"]
        return sum(int(np.count_nonzero(np.asarray(regime[index]) == code)) for index in _slabs(self.shape, 1))

    def _reset_failed(self) -> int:
        """Mark every failed cell not computed, so that this run computes it again."""
        regime = self._variables["regime"]
        reset = 0
        with self._guard("reset the failed cells of"):
            for index in _slabs(self.shape, 1):
                block = np.asarray(regime[index])
                failed = block == REGIMES["failed"]
                if failed.any():
                    block[failed] = REGIMES["not_computed"]
                    regime[index] = block
                    reset += int(np.count_nonzero(failed))
            self._h5.flush()
        return reset

    # --- what is left ---------------------------------------------------------------------------
    def _regime_rows(self) -> Iterator[tuple[tuple[int, ...], np.ndarray, int]]:
        """(lead index, regime codes of a row or row segment, column of its first cell), in C order,
        read slab by slab."""
        regime = self._variables["regime"]
        n_dims = len(self.shape)
        for index in _slabs(self.shape, 1):
            block = np.asarray(regime[index])
            head = tuple(int(i) for i in index[:-1])
            last = index[-1]
            if len(index) == n_dims:  # a segment of one row (or of the only axis)
                yield head, block, int(last.start)
                continue
            for k in range(block.shape[0]):
                rows = block[k]
                for inner in np.ndindex(*rows.shape[:-1]):
                    yield head + (int(last.start) + k,) + tuple(int(i) for i in inner), rows[inner], 0

    def count_todo(self) -> int:
        """Cells whose regime is still ``not_computed``."""
        return self._count_regime(REGIMES["not_computed"])

    def todo_chunks(self, chunk_size: int) -> Iterator[tuple[tuple[int, ...], np.ndarray]]:
        """(lead, cols) of the cells not computed yet, at most ``chunk_size`` per chunk, never across
        rows; lazily, so that a job of any size costs the master one slab of memory."""
        for lead, row, start in self._regime_rows():
            cols = np.flatnonzero(row == REGIMES["not_computed"]) + start
            for i in range(0, cols.size, chunk_size):
                yield lead, cols[i:i + chunk_size]

    def todo_cells(self) -> Iterator[np.ndarray]:
        """Flat C-order indices of the cells not computed yet, one array per slab read (lazily:
        the master holds one slab of the regime codes at a time)."""
        regime = self._variables["regime"]
        for index in _slabs(self.shape, SLAB_BYTES // TODO_SLAB_CELLS):  # TODO_SLAB_CELLS cells a slab
            block = np.asarray(regime[index])
            first = tuple(s.start if isinstance(s, slice) else int(s) for s in index)
            base = int(np.ravel_multi_index(first + (0,) * (len(self.shape) - len(first)), self.shape))
            cells = np.flatnonzero(block.reshape(-1) == REGIMES["not_computed"])
            if cells.size:
                yield cells.astype(np.int64) + base

    # --- writing --------------------------------------------------------------------------------
    def write(self, results: Sequence[CellResults]) -> None:
        """Commit a batch: values first (flushed), then regime codes (flushed)."""
        with self._guard("write results into"):
            self._write(results)

    def _write(self, results: Sequence[CellResults]) -> None:
        # failure messages first: a row is written before the cells that name it
        results = [self._with_table_rows(r) for r in results]
        pieces, batch, flat = _pack(self.shape, results)
        if not pieces:
            return
        selections = _BatchSelection(self.shape, pieces, flat)
        for name, values in batch.items():
            if name == "regime" or name not in self._variables:
                continue
            selections.write(self._variables[name], values)
        self._h5.flush()
        selections.write(self._variables["regime"], batch["regime"])
        self._h5.flush()

    def _with_table_rows(self, result: CellResults) -> CellResults:
        """``result`` with its failed cells' ``failure`` turned from rows of its own messages into
        rows of the atlas's table (new messages written into the table's next empty rows)."""
        if not result.failures:
            return result
        rows = np.array([self._table_row(message) for message in result.failures], dtype=np.int32)
        local = np.asarray(result.columns["failure"])
        columns = dict(result.columns)
        columns["failure"] = np.where(local >= 0, rows[np.clip(local, 0, rows.size - 1)], -1).astype(np.int32)
        return dataclasses.replace(result, columns=columns, failures=())

    def _table_row(self, message: str) -> int:
        """The row of the failure table holding ``message`` (counted from this file's first row),
        written into the next empty row if it is new; the last row, which says the table is
        full, when no empty row is left."""
        text = decode_status(encode_status([message]))[0]  # as the table keeps it: cut to FAILURE_LENGTH
        row = self._rows.get(text)
        if row is None and self._next_row < self._table_rows - 1:
            row = self._next_row
            self._next_row += 1
            self._write_row(row, text)
        elif row is None:
            row, full = self._table_rows - 1, overflow_message(self._table_rows)
            if self._rows.get(full) != row:
                self._write_row(row, full)
        return self._first_row + row

    def _write_row(self, row: int, text: str) -> None:
        self._variables[FAILURE_TABLE][row] = encode_status([text])[0]
        self._rows[text] = row


def _bound_metadata_cache(h5: h5py.File) -> None:
    """HDF5's metadata cache (chunk indices, object headers) held to WRITER_METADATA_CACHE: by
    default it grows with the chunks a run touches, and with it the master's memory."""
    config = h5.id.get_mdc_config()
    config.set_initial_size = True
    config.initial_size = WRITER_METADATA_CACHE // 2
    config.min_size = WRITER_METADATA_CACHE // 4
    config.max_size = WRITER_METADATA_CACHE
    h5.id.set_mdc_config(config)


def _pack(shape: tuple[int, ...], results: Sequence[CellResults]) -> tuple[list[tuple], dict[str, np.ndarray],
                                                                           np.ndarray]:
    """A batch of results as one set of arrays sorted by cell, the few rectangular blocks of the
    grid that hold them, (index, start, stop, block shape) into the arrays, and the cells' flat
    indices in that order. A run of consecutive cells is at most a partial row, a block of whole
    rows and a partial row (on a grid of more axes, a block of whole rows per plane);
    ``_BatchSelection`` writes them all at once."""
    results = [r for r in results if len(r)]
    if not results:
        return [], {}, np.zeros(0, dtype=np.int64)
    flat = np.concatenate([r.flat_cells(shape) for r in results])
    order = np.argsort(flat, kind="stable")
    flat = flat[order]
    if flat.size > 1 and not (np.diff(flat) > 0).all():
        raise AtlasError("a batch of results holds a cell twice")
    batch = {name: np.concatenate([r.columns[name] for r in results])[order] for name in results[0].columns}
    if results[0].strobe_theta is not None:
        batch["strobe_theta"] = np.concatenate([r.strobe_theta for r in results])[order]
        batch["strobe_dtheta"] = np.concatenate([r.strobe_dtheta for r in results])[order]
    breaks = np.flatnonzero(np.diff(flat) != 1) + 1
    pieces: list[tuple] = []
    for start, stop in zip(np.concatenate([[0], breaks]), np.concatenate([breaks, [flat.size]])):
        pieces.extend(_rectangles(shape, int(flat[start]), int(flat[stop - 1]) + 1, int(start)))
    return pieces, batch, flat


class _BatchSelection:
    """The cells of one batch as one HDF5 selection a variable shape, so that each variable is one
    HDF5 write per batch however many blocks (``_pack``) the batch has: in the file the union of
    the blocks as hyperslabs; in memory the same union within the batch's bounding box, where the
    batch's values are laid out as in the grid.

    Why one write: through h5py's ``dset[index] = ...`` each block of each variable was one write
    with its own selection parsed in Python, a fixed cost that grew with the blocks of a batch, and
    so with replies that came back out of order (more ranks, more gaps). Why the box: HDF5 moves a
    selection fast when the memory selection has the file selection's shape; against a memory
    space of another shape (the batch as one flat array) it maps the elements one by one, about
    four times the cost of the data on a grid of two axes (BENCHMARKS.md, "The master's ceiling",
    has both measurements). The box is at most BOX_FACTOR times the batch's cells and BOX_BYTES a
    variable; a batch spread wider (a resume of scattered cells, a batch across planes of a 3-axis
    grid, many strobe points) is written against the flat memory space instead: one write still,
    HDF5's slower mapping. Either way the elements go in C order of the file (HDF5 transfers a
    hyperslab selection in that order, whatever the order of the blocks that make it), the order
    of a batch sorted by flat cell. A variable with a trailing dimension (the strobe points) has
    the same blocks with that dimension whole."""

    BOX_FACTOR = 8             # the box's cells at most this many times the batch's
    BOX_BYTES = 4 * SLAB_BYTES  # and its buffer at most this large (one variable at a time)

    def __init__(self, shape: tuple[int, ...], pieces: Sequence[tuple], flat: np.ndarray) -> None:
        self.shape = shape
        self.cells = int(flat.size)
        self.blocks = [_hyperslab(shape, index) for index, _, _, _ in pieces]
        index = np.unravel_index(flat, shape)
        self.low = tuple(int(i.min()) for i in index)
        self.box = tuple(int(i.max()) - lo + 1 for i, lo in zip(index, self.low))
        self.boxed = math.prod(self.box) <= self.BOX_FACTOR * max(1, self.cells)
        # where each cell of the batch lies in the box, in C order
        self.places = (np.ravel_multi_index(tuple(i - lo for i, lo in zip(index, self.low)), self.box)
                       if self.boxed else None)
        self._spaces: dict[tuple, tuple[h5py.h5s.SpaceID, h5py.h5s.SpaceID]] = {}

    def _union(self, space: h5py.h5s.SpaceID, shift: tuple[int, ...], trailing: tuple[int, ...]) -> None:
        whole = (0,) * len(trailing)
        for k, (start, count) in enumerate(self.blocks):
            space.select_hyperslab(tuple(a - b for a, b in zip(start, shift)) + whole, count + trailing,
                                   op=h5py.h5s.SELECT_SET if k == 0 else h5py.h5s.SELECT_OR)

    def in_box(self, trailing: tuple[int, ...], itemsize: int) -> bool:
        """Whether a variable of that trailing shape and item size is written from the box."""
        return self.boxed and math.prod(self.box) * math.prod(trailing) * itemsize <= self.BOX_BYTES

    def spaces(self, trailing: tuple[int, ...], boxed: bool) -> tuple[h5py.h5s.SpaceID, h5py.h5s.SpaceID]:
        """(memory space, file space) for a variable of shape ``self.shape + trailing``, its values
        in the box or (not ``boxed``) as the batch's sorted array."""
        spaces = self._spaces.get((trailing, boxed))
        if spaces is None:
            file_space = h5py.h5s.create_simple(self.shape + trailing)
            self._union(file_space, (0,) * len(self.shape), trailing)
            expected = self.cells * math.prod(trailing)
            if file_space.get_select_npoints() != expected:  # blocks that overlap, or miss a cell
                raise AtlasError(f"a batch of {self.cells} cells selects {file_space.get_select_npoints()} "
                                 f"values of a variable of shape {self.shape + trailing}, not {expected}")
            if boxed:
                memory_space = h5py.h5s.create_simple(self.box + trailing)
                self._union(memory_space, self.low, trailing)
            else:
                memory_space = h5py.h5s.create_simple((self.cells,) + trailing)
            spaces = self._spaces[(trailing, boxed)] = (memory_space, file_space)
        return spaces

    def write(self, dset: h5py.Dataset, values: np.ndarray) -> None:
        """``values`` (the batch's, sorted by cell) written into ``dset`` at the batch's cells."""
        trailing, dtype = values.shape[1:], dset.dtype
        boxed = self.in_box(trailing, dtype.itemsize)
        memory, file = self.spaces(trailing, boxed)
        if boxed:   # the box's other places are not selected: never read
            laid_out = np.empty((math.prod(self.box),) + trailing, dtype=dtype)
            laid_out[self.places] = values
        else:
            laid_out = np.ascontiguousarray(values, dtype=dtype)  # as h5py's own write casts
        dset.id.write(memory, file, laid_out)


def _hyperslab(shape: tuple[int, ...], index: tuple[slice | int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(start, count) of the block ``index`` (ints and slices of step 1, as ``_rectangles`` cuts
    them) of a grid of ``shape``."""
    start, count = [], []
    for n, i in zip(shape, index + (slice(None),) * (len(shape) - len(index))):
        if isinstance(i, slice):
            first, end, _ = i.indices(n)
            start.append(first)
            count.append(end - first)
        else:
            start.append(int(i))
            count.append(1)
    return tuple(start), tuple(count)


def _rectangles(shape: tuple[int, ...], first: int, end: int, offset: int) -> list[tuple]:
    """The flat cells [first, end) of a grid of ``shape`` as blocks (index, start, stop, shape),
    with ``start``/``stop`` counted from ``offset``."""
    if len(shape) == 1:
        return [((slice(first, end),), offset, offset + end - first, (end - first,))]
    row_length = shape[-1]
    out = []
    cell = first
    while cell < end:
        row, col = divmod(cell, row_length)
        if col or end - cell < row_length:  # a partial row
            stop = min(end, (row + 1) * row_length)
            lead = tuple(int(i) for i in np.unravel_index(row, shape[:-1]))
            out.append((lead + (slice(col, col + stop - cell),), offset + cell - first, offset + stop - first,
                        (stop - cell,)))
            cell = stop
            continue
        # whole rows, as far as they go without crossing a boundary of the second-last axis
        rows_here = min((end - cell) // row_length, shape[-2] - row % shape[-2])
        outer = tuple(int(i) for i in np.unravel_index(row // shape[-2], shape[:-2])) if len(shape) > 2 else ()
        inner = row % shape[-2]
        stop = cell + rows_here * row_length
        out.append((outer + (slice(inner, inner + rows_here), slice(None)), offset + cell - first, offset + stop - first,
                    (rows_here, row_length)))
        cell = stop
    return out


# --- skeleton --------------------------------------------------------------------------------------

def create_skeleton(path: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]],
                    first_row: int = 0) -> None:
    """Write the complete skeleton of ``job``'s atlas (every cell not computed) into a temporary
    file next to ``path`` and rename it into place, so that ``path`` never holds half a skeleton
    (and keeps what it held if the write fails). ``first_row``: see ``AtlasWriter.open``."""
    tmp = skeleton_name(path)
    write_then_replace(path, tmp, lambda: build_skeleton(tmp, job, record_fields, first_row),
                       "write the atlas's skeleton")


def write_then_replace(path: Path, tmp: Path, write: Any, what: str) -> None:
    """Run ``write`` (which fills ``tmp``) in a child process, then rename ``tmp`` over ``path``: on
    any OS error ``path`` keeps what it held and ``tmp`` is removed."""
    try:
        in_child(write)
        os.replace(tmp, path)
    except OSError as err:
        raise AtlasWriteError(f"{path}: cannot {what} ({tmp.name}): {os_cause(err)}; nothing was changed") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def build_skeleton(tmp: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]],
                   first_row: int = 0) -> None:
    # no `with`: after a failed write the files must stay unclosed (see _in_child)
    h5 = h5py.File(tmp, "w", locking=False, track_order=True, libver="earliest")
    nc = h5netcdf.File(h5, "w")
    _write_skeleton(nc, job, record_fields, first_row)
    nc.close()
    h5.flush()
    h5.close()


def _write_skeleton(nc: h5netcdf.File, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]],
                    first_row: int = 0) -> None:
    scalar_names = write_frame(nc, job, failure_rows(job.n_cells))
    axis_dims = tuple(axis.name for axis in job.axes)
    for spec in cell_variables(record_fields, job.output.strobe_points):
        dims_of = axis_dims + spec.trailing
        fill = None if spec.name == "regime" else spec.fill
        trailing = tuple(nc.dimensions[d].size for d in spec.trailing)
        chunks = _chunks(job.shape, spec.dtype.itemsize * math.prod(trailing), trailing)
        # every chunk allocated and written with the fill value by HDF5 as the variable is made
        var = nc.create_variable(spec.name, dims_of, spec.dtype, fillvalue=fill, chunks=chunks, **CHECKSUM,
                                 dcpl=_filled_at_creation())
        var.attrs.update(variable_attrs(spec, scalar_names))
        if spec.name == "failure":
            var.attrs[FIRST_ROW_ATTRIBUTE] = np.int64(first_row)
    rows = nc.dimensions[FAILURE_DIM].size
    table = nc.create_variable(FAILURE_TABLE, (FAILURE_DIM, MESSAGE_DIM), "S1", chunks=(min(rows, 256), FAILURE_LENGTH),
                               **CHECKSUM, dcpl=_filled_at_creation())
    table.attrs.update(failure_table_attrs(rows))


def failure_table_attrs(rows: int) -> dict[str, Any]:
    return {"long_name": "why cells failed: the distinct messages, one a row (a failed cell's `failure` is its row)",
            "_Encoding": "utf-8",
            "comment": f"UTF-8, cut to {FAILURE_LENGTH} bytes; empty rows unused; when every row is taken the "
                       f"last ({rows - 1}) says so and later new messages are not kept"}


def _filled_at_creation() -> h5py.h5p.PropDCID:
    """A dataset creation property list whose chunks are all allocated, and filled, when the
    dataset is created: no later write changes the file's structure."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5py.h5d.FILL_TIME_ALLOC)
    return dcpl


def variable_attrs(spec: VariableSpec, scalar_names: Sequence[str]) -> dict[str, Any]:
    """The netCDF attributes of a cell variable: its own and the scalar coordinates it has."""
    attrs = dict(spec.attrs)
    if scalar_names:
        attrs["coordinates"] = " ".join(scalar_names)
    return attrs


def write_frame(nc: h5netcdf.File, job: JobSpec, rows: int) -> list[str]:
    """Everything of an atlas but its cell variables and failure table (of ``rows`` rows):
    dimensions, coordinates, the fixed parameters as scalar coordinates, the global attributes.
    The names of the scalar coordinates."""
    dims = {axis.name: axis.size for axis in job.axes}
    dims[FAILURE_DIM] = rows
    dims[MESSAGE_DIM] = FAILURE_LENGTH
    if job.output.strobe_points:
        dims[STROBE_DIM] = job.output.strobe_points
    nc.dimensions = dims
    for axis in job.axes:
        coord = nc.create_variable(axis.name, (axis.name,), "f8", chunks=_chunks((axis.size,), 8), **CHECKSUM)
        coord[:] = np.asarray(axis.values)
        coord.attrs.update(units=axis.units, long_name=axis.long_name)
    scalar_names = []
    for name, value in job.fixed:
        if value is None:
            continue
        var = nc.create_variable(name, (), "f8")
        var[()] = value
        var.attrs.update(units=PARAMETERS[name].units, long_name=PARAMETERS[name].long_name)
        scalar_names.append(name)
    for name, value in job.block:
        if name in BLOCK_PARAMETERS:
            units, long_name = BLOCK_PARAMETERS[name]
            var = nc.create_variable(name, (), "f8")
            var[()] = value
            var.attrs.update(units=units, long_name=long_name)
            scalar_names.append(name)
    if job.output.strobe_points:
        strobe = nc.create_variable(STROBE_DIM, (STROBE_DIM,), "i4",
                                    chunks=_chunks((job.output.strobe_points,), 4), **CHECKSUM)
        strobe[:] = np.arange(job.output.strobe_points, dtype="i4")
        strobe.attrs.update(units="1", long_name="index of the strobe point among the last ones of the window")

    attrs = nc.attrs
    attrs["Conventions"] = "CF-1.10"
    attrs["title"] = f"rocksweep regime atlas: {job.name}"
    attrs["summary"] = job.description or job.name
    attrs["comment"] = ("Cells with regime 0 (not_computed) are not done yet; a resumed run computes only "
                        "those. Normalisation: Theta = theta/psi, tau = p t, Omega = omega/p, accelerations "
                        "in units of psi g. Initial condition: Theta(0) = theta0, dTheta/dtau(0) = dtheta0.")
    attrs["rocksweep_atlas_format"] = ATLAS_FORMAT
    attrs["rocksweep_job_name"] = job.name
    attrs["rocksweep_job_source"] = job.source
    attrs["rocksweep_job_text"] = job.text
    # an axis given by a recipe is kept as it (a 10^6-long axis listed was 16 MB of text here);
    # the values are the coordinate's, and the fingerprint is of the canonical form with them all
    attrs["rocksweep_job_canonical"] = job.stored_canonical_text()
    attrs["rocksweep_job_fingerprint"] = job.fingerprint()
    attrs["rocksweep_created"] = _now()
    attrs["rocksweep_runs"] = 0
    attrs["history"] = f"{attrs['rocksweep_created']} skeleton of {job.n_cells} cells from {job.source}\n"
    attrs["source"] = software_versions()
    return scalar_names


def _slab_shape(shape: tuple[int, ...], index: tuple[slice | int, ...]) -> tuple[int, ...]:
    out = []
    for n, s in zip(shape, index):
        if isinstance(s, slice):
            out.append(len(range(*s.indices(n))))
    return tuple(out) + shape[len(index):]


def user_key(key: str) -> str:
    """A key of ``JobSpec.canonical`` in the job file's words: ``grid.A_h``, ``parameters.e``."""
    head, _, rest = key.partition(".")
    if head == "axes":
        return f"grid.{rest}"
    if head == "fixed":
        return "block (psi)" if rest == "psi" else f"parameters.{rest}"
    if head == "run":
        return f"settings.{rest}"
    if head == "strobe_points":
        return "output.strobe_points"
    return key


def check_matches(path: Path, job: JobSpec) -> int:
    """The atlas format of ``path``; AtlasMismatch unless it was made by a job with ``job``'s
    canonical form."""
    attrs = _atlas_attrs(path)
    fmt = int(_scalar(attrs["rocksweep_atlas_format"]))
    if fmt > ATLAS_FORMAT:
        raise AtlasMismatch(f"{path}: atlas format {fmt}, newer than this rocksweep reads ({ATLAS_FORMAT}): "
                            "update rocksweep, or write elsewhere with --out")
    if fmt < ATLAS_FORMAT:
        raise AtlasMismatch(f"{path}: atlas format {fmt} (each cell's status a text), older than the format "
                            f"{ATLAS_FORMAT} this rocksweep writes: it still reads, but a run cannot resume it; "
                            "--restart computes it again from scratch, --out writes this job elsewhere")
    stored_fingerprint = _text(attrs.get("rocksweep_job_fingerprint", ""))
    if stored_fingerprint == job.fingerprint():
        return fmt
    stored = _stored_canonical(_text(attrs.get("rocksweep_job_canonical", "{}")))
    differences = [user_key(line.split(":", 1)[0]) + ":" + line.split(":", 1)[1]
                   for line in job_differences(stored, job.canonical())]
    done = _cells_done(path)
    raise AtlasMismatch(
        f"{path} was made by a different job ({_text(attrs.get('rocksweep_job_source', '?'))}) than "
        f"{job.source} (the job file changed since, or the atlas is another job's); they differ in: " + "; ".join(differences or ["the fingerprint"])
        + f". The atlas holds {done} computed cell(s): to keep them, restore the job file or write this job "
        "elsewhere with --out; --restart discards them and starts over.")


def _stored_canonical(text: str) -> dict[str, Any]:
    """An atlas's ``rocksweep_job_canonical`` with each axis's values: a list in atlases made before
    axes kept their recipe, a recipe since (``JobSpec.stored_canonical``), made into values again."""
    stored = json.loads(text)
    axes = stored.get("axes")
    if isinstance(axes, dict):
        for name, entry in list(axes.items()):
            try:
                axes[name] = stored_axis_values(name, entry, source="the atlas's job")
            except (JobError, KeyError, TypeError, ValueError):
                pass   # described as it is stored
    return stored


def _cells_done(path: Path) -> str:
    try:
        with open_h5(path) as h5:
            return str(sum(int(np.count_nonzero(h5["regime"][r])) for r in atlas_check.regions(h5["regime"])))
    except (OSError, AtlasError):
        return "an unknown number of"


def _repair(path: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]],
            upgrade: bool) -> tuple[int, list[str]]:
    """Rebuild ``path`` when cells are damaged (or it is of format 1): the cells that read back
    are kept, the damaged ones reset to not computed. (cells reset, notes for the history)."""
    with open_h5(path) as h5:
        report = atlas_check.scan(h5, path)
    if not report.problems and not upgrade:
        return 0, []
    tmp = skeleton_name(path)
    with open_h5(path) as h5:
        first_row = int(_scalar(h5["failure"].attrs.get(FIRST_ROW_ATTRIBUTE, 0))) if "failure" in h5 else 0

    def rebuild() -> None:  # in the child; no `with`, as in build_skeleton
        build_skeleton(tmp, job, record_fields, first_row)
        old, new = open_h5(path), h5py.File(tmp, "r+", locking=False)
        atlas_check.copy_sound_chunks(old, new, report.mask, keep=("rocksweep_atlas_format", COMPACTED_ATTRIBUTE))
        new.close()
        old.close()

    write_then_replace(path, tmp, rebuild, "rebuild the atlas")
    notes = []
    if report.problems:
        notes.append(f"{report.damaged} damaged cell(s) reset to not computed, coordinates rewritten from the job: "
                     + "; ".join(report.describe(limit=3)))
    if upgrade:
        notes.append("rewritten uncompressed (checksums on every chunk, each chunk at a fixed place, so that a "
                     "run can write it)")
    return report.damaged, notes
