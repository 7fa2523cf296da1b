"""An atlas in parts: one file per part of the grid, and an index file that is the whole atlas.

Why parts: one master writes a few hundred thousand cells a second, and a run on 10^4 ranks needs
more. A run in groups of ranks (``rocksweep.sweep.engine.run``) gives each group's master its
own part files to write, so that the writing scales with the groups. A part is a complete atlas
of its own (the job with the first axis cut to the part's rows): it has its lock, its checksums,
its provenance; ``status``, ``verify``, resume and ``--retry_failed`` work on it as on any atlas.

For the user it stays one atlas. The index file at the atlas's path is a netCDF-4 file with the
coordinates, the scalar coordinates and the provenance of the whole job, and every cell variable
as an HDF5 virtual dataset over the parts' variables (regime, status, ...): ``open_atlas(PATH)``
and ``xarray.open_dataset(PATH, engine="h5netcdf")`` read the whole grid, the values in place in
the part files (nothing is copied; a part not written yet reads as not computed). The parts are
in the directory ``PATH.parts/`` beside the index, named in the index by relative paths, so the
atlas moves as a pair (the index and its directory).

The index is written once, before any part, into a temporary file renamed into place; the parts
are written as any atlas is (safe against SIGKILL). ``rocksweep compact`` joins the parts into
one ordinary file.

The parts cut the first grid axis into contiguous blocks of rows, so a part's flat cell k is the
whole grid's cell ``offset + k``; their count is fixed when the atlas is made (the groups of
that run) and a later run, on any number of ranks, takes the parts in turn.
"""
from __future__ import annotations

import dataclasses
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import h5netcdf
import h5py
import numpy as np

from rocksweep.atlas.files import AtlasError, open_h5, writable_path
from rocksweep.atlas.reader import PARTS_ATTRIBUTE, text as _text
from rocksweep.atlas.writer import (FAILURE_DIM, FAILURE_LENGTH, FAILURE_TABLE, MESSAGE_DIM,
                                    cell_variables, check_matches, failure_rows, failure_table_attrs, variable_attrs,
                                    write_frame, write_then_replace)
from rocksweep.jobspec import JobSpec



@dataclass(frozen=True)
class Part:
    """One part: its file, its job (rows ``rows`` of the first axis), its first cell in the whole
    grid, and the row of the index's failure table its own table's first row is."""

    number: int
    path: Path
    job: JobSpec
    rows: tuple[int, int]
    offset: int
    first_row: int = 0


@dataclass(frozen=True)
class Layout:
    """The parts of an atlas whose index is at ``path``."""

    path: Path
    parts: tuple[Part, ...]


def parts_directory(path: Path) -> Path:
    return path.with_name(path.name + ".parts")


def part_name(number: int, count: int) -> str:
    return f"part-{number:04d}-of-{count:04d}.nc"


def split_rows(rows: int, parts: int) -> list[tuple[int, int]]:
    """``rows`` cut into ``parts`` contiguous blocks whose sizes differ by at most one."""
    edges = np.linspace(0, rows, parts + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def part_job(job: JobSpec, rows: tuple[int, int]) -> JobSpec:
    """``job`` with its first axis cut to ``rows``."""
    return dataclasses.replace(job, axes=(job.axes[0].cut(*rows),) + tuple(job.axes[1:]))


def is_index(path: Path) -> bool:
    """True if ``path`` is the index file of an atlas in parts."""
    try:
        with open_h5(path) as h5:
            return PARTS_ATTRIBUTE in h5.attrs
    except (OSError, AtlasError):
        return False


def layout_of(path: Path, job: JobSpec) -> Layout:
    """The parts named in the index at ``path``, for ``job`` (AtlasMismatch if another job made it)."""
    check_matches(path, job)
    with open_h5(path) as h5:
        names = json.loads(_text(h5.attrs["rocksweep_part_files"]))
        rows = json.loads(_text(h5.attrs["rocksweep_part_rows"]))
    row_cells = math.prod(job.shape[1:])
    first_rows = _first_rows(job, rows)
    parts = tuple(Part(number=i, path=path.parent / name, job=part_job(job, tuple(r)), rows=tuple(r),
                       offset=r[0] * row_cells, first_row=first_rows[i]) for i, (name, r) in enumerate(zip(names, rows)))
    return Layout(path=path, parts=parts)


def _first_rows(job: JobSpec, rows: list) -> list[int]:
    """The row of the index's failure table at which each part's table begins (the parts' tables
    one after the other)."""
    row_cells = math.prod(job.shape[1:])
    sizes = [failure_rows((b - a) * row_cells) for a, b in rows]
    return [int(x) for x in np.concatenate([[0], np.cumsum(sizes)[:-1]])]


def prepare(path: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]], groups: int,
            restart: bool = False, before_create: Callable[[], None] | None = None) -> Layout | None:
    """The parts of the atlas at ``path`` for a run in ``groups`` groups: those of an existing
    index (checked against ``job``), or a new index with one part per group (at most one per row
    of the first axis). None: the atlas is one file (one group, or an atlas in one file already).
    ``restart`` discards an existing index and its parts. ``before_create()`` runs before a new
    index is written (the size and disk checks)."""
    path = writable_path(Path(path))
    if path.exists() and is_index(path):
        if not restart:
            return layout_of(path, job)
        shutil.rmtree(parts_directory(path), ignore_errors=True)
        if groups <= 1:
            path.unlink()
            return None
    elif path.exists() and not restart:
        return None
    count = min(groups, job.shape[0])
    if count <= 1:
        return None
    if before_create is not None:
        before_create()
    create_index(path, job, record_fields, count)
    return layout_of(path, job)


