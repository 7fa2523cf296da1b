"""Reading an atlas: the one place readers go, whether the atlas is one file or an index over parts.

``open_atlas`` gives the atlas as an ``xarray.Dataset`` with the ``ds.regimes`` helpers; the
others read without xarray (h5py only, no kernel), for ``rocksweep status``, ``verify``, the
basins and the plots: the global attributes (``atlas_attrs``, ``text``, ``scalar``), the grid
(``dimensions``), whole variables (``read_cells``, ``read_status``), and the files an atlas is
made of (``atlas_files``: the file itself, or the index and its parts, ``rocksweep.atlas.parts``).
Every read is without HDF5 file locking, as any reader may while a run writes the atlas
(``rocksweep.atlas.writer`` explains why that is safe). An atlas in parts reads whole through
its index: the index's variables are HDF5 virtual datasets over the parts' (a part not begun yet
reads as not computed).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, Iterable, Sequence

import h5py
import numpy as np

from rocksweep.atlas import check as atlas_check
from rocksweep.atlas.files import AtlasError, open_h5, os_cause
from rocksweep.atlas.status_text import FAILURE_TABLE, FIRST_ROW_ATTRIBUTE, decode_status, status_texts
from rocksweep.regimes import REGIMES, REGIME_NAMES

STROBE_DIM = "strobe"
PARTS_ATTRIBUTE = "rocksweep_parts"   # in an index file: how many parts


class AtlasDamaged(AtlasError):
    """An atlas with cells whose bytes changed on disk (``rocksweep verify`` lists them)."""


def atlas_attrs(path: Path) -> dict[str, Any]:
    """The global attributes of the atlas at ``path``; AtlasError if it is not one."""
    try:
        with open_h5(path) as h5:
            attrs = dict(h5.attrs)
            has_regime = "regime" in h5
    except OSError as err:
        raise AtlasError(f"{path}: cannot open as an atlas: {os_cause(err)}. If it is not an atlas, write "
                         "elsewhere with --out, or move it away yourself") from None
    if "rocksweep_atlas_format" not in attrs or not has_regime:
        raise AtlasError(f"{path}: not a rocksweep atlas (no `rocksweep_atlas_format` attribute or `regime`); "
                         "write elsewhere with --out, or move it away yourself")
    return attrs


def text(value: Any) -> str:
    value = scalar(value)
    return value.decode() if isinstance(value, bytes) else str(value)


def scalar(value: Any) -> Any:
    """netCDF stores a number attribute as a 1-element array: its one value."""
    if isinstance(value, np.ndarray):
        return value.reshape(-1)[0].item() if value.size == 1 else value
    return value


def part_files(path: Path) -> list[Path]:
    """The part files of the atlas at ``path`` if it is an index over parts, else []."""
    with open_h5(Path(path)) as h5:
        if PARTS_ATTRIBUTE not in h5.attrs:
            return []
        names = json.loads(text(h5.attrs["rocksweep_part_files"]))
    return [Path(path).parent / name for name in names]


def atlas_files(path: Path) -> list[Path]:
    """The files that hold the cells of the atlas at ``path``: its parts, or the file itself."""
    return part_files(path) or [Path(path)]


def dimensions(path: Path) -> list[tuple[str, int]]:
    """The grid axes of the atlas at ``path`` and their sizes, in order."""
    with open_h5(Path(path)) as h5:
        names = atlas_check.axis_names(h5)
        return [(name, int(h5[name].size)) for name in names]


def read_cells(path: Path, names: Iterable[str]) -> dict[str, np.ndarray]:
    """The whole-grid arrays of the cell variables ``names`` of the atlas at ``path`` that it has
    (a name it lacks is left out)."""
    out = {}
    with open_h5(Path(path)) as h5:
        for name in names:
            if name in h5:
                out[name] = np.asarray(h5[name][...])
    return out


def read_status(path: Path) -> np.ndarray:
    """Every cell's status text, in the grid's shape: remade from the record (the status code and,
    for an early stop, its fields; a failed cell's message from the failure table), or, in an atlas
    of format 2, the text stored per cell."""
    from rocksweep.status import STATUS_FIELDS

    with open_h5(Path(path)) as h5:
        if "status" in h5:   # atlas format 2: a UTF-8 char array
            raw = np.asarray(h5["status"][...])
            rows = np.ascontiguousarray(raw).view(f"S{raw.shape[-1]}").reshape(raw.shape[:-1])
            return np.vectorize(lambda b: b.decode("utf-8", errors="replace"), otypes=[object])(rows)
        shape = h5["regime"].shape
        columns = {name: np.asarray(h5[name][...]).reshape(-1) for name in ("regime",) + STATUS_FIELDS if name in h5}
        failure = np.asarray(h5["failure"][...]).reshape(-1)
        table = decode_status(np.asarray(h5[FAILURE_TABLE][...]))
        first_row = int(scalar(h5["failure"].attrs.get(FIRST_ROW_ATTRIBUTE, 0)))
        if isinstance(h5["failure"], h5py.Dataset) and h5["failure"].is_virtual:
            first_row = 0   # an index: its table holds every part's rows
    return np.array(status_texts(columns, table, failure, first_row), dtype=object).reshape(shape)


def same_values(a: Path, b: Path, ignore: Sequence[str] = ("cpu_seconds",)) -> list[str]:
    """The variables in which two atlases differ (NaN equal to NaN), each with how many values;
    [] when they hold the same cells. ``ignore``: measurements such as ``cpu_seconds``. The failed
    cells' messages are compared as texts (``status``): their rows in the failure table follow the
    order in which the failures were written."""
    differences = []
    texts_a, texts_b = read_status(Path(a)), read_status(Path(b))
    if texts_a.shape != texts_b.shape or not (texts_a == texts_b).all():
        differences.append("status: " + (f"shapes {texts_a.shape} and {texts_b.shape}" if texts_a.shape != texts_b.shape
                                         else f"{int(np.count_nonzero(texts_a != texts_b))} value(s) differ"))
    ignore = tuple(ignore) + ("failure", "failure_message", "failure_row", "message_length")
    with open_h5(Path(a)) as fa, open_h5(Path(b)) as fb:
        names_a = {n for n, o in fa.items() if isinstance(o, h5py.Dataset)}
        names_b = {n for n, o in fb.items() if isinstance(o, h5py.Dataset)}
        for name in sorted(names_a ^ names_b):
            differences.append(f"{name}: only in {a if name in names_a else b}")
        for name in sorted(names_a & names_b):
            if name in ignore:
                continue
            x, y = np.asarray(fa[name][...]), np.asarray(fb[name][...])
            if x.shape != y.shape:
                differences.append(f"{name}: shapes {x.shape} and {y.shape}")
                continue
            equal = (x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind == "f" else x == y
            if not np.all(equal):
                differences.append(f"{name}: {int(np.count_nonzero(~equal))} value(s) differ")
    return differences


def open_atlas(path: str | Path) -> Any:
    """The atlas at ``path`` as an ``xarray.Dataset`` (lazily loaded; ``regime`` stays int8).

    ``ds.regimes`` holds the helpers: ``ds.regimes.mask("chaotic", "quasi_periodic")``,
    ``ds.regimes.select("periodic")`` (the dataset where the regime is one of those),
    ``ds.regimes.names()`` (regime names per cell), ``ds.regimes.counts()``,
    ``ds.regimes.fractions()`` (over computed cells).
    """
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise AtlasError(f"{path}: no such atlas")
    atlas_attrs(path)
    check_regime(path)
    _register_accessor()
    return xr.open_dataset(path, engine="h5netcdf")


def check_regime(path: Path) -> None:
    """AtlasDamaged if a chunk of ``regime`` or of a coordinate fails its checksum, or a regime
    code is outside the flag table: such cells are not read back as results (the other variables'
    chunks are checked by HDF5 as they are read). A read that races a write of the same chunk can
    see it half-written: a second read decides."""
    for attempt in range(2):
        problems, damaged, lines = 0, 0, []
        for one in [path] + part_files(path):   # an atlas in parts: each part's own chunks
            if not one.exists():
                continue                        # a part not begun yet: its cells read as not computed
            with open_h5(one) as h5:
                atlas_check.require_filters(h5, one)   # every variable: a codec not here is not damage
                if isinstance(h5["regime"], h5py.Dataset) and h5["regime"].is_virtual:
                    continue
                small = ("regime", STROBE_DIM) + atlas_check.axis_names(h5)
                report = atlas_check.scan(h5, one, only=small)
            problems += len(report.problems)
            damaged += report.damaged
            lines += report.describe(limit=2)
        if not problems:
            return
        if attempt == 0:
            time.sleep(0.5)
    raise AtlasDamaged(f"{path} is damaged, {damaged} cell(s) and {problems} place(s) in all: "
                       f"{'; '.join(lines[:2])}. `rocksweep verify {path}` lists them, running the "
                       "atlas's job again recomputes them")


def regime_mask(ds: Any, *names: str) -> Any:
    """Boolean DataArray: cells whose regime is one of ``names`` (ValueError names an unknown one)."""
    from rocksweep.regimes import regime_code

    if not names:
        raise ValueError("give at least one regime name; known: " + ", ".join(REGIMES))
    codes = [regime_code(name) for name in names]
    return ds["regime"].isin(codes)


_ACCESSOR_REGISTERED = False


def _unmasked(values: Any, integer: bool) -> np.ndarray:
    """Values as stored, flat: xarray reads the fill (-1) of an ``integer`` variable as NaN, in floats."""
    values = np.asarray(values).reshape(-1)
    if integer and values.dtype.kind == "f":
        return np.where(np.isnan(values), -1, values).astype(np.int64)
    return values


def _register_accessor() -> None:
    global _ACCESSOR_REGISTERED
    if _ACCESSOR_REGISTERED:
        return
    import xarray as xr

    @xr.register_dataset_accessor("regimes")
    class RegimeAccessor:
        """Selections of an atlas by regime name."""

        def __init__(self, ds: xr.Dataset) -> None:
            self._ds = ds

        def mask(self, *names: str) -> xr.DataArray:
            return regime_mask(self._ds, *names)

        def select(self, *names: str) -> xr.Dataset:
            return self._ds.where(regime_mask(self._ds, *names))

        def names(self) -> xr.DataArray:
            lookup = np.array([REGIME_NAMES.get(code, "unknown") for code in range(256)], dtype=object)
            return xr.apply_ufunc(lambda codes: lookup[codes.astype(np.intp) % 256], self._ds["regime"])

        def counts(self) -> dict[str, int]:
            codes = np.asarray(self._ds["regime"].values).ravel().astype(np.intp)
            known = np.isin(codes, sorted(REGIME_NAMES))
            tally = np.bincount(codes[known], minlength=max(REGIME_NAMES) + 1)
            counts = {REGIME_NAMES[c]: int(tally[c]) for c in sorted(REGIME_NAMES)}
            if not known.all():  # never dropped: a code outside the table is damage, and counted
                counts["unknown"] = int(np.count_nonzero(~known))
            return counts

        def fractions(self) -> dict[str, float]:
            counts = self.counts()
            done = sum(n for name, n in counts.items() if name != "not_computed")
            return {name: (n / done if done else math.nan) for name, n in counts.items()
                    if name not in ("not_computed", "unknown")}

        def status(self) -> xr.DataArray:
            """Every cell's status text (how its integration ended, or why it failed), remade from
            its record as ``read_status`` does; an atlas of format 2 has it as ``status``."""
            from rocksweep.status import STATUS_FIELDS

            ds = self._ds
            if FAILURE_TABLE not in ds:   # atlas format 2: a text per cell
                return ds["status"]
            integer = ("regime", "status_code", "period", "newton_steps", "floquet_first")
            columns = {name: _unmasked(ds[name].values, name in integer) for name in ("regime",) + STATUS_FIELDS
                       if name in ds}
            table = [t.decode("utf-8", errors="replace") if isinstance(t, bytes) else str(t)
                     for t in np.asarray(ds[FAILURE_TABLE].values).reshape(-1)]
            first_row = int(scalar(ds["failure"].attrs.get("rocksweep_first_row", 0)))
            texts = np.array(status_texts(columns, table, _unmasked(ds["failure"].values, True), first_row),
                             dtype=object).reshape(ds["regime"].shape)
            return xr.DataArray(texts, dims=ds["regime"].dims, coords=ds["regime"].coords, name="status")

        def outcomes(self) -> xr.DataArray:
            """Regime names with overturned and invalid cells told apart by how they ended
            (``rocksweep.analysis.falls.OUTCOMES``: lay flat, lost contact while falling, lifted off ...)."""
            from rocksweep.analysis.falls import outcome_names

            return xr.DataArray(outcome_names(self._ds), dims=self._ds["regime"].dims,
                                coords=self._ds["regime"].coords, name="outcome")

        def outcome_fractions(self) -> dict[str, float]:
            """Fractions of the computed cells by outcome (``outcomes``), largest first."""
            names = self.outcomes().values.ravel()
            names = names[names != "not_computed"]
            values, counts = np.unique(names.astype(str), return_counts=True)
            order = np.argsort(-counts, kind="stable")
            return {str(values[i]): float(counts[i] / names.size) for i in order}

        def overturning_spectrum(self, along: str = "A_h", criterion: str = "fall") -> xr.Dataset:
            """The smallest ``along`` that overturns the block, per value of the other axis
            (``rocksweep.analysis.falls.overturning_spectrum``)."""
            from rocksweep.analysis.falls import overturning_spectrum

            return overturning_spectrum(self._ds, along, criterion)

    _ACCESSOR_REGISTERED = True
