"""Which lossless codec and which chunks make a compacted atlas smallest: bytes a cell by variable,
the time to compact and to read back (as ratios to ``rocksweep compact``'s zlib 4 + shuffle with the
run's chunks), every value checked bit for bit after the round trip.

    python benchmarks/compact_codecs.py                      # the disk atlas (80 x 60 real cells) and out/repro's
    python benchmarks/compact_codecs.py --atlas A.nc [B.nc]  # these finished atlases instead (never written to)
    python benchmarks/compact_codecs.py --quick              # a 10 x 8 disk atlas, few codecs
    python benchmarks/compact_codecs.py --compact_only ...   # step 1 only (``rocksweep compact`` as it is now)

The disk atlas is ``benchmarks/master_ceiling.py``'s (``--only disk``): its job is run serially
here first (a few minutes). The real atlases of REPRODUCTION.md (``out/repro/atlas_ah_av_e0912.nc``,
``..._e1.nc``, ``atlas_ah_omega.nc``, made by ``rocksweep run jobs/...``) are measured too where
they exist. For each atlas:

1. ``rocksweep compact`` as this checkout has it ("today" in the output), on a copy: bytes a cell of
   each cell variable, and of the file (the log of record, ``compact_codecs.log``, was made before
   ``compact`` moved to zlib 6 in whole rows: its "today" is zlib 4 in the run's chunks);
2. every candidate (the codecs of HDF5 and of ``hdf5plugin``, with the run's chunks and with
   chunks of whole rows up to 1 MiB): each cell variable written with h5py, Fletcher-32 on, and read
   back whole in a fresh file handle; the seconds of both divided by those of zlib 4 with the run's
   chunks measured just before it (interleaved, so that the load of the machine cancels); the
   values compared bit for bit (NaN payloads included) — a candidate that changes a bit is an error;
3. what the redundancies of the values would save if the format dropped them (measured, not
   built): ``floquet_2`` where it is the exact conjugate of ``floquet_1``, and ``t_stopped`` as a
   whole number of forcing periods.

Written to ``benchmarks/results/compact_codecs[_quick].json``; the printed lines are the ``.log``.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
REPRO = [ROOT / "out" / "repro" / name for name in ("atlas_ah_av_e0912.nc", "atlas_ah_av_e1.nc", "atlas_ah_omega.nc")]
MIB = 1 << 20


def rows_chunks(dset: h5py.Dataset, limit: int = MIB) -> tuple[int, ...]:
    """Whole rows of the first grid axis, as many as fit in ``limit`` bytes (uncompressed)."""
    row_bytes = dset.dtype.itemsize * int(np.prod(dset.shape[1:], dtype=np.int64))
    return (max(1, min(dset.shape[0], limit // max(1, row_bytes))),) + tuple(dset.shape[1:])


def run_chunks(dset: h5py.Dataset) -> tuple[int, ...]:
    return tuple(dset.chunks)


def candidates(quick: bool) -> list[tuple[str, Callable[[], dict], Callable[[h5py.Dataset], tuple]]]:
    """(label, the h5py filter keywords, the chunks): zlib first (the baseline is zlib 4, run's chunks)."""
    zlib = lambda level: (lambda: {"compression": "gzip", "compression_opts": level, "shuffle": True})  # noqa: E731
    rows: list[tuple[str, Callable[[], dict], Callable]] = []
    for level in (4, 6, 9):
        rows.append((f"zlib {level} + shuffle, run's chunks", zlib(level), run_chunks))
        rows.append((f"zlib {level} + shuffle, rows <= 1 MiB", zlib(level), rows_chunks))
    try:
        import hdf5plugin as p
    except ImportError:
        print("hdf5plugin is not installed: zlib only", flush=True)
        return rows
    plugin = [
        ("zstd 3 + shuffle", lambda: {"shuffle": True, **p.Zstd(clevel=3)}),
        ("zstd 9 + shuffle", lambda: {"shuffle": True, **p.Zstd(clevel=9)}),
        ("zstd 19 + shuffle", lambda: {"shuffle": True, **p.Zstd(clevel=19)}),
        ("zstd 22 + shuffle", lambda: {"shuffle": True, **p.Zstd(clevel=22)}),
        ("bzip2 9 + shuffle", lambda: {"shuffle": True, **p.BZip2(blocksize=9)}),
        ("blosc zstd 9 + byte shuffle", lambda: dict(p.Blosc(cname="zstd", clevel=9, shuffle=p.Blosc.SHUFFLE))),
        ("blosc zstd 9 + bit shuffle", lambda: dict(p.Blosc(cname="zstd", clevel=9, shuffle=p.Blosc.BITSHUFFLE))),
        ("blosc lz4hc 9 + byte shuffle", lambda: dict(p.Blosc(cname="lz4hc", clevel=9, shuffle=p.Blosc.SHUFFLE))),
        ("blosc2 zstd 9 + byte shuffle", lambda: dict(p.Blosc2(cname="zstd", clevel=9, filters=p.Blosc2.SHUFFLE))),
        ("blosc2 zstd 9 + bit shuffle", lambda: dict(p.Blosc2(cname="zstd", clevel=9, filters=p.Blosc2.BITSHUFFLE))),
        ("blosc2 lz4hc 9 + byte shuffle", lambda: dict(p.Blosc2(cname="lz4hc", clevel=9, filters=p.Blosc2.SHUFFLE))),
        ("bitshuffle + lz4", lambda: dict(p.Bitshuffle(cname="lz4"))),
        ("bitshuffle + zstd 9", lambda: dict(p.Bitshuffle(cname="zstd", clevel=9))),
    ]
    if quick:
        plugin = [plugin[1], plugin[2], plugin[4], plugin[5], plugin[12]]
    for label, filters in plugin:
        rows.append((f"{label}, run's chunks", filters, run_chunks))
        rows.append((f"{label}, rows <= 1 MiB", filters, rows_chunks))
    return rows


def bit_identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def write_and_read(source: h5py.File, names: list[str], cells: int, filters: dict, chunks: Callable,
                   target: Path) -> dict[str, Any]:
    """The cell variables of ``source`` written to ``target`` with ``filters`` and ``chunks``, then
    read back whole from a fresh handle: bytes a cell by variable, seconds, bit-identical or not."""
    data = {name: source[name][...] for name in names}
    started = time.perf_counter()
    with h5py.File(target, "w", locking=False) as h5:
        for name in names:
            h5.create_dataset(name, data=data[name], chunks=chunks(source[name]), fletcher32=True, **filters)
    write_seconds = time.perf_counter() - started
    started = time.perf_counter()
    with h5py.File(target, "r", locking=False) as h5:
        back = {name: h5[name][...] for name in names}
    read_seconds = time.perf_counter() - started
    with h5py.File(target, "r", locking=False) as h5:
        by_variable = {name: h5[name].id.get_storage_size() / cells for name in names}
    wrong = [name for name in names if not bit_identical(data[name], back[name])]
    target.unlink()
    return {"by_variable": by_variable, "bytes_per_cell": sum(by_variable.values()), "write_seconds": write_seconds,
            "read_seconds": read_seconds, "changed": wrong}


def todays_compact(path: Path, work: Path, single_precision: bool = False) -> dict[str, Any]:
    """``rocksweep compact`` (its default, or ``--single_precision``) on a copy of ``path``: bytes a
    cell by cell variable and of the file."""
    from rocksweep.atlas import check as atlas_check
    from rocksweep.atlas.compact import compact

    copy = work / f"compact_{path.name}"
    shutil.copyfile(path, copy)
    started = time.perf_counter()
    done = compact(copy, single_precision=single_precision)
    seconds = time.perf_counter() - started
    with h5py.File(copy, "r", locking=False) as h5:
        names = atlas_check.cell_variables(h5)
        by_variable = {name: h5[name].id.get_storage_size() / done.cells for name in names}
        how = h5.attrs.get("rocksweep_compacted", b"")
    copy.unlink()
    return {"cells": done.cells, "file_bytes_per_cell": done.bytes_after / done.cells,
            "before_bytes_per_cell": done.bytes_before / done.cells, "by_variable": by_variable,
            "bytes_per_cell": sum(by_variable.values()), "seconds": seconds,
            "how": how.decode() if isinstance(how, bytes) else str(how)}


def redundancies(source: h5py.File, names: list[str], cells: int, work: Path, filters: dict, chunks: Callable) -> dict:
    """What dropping two exact redundancies would save, with ``filters``: bytes a cell of the
    fields as stored, and as they would be stored without the redundant values (NaN where
    ``floquet_2`` = conj(``floquet_1``) to the bit, plus a 1-byte flag; ``t_stopped`` as an int32
    count of forcing periods where it is one to 1e-9 relative)."""
    out: dict[str, Any] = {}
    if all(n in names for n in ("floquet_1_re", "floquet_1_im", "floquet_2_re", "floquet_2_im")):
        f1r, f1i, f2r, f2i = (source[n][...] for n in ("floquet_1_re", "floquet_1_im", "floquet_2_re", "floquet_2_im"))
        conj = (f2r == f1r) & (f2i == -f1i) & np.isfinite(f1r) & (f1i != 0)
        periodic = np.isfinite(f1r)
        like, flag = source["floquet_2_re"], source["regime"]   # float64 and int8 chunks
        stored = size_of({"floquet_2_re": (f2r, like), "floquet_2_im": (f2i, like)}, cells, work, filters, chunks)
        dropped = size_of({"floquet_2_re": (np.where(conj, np.nan, f2r), like),
                           "floquet_2_im": (np.where(conj, np.nan, f2i), like),
                           "floquet_conjugate": (conj.astype(np.int8), flag)}, cells, work, filters, chunks)
        out["floquet_2_conjugate"] = {"cells_with_multipliers": int(periodic.sum()), "conjugate_cells": int(conj.sum()),
                                      "stored_bytes_per_cell": stored, "without_bytes_per_cell": dropped,
                                      "saves_bytes_per_cell": stored - dropped}
    if "t_stopped" in names and "Omega" in source:
        t = source["t_stopped"][...]
        omega = np.broadcast_to(np.asarray(source["Omega"][...], dtype=float), t.shape) if source["Omega"].ndim == 0 \
            else omega_on_grid(source, t.shape)
        periods = t * omega / (2 * np.pi)
        whole = np.isfinite(t) & (np.abs(periods - np.round(periods)) <= 1e-9 * np.maximum(1.0, np.abs(periods)))
        count = np.where(whole, np.round(np.where(np.isfinite(periods), periods, 0)), -1).astype(np.int32)
        like, count_like = source["t_stopped"], source["n_impacts"]   # float64 and int32 chunks
        stored = size_of({"t_stopped": (t, like)}, cells, work, filters, chunks)
        dropped = size_of({"t_stopped_periods": (count, count_like), "t_stopped": (np.where(whole, np.nan, t), like)},
                          cells, work, filters, chunks)
        out["t_stopped_periods"] = {"finite_cells": int(np.isfinite(t).sum()), "whole_periods_cells": int(whole.sum()),
                                    "stored_bytes_per_cell": stored, "without_bytes_per_cell": dropped,
                                    "saves_bytes_per_cell": stored - dropped}
    return out


def omega_on_grid(source: h5py.File, shape: tuple[int, ...]) -> np.ndarray:
    """Omega at every cell where it is a grid axis."""
    from rocksweep.atlas import check as atlas_check

    axes = atlas_check.axis_names(source)
    values = source["Omega"][...]
    where = [1] * len(shape)
    where[axes.index("Omega")] = -1
    return np.broadcast_to(values.reshape(where), shape)


def size_of(arrays: dict[str, tuple[np.ndarray, h5py.Dataset]], cells: int, work: Path, filters: dict,
            chunks: Callable) -> float:
    """Bytes a cell of ``arrays``, each chunked as the atlas variable of its dtype given beside it."""
    target = work / "redundancy.h5"
    with h5py.File(target, "w", locking=False) as h5:
        total = 0
        for name, (values, like) in arrays.items():
            dset = h5.create_dataset(name, data=values, chunks=chunks(like), fletcher32=True, **filters)
            total += dset.id.get_storage_size()
    target.unlink()
    return total / cells


def make_disk_atlas(work: Path, quick: bool) -> Path:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from master_ceiling import REAL_JOB

    n_ah, n_av = (10, 8) if quick else (80, 60)
    job = work / "disk.toml"
    job.write_text(REAL_JOB.format(n_ah=n_ah, n_av=n_av))
    out = work / "disk.nc"
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "rocksweep", "run", str(job), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    print(f"disk atlas: {n_ah} x {n_av} real cells run in {time.perf_counter() - started:.0f} s", flush=True)
    return out


def measure(path: Path, work: Path, quick: bool, subset: bool) -> dict[str, Any]:
    from rocksweep.atlas import check as atlas_check

    today = todays_compact(path, work)
    cells = today["cells"]
    print(f"\n== {path} ({cells} cells): rocksweep compact today ({today['how']}): "
          f"{today['bytes_per_cell']:.2f} B a cell of cell variables, {today['file_bytes_per_cell']:.2f} B a cell "
          f"with the file's metadata ({today['before_bytes_per_cell']:.1f} before)", flush=True)
    rows = []
    with h5py.File(path, "r", locking=False) as source:
        names = atlas_check.cell_variables(source)
        chosen = candidates(quick)
        if subset:  # the larger atlases: the zlib rows and the best of each family on the disk atlas
            chosen = [c for c in chosen if c[0].startswith(("zlib", "zstd 19", "zstd 9 ", "blosc2 zstd 9 + byte",
                                                            "bzip2"))]
        for label, filters, chunks in chosen:
            base = write_and_read(source, names, cells, candidates(True)[0][1](), run_chunks, work / "base.h5")
            row = write_and_read(source, names, cells, filters(), chunks, work / "candidate.h5")
            if row["changed"] or base["changed"]:
                raise AssertionError(f"{path}: {label} changed the values of {row['changed'] or base['changed']}")
            row.update(label=label, write_ratio=row["write_seconds"] / base["write_seconds"],
                       read_ratio=row["read_seconds"] / base["read_seconds"],
                       against_zlib4=row["bytes_per_cell"] / base["bytes_per_cell"])
            rows.append(row)
            print(f"  {label:45s} {row['bytes_per_cell']:6.2f} B a cell ({row['against_zlib4']:.3f} of zlib 4), "
                  f"compact x{row['write_ratio']:.2f}, read x{row['read_ratio']:.2f}; bit-identical", flush=True)
        best = min(rows, key=lambda r: r["bytes_per_cell"])
        label = best["label"]
        filters, chunks = next((f, c) for lab, f, c in candidates(quick) if lab == label)
        saved = {"with zlib 4, run's chunks": redundancies(source, names, cells, work, candidates(True)[0][1](),
                                                            run_chunks),
                 f"with {label}": redundancies(source, names, cells, work, filters(), chunks)}
    zlib4 = next(r for r in rows if r["label"] == "zlib 4 + shuffle, run's chunks")
    print(f"  by variable, B a cell: during the run / rocksweep compact today / {label}", flush=True)
    with h5py.File(path, "r", locking=False) as source:
        running = {name: source[name].id.get_storage_size() / cells for name in names}
    for name in sorted(names, key=lambda n: -today["by_variable"][n]):
        print(f"    {name:18s} {running[name]:6.2f} {today['by_variable'][name]:6.2f} {best['by_variable'][name]:6.2f}")
    print(f"    {'total':18s} {sum(running.values()):6.2f} {today['bytes_per_cell']:6.2f} {best['bytes_per_cell']:6.2f}")
    for how, found in saved.items():
        for name, r in found.items():
            print(f"  not stored, {how}: {name}: {r['stored_bytes_per_cell']:.2f} -> {r['without_bytes_per_cell']:.2f} "
                  f"B a cell (saves {r['saves_bytes_per_cell']:.2f}; "
                  + (f"{r['conjugate_cells']} of {r['cells_with_multipliers']} cells with multipliers conjugate)"
                     if "conjugate_cells" in r else
                     f"{r['whole_periods_cells']} of {r['finite_cells']} finite values whole periods)"), flush=True)
    return {"path": str(path), "cells": cells, "running_by_variable": running, "today": today, "candidates": rows,
            "best": label, "zlib4_check": zlib4["bytes_per_cell"], "redundancies": saved}


def compact_only(path: Path, work: Path) -> dict[str, Any]:
    """Step 1 alone: ``rocksweep compact`` as it is in this checkout, by variable."""
    today = todays_compact(path, work)
    with h5py.File(path, "r", locking=False) as source:
        running = {name: source[name].id.get_storage_size() / today["cells"] for name in today["by_variable"]}
    print(f"\n== {path} ({today['cells']} cells): rocksweep compact ({today['how']}): {today['bytes_per_cell']:.2f} B "
          f"a cell of cell variables, {today['file_bytes_per_cell']:.2f} B a cell with the file's metadata "
          f"({today['before_bytes_per_cell']:.1f} before), in {today['seconds']:.2f} s", flush=True)
    single = todays_compact(path, work, single_precision=True)
    print(f"   compact --single_precision: {single['bytes_per_cell']:.2f} B a cell of cell variables, "
          f"{single['file_bytes_per_cell']:.2f} B with the metadata", flush=True)
    print("   by variable, B a cell: during the run -> compacted, --single_precision", flush=True)
    for name in sorted(running, key=lambda n: -today["by_variable"][n]):
        print(f"    {name:18s} {running[name]:6.2f} -> {today['by_variable'][name]:6.2f}, "
              f"{single['by_variable'][name]:6.2f}")
    return {"path": str(path), "cells": today["cells"], "running_by_variable": running, "today": today,
            "single_precision": single}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--atlas", nargs="+", type=Path, help="finished atlases to measure (default: the disk atlas "
                        "and out/repro's)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--compact_only", action="store_true", help="only `rocksweep compact` as the checkout has it")
    args = parser.parse_args()
    try:
        import hdf5plugin
        plugin = hdf5plugin.version
    except ImportError:   # zlib alone then (pip install -e '.[bench]' brings it)
        plugin = None
    out: dict[str, Any] = {"hdf5plugin": plugin, "h5py": h5py.__version__,
                           "hdf5": h5py.version.hdf5_version, "atlases": []}
    with tempfile.TemporaryDirectory(prefix="compact_codecs_") as tmp:
        work = Path(tmp)
        paths = args.atlas or [make_disk_atlas(work, args.quick)] + ([] if args.quick else
                                                                      [p for p in REPRO if p.exists()])
        for i, path in enumerate(paths):
            out["atlases"].append(compact_only(path, work) if args.compact_only else
                                  measure(path, work, args.quick, subset=i > 1))
    RESULTS.mkdir(exist_ok=True)
    target = RESULTS / f"compact_codecs{'_quick' if args.quick else ''}{'_compact_only' if args.compact_only else ''}.json"
    target.write_text(json.dumps(out, indent=2) + "\n")
    print(f"\nwritten: {target}")


if __name__ == "__main__":
    main()