def create_index(path: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]], count: int) -> None:
    """Write the index of an atlas in ``count`` parts (the parts themselves are made by their runs)."""
    rows = split_rows(job.shape[0], count)
    directory = parts_directory(path)
    directory.mkdir(exist_ok=True)
    names = [f"{directory.name}/{part_name(i, count)}" for i in range(count)]
    tmp = path.with_name(f".{path.name}.index")
    write_then_replace(path, tmp, lambda: _build_index(tmp, job, record_fields, names, rows), "write the atlas's index")


def _build_index(tmp: Path, job: JobSpec, record_fields: Mapping[str, tuple[str, str, str]], names: list[str],
                 rows: list[tuple[int, int]]) -> None:
    # virtual datasets need the HDF5 1.10 file format; no `with`, as in writer.build_skeleton
    h5 = h5py.File(tmp, "w", locking=False, track_order=True, libver=("v110", "latest"))
    nc = h5netcdf.File(h5, "w")
    row_cells = math.prod(job.shape[1:])
    sizes = [failure_rows((b - a) * row_cells) for a, b in rows]
    scalar_names = write_frame(nc, job, sum(sizes))
    nc.attrs[PARTS_ATTRIBUTE] = len(names)
    nc.attrs["rocksweep_part_files"] = json.dumps(names)
    nc.attrs["rocksweep_part_rows"] = json.dumps([list(r) for r in rows])
    nc.attrs["history"] = f"{nc.attrs['history']}index of {len(names)} part(s) in {Path(names[0]).parent}\n"
    nc.close()
    axis_dims = [axis.name for axis in job.axes]
    row_cells_shape = job.shape[1:]
    for spec in cell_variables(record_fields, job.output.strobe_points):
        trailing = tuple(job.output.strobe_points for _ in spec.trailing)
        layout = h5py.VirtualLayout(shape=job.shape + trailing, dtype=spec.dtype)
        for name, (a, b) in zip(names, rows):
            layout[a:b] = h5py.VirtualSource(name, spec.name, shape=(b - a,) + row_cells_shape + trailing)
        dset = h5.create_virtual_dataset(spec.name, layout, fillvalue=spec.fill)
        for i, dim in enumerate(axis_dims + list(spec.trailing)):
            dset.dims[i].attach_scale(h5[dim])
        for key, value in variable_attrs(spec, scalar_names).items():
            dset.attrs[key] = value
    # the parts' failure tables one after the other; their cells name rows of this one
    layout = h5py.VirtualLayout(shape=(sum(sizes), FAILURE_LENGTH), dtype="S1")
    for name, start, size in zip(names, np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes):
        layout[int(start):int(start) + size] = h5py.VirtualSource(name, FAILURE_TABLE, shape=(size, FAILURE_LENGTH))
    table = h5.create_virtual_dataset(FAILURE_TABLE, layout)  # HDF5's fill: zero bytes, an empty row
    for i, dim in enumerate((FAILURE_DIM, MESSAGE_DIM)):
        table.dims[i].attach_scale(h5[dim])
    for key, value in failure_table_attrs(sum(sizes)).items():
        table.attrs[key] = value
    h5.flush()
    h5.close()
