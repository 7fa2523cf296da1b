"""What the chunk checksums cost: skeleton, the master's writes, a full read and a verify, for the
atlas of a 500 x 500 job (250 000 cells, 55 MB), in three layouts: contiguous without checksums
(atlas format 1), chunked without, chunked with Fletcher-32 (format 2, the default).

    python benchmarks/atlas_checksum_cost.py [--cells-per-axis 500] [--repeat 3]

Prints one line per layout (best of ``--repeat`` interleaved runs; the skeleton in wall seconds,
as a forked child writes it, the rest in the master's CPU seconds) and writes
benchmarks/results/atlas_checksum_cost.json.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from rocksweep.atlas import writer as atlas
from rocksweep.atlas import check as atlas_check
from rocksweep.atlas.writer import AtlasWriter, CellResults
from rocksweep.jobspec import parse_job

JOB = """
schema_version = 1
name = "checksum-cost"
[block]
psi = 0.25
[parameters]
Omega = 15.708
e = 0.9
[grid]
A_h = {{ start = 1.0, stop = 2.0, num = {n} }}
A_v = {{ start = 0.0, stop = 1.0, num = {n} }}
"""
BATCH = 8192  # cells per write, as the master's MAX_PENDING_CELLS
ROW_SEGMENT = 64  # cells per chunk of work, as MAX_CHUNK


def batches(job, fields):
    n0, n1 = job.shape
    cells = [(i, c) for i in range(n0) for c in range(0, n1, ROW_SEGMENT)]
    batch, size = [], 0
    for i, c in cells:
        cols = np.arange(c, min(c + ROW_SEGMENT, n1))
        columns = {name: np.full(cols.size, 2 if name == "regime" else 1, dtype=np.dtype(dtype) if dtype != "bool" else "i1")
                   for name, (dtype, _, _) in fields.items()}
        columns["cpu_seconds"] = np.full(cols.size, 0.01)
        batch.append(CellResults(lead=(i,), cols=cols, columns=columns, status=["done"] * cols.size))
        size += cols.size
        if size >= BATCH:
            yield batch
            batch, size = [], 0
    if batch:
        yield batch


def measure(layout: str, job, fields, workdir: Path) -> dict[str, float]:
    saved = atlas.CHECKSUM, atlas.chunk_shape
    if layout != "chunked+fletcher32":
        atlas.CHECKSUM = {}
    if layout == "contiguous":
        atlas.chunk_shape = lambda shape, cell_bytes: None
    try:
        path = workdir / f"{layout}.nc"
        start = time.perf_counter()
        writer = AtlasWriter.open(path, job, fields, restart=True)
        skeleton = time.perf_counter() - start
        work = list(batches(job, fields))
        start = time.process_time()  # CPU time: the machine is shared, wall time swings with its load
        for batch in work:
            writer.write(batch)
        write = time.process_time() - start
        writer.close()
        start = time.process_time()
        with h5py.File(path, "r") as h5:
            for name in atlas_check.cell_variables(h5):
                h5[name][...]
        read = time.process_time() - start
        start = time.process_time()
        with h5py.File(path, "r") as h5:
            report = atlas_check.scan(h5, path)
        verify = time.process_time() - start
        assert not report.problems
        return {"skeleton": skeleton, "write": write, "read": read, "verify": verify,
                "bytes": path.stat().st_size, "writes": len(work)}
    finally:
        atlas.CHECKSUM, atlas.chunk_shape = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--cells-per-axis", type=int, default=500)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from rocksweep.sweep.engine import record_fields

    job = parse_job(JOB.format(n=args.cells_per_axis))
    fields = record_fields()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        layouts = ("contiguous", "chunked", "chunked+fletcher32")
        runs: dict[str, list[dict[str, float]]] = {layout: [] for layout in layouts}
        for _ in range(args.repeat):  # interleaved, so that a change of the machine's load hits all alike
            for layout in layouts:
                runs[layout].append(measure(layout, job, fields, Path(tmp)))
        for layout in layouts:
            best = {key: min(run[key] for run in runs[layout]) for key in runs[layout][0]}
            results[layout] = best
            print(f"{layout:20s} skeleton {best['skeleton']:.3f} s  {best['writes']} writes {best['write']:.3f} s "
                  f"({1e3 * best['write'] / best['writes']:.2f} ms each)  read {best['read']:.3f} s  "
                  f"verify {best['verify']:.3f} s  {best['bytes'] / 1e6:.1f} MB")
    out = Path(__file__).resolve().parent / "results" / "atlas_checksum_cost.json"
    out.write_text(json.dumps({"cells": job.n_cells, "repeat": args.repeat, "results": results}, indent=2) + "\n")
    print(out)


if __name__ == "__main__":
    main()
