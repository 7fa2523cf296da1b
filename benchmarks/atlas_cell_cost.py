"""What an atlas cell costs in the sweep, in two revisions side by side: CPU per cell, interleaved.

    python benchmarks/atlas_cell_cost.py BASE [--job JOB.toml] [--rounds 5] [--out DIR]

Every cell of ``--job`` (default jobs/early_stop_check.toml, the paper-standard window with the
early stop) is computed as a sweep's worker computes it (``rocksweep.sweep.engine.evaluate_chunk``
on the whole grid, one process, one core), in the tree of git revision BASE and in the working
tree (laid out as ``compare_revisions.py`` does), a child process per tree and round, the trees
alternating round by round so that load from other work falls on both alike. Each child computes
the grid once to warm up (numba's cache, the strobe times), then once timed; a cell's cost is the
sweep's own ``cpu_seconds`` of it, the fastest over the rounds.

Printed and written (``atlas_cell_cost_JOB.json``, JOB the job file's stem): per kind of cell (stopped early on a periodic orbit
or at rest, the others) the median CPU per cell in each tree and the median over cells of the
ratio head / base; the whole grid's CPU; and whether the two trees wrote the same atlas (every
record field and status, cell by cell, to the bit). And where an early-stopped cell's CPU goes:
a last pass times each cell alone with the kernel's calls timed (``loop.simulate_cell`` wrapped:
numba's dispatch counts as the kernel's), so that a cell's CPU splits into its kernel calls and
the rest (validation, the run's set-up, Newton's and the classifier's Python, the record).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

CHILD = r"""
import json, sys
import numpy as np
from rocksweep.jobspec import load_job
from rocksweep.sweep.engine import CellRecipe, evaluate_chunk, load_kernel
job = load_job(sys.argv[1])
recipe = CellRecipe.from_job(job)
load_kernel()
cells = np.arange(job.n_cells)
evaluate_chunk(recipe, cells)           # warm up
out = evaluate_chunk(recipe, cells)
columns = {name: [None if isinstance(v, float) and v != v else v for v in column.tolist()]
           for name, column in out.columns.items()}
status = [text.encode()[:128].decode("utf-8", "ignore") for text in out.status_text()]  # atlas format 2 kept 128 bytes
dtypes = {name: str(column.dtype) for name, column in out.columns.items()}
# once more, with the kernel's calls timed: the CPU of each cell's kernel calls (numba's dispatch
# included) and their count, cell by cell
import time
from rocksweep.kernel import loop
kernel_cpu = np.zeros(job.n_cells); calls = np.zeros(job.n_cells, dtype=int); current = [0]
original = loop.simulate_cell
def timed(*args):
    start = time.process_time()
    try:
        return original(*args)
    finally:
        kernel_cpu[current[0]] += time.process_time() - start
        calls[current[0]] += 1
loop.simulate_cell = timed
whole = np.zeros(job.n_cells)
for cell in cells:
    current[0] = int(cell)
    whole[cell] = evaluate_chunk(recipe, np.array([cell])).columns["cpu_seconds"][0]
loop.simulate_cell = original
clock = min(__import__("timeit").repeat(time.process_time, number=1000, repeat=5)) / 1000
print(json.dumps(dict(columns=columns, dtypes=dtypes, status=status, kernel_cpu=kernel_cpu.tolist(), kernel_calls=calls.tolist(),
                      timed_cpu=whole.tolist(), clock_seconds=clock)))
