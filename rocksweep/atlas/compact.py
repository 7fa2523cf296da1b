"""``rocksweep compact ATLAS``: a finished atlas rewritten small, as one ordinary netCDF-4 file.

Why not compressed from the start: during a run every chunk keeps its size and place on disk, so
that a write changes no HDF5 metadata and the file survives SIGKILL (``rocksweep.atlas.writer``);
a compressed chunk changes size with its content. So the atlas is written uncompressed and
compacted once it is done: every cell variable is rewritten with HDF5's shuffle and zlib
(deflate) filters and its Fletcher-32 checksum, the same values, attributes and provenance, in
larger chunks than the run's: whole rows of the grid, up to COMPACT_CHUNK_BYTES (1 MiB) a chunk
before compression (a run's chunks are 64 KiB: a checksum, and a repair, cover that much; in a
compacted atlas a damaged chunk costs up to 1 MiB of cells to recompute). The fields that are NaN
for most regimes shrink the most; the float64 fields computed to 1e-12 (an orbit's point, its
Floquet multipliers, the force extremes) least, their low mantissa bits being as random as the
physics makes them. Why zlib and not a codec of ``hdf5plugin`` (zstd, blosc, blosc2, bzip2,
bitshuffle): at about zlib's time to compact none is more than 0.5 % smaller, the smallest (zstd
19, blosc zstd 9, whole rows) are 2-4.3 % smaller for 4-36 times the time, and a file they
compress does not open in plain xarray with rocksweep's dependencies (h5netcdf needs ``import
hdf5plugin``): ``benchmarks/compact_codecs.py``, ``benchmarks/compact_readers.py``, BENCHMARKS.md.
An atlas in parts (``rocksweep.atlas.parts``) becomes one file: the index is replaced, the parts'
directory removed. The compacted file reads with plain xarray (any netCDF-4 reader with zlib); a
later run of its job rewrites it uncompressed first (as it upgrades an old format) and goes on.

``single_precision`` (``rocksweep compact --single_precision``) also rounds every float64 cell
field to float32: a copy to hand out or archive, about half the size, whose orbit points, event
times, Floquet multipliers and extremes keep 7 digits instead of the integration's 11-13
(``benchmarks/field_precision.py``). Its values are no longer the run's, so no run resumes it (the
writer refuses it in one line); keep the full-precision atlas where cells may still be added.

The new file is written beside the old one and renamed over it, with every writer's lock held,
so that the atlas is at every moment either the old file or the new one.
"""
from __future__ import annotations

import contextlib
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import h5netcdf
import h5py
import numpy as np

from rocksweep.atlas import check as atlas_check
from rocksweep.atlas.errors import AtlasError
from rocksweep.atlas.files import open_h5
from rocksweep.atlas.lock import WriterLock
from rocksweep.atlas.reader import PARTS_ATTRIBUTE, atlas_attrs, atlas_files, part_files
from rocksweep.atlas.writer import CHECKSUM, COMPACTED_ATTRIBUTE, SINGLE_PRECISION_ATTRIBUTE, _now, write_then_replace
from rocksweep.regimes import REGIMES

ZLIB_LEVEL = 6                  # deflate: 1 % smaller than 4 in about its time; 9: 0.2-1 % more, 3-5x the time
COMPACT_CHUNK_BYTES = 1 << 20   # a compacted chunk before compression, whole rows: 0.7-1.6 % smaller than 64 KiB
# attributes HDF5, netCDF-4 and h5netcdf manage themselves: not copied by hand
_MANAGED = ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME", "_Netcdf4Dimid", "_Netcdf4Coordinates",
            "_FillValue", "_NCProperties")


@dataclass(frozen=True)
class Compacted:
    path: Path
    bytes_before: int
    bytes_after: int
    cells: int

    def describe(self) -> str:
        return (f"{self.path}: compacted, {self.bytes_before} -> {self.bytes_after} bytes "
                f"({self.bytes_before / max(1, self.cells):.0f} -> {self.bytes_after / max(1, self.cells):.0f} "
                f"bytes a cell, {self.cells} cells)")


