"""Damage in an atlas: found chunk by chunk, reported cell by cell, repaired by recomputing.

Every chunk of every variable carries HDF5's Fletcher-32 checksum (written by
``rocksweep.atlas.writer``); a chunk whose bytes changed on disk does not read back, HDF5 refuses it
("filter returned failure during read"). ``scan`` reads every chunk once and records the cells
that a refused chunk covers, and the cells whose regime code is not in the flag table (a file
written by another tool, or an atlas of format 1, which has no checksums). ``rebuild`` makes a
new skeleton of the same job, copies every chunk that reads back, leaves the damaged cells
``not_computed`` and renames the new file into place, so that the next run computes exactly
those cells again. The damaged file is never written to: a partial write to a chunk that does
not read back would fail the same way.

Attributes and scalar coordinates have no checksum (HDF5 metadata of the netCDF-4 layout does
not carry one); the job's text and fingerprint are there to compare against.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping

import h5py
import numpy as np

from rocksweep.atlas.errors import AtlasError
from rocksweep.regimes import REGIMES, REGIME_NAMES

# Datasets that are neither per cell nor rewritten from the job: the failure table of atlas format 3
# (``rocksweep.atlas.writer``), whose rows the failed cells' ``failure`` name.
TABLES = ("failure_message",)
# HDF5 filters that an atlas may meet (written by another tool, e.g. ``nccopy -F`` or h5py with
# ``hdf5plugin``) and that HDF5 itself does not have: by their registered id
PLUGIN_FILTERS = {307: "bzip2", 32001: "blosc", 32004: "lz4", 32008: "bitshuffle", 32013: "zfp", 32015: "zstd",
                  32017: "sz", 32018: "fcidecomp", 32024: "sz3", 32026: "blosc2", 32028: "sperr", 32033: "htj2k"}


@dataclass
class Damage:
    """One problem: a variable, the cells it touches (one slice per grid axis), why, how many."""

    variable: str
    region: tuple[slice, ...]
    reason: str
    cells: int


@dataclass
class Report:
    """What ``scan`` found in the atlas at ``path``."""

    path: Path
    axes: tuple[str, ...]
    shape: tuple[int, ...]
    checksummed: bool
    problems: list[Damage] = field(default_factory=list)
    mask: np.ndarray | None = None   # damaged cells, True where damaged (None: none)

    @property
    def damaged(self) -> int:
        return 0 if self.mask is None else int(np.count_nonzero(self.mask))

    def add(self, variable: str, region: tuple[slice, ...], reason: str, where: np.ndarray | None = None) -> None:
        """Cells ``region`` damaged (or those of it where ``where`` is True); an empty ``region``
        is a variable that is not per cell (a coordinate: rewritten from the job, no cell lost)."""
        if not region:
            self.problems.append(Damage(variable, (), reason, 0))
            return
        if self.mask is None:
            self.mask = np.zeros(self.shape, dtype=bool)
        if where is None:
            self.mask[region] = True
            self.problems.append(Damage(variable, region, reason, int(np.prod([s.stop - s.start for s in region]))))
            return
        self.mask[region] |= where
        cells = np.argwhere(where)
        if len(cells) > 20:  # name the block, not every cell
            self.problems.append(Damage(variable, region, reason, len(cells)))
            return
        for cell in cells:
            single = tuple(slice(s.start + int(i), s.start + int(i) + 1) for s, i in zip(region, cell))
            self.problems.append(Damage(variable, single, reason, 1))

    def describe(self, coordinates: Mapping[str, np.ndarray] | None = None, limit: int = 20) -> list[str]:
        """One line per problem (at most ``limit``), cells named by their grid values."""
        lines = []
        for damage in self.problems[:limit]:
            if not damage.region and damage.variable in TABLES:
                lines.append(f"{damage.variable}: {damage.reason} (the failed cells whose message is there are "
                             "computed again)")
                continue
            if not damage.region:
                lines.append(f"{damage.variable}: {damage.reason} (not per cell: rewritten from the job)")
                continue
            where = ", ".join(_span(name, s, (coordinates or {}).get(name)) for name, s in zip(self.axes, damage.region))
            lines.append(f"{damage.variable}: {damage.cells} cell(s) at {where}: {damage.reason}")
        if len(self.problems) > limit:
            lines.append(f"... and {len(self.problems) - limit} more")
        return lines


def _span(name: str, s: slice, values: np.ndarray | None) -> str:
    if values is None or values.size < s.stop:
        return f"{name}[{s.start}]" if s.stop == s.start + 1 else f"{name}[{s.start}:{s.stop}]"
    if s.stop == s.start + 1:
        return f"{name} = {values[s.start]:.12g}"
    return f"{name} = {values[s.start]:.12g} .. {values[s.stop - 1]:.12g}"


def regions(dset: h5py.Dataset) -> Iterator[tuple[slice, ...]]:
    """The chunks of ``dset`` as index tuples (row blocks of about a MiB if it is contiguous)."""
    if dset.chunks is not None:
        yield from dset.iter_chunks()
        return
    rows = max(1, (1 << 20) // max(1, dset.dtype.itemsize * int(np.prod(dset.shape[1:], dtype=np.int64))))
    for start in range(0, dset.shape[0], rows):
        yield (slice(start, min(start + rows, dset.shape[0])),) + tuple(slice(0, n) for n in dset.shape[1:])


def axis_names(h5: h5py.File) -> tuple[str, ...]:
    """The grid axes of an atlas, in order: the dimensions of ``regime``."""
    names = []
    for dim in h5["regime"].dims:
        try:
            names.append(dim[0].name.lstrip("/"))
        except (IndexError, RuntimeError):
            names.append(dim.label or f"axis{len(names)}")
    return tuple(names)


def cell_variables(h5: h5py.File) -> list[str]:
    """Datasets with one value (or one row of values) per cell: their leading shape is the grid's."""
    shape = h5["regime"].shape
    return [name for name, obj in h5.items()
            if isinstance(obj, h5py.Dataset) and obj.ndim >= len(shape) and obj.shape[:len(shape)] == shape
            and name not in TABLES]