"""


def in_tree(tree: Path, job: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", CHILD, str(job)], capture_output=True, text=True, env=env,
                          cwd=tempfile.gettempdir(), check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _same_column(base: list, head: list, head_dtype: str) -> bool:
    """The two trees' values of a field alike at the head's stored precision (a field the head
    stores as float32 is compared after rounding the base's float64 values to it)."""
    as_array = lambda values: np.array([np.nan if v is None else v for v in values], dtype=head_dtype)
    return bool(np.array_equal(as_array(base), as_array(head), equal_nan=np.dtype(head_dtype).kind == "f"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--job", type=Path, default=ROOT / "jobs" / "early_stop_check.toml")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    from compare_revisions import _tree

    job = args.job.resolve()
    runs: dict[str, list[dict]] = {"base": [], "head": []}
    trees = {"base": _tree(args.base), "head": ROOT}
    for _ in range(args.rounds):
        for which, tree in trees.items():
            runs[which].append(in_tree(tree, job))
    cpu = {which: np.min([r["columns"]["cpu_seconds"] for r in rounds], axis=0) for which, rounds in runs.items()}
    first = {which: rounds[0] for which, rounds in runs.items()}
    same = first["base"]["status"] == first["head"]["status"] and all(
        _same_column(first["base"]["columns"][name], first["head"]["columns"][name], first["head"]["dtypes"][name])
        for name in first["base"]["columns"] if name != "cpu_seconds" and name in first["head"]["columns"])
    stopped = np.array([t is not None for t in first["head"]["columns"]["t_stopped"]])
    report: dict = {"base": args.base, "job": str(args.job), "rounds": args.rounds, "cells": int(stopped.size),
                    "same_atlas": same, "kinds": {}}
    print(f"{args.job.name}: {stopped.size} cells, CPU per cell as the sweep measures it (fastest of "
          f"{args.rounds} interleaved rounds); head = working tree, base = {args.base}")
    for kind, mask in (("stopped early", stopped), ("the others", ~stopped), ("all cells", np.ones_like(stopped))):
        if not mask.any():
            continue
        base_ms, head_ms = 1e3 * cpu["base"][mask], 1e3 * cpu["head"][mask]
        ratio = statistics.median((head_ms / base_ms).tolist())
        row = dict(cells=int(mask.sum()), base_median_ms=float(np.median(base_ms)),
                   head_median_ms=float(np.median(head_ms)), base_total_s=float(base_ms.sum() / 1e3),
                   head_total_s=float(head_ms.sum() / 1e3), median_ratio=ratio,
                   total_ratio=float(head_ms.sum() / base_ms.sum()))
        report["kinds"][kind] = row
        print(f"  {kind:>13}: {row['cells']:4d} cells, median {row['base_median_ms']:.3f} ms -> "
              f"{row['head_median_ms']:.3f} ms (median ratio {ratio:.3f}); total {row['base_total_s']:.3f} s -> "
              f"{row['head_total_s']:.3f} s ({row['total_ratio']:.3f})")
    print(f"  the same atlas (every field but cpu_seconds, and every status): {'yes' if same else 'NO'}")
    # where an early-stopped cell's CPU goes, in each tree: its kernel calls and the rest (from the
    # pass with the kernel's calls timed; each timed call also pays one reading of the CPU clock,
    # taken off the rest)
    report["split"] = {}
    for which, rounds in runs.items():
        kernel = np.min([r["kernel_cpu"] for r in rounds], axis=0)[stopped]
        calls = np.array(rounds[0]["kernel_calls"])[stopped]
        timed = np.min([r["timed_cpu"] for r in rounds], axis=0)[stopped]
        clock = min(r["clock_seconds"] for r in rounds)
        rest = timed - kernel - calls * clock
        row = dict(kernel_calls_per_cell=float(np.mean(calls)), kernel_median_ms=float(np.median(kernel) * 1e3),
                   rest_median_ms=float(np.median(rest) * 1e3), rest_per_call_us=float(np.median(rest / calls) * 1e6),
                   clock_us=clock * 1e6)
        report["split"][which] = row
        print(f"  early-stopped cells, {which}: {row['kernel_calls_per_cell']:.1f} kernel calls a cell, kernel "
              f"{row['kernel_median_ms']:.3f} ms, the rest {row['rest_median_ms']:.3f} ms a cell (median; "
              f"{row['rest_per_call_us']:.0f} us per kernel call)")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"atlas_cell_cost_{args.job.stem}.json"
    path.write_text(json.dumps(report, indent=1) + "\n")
    print(f"written: {path}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