def compact(path: str | Path, allow_unfinished: bool = False, single_precision: bool = False) -> Compacted:
    """Rewrite the atlas at ``path`` compressed, in one file, its float64 cell fields rounded to
    float32 if ``single_precision``. AtlasError if cells are still to compute (unless
    ``allow_unfinished``), or if a run holds it (AtlasBusy)."""
    path = Path(path)
    if not path.exists():
        raise AtlasError(f"{path}: no such atlas")
    attrs = atlas_attrs(path)
    files = atlas_files(path)
    parts = part_files(path)
    before = sum(f.stat().st_size for f in [path] + parts if f.exists())
    with _locked([path] + parts):
        with open_h5(path) as h5:
            regime = h5["regime"]
            todo = sum(int(np.count_nonzero(regime[r] == REGIMES["not_computed"])) for r in atlas_check.regions(regime))
            cells = int(np.prod(regime.shape))
        if todo and not allow_unfinished:
            raise AtlasError(f"{path}: {todo} of {cells} cells not computed yet: finish the run first (a run "
                             "resumes it), or compact it anyway with --allow_unfinished (a later run rewrites it "
                             "uncompressed first)")
        missing = [f for f in files if not f.exists()]
        if missing:
            raise AtlasError(f"{path}: part file {missing[0]} is missing: the atlas cannot be compacted whole")
        tmp = path.with_name(f".{path.name}.compact")
        write_then_replace(path, tmp, lambda: _rewrite(path, tmp, attrs, single_precision), "write the compacted atlas")
    if parts:
        shutil.rmtree(parts[0].parent, ignore_errors=True)
        for part in parts:  # the parts' locks, left beside the directory
            with contextlib.suppress(OSError):
                part.with_name(part.name + ".lock").unlink()
    return Compacted(path=path, bytes_before=before, bytes_after=path.stat().st_size, cells=cells)


@contextlib.contextmanager
def _locked(paths: list[Path]) -> Iterator[None]:
    """Every writer's lock of ``paths`` held (AtlasBusy if a run holds one)."""
    locks = []
    try:
        for path in paths:
            lock = WriterLock(path, "rocksweep compact")
            lock.acquire()
            locks.append(lock)
        yield
    finally:
        for lock in locks:
            lock.release()