def scan(h5: h5py.File, path: Path, only: tuple[str, ...] | None = None) -> Report:
    """Read every chunk of every cell variable (or of those in ``only``) of the open atlas ``h5``.
    AtlasError if a variable's codec is not in this HDF5 (its chunks are not damaged: unreadable here)."""
    require_filters(h5, path, only)
    regime = h5["regime"]
    shape = tuple(regime.shape)
    report = Report(path=path, axes=axis_names(h5), shape=shape, checksummed=regime.fletcher32)
    codes = np.asarray(regime.attrs.get("flag_values", sorted(REGIME_NAMES)), dtype=np.int64)
    n_axes = len(shape)
    per_cell = cell_variables(h5)
    others = [name for name, obj in h5.items() if isinstance(obj, h5py.Dataset) and obj.chunks is not None
              and name not in per_cell]
    for name in per_cell + others:
        if only is not None and name not in only:
            continue
        dset = h5[name]
        for region in regions(dset):
            cells = region[:n_axes] if name in per_cell else ()
            try:
                block = dset[region]
            except OSError as err:
                if name in TABLES:
                    _table_damage(h5, report, name, region[0], _reason(err))
                else:
                    report.add(name, cells, _reason(err))
                continue
            if name == "regime":
                bad = ~np.isin(block, codes)
                if bad.any():
                    values = sorted({int(v) for v in block[bad]})[:5]
                    report.add(name, cells, f"regime code(s) {values} outside the flag table", where=bad)
    return report


def require_filters(h5: h5py.File, path: Path, only: tuple[str, ...] | None = None) -> None:
    """AtlasError naming the first variable (of ``only``, or any) compressed with an HDF5 filter
    that this process cannot decode, and how to read it: HDF5 would refuse every chunk of it, and
    ``scan`` would take them for damage (and a run recompute them)."""
    for name, obj in h5.items():
        if not isinstance(obj, h5py.Dataset) or obj.chunks is None or (only is not None and name not in only):
            continue
        plist = obj.id.get_create_plist()
        for i in range(plist.get_nfilters()):
            code = plist.get_filter(i)[0]
            if not h5py.h5z.filter_avail(code):
                codec = PLUGIN_FILTERS.get(code, "unknown")
                raise AtlasError(f"{path}: `{name}` is compressed with the HDF5 filter {codec} (id {code}), which this "
                                 "HDF5 cannot decode: `pip install hdf5plugin` and `import hdf5plugin` before opening "
                                 "it (or set HDF5_PLUGIN_PATH to its plugins folder), or read it with netCDF4-python "
                                 "(whose wheels, 1.7.6 checked, decode zstd, bzip2 and blosc)")


def _table_damage(h5: h5py.File, report: Report, name: str, rows: slice, reason: str) -> None:
    """Rows ``rows`` of the failure table do not read back: the failed cells whose message is in
    them are damaged (computed again by a repair); the table's chunk is rewritten empty."""
    first = int(np.asarray(h5["failure"].attrs.get("rocksweep_first_row", 0)).reshape(-1)[0])
    report.problems.append(Damage(name, (), f"{reason}, rows {rows.start}..{rows.stop - 1}", 0))
    for region in regions(h5["failure"]):
        try:
            row = np.asarray(h5["failure"][region]) - first
        except OSError:
            continue  # the cells of that chunk are damaged already
        where = (row >= rows.start) & (row < rows.stop)
        if where.any():
            report.add("failure", region, f"its message is in damaged rows of {name}", where=where)


def _reason(err: OSError) -> str:
    text = str(err)
    if "filter returned failure" in text:
        return "checksum mismatch (the chunk's bytes changed on disk)"
    return f"unreadable ({text.splitlines()[0][:120]})"


def coordinates(h5: h5py.File, axes: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The grid values of each axis that still reads back."""
    out = {}
    for name in axes:
        try:
            out[name] = np.asarray(h5[name][...])
        except (OSError, KeyError):
            pass
    return out


def copy_sound_chunks(old: h5py.File, new: h5py.File, mask: np.ndarray | None,
                      keep: tuple[str, ...] = ("rocksweep_atlas_format",)) -> None:
    """Copy every chunk of ``old`` that reads back into ``new`` (a fresh skeleton of the same job),
    then mark the cells of ``mask`` ``not_computed``, so that a run computes them again."""
    for name in cell_variables(new) + [t for t in TABLES if t in new]:
        if name not in old or old[name].shape != new[name].shape or old[name].dtype != new[name].dtype:
            continue
        source, target = old[name], new[name]
        for region in regions(target):
            try:
                block = source[region]
            except OSError:
                continue
            target[region] = block
    if mask is not None:
        regime = new["regime"]
        for region in regions(regime):
            bad = mask[region]
            if bad.any():
                block = regime[region]
                block[bad] = REGIMES["not_computed"]
                regime[region] = block
    for key, value in old.attrs.items():
        # the netCDF library's own (_NCProperties) and those in ``keep`` stay the new file's
        if not key.startswith("_") and key not in keep:
            new.attrs[key] = value


def summary_line(report: Report) -> str:
    if not report.problems:
        return f"{report.path}: no damage found in {int(np.prod(report.shape))} cells" + (
            "" if report.checksummed else " (regime codes only: this atlas has no checksums)")
    return (f"{report.path}: {report.damaged} damaged cell(s), {len(report.problems)} damaged chunk(s) or "
            "code(s); running its job again recomputes them")
