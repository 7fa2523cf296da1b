#!/usr/bin/env python
"""What a compacted atlas would weigh if its float64 fields kept only the bits their own error
leaves meaningful: a measurement for the format decision of issue #21's 50-bytes target, not a
feature (``rocksweep compact`` keeps every bit; ``--single_precision`` keeps 24).

Each float64 cell field of an atlas is rounded to ``k`` mantissa bits (round to nearest: a relative
change of at most 2^-(k+1)), then written as ``rocksweep compact`` writes a variable (shuffle, zlib at
its level, its chunks), and the bytes a cell are summed over the fields, for k from 52 (the stored values) down.
Beside each k, the fields' own error as ``benchmarks/field_precision.py`` measured it (the median
relative difference of each field between rtol 1e-10 and 1e-13 over its 80 cells): a rounding
below a field's own error removes bits that are integration noise, one above it removes
information. The other variables are counted as compacted today.

    python benchmarks/mantissa_rounding.py [ATLAS ...] [--out DIR]

ATLAS defaults to the e = 0.912 atlas of REPRODUCTION.md (``python scripts/reproduce.py figures
--only atlas_ah_av_e0912`` writes it). Prints a table and writes benchmarks/results/mantissa_rounding.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep.atlas.compact import ZLIB_LEVEL, compact_chunks  # noqa: E402

DEFAULT = ROOT / "out" / "repro" / "atlas_ah_av_e0912.nc"
RESULTS = ROOT / "benchmarks" / "results"
BITS = (52, 48, 46, 44, 42, 40, 36, 23)
MANTISSA = 52


def rounded(values: np.ndarray, keep: int) -> np.ndarray:
    """``values`` (float64) rounded to nearest at ``keep`` mantissa bits; NaN and inf unchanged."""
    if keep >= MANTISSA:
        return values
    bits = values.view(np.uint64).copy()
    drop = np.uint64(MANTISSA - keep)
    half, mask = np.uint64(1) << (drop - np.uint64(1)), ~((np.uint64(1) << drop) - np.uint64(1))
    finite = np.isfinite(values)
    bits[finite] = (bits[finite] + half) & mask
    return bits.view(np.float64)


def compacted_bytes(values: np.ndarray, chunks: tuple[int, ...] | None, scratch: Path) -> int:
    """The bytes of ``values`` written as the compaction writes a variable."""
    with h5py.File(scratch, "w") as h5:
        h5.create_dataset("x", data=values, chunks=chunks or True, compression="gzip",
                          compression_opts=ZLIB_LEVEL, shuffle=True, fletcher32=True)
    with h5py.File(scratch, "r") as h5:
        return int(h5["x"].id.get_storage_size())


def measure(path: Path, own_errors: dict[str, float]) -> dict:
    with h5py.File(path, "r") as h5:
        shape = h5["regime"].shape
        cells = int(np.prod(shape))
        names = [n for n in h5 if isinstance(h5[n], h5py.Dataset) and h5[n].shape == shape]
        floats = [n for n in names if h5[n].dtype == np.float64]
        others = [n for n in names if n not in floats]
        data = {n: np.ascontiguousarray(h5[n][...]) for n in names}
        chunks = {n: compact_chunks(shape, h5[n].dtype.itemsize, len(shape)) for n in names}
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / "x.h5"
        rest = sum(compacted_bytes(data[n], chunks[n], scratch) for n in others) / cells
        rows = []
        for keep in BITS:
            per_field = {n: compacted_bytes(rounded(data[n], keep), chunks[n], scratch) / cells for n in floats}
            rows.append(dict(bits=keep, largest_change=2.0 ** -(keep + 1) if keep < MANTISSA else 0.0,
                             float64_fields=sum(per_field.values()), total=rest + sum(per_field.values()),
                             per_field=per_field,
                             fields_whose_own_error_is_smaller=sorted(
                                 n for n in floats if n in own_errors and keep < MANTISSA
                                 and own_errors[n] < 2.0 ** -(keep + 1))))
    return dict(atlas=str(path), cells=cells, float64_fields=floats, other_variables_bytes=rest, rows=rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    parser.add_argument("atlases", nargs="*", type=Path, default=[DEFAULT])
    parser.add_argument("--out", type=Path, default=RESULTS, help="the folder of the results file")
    args = parser.parse_args(argv)
    precision = json.loads((RESULTS / "field_precision.json").read_text())["fields"]
    own = {n: float(v["median"]) for n, v in precision.items() if v["cells"]}   # 0: the same at both rtols
    out = dict(own_error_median=own, atlases=[])
    for path in args.atlases:
        if not path.exists():
            raise SystemExit(f"mantissa_rounding.py: no atlas at {path}: `python scripts/reproduce.py figures "
                             "--only atlas_ah_av_e0912` writes the default one")
        result = measure(path, own)
        out["atlases"].append(result)
        print(f"\n{path} ({result['cells']} cells; the other variables {result['other_variables_bytes']:.1f} "
              "bytes a cell as compacted)\n")
        print("| mantissa bits kept | largest relative change | float64 fields (B a cell) | atlas (B a cell) "
              "| fields whose own error (median) is below the change |")
        print("| --- | --- | --- | --- | --- |")
        for row in result["rows"]:
            below = ", ".join(row["fields_whose_own_error_is_smaller"]) or "none"
            print(f"| {row['bits']} | {row['largest_change']:.1e} | {row['float64_fields']:.1f} | {row['total']:.1f} "
                  f"| {below} |")
    print("\nown error of each float64 field (median relative difference, rtol 1e-10 against 1e-13, "
          "benchmarks/results/field_precision.json): "
          + ", ".join(f"{n} {v:.1e}" for n, v in sorted(own.items(), key=lambda item: item[1])))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "mantissa_rounding.json").write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out / 'mantissa_rounding.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