def _rewrite(source_path: Path, tmp: Path, attrs: dict[str, Any], single_precision: bool = False) -> None:
    # in a child (writer.write_then_replace); no `with` on the new file, as in writer.build_skeleton
    source = open_h5(source_path)
    h5 = h5py.File(tmp, "w", locking=False, track_order=True, libver="earliest")
    nc = h5netcdf.File(h5, "w")
    regime = source["regime"]
    grid = atlas_check.axis_names(source)
    per_cell = atlas_check.cell_variables(source)
    dims: dict[str, int] = {}
    tables = [name for name in atlas_check.TABLES if name in source]
    for name in per_cell + tables:
        for i, dim in enumerate(source[name].dims):
            label = grid[i] if i < len(grid) and name in per_cell else _dimension_name(dim)
            dims[label] = source[name].shape[i]
    nc.dimensions = dims
    for name, obj in source.items():  # coordinates and scalar coordinates, as they are
        if not isinstance(obj, h5py.Dataset) or name in per_cell or name in tables:
            continue
        if name in dims and bytes(obj.attrs.get("NAME", b"")).startswith(b"This is a netCDF dimension"):
            continue  # a dimension without a coordinate variable: made by nc.dimensions
        var_dims = (name,) if name in dims else ()
        var = nc.create_variable(name, var_dims, obj.dtype, **({"chunks": obj.chunks, **CHECKSUM} if var_dims else {}))
        var[...] = obj[...]
        _copy_attrs(obj, var)
    for name in tables:  # the failure table: the parts' one after the other (an index's is virtual)
        obj = source[name]
        var = nc.create_variable(name, tuple(_dimension_name(d) for d in obj.dims), obj.dtype,
                                 chunks=obj.chunks or (min(obj.shape[0], 256),) + tuple(obj.shape[1:]),
                                 compression="gzip", compression_opts=ZLIB_LEVEL, shuffle=True, **CHECKSUM)
        var[...] = obj[...]
        _copy_attrs(obj, var)
    for name in per_cell:
        dset = source[name]
        var_dims = tuple(grid) + tuple(_dimension_name(d) for d in list(dset.dims)[len(grid):])
        chunks = compact_chunks(dset.shape, dset.dtype.itemsize, len(grid))
        fill = None if name in ("regime", "status") else dset.fillvalue
        dtype = dset.dtype
        rounded = single_precision and dtype == np.float64
        if rounded:
            dtype, fill = np.dtype(np.float32), np.float32(fill)
        var = nc.create_variable(name, var_dims, dtype, chunks=chunks, fillvalue=fill, compression="gzip",
                                 compression_opts=ZLIB_LEVEL, shuffle=True, **CHECKSUM)
        for region in atlas_check.regions(regime):
            var[region] = dset[region].astype(dtype, copy=False)
        _copy_attrs(dset, var)
        if rounded:
            var.attrs[SINGLE_PRECISION_ATTRIBUTE] = "computed in float64, rounded to float32 by rocksweep compact"
        if name == "failure" and PARTS_ATTRIBUTE in source.attrs:  # the parts' tables are one now
            var.attrs["rocksweep_first_row"] = np.int64(0)
    for key, value in attrs.items():
        if not key.startswith("_") and not key.startswith(("rocksweep_part", PARTS_ATTRIBUTE)):
            nc.attrs[key] = value
    how = (f"shuffle + zlib level {ZLIB_LEVEL}, chunks of whole rows up to {COMPACT_CHUNK_BYTES >> 20} MiB"
           f" uncompressed") + (", float64 cell fields rounded to float32" if single_precision else "")
    nc.attrs[COMPACTED_ATTRIBUTE] = how
    if single_precision:
        nc.attrs[SINGLE_PRECISION_ATTRIBUTE] = ("the float64 cell fields were rounded to float32 by rocksweep compact "
                                                "--single_precision: no run resumes this atlas")
    history = attrs.get("history", "")
    history = history.decode() if isinstance(history, bytes) else str(history)
    nc.attrs["history"] = f"{history}{_now()} compacted: {how}\n"
    nc.close()
    h5.flush()
    h5.close()
    source.close()


def compact_chunks(shape: tuple[int, ...], itemsize: int, n_grid: int) -> tuple[int, ...]:
    """Chunks of a compacted cell variable of ``shape`` (the grid's ``n_grid`` axes, then a
    cell's own, kept whole): as much of the grid as fits in COMPACT_CHUNK_BYTES, whole along the
    last axes first (whole rows), as the run's chunks are, only larger."""
    trailing = tuple(int(n) for n in shape[n_grid:])
    budget = max(1, COMPACT_CHUNK_BYTES // max(1, itemsize * int(np.prod(trailing, dtype=np.int64))))
    grid = [1] * n_grid
    for axis in reversed(range(n_grid)):
        grid[axis] = max(1, min(int(shape[axis]), budget))
        budget //= grid[axis]
        if budget <= 1:
            break
    return tuple(grid) + trailing


def _dimension_name(dim: Any) -> str:
    try:
        return Path(dim[0].name).name
    except (IndexError, RuntimeError):
        return dim.label


def _copy_attrs(source: h5py.Dataset, var: Any) -> None:
    for key, value in source.attrs.items():
        if key not in _MANAGED:
            var.attrs[key] = value
