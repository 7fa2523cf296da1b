"""The MPI master's ceiling: how many cells a second one master absorbs, and what that means at scale.

    python benchmarks/master_ceiling.py                 # every section (about 15 min on 2 shared cores)
    python benchmarks/master_ceiling.py --quick         # small grids, for a smoke run
    python benchmarks/master_ceiling.py --only chunks ranks   # some sections
    python benchmarks/master_ceiling.py --model-from benchmarks/results/master_ceiling.json   # the model again
    python benchmarks/master_ceiling.py --only ranks --ranks-chunk 16384   # the ranks section at a fixed chunk size
    python benchmarks/master_ceiling.py --split-from A.json B.json   # the ranks rows of results files split together
    python benchmarks/master_ceiling.py --only ranks --base TREE ... # the ranks section against other trees, interleaved
    python benchmarks/master_ceiling.py --only axes --base TREE ...  # the same for the two grid shapes

The real ``rocksweep.sweep.engine.run`` (master loop, its MPI transport, ``AtlasWriter``) runs under
``mpiexec`` with fake workers passed through its ``evaluate=`` hook: ``instant_chunk`` returns a
result precomputed once per worker (no simulation), so that all the time measured is the
master's; ``sleeping_chunk`` sleeps a cell's cost per cell, for the correctness run at many ranks.
The machine has 2 cores shared with other work, so the rates are lower bounds and the ratios
between rows of one run are what to read.

Sections (each in fresh processes):
- ``chunks``: cells/s and master CPU per cell (all its threads, MPI polling included) by chunk size, 3 ranks;
- ``serial``: the master's own work (writer, loop) without MPI, one rank;
- ``ranks``: the same at the automatic chunk size on 3, 9, 17 and 33 ranks (oversubscribed), two
  rounds interleaved, the master's CPU split into its main thread's (``RunSummary.master_thread_cpu_seconds``:
  the loop, the batching, the writer and, since ``rocksweep.sweep.transport``, the MPI sends and
  receives) and the rest of its process (before it, mpi4py.futures' executor thread: MPI sends,
  receives, pickles and polling); with ``--base TREE`` each run again in another source tree
  (e.g. main's), right after this tree's, and the two compared run by run;
- ``crowding``: a control for ``ranks`` on an oversubscribed machine: the master without MPI beside
  0, 8, 16 and 32 processes that sleep as idle workers do, so that the growth of its CPU a cell with
  the crowding of the cores alone is measured;
- ``job``: the peak RSS a process takes to parse the job (every rank does), with its fingerprint and
  its atlas's frame (the master), and the bytes of the job's attributes, a plane's and one axis
  10^4, 10^6 and 10^7 long (with ``--base``, each again in the other trees);
- ``profile``: where the master's CPU goes by thread, ``perf record`` of the master rank on 3 and 9
  ranks (and in the ``--base`` trees): each thread's share, its share in ``sched_yield``, its top symbols;
- ``transport``: the same on 3 and 17 ranks by mpi4py.futures' transport settings (out-of-band
  pickle, polling backoff), interleaved: a section of the engine before ``rocksweep.sweep.transport``
  (with it, these settings change nothing: run it with ``--base`` of such a tree to see them);
- ``reply``: a reply's pickle and unpickle per cell, as sent and as one structured array (one process);
- ``axes``: the same for a 10^2-long and a 10^6-long axis, and the bytes of one task (with ``--base``,
  each run again in the other trees and compared, two rounds);
- ``writes``: the writer alone (one process): a batch written block by block (as before one
  selection a batch), as one selection against a flat memory space, and from the batch's box, by
  grid shape, chunk size and gaps;
- ``memory``: the master's peak RSS at 10^6 and 10^7 cells, and at 10^7 cells on a 10^6 x 10 grid (with
  ``--base``, that one again in the other trees);
- ``groups``: one run on 9 and 33 ranks split into 1, 2 and 4 groups of ranks (``--ranks_per_group``);
- ``correct``: 33 ranks in 4 groups with sleeping workers, the atlas compared with a serial run's;
- ``candidates``: reading an atlas in parts through its index, through xarray's combine, as one file;
- ``disk``: bytes a cell on disk of an atlas of real cells, during a run and after ``rocksweep compact``;
- ``model``: the efficiency at 10^3, 10^4 and 10^5 ranks for 2.3 ms and 46 ms cells and 10^8 cells,
  from the costs measured in the other sections (see ``model``).

Results are printed and written to ``benchmarks/results/master_ceiling[_quick].json``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
ROOT = HERE.parent

JOB = """\
schema_version = 1
name = "master_ceiling"
[block]
psi = 0.245
[parameters]
Omega = 15.708
{parameters}[grid]
{grid}
[sweep]
{chunk}flush_seconds = 2.0
max_cells = 1000000000
"""

# The cells of the atlas, the cell costs and the rank counts the model is asked about
MODEL_CELLS = 10 ** 8
MODEL_CELL_SECONDS = (2.3e-3, 46e-3)
MODEL_RANKS = (10 ** 3, 10 ** 4, 10 ** 5)
GROUP_SIZES = (32, 64, 128, 256, 512, 1024)   # ranks a group, for the best one the model finds

_PRECOMPUTED: dict[int, object] = {}


def instant_chunk(recipe, cells):
    """A fake worker: the result of a chunk of ``len(cells)`` cells, built once per chunk length on
    this worker and handed back with the chunk's indices (no simulation, no per-cell work)."""
    from dataclasses import replace

    from rocksweep.regimes import REGIMES
    from rocksweep.status import STATUS_FINISHED
    from rocksweep.sweep.engine import empty_results

    n = len(cells)
    template = _PRECOMPUTED.get(n)
    if template is None:
        template = empty_results(recipe, cells)
        template.columns["regime"][:] = REGIMES["undecided"]
        template.columns["cpu_seconds"][:] = 0.0
        template.columns["status_code"][:] = STATUS_FINISHED
        _PRECOMPUTED[n] = template
    return replace(template, cols=np.asarray(cells, dtype=np.int64))


SLEEP_SECONDS = 2e-3


def sleeping_chunk(recipe, cells):
    """A fake worker whose cells take SLEEP_SECONDS each (a sleep, so that 33 ranks share 2 cores),
    with values that depend on the cell's grid values, so that a misplaced cell is seen."""
    from rocksweep.regimes import REGIMES
    from rocksweep.status import STATUS_FINISHED
    from rocksweep.sweep.engine import empty_results

    out = empty_results(recipe, cells)
    time.sleep(SLEEP_SECONDS * len(cells))
    kwargs = [recipe.kwargs(recipe.index(c)) for c in cells]
    out.columns["regime"][:] = [REGIMES["periodic"] if k["A_h"] < 0.5 else REGIMES["chaotic"] for k in kwargs]
    if "period" in out.columns:
        out.columns["period"][:] = [1 + int(10 * k["A_h"]) for k in kwargs]
    out.columns["cpu_seconds"][:] = SLEEP_SECONDS
    out.columns["status_code"][:] = STATUS_FINISHED
    return out


FAKES = {"instant": instant_chunk, "sleeping": sleeping_chunk}


def child_run(job_path: str, out: str, result: str, fake: str, extra: list[str]) -> None:
    """One sweep in this process (under mpiexec: one rank); the master (of each group) writes its summary."""
    from rocksweep.jobspec import load_job
    from rocksweep.sweep import engine as sweep

    job = load_job(job_path)
    options = json.loads(extra[0]) if extra else {}
    writes = count_blocks()
    split = time_split()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MPI is initialised already
    summary = sweep.run(job, out=out, restart=True, progress=False, evaluate=FAKES[fake], yes=True, **options)
    if summary is None:
        return
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    record = {
        "cells": summary.cells_computed, "chunks": summary.chunks, "chunk_size": summary.chunk_size,
        "ranks": summary.ranks, "workers": summary.workers, "wall_seconds": summary.wall_seconds,
        "loop_seconds": summary.loop_seconds, "master_cpu_seconds": summary.master_cpu_seconds,
        "master_cpu_per_cell": summary.master_cpu_seconds / max(1, summary.cells_computed),
        "master_thread_cpu_seconds": summary.master_thread_cpu_seconds,
        "cells_per_second_loop": summary.cells_computed / summary.loop_seconds if summary.loop_seconds else math.nan,
        "task_bytes": getattr(summary, "task_bytes", None), "peak_rss_mib": peak, "rss_before_run_mib": before,
        "groups": len(summary.groups) or 1, "batches": writes["batches"], "blocks": writes["blocks"],
        "write_cpu_seconds": split["write"], "transport_cpu_seconds": split["transport"],
        "group_masters": [{"cells": g.cells_computed, "loop_seconds": g.loop_seconds,
                           "master_cpu_seconds": g.master_cpu_seconds,
                           "master_thread_cpu_seconds": g.master_thread_cpu_seconds} for g in summary.groups],
    }
    rank = int(os.environ.get("PMI_RANK", "0"))
    Path(f"{result}.{rank}").write_text(json.dumps(record))


def count_blocks() -> dict:
    """Count the batches the writer writes in this process and the rectangular blocks it cuts
    them into (each block one HDF5 write a variable), by wrapping ``rocksweep.atlas.writer._pack``:
    a counter in the benchmark, nothing in the engine."""
    from rocksweep.atlas import writer

    counts = {"batches": 0, "blocks": 0}
    pack = writer._pack

    def counted(shape, results):
        packed = pack(shape, results)   # (pieces, batch[, flat cells]): the pieces first in every version
        if packed[0]:
            counts["batches"] += 1
            counts["blocks"] += len(packed[0])
        return packed

    writer._pack = counted
    return counts


def time_split() -> dict:
    """The thread CPU (``time.thread_time``) of this process's master in the writer
    (``AtlasWriter.write``: batching, HDF5, flushes) and in its transport (each step of
    ``transport.Master.map``: receives, unpacking, sends), by wrapping them: a counter in the
    benchmark, nothing in the engine. The rest of the main thread's CPU is the engine's loop."""
    from rocksweep.atlas.writer import AtlasWriter

    split = {"write": 0.0, "transport": 0.0}
    write = AtlasWriter.write

    def timed_write(self, results):
        started = time.thread_time()
        try:
            return write(self, results)
        finally:
            split["write"] += time.thread_time() - started

    AtlasWriter.write = timed_write
    try:
        from rocksweep.sweep import transport
    except ImportError:   # a tree before the point-to-point master
        return split
    master_map = transport.Master.map

    def timed_map(self, cells, sizer):
        steps = master_map(self, cells, sizer)
        while True:
            started = time.thread_time()
            try:
                result = next(steps)
            except StopIteration:
                return
            finally:
                split["transport"] += time.thread_time() - started
            yield result

    transport.Master.map = timed_map
    return split


def child_command(ranks: int, job: Path, out: Path, result: Path, fake: str, options: dict | None,
                  environment: dict | None, tree: Path | None) -> tuple[list[str], dict]:
    """The command and environment of one run (see ``launch``)."""
    script = Path(__file__).resolve() if tree is None else Path(tree).resolve() / "benchmarks" / Path(__file__).name
    command = [sys.executable, str(script), "--child-run", str(job), str(out), str(result), fake]
    if options:
        command.append(json.dumps(options))
    if ranks > 1:
        mpiexec = shutil.which("mpiexec") or str(Path(sys.executable).parent / "mpiexec")
        command = [mpiexec, "-n", str(ranks), sys.executable, "-m", "mpi4py"] + command[1:]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    env.update(environment or {})
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(tree).resolve())] + [p for p in [env.get("PYTHONPATH")] if p])
    return command, env


def launch(ranks: int, job: Path, out: Path, result: Path, fake: str = "instant", options: dict | None = None,
           timeout: float = 3600, environment: dict | None = None, tree: Path | None = None) -> dict:
    """Run the job on ``ranks`` ranks; the record of the (first) master, with every master's in
    ``masters``. ``tree``: another source tree of rocksweep (e.g. main's), whose own copy of this
    script and package run instead (through PYTHONPATH), for a comparison interleaved with this one."""
    for old in result.parent.glob(result.name + ".*"):
        old.unlink()
    command, env = child_command(ranks, job, out, result, fake, options, environment, tree)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-4000:]}")
    masters = [json.loads(p.read_text()) for p in sorted(result.parent.glob(result.name + ".*"))]
    record = dict(masters[0])
    record["masters"] = masters
    record["command_wall_seconds"] = wall
    # all masters together: cells over the longest loop, CPU per cell over all cells
    cells = sum(m["cells"] for m in masters)
    record["cells_all_groups"] = cells
    record["cells_per_second_all_groups"] = cells / max(m["loop_seconds"] for m in masters)
    record["master_cpu_per_cell_all_groups"] = sum(m["master_cpu_seconds"] for m in masters) / max(1, cells)
    # the masters' main threads (their own work), and the rest of their processes (the MPI transport)
    record["main_thread_cpu_per_cell_all_groups"] = sum(m["master_thread_cpu_seconds"] for m in masters) / max(1, cells)
    record["other_threads_cpu_per_cell_all_groups"] = (record["master_cpu_per_cell_all_groups"]
                                                       - record["main_thread_cpu_per_cell_all_groups"])
    # the other threads' CPU over the loop's wall time: the share of a core the executor's polling takes
    record["other_threads_cpu_per_loop_second"] = sum(
        m["master_cpu_seconds"] - m["master_thread_cpu_seconds"] for m in masters) / max(m["loop_seconds"] for m in masters)
    return record


def write_job(work: Path, name: str, grid: str, chunk_size: int | None = None) -> Path:
    path = work / f"{name}.toml"
    chunk = f"chunk_size = {chunk_size}\n" if chunk_size else ""
    parameters = "" if "A_v" in grid else "A_v = 0.0\n"
    path.write_text(JOB.format(grid=grid, chunk=chunk, parameters=parameters))
    return path


def grid_2d(n_ah: int, n_av: int) -> str:
    return (f"A_h = {{ start = 0.0, stop = 1.0, num = {n_ah} }}\n"
            f"A_v = {{ start = 0.0, stop = 2.0, num = {n_av} }}")


def grid_1d(n: int) -> str:
    return f"A_h = {{ start = 0.0, stop = 1.0, num = {n} }}"


def show(label: str, r: dict) -> None:
    print(f"{label}: {r['cells_all_groups']} cells, chunk {r['chunk_size']}, {r['ranks']} ranks: "
          f"{r['cells_per_second_all_groups']:.0f} cells/s, master CPU {r['master_cpu_per_cell_all_groups'] * 1e6:.2f} "
          f"us/cell, task {r['task_bytes']} B, peak RSS {r['peak_rss_mib']:.0f} MiB", flush=True)


def section_chunks(work: Path, quick: bool) -> list[dict]:
    rows = []
    for chunk in (16, 64, 256, 1024, 4096):
        cells = min(20_000 if quick else 400_000, chunk * (200 if quick else 2000))
        n_ah = max(1, cells // 100)
        job = write_job(work, f"chunks{chunk}", grid_2d(n_ah, 100), chunk)
        r = launch(3, job, work / "chunks.nc", work / "chunks.json")
        r["chunk"] = chunk
        show(f"chunk {chunk}", r)
        rows.append(r)
    return rows


def section_serial(work: Path, quick: bool) -> dict:
    """The master's own work without MPI: one rank, the fake worker called in the master's
    process (its cost, a copy of a template, is included), the same writer and loop."""
    cells = 20_000 if quick else 1_000_000
    job = write_job(work, "serial", grid_2d(cells // 100, 100))
    r = launch(1, job, work / "serial.nc", work / "serial.json")
    show("1 rank (no MPI)", r)
    show_threads(r)
    return r


RANK_COUNTS = (3, 9, 17, 33)

# An idle worker of ``rocksweep.sweep.transport.serve`` as a process without MPI (or numpy): it sleeps
# with the same backoff (POLL_MIN_SECONDS doubling to POLL_MAX_SECONDS, given as arguments) and starts again from the shortest
# sleep every ``period`` seconds, as a fake instant worker does each time a task reaches it.
IDLE_WORKER = """
import sys, time
period, shortest, longest = (float(a) for a in sys.argv[1:4])
while True:
    start, pause = time.monotonic(), shortest
    while time.monotonic() - start < period:
        time.sleep(pause)
        pause = min(longest, 2 * pause)
"""
IDLE_PERIOD = 0.1    # seconds between a fake worker's tasks at 33 ranks (~300 chunks over 1-3 s on 32 workers)


def section_crowding(work: Path, quick: bool) -> list[dict]:
    """A control for the ranks section on this machine: the master without MPI (``serial``'s run,
    400 000 cells as in ``ranks``) beside 0, 8, 16 and 32 processes that do what an idle worker of
    an oversubscribed run does (``IDLE_WORKER``), interleaved over two rounds. Its CPU a cell rises
    with them only by the crowding of the two cores (caches, switches), since its work is the
    same: the part of the ranks section's growth that is the machine's, not the master's."""
    from rocksweep.sweep.transport import POLL_MAX_SECONDS, POLL_MIN_SECONDS

    rows = []
    cells = 20_000 if quick else 400_000
    job = write_job(work, "crowding", grid_2d(cells // 100, 100))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    for round_ in range(1 if quick else 2):
        for idle in (0, 8, 16, 32):
            others = [subprocess.Popen([sys.executable, "-c", IDLE_WORKER, str(IDLE_PERIOD), str(POLL_MIN_SECONDS),
                                        str(POLL_MAX_SECONDS)], env=env) for _ in range(idle)]
            try:
                time.sleep(0.5 if idle else 0.0)   # the idle workers started
                r = launch(1, job, work / "crowding.nc", work / "crowding.json")
            finally:
                for other in others:
                    other.kill()
                for other in others:
                    other.wait()
            r.update(round=round_, idle_processes=idle)
            show(f"round {round_}, no MPI beside {idle} idle worker processes", r)
            rows.append(r)
    for round_ in sorted({r["round"] for r in rows}):
        mine = [r for r in rows if r["round"] == round_]
        low = min(r["master_cpu_per_cell_all_groups"] for r in mine)
        print(f"round {round_}: master CPU a cell, largest over smallest across 0-32 idle processes: "
              f"{max(r['master_cpu_per_cell_all_groups'] for r in mine) / low:.2f}", flush=True)
    return rows


def section_ranks(work: Path, quick: bool, chunk_size: int | None = None, bases: list[Path] = ()) -> list[dict]:
    """The automatic chunk size (or ``chunk_size``) on RANK_COUNTS ranks, the rank counts
    interleaved over two rounds (one if quick) so that the machine's load falls on all alike; each
    row's master CPU split into its main thread's and the rest of its process's (``show_threads``).
    With ``bases`` (other source trees), each row is run in each of them too, right after this
    one's: its rows carry ``"tree"``, the tree's directory name ("this" for this tree)."""
    rows = []
    cells = 20_000 if quick else 400_000
    job = write_job(work, "ranks", grid_2d(cells // 100, 100), chunk_size)
    trees = [("this", None)] + [(Path(b).resolve().name, b) for b in bases]
    for round_ in range(1 if quick else 2):
        for ranks in RANK_COUNTS:
            for label, tree in trees:
                r = launch(ranks, job, work / "ranks.nc", work / "ranks.json", tree=tree)
                r.update(round=round_, tree=label)
                show(f"round {round_}, {ranks} ranks" + (f", tree {label}" if bases else ""), r)
                show_threads(r)
                rows.append(r)
    return rows


def ranks_against_base(rows: list[dict], label: str) -> dict:
    """This tree's ranks rows against those of the tree ``label``, run by run: the ratio of the
    master's process CPU a cell and of its main thread's, and of the cells a second, by rank count
    and round."""
    this = {(r["round"], r["ranks"]): r for r in rows if r.get("tree") == "this"}
    base = {(r["round"], r["ranks"]): r for r in rows if r.get("tree") == label}
    out = []
    for key in sorted(this.keys() & base.keys()):
        a, b = this[key], base[key]
        row = {"round": key[0], "ranks": key[1], "chunks": (a["chunks"], b["chunks"]),
               "process_us": (a["master_cpu_per_cell_all_groups"] * 1e6, b["master_cpu_per_cell_all_groups"] * 1e6),
               "main_thread_us": (a["main_thread_cpu_per_cell_all_groups"] * 1e6,
                                  b["main_thread_cpu_per_cell_all_groups"] * 1e6),
               "cells_per_second": (a["cells_per_second_all_groups"], b["cells_per_second_all_groups"]),
               "peak_rss_mib": (a["peak_rss_mib"], b["peak_rss_mib"])}
        row["process_ratio"] = row["process_us"][0] / row["process_us"][1]
        row["main_thread_ratio"] = row["main_thread_us"][0] / row["main_thread_us"][1]
        row["rate_ratio"] = row["cells_per_second"][0] / row["cells_per_second"][1]
        out.append(row)
        print(f"round {key[0]}, {key[1]} ranks, this / {label}: process CPU a cell {row['process_us'][0]:.2f} / "
              f"{row['process_us'][1]:.2f} us ({row['process_ratio']:.2f}), main thread {row['main_thread_us'][0]:.2f} / "
              f"{row['main_thread_us'][1]:.2f} us ({row['main_thread_ratio']:.2f}), cells/s "
              f"{row['cells_per_second'][0]:.0f} / {row['cells_per_second'][1]:.0f} ({row['rate_ratio']:.2f}), chunks "
              f"{row['chunks'][0]} / {row['chunks'][1]}, peak RSS {row['peak_rss_mib'][0]:.0f} / "
              f"{row['peak_rss_mib'][1]:.0f} MiB", flush=True)
    return {"rows": out}


def show_threads(r: dict) -> None:
    print(f"  {r['chunks']} chunks written in {r['batches']} batches of {r['blocks'] / max(1, r['batches']):.1f} "
          f"blocks on average", flush=True)
    if "write_cpu_seconds" in r:   # this script's own child (a --base tree runs its own copy)
        rest = r["master_thread_cpu_seconds"] - r["write_cpu_seconds"] - r["transport_cpu_seconds"]
        print(f"  main thread {r['master_thread_cpu_seconds']:.3f} s = writer {r['write_cpu_seconds']:.3f} s + transport "
              f"{r['transport_cpu_seconds']:.3f} s + the loop's rest {rest:.3f} s", flush=True)
    print(f"  master CPU a cell {r['master_cpu_per_cell_all_groups'] * 1e6:.2f} us = main thread "
          f"{r['main_thread_cpu_per_cell_all_groups'] * 1e6:.2f} us (loop, batching, writer; the transport since "
          f"rocksweep.sweep.transport) + other threads {r['other_threads_cpu_per_cell_all_groups'] * 1e6:.2f} us "
          f"(mpi4py.futures' executor before it; "
          f"{r['other_threads_cpu_per_loop_second']:.2f} s of CPU a second of the loop)", flush=True)


def ranks_split(rows: list[dict]) -> dict:
    """The spread of each part of the master's CPU a cell in the ``ranks`` rows: the largest over
    the smallest (and its excess in %) across rank counts within a round, across rounds at one
    rank count, and across all the rows."""
    parts = {"process": "master_cpu_per_cell_all_groups", "main_thread": "main_thread_cpu_per_cell_all_groups",
             "other_threads": "other_threads_cpu_per_cell_all_groups"}

    def spread(values: list[float]) -> dict:
        return {"min_us": min(values) * 1e6, "max_us": max(values) * 1e6,
                "max_over_min_percent": (max(values) / min(values) - 1.0) * 100.0 if min(values) > 0 else math.nan}

    out: dict = {}
    for part, key in parts.items():
        rounds = sorted({r["round"] for r in rows})
        out[part] = {"all_rows": spread([r[key] for r in rows]),
                     "across_ranks_by_round": {str(k): spread([r[key] for r in rows if r["round"] == k]) for k in rounds},
                     "across_rounds_by_ranks": {str(n): spread([r[key] for r in rows if r["ranks"] == n])
                                                for n in sorted({r["ranks"] for r in rows})}}
        a = out[part]["all_rows"]
        print(f"ranks, {part}: {a['min_us']:.2f}-{a['max_us']:.2f} us a cell over all rows "
              f"(max/min - 1 = {a['max_over_min_percent']:.0f} %); across rank counts by round: "
              + ", ".join(f"{k}: {v['max_over_min_percent']:.0f} %" for k, v in out[part]["across_ranks_by_round"].items())
              + "; across rounds by ranks: "
              + ", ".join(f"{k}: {v['max_over_min_percent']:.0f} %" for k, v in out[part]["across_rounds_by_ranks"].items()),
              flush=True)
    out["main_thread_fit"] = main_thread_fit(rows)
    return out


def main_thread_fit(rows: list[dict]) -> dict:
    """The main thread's CPU of each row fitted, least squares, as a cost a cell plus a cost a
    chunk (the automatic size cuts more, smaller chunks on more workers: the tail's and the
    in-flight cap's), with the largest residual."""
    design = np.array([[r["cells"], r["chunks"]] for r in rows], dtype=float)
    seconds = np.array([r["master_thread_cpu_seconds"] for r in rows])
    (per_cell, per_chunk), *_ = np.linalg.lstsq(design, seconds, rcond=None)
    residual = seconds - design @ np.array([per_cell, per_chunk])
    worst = int(np.argmax(np.abs(residual)))
    out = {"rows": len(rows), "per_cell_us": per_cell * 1e6, "per_chunk_ms": per_chunk * 1e3,
           "largest_residual_seconds": float(residual[worst]), "largest_residual_row": (rows[worst]["round"], rows[worst]["ranks"]),
           "chunks_by_row": [(r["round"], r["ranks"], r["chunks"]) for r in rows]}
    print(f"main thread fitted over {len(rows)} rows: {per_cell * 1e6:.2f} us a cell + {per_chunk * 1e3:.3f} ms a chunk "
          f"(largest residual {residual[worst]:+.3f} s of {seconds[worst]:.3f} s, round {rows[worst]['round']}, "
          f"{rows[worst]['ranks']} ranks); chunks by row: "
          + ", ".join(f"{r['ranks']}: {r['chunks']}" for r in rows), flush=True)
    return out


# mpi4py.futures' own settings of its transport (read from the environment by every rank):
# the out-of-band pickle (protocol 5 buffers sent as they are: a reply's arrays without a copy
# into one pickle), and the longest sleep of its polling loops between probes
TRANSPORTS = {"as run": {}, "pkl5": {"MPI4PY_FUTURES_USE_PKL5": "1"},
              "backoff 10 ms": {"MPI4PY_FUTURES_BACKOFF": "0.01"},
              "pkl5, backoff 10 ms": {"MPI4PY_FUTURES_USE_PKL5": "1", "MPI4PY_FUTURES_BACKOFF": "0.01"}}


def section_transport(work: Path, quick: bool) -> list[dict]:
    """The master's CPU a cell by mpi4py.futures' transport settings (TRANSPORTS), on 3 and 17
    ranks, the variants interleaved over rounds so that the machine's load falls on all alike."""
    rows = []
    cells = 20_000 if quick else 400_000
    job = write_job(work, "transport", grid_2d(cells // 100, 100))
    for round_ in range(1 if quick else 2):
        for ranks in (3, 17):
            for label, environment in TRANSPORTS.items():
                r = launch(ranks, job, work / "transport.nc", work / "transport.json", environment=environment)
                r.update(transport=label, round=round_)
                show(f"round {round_}, {ranks} ranks, {label}", r)
                rows.append(r)
    return rows


PROFILE_SECONDS = 8.0


def rank_pid(out: Path, rank: int = 0, timeout: float = 120.0) -> int | None:
    """The pid of MPI rank ``rank`` of the run writing ``out`` (its environment says PMI_RANK)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                command = (entry / "cmdline").read_bytes()
                environ = (entry / "environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if str(out).encode() in command and f"PMI_RANK={rank}".encode() in environ:
                return int(entry.name)
        time.sleep(0.05)
    return None


def perf_threads(data: Path, pid: int) -> list[dict]:
    """The samples of a ``perf record`` by thread of the master (its main thread is the one whose
    id is the process's): each thread's share, its share in ``sched_yield`` (MPICH's blocking
    waits yield the core in a loop) and its top symbols."""
    done = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "pid,sym", "--stdio",
                           "-g", "none"], capture_output=True, text=True)
    threads: dict[int, dict] = {}
    for line in done.stdout.splitlines():
        parts = line.split()
        if len(parts) < 4 or not parts[0].endswith("%") or ":" not in parts[1]:
            continue
        share, tid, symbol = float(parts[0][:-1]), int(parts[1].split(":")[0]), " ".join(parts[3:])
        thread = threads.setdefault(tid, {"tid": tid, "main": tid == pid, "percent": 0.0,
                                          "sched_yield_percent": 0.0, "top": []})
        thread["percent"] += share
        if "sched_yield" in symbol or symbol == "__schedule":
            thread["sched_yield_percent"] += share
        if len(thread["top"]) < 8:
            thread["top"].append((symbol, share))
    return sorted(threads.values(), key=lambda t: -t["percent"])


def section_profile(work: Path, quick: bool, bases: list[Path] = ()) -> list[dict]:
    """Where the master's CPU goes, by thread: ``perf record`` (on-CPU samples, 499 a second,
    PROFILE_SECONDS) of the master rank of a 2·10^6-cell run (10^5 if quick) on 3 and 9 ranks, in
    this tree and in each of ``bases``. Needs ``perf`` and leave to trace (perf_event_paranoid)."""
    if shutil.which("perf") is None:
        print("profile: perf is not installed: not measured", flush=True)
        return []
    cells = 100_000 if quick else 2_000_000
    job = write_job(work, "profile", grid_2d(cells // 100, 100))
    rows = []
    for ranks in (3, 9):
        for label, tree in [("this", None)] + [(Path(b).resolve().name, b) for b in bases]:
            out, result = work / f"profile_{label}_{ranks}.nc", work / "profile.json"
            command, env = child_command(ranks, job, out, result, "instant", None, None, tree)
            process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                       env=env, cwd=ROOT)
            pid = rank_pid(out)
            time.sleep(4.0)   # past the imports and the skeleton
            data = work / "perf.data"
            subprocess.run(["perf", "record", "-F", "499", "-g", "-p", str(pid), "-o", str(data), "--", "sleep",
                            str(PROFILE_SECONDS if not quick else 1.0)], capture_output=True)
            _, stderr = process.communicate(timeout=3600)
            if process.returncode != 0:
                raise RuntimeError(f"{' '.join(command)} failed:\n{stderr[-4000:]}")
            threads = perf_threads(data, pid)
            rows.append({"tree": label, "ranks": ranks, "threads": threads})
            for t in threads[:3]:
                print(f"profile, tree {label}, {ranks} ranks: thread {t['tid']}{' (main)' if t['main'] else ''}: "
                      f"{t['percent']:.1f} % of the master's samples, {t['sched_yield_percent']:.1f} % in sched_yield; "
                      "top: " + ", ".join(f"{s} {p:.1f} %" for s, p in t["top"][:5]), flush=True)
    return rows


def section_reply(work: Path, quick: bool) -> dict:
    """What a reply costs to pickle and unpickle (mpi4py.futures pickles it on the worker and
    unpickles it on the master), per cell, in one process: a chunk's ``CellResults`` as sent (one
    array a field) against the same values as one structured array (one contiguous buffer), best
    of 5 rounds of 50, at the chunk sizes the master chooses."""
    import pickle

    from rocksweep.jobspec import load_job
    from rocksweep.sweep.engine import CellRecipe

    recipe = CellRecipe.from_job(load_job(write_job(work, "reply", grid_2d(100, 100))))
    out = {}
    for n in (256, 4096):
        result = instant_chunk(recipe, np.arange(n))
        packed = np.empty(n, dtype=[(name, column.dtype) for name, column in result.columns.items()])
        for name, column in result.columns.items():
            packed[name] = column

        def cost(value) -> tuple[float, int]:
            best = math.inf
            for _ in range(5):
                started = time.process_time()
                for _ in range(50):
                    blob = pickle.dumps(value, protocol=5)
                    pickle.loads(blob)
                best = min(best, (time.process_time() - started) / 50)
            return best / n, len(blob) / n

        as_sent, as_sent_bytes = cost(result)
        structured, structured_bytes = cost((result.cols, packed))
        out[str(n)] = {"as_sent_us_per_cell": as_sent * 1e6, "as_sent_bytes_per_cell": as_sent_bytes,
                       "structured_us_per_cell": structured * 1e6, "structured_bytes_per_cell": structured_bytes}
        print(f"reply of {n} cells: pickled and unpickled in {as_sent * 1e6:.3f} us a cell as sent "
              f"({as_sent_bytes:.0f} B a cell), {structured * 1e6:.3f} us a cell as one structured array "
              f"({structured_bytes:.0f} B a cell)", flush=True)
    return out


def section_axes(work: Path, quick: bool, bases: list[Path] = ()) -> list[dict]:
    """10^6 cells on 3 ranks as 10^4 x 10^2 and as one 10^6-long axis. With ``bases`` (other source
    trees), each row is run in each of them too, right after this one's, over two rounds (one if
    quick): its rows carry ``"tree"`` and ``"round"``, as in ``section_ranks``."""
    rows = []
    cells = 20_000 if quick else 1_000_000
    trees = [("this", None)] + [(Path(b).resolve().name, b) for b in bases]
    for round_ in range(1 if quick or not bases else 2):
        for label, grid in (("10^2-long axes", grid_2d(cells // 100, 100)), ("one 10^6-long axis", grid_1d(cells))):
            if quick and "10^6" in label:
                grid = grid_1d(10 ** 6 // 50)  # the bytes of a long axis, without its run time
            job = write_job(work, "axes", grid)
            for tree_label, tree in trees:
                r = launch(3, job, work / "axes.nc", work / "axes.json", tree=tree)
                r.update(label=label, round=round_, tree=tree_label)
                show(label + (f", round {round_}, tree {tree_label}" if bases else ""), r)
                show_threads(r)
                rows.append(r)
    return rows


# a fresh process's peak RSS before and after it parses a job (every rank of a run parses it)
JOB_PARSE = """
import json, resource, sys
def rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
import numpy, rocksweep.jobspec
before = rss()
job = rocksweep.jobspec.load_job(sys.argv[1])
print(json.dumps({"before_mib": before, "after_mib": rss(), "canonical_json_bytes": len(json.dumps(job.canonical()))}))
"""


# What the job costs a rank and its master, in a fresh process of one source tree: the peak RSS
# before and after ``load_job`` (every rank of a run parses the job), after its fingerprint, and
# after the frame of its atlas (coordinates and attributes, ``writer.write_frame``, as the master
# writes them; the bytes of each of its job attributes); the CPU of each step.
JOB_COST = """
import json, resource, sys, time
def rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
import h5netcdf, h5py, numpy, rocksweep.jobspec
from rocksweep.atlas import writer
before = rss()
cpu = time.process_time()
job = rocksweep.jobspec.load_job(sys.argv[1])
parse_cpu, cpu = time.process_time() - cpu, time.process_time()
after_parse = rss()
fingerprint = job.fingerprint()
fingerprint_cpu, cpu = time.process_time() - cpu, time.process_time()
after_fingerprint = rss()
h5 = h5py.File(sys.argv[2], "w", locking=False, track_order=True, libver="earliest")
nc = h5netcdf.File(h5, "w")
writer.write_frame(nc, job, 16)
nc.close()
h5.close()
frame_cpu = time.process_time() - cpu
with h5py.File(sys.argv[2], "r") as f:
    attributes = {k: len(v) if isinstance(v, (str, bytes)) else len(str(v)) for k, v in f.attrs.items()
                  if k.startswith("rocksweep_job")}
print(json.dumps({"before_mib": before, "after_mib": after_parse, "after_fingerprint_mib": after_fingerprint,
                  "after_frame_mib": rss(), "parse_cpu_seconds": parse_cpu, "fingerprint_cpu_seconds": fingerprint_cpu,
                  "frame_cpu_seconds": frame_cpu, "fingerprint": fingerprint, "attribute_bytes": attributes,
                  "axis_bytes": sum(8 * a.size for a in job.axes)}))
"""

JOB_AXES = (10 ** 4, 10 ** 6, 10 ** 7)   # the long axis of the job section


def section_job(work: Path, quick: bool, bases: list[Path] = ()) -> list[dict]:
    """What the job costs a process, by grid shape: ``JOB_COST`` for 10^6 cells as 10^4 x 10^2 and
    for one axis 10^4, 10^6 and 10^7 long, in this tree and each of ``bases`` (other source trees),
    one after the other for each job. The rows carry ``"tree"``; ``per_rank_mib`` is what parsing
    added to the peak RSS, against the axis arrays' own ``axis_bytes``."""
    cells = 20_000 if quick else 1_000_000
    jobs = [("10^2-long axes", grid_2d(cells // 100, 100))]
    jobs += [(f"one 10^{round(math.log10(n))}-long axis", grid_1d(n)) for n in ((10 ** 4, 10 ** 5) if quick else JOB_AXES)]
    trees = [("this", None)] + [(Path(b).resolve().name, b) for b in bases]
    rows = []
    for label, grid in jobs:
        job = write_job(work, "job", grid)
        for tree_label, tree in trees:
            env = {k: v for k, v in os.environ.items()}
            if tree is not None:
                env["PYTHONPATH"] = os.pathsep.join([str(Path(tree).resolve())] + [p for p in [env.get("PYTHONPATH")] if p])
            frame = work / "job_frame.nc"
            done = subprocess.run([sys.executable, "-c", JOB_COST, str(job), str(frame)], capture_output=True, text=True,
                                  check=True, env=env, cwd=work)
            frame.unlink(missing_ok=True)
            r = json.loads(done.stdout)
            r.update(label=label, tree=tree_label, cells=math.prod(int(n) for n in _axis_sizes(grid)),
                     per_rank_mib=r["after_mib"] - r["before_mib"])
            attributes = r["attribute_bytes"]
            print(f"job, {label}, tree {tree_label}: peak RSS {r['before_mib']:.1f} -> {r['after_mib']:.1f} MiB parsed "
                  f"(+{r['per_rank_mib']:.1f}; the axes' arrays {r['axis_bytes'] / 2 ** 20:.1f} MiB), "
                  f"{r['after_fingerprint_mib']:.1f} with the fingerprint, {r['after_frame_mib']:.1f} with the atlas's "
                  f"frame; CPU parse {r['parse_cpu_seconds']:.2f} s, fingerprint {r['fingerprint_cpu_seconds']:.2f} s, "
                  f"frame {r['frame_cpu_seconds']:.2f} s; attributes rocksweep_job_canonical "
                  f"{attributes.get('rocksweep_job_canonical', 0)} B, rocksweep_job_text "
                  f"{attributes.get('rocksweep_job_text', 0)} B; fingerprint {r['fingerprint'][:12]}", flush=True)
            rows.append(r)
    by_label: dict[str, set] = {}
    for r in rows:
        by_label.setdefault(r["label"], set()).add(r["fingerprint"])
    for label, prints in by_label.items():
        print(f"job, {label}: {'the same fingerprint in every tree' if len(prints) == 1 else 'FINGERPRINTS DIFFER'}",
              flush=True)
    return rows


def _axis_sizes(grid: str) -> list[str]:
    """The ``num`` of each axis of a grid made by ``grid_2d`` or ``grid_1d``."""
    return [part.split("}")[0].strip() for part in grid.split("num = ")[1:]]


def axes_against_base(rows: list[dict], label: str) -> dict:
    """The axes rows of this tree against the tree ``label``'s, run by run (the master's process
    CPU a cell, this / it), and within each tree and round the plane's CPU a cell over the long
    axis's (1 where the shape does not matter)."""
    def cpu(r: dict) -> float:
        return r["master_cpu_per_cell_all_groups"] * 1e6

    by = {(r["tree"], r["round"], r["label"]): r for r in rows}
    out = []
    for (tree, round_, shape), r in sorted(by.items()):
        if tree != "this" or (label, round_, shape) not in by:
            continue
        b = by[(label, round_, shape)]
        row = {"round": round_, "label": shape, "process_us": (cpu(r), cpu(b)), "process_ratio": cpu(r) / cpu(b),
               "cells_per_second": (r["cells_per_second_all_groups"], b["cells_per_second_all_groups"]),
               "blocks_per_batch": (r["blocks"] / max(1, r["batches"]), b["blocks"] / max(1, b["batches"]))}
        out.append(row)
        print(f"axes, round {round_}, {shape}, this / {label}: process CPU a cell {row['process_us'][0]:.2f} / "
              f"{row['process_us'][1]:.2f} us ({row['process_ratio']:.2f}), cells/s {row['cells_per_second'][0]:.0f} / "
              f"{row['cells_per_second'][1]:.0f}, blocks a batch {row['blocks_per_batch'][0]:.1f} / "
              f"{row['blocks_per_batch'][1]:.1f}", flush=True)
    shapes = {}
    for tree in ("this", label):
        for round_ in sorted({r["round"] for r in rows}):
            plane, axis = by.get((tree, round_, "10^2-long axes")), by.get((tree, round_, "one 10^6-long axis"))
            if plane and axis:
                shapes[f"{tree}, round {round_}"] = cpu(plane) / cpu(axis)
                print(f"axes, tree {tree}, round {round_}: the plane's CPU a cell over the long axis's "
                      f"{cpu(plane) / cpu(axis):.2f}", flush=True)
    return {"rows": out, "plane_over_axis": shapes}


def block_by_block_write(writer, results) -> None:
    """The writer's batch write before one selection a batch (``_BatchSelection``): each block of
    each variable through h5py's ``dset[index] = values``, for ``section_writes``' comparison."""
    from rocksweep.atlas.writer import _pack

    results = [writer._with_table_rows(r) for r in results]
    pieces, batch = _pack(writer.shape, results)[:2]
    for name, values in batch.items():
        if name == "regime" or name not in writer._variables:
            continue
        for index, start, stop, block_shape in pieces:
            writer._variables[name][index] = values[start:stop].reshape(block_shape + values.shape[1:])
    writer._h5.flush()
    for index, start, stop, block_shape in pieces:
        writer._variables["regime"][index] = batch["regime"][start:stop].reshape(block_shape)
    writer._h5.flush()


WRITE_BATCHES = 20


def section_writes(work: Path, quick: bool) -> list[dict]:
    """The writer alone, in this process: CPU a batch of MAX_PENDING_CELLS cells (the engine's
    batch) written block by block (``block_by_block_write``), as one selection against the batch
    as one flat array (``_BatchSelection`` with its box refused), and as one selection from the
    batch's box (the writer's), interleaved, on 4000 x 100 and on one 400 000-long axis; the batch's
    chunks in order, or shuffled with every third chunk left out (a gap, as replies out of order
    leave), at 4096, 1024 and 256 cells a chunk; or shuffled with every third chunk written with the
    next batch (as a straggler is: the gaps filled one batch later, in chunks of the file written
    before)."""
    from rocksweep.atlas import writer as atlas_writer
    from rocksweep.jobspec import load_job
    from rocksweep.sweep.engine import MAX_PENDING_CELLS, CellRecipe, record_fields

    batches = 4 if quick else WRITE_BATCHES
    cells = MAX_PENDING_CELLS
    selection = atlas_writer._BatchSelection

    def flat_memory(self, trailing, itemsize):
        return False

    ways = {"block by block": block_by_block_write, "one selection, flat memory": "flat",
            "one selection, the box": atlas_writer.AtlasWriter.write}
    rows = []
    rng = np.random.default_rng(5)
    for label, grid in (("4000 x 100", grid_2d(4000, 100)), ("one 400000-long axis", grid_1d(400_000))):
        job = load_job(write_job(work, "writes", grid))
        recipe = CellRecipe.from_job(job)
        for chunk, gapped in ((4096, False), (4096, True), (1024, True), (256, True), (4096, "late"), (1024, "late")):
            for round_ in range(2):
                for way, write in ways.items():
                    path = work / "writes.nc"
                    with atlas_writer.AtlasWriter.open(path, job, record_fields(job), restart=True) as writer:
                        in_box = selection.in_box
                        if write == "flat":
                            selection.in_box, write = flat_memory, atlas_writer.AtlasWriter.write
                        try:
                            seconds, blocks, written = 0.0, 0, 0
                            held: list = []
                            for b in range(batches):
                                first = b * cells + 37 * (b % 3)   # batches that do not start on a row
                                if gapped == "late":   # batches apart, so that a late chunk meets no cell twice
                                    first = b * (cells + 100) + 37 * (b % 3)
                                chunks = [np.arange(first + k * chunk, first + (k + 1) * chunk)
                                          for k in range(cells // chunk)]
                                if gapped == "late":   # every third chunk comes back with the next batch
                                    late = [c for k, c in enumerate(chunks) if k % 3 == 1]
                                    chunks = [c for k, c in enumerate(chunks) if k % 3 != 1] + held
                                    held = late
                                    rng.shuffle(chunks)
                                elif gapped:
                                    chunks = [c for k, c in enumerate(chunks) if k % 3 != 1]
                                    rng.shuffle(chunks)
                                results = [instant_chunk(recipe, c) for c in chunks]
                                blocks += len(atlas_writer._pack(job.shape, results)[0])
                                written += sum(c.size for c in chunks)
                                started = time.process_time()
                                write(writer, results)
                                seconds += time.process_time() - started
                        finally:
                            selection.in_box = in_box
                    row = {"grid": label, "chunk": chunk, "gapped": gapped, "round": round_, "way": way,
                           "late": gapped == "late",
                           "us_per_cell": seconds / written * 1e6, "ms_per_batch": seconds / batches * 1e3,
                           "blocks_per_batch": blocks / batches}
                    rows.append(row)
                    order = {False: ", in order", True: ", gapped and shuffled",
                             "late": ", shuffled, every third a batch late"}[gapped]
                    print(f"writes, {label}, chunks of {chunk}{order}, "
                          f"round {round_}, {way}: {row['us_per_cell']:.3f} us a cell, {row['ms_per_batch']:.1f} ms a "
                          f"batch of {row['blocks_per_batch']:.1f} blocks", flush=True)
    return rows


def section_memory(work: Path, quick: bool, bases: list[Path] = ()) -> list[dict]:
    """The master's peak RSS (3 ranks) at 10^6 and 10^7 cells on a 10^3-wide plane, then at 10^7
    cells on a 10^6 x 10 grid (a long axis: the job's size shows), in this tree and, right after,
    in each of ``bases``. The plane's rows are this tree's (what the model reads); the long axis's
    carry ``"tree"`` and ``"shape": "long axis"``."""
    rows = []
    trees = [("this", None)] + [(Path(b).resolve().name, b) for b in bases]
    runs = [(cells, grid_2d(cells // 1000, 1000), "plane", trees[:1]) for cells in ((10 ** 5,) if quick else (10 ** 6, 10 ** 7))]
    long_cells = 10 ** 5 if quick else 10 ** 7
    runs.append((long_cells, grid_2d(long_cells // 10, 10), "long axis", trees))
    for cells, grid, shape, run_trees in runs:
        job = write_job(work, "memory", grid)
        for tree_label, tree in run_trees:
            out = work / "memory.nc"
            r = launch(3, job, out, work / "memory.json", tree=tree)
            r["grid_cells"] = cells
            r["atlas_bytes"] = sum(p.stat().st_size for p in work.glob("memory*.nc"))
            r["bytes_per_cell"] = r["atlas_bytes"] / cells
            r.update(shape=shape, tree=tree_label, grid_shape=[cells // (1000 if shape == "plane" else 10),
                                                                1000 if shape == "plane" else 10])
            show(f"memory {cells}, {shape} {r['grid_shape'][0]} x {r['grid_shape'][1]}, tree {tree_label}", r)
            print(f"memory {cells}, {shape}, tree {tree_label}: master peak RSS {r['peak_rss_mib']:.1f} MiB "
                  f"({r['rss_before_run_mib']:.1f} before the run)", flush=True)
            for p in work.glob("memory*.nc"):
                p.unlink()
            rows.append(r)
    return rows


def section_groups(work: Path, quick: bool) -> list[dict]:
    rows = []
    cells = 20_000 if quick else 400_000
    job = write_job(work, "groups", grid_2d(cells // 100, 100))
    for ranks, groups in ((9, 1), (9, 2), (9, 4), (33, 1), (33, 4)):
        options = {} if groups == 1 else {"ranks_per_group": ranks // groups}
        r = launch(ranks, job, work / "groups.nc", work / "groups.json", options=options)
        r["groups_asked"] = groups
        show(f"{ranks} ranks, {groups} group(s)", r)
        rows.append(r)
    return rows


def section_correct(work: Path, quick: bool) -> dict:
    """33 ranks in 4 groups, sleeping workers: the atlas equals a serial run's, cell for cell."""
    from rocksweep.atlas.reader import same_values

    job = write_job(work, "correct", grid_2d(40 if quick else 64, 20), 4)
    serial = launch(1, job, work / "serial.nc", work / "serial.json", fake="sleeping")
    grouped = launch(33, job, work / "grouped.nc", work / "grouped.json", fake="sleeping",
                     options={"ranks_per_group": 8}, timeout=1800)
    differences = same_values(work / "serial.nc", work / "grouped.nc", ignore=("cpu_seconds",))
    out = {"cells": serial["cells"], "serial_wall_seconds": serial["wall_seconds"],
           "grouped_wall_seconds": grouped["command_wall_seconds"], "groups": grouped["groups"],
           "identical": not differences, "differences": differences}
    print(f"33 ranks in {out['groups']} groups vs serial, {out['cells']} cells: identical = {out['identical']}",
          flush=True)
    return out


REAL_JOB = """\
schema_version = 1
name = "master_ceiling_disk"
[block]
psi = 0.245
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = {{ start = 0.5, stop = 6.0, num = {n_ah} }}
A_v = {{ start = 0.0, stop = 3.5, num = {n_av} }}
[settings]
transient = 100.0
window = 40.0
"""


def section_disk(work: Path, quick: bool) -> dict:
    """Bytes a cell on disk of an atlas of real cells (simulated, serially), during a run and
    compacted, by variable: the fake workers' constant values would compress to nothing."""
    import h5py

    from rocksweep.atlas.compact import compact

    n_ah, n_av = (10, 8) if quick else (80, 60)
    job = work / "disk.toml"
    job.write_text(REAL_JOB.format(n_ah=n_ah, n_av=n_av))
    out = work / "disk.nc"
    done = subprocess.run([sys.executable, "-m", "rocksweep", "run", str(job), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    cells = n_ah * n_av

    def by_variable(path: Path) -> dict:
        with h5py.File(path, "r") as h5:
            return {name: obj.id.get_storage_size() / cells for name, obj in h5.items()
                    if isinstance(obj, h5py.Dataset) and obj.shape[:2] == (n_ah, n_av)}

    running = {"file_bytes_per_cell": out.stat().st_size / cells, "by_variable": by_variable(out)}
    variants = compaction_variants(out, work, cells)
    single = work / "disk_single.nc"   # the same atlas, `rocksweep compact --single_precision`
    shutil.copyfile(out, single)
    compact(single, single_precision=True)
    single_precision = {"file_bytes_per_cell": single.stat().st_size / cells, "by_variable": by_variable(single)}
    started = time.perf_counter()
    result = compact(out)
    seconds = time.perf_counter() - started
    compacted = {"file_bytes_per_cell": out.stat().st_size / cells, "by_variable": by_variable(out),
                 "seconds": seconds}
    r = {"cells": cells, "running": running, "compacted": compacted, "bytes_before": result.bytes_before,
         "bytes_after": result.bytes_after, "variants": variants, "single_precision": single_precision}
    for label, part in (("during a run", running), ("compacted", compacted), ("single precision", single_precision)):
        part["cell_variables_per_cell"] = sum(part["by_variable"].values())
    status = ("status_code", "failure")
    print(f"disk: {cells} real cells: {running['cell_variables_per_cell']:.1f} B a cell of cell variables during a "
          f"run ({running['file_bytes_per_cell']:.1f} B with the file's metadata and failure table; the status "
          f"{sum(running['by_variable'].get(n, 0) for n in status):.1f} B), {compacted['cell_variables_per_cell']:.1f} "
          f"B compacted ({compacted['file_bytes_per_cell']:.1f} B with the metadata; the status "
          f"{sum(compacted['by_variable'].get(n, 0) for n in status):.2f} B), compacted in {seconds:.2f} s",
          flush=True)
    print(f"disk: compact --single_precision: {single_precision['cell_variables_per_cell']:.1f} B a cell of cell "
          f"variables ({single_precision['file_bytes_per_cell']:.1f} B with the metadata)", flush=True)
    for name, value in sorted(compacted["by_variable"].items(), key=lambda kv: -kv[1]):
        print(f"  {name:18s} {running['by_variable'][name]:5.1f} B during a run, {value:5.2f} B compacted")
    return r


def compaction_variants(path: Path, work: Path, cells: int) -> list[dict]:
    """The cell variables of the atlas at ``path`` rewritten (h5py, checksums on) with other filters
    and chunks than ``rocksweep compact``'s (zlib 4 + shuffle, the writer's chunks): bytes a cell
    of cell variables, and the seconds to write them. The codecs of ``hdf5plugin`` (if installed)
    need it at read time too: not readable by plain xarray or ncdump, measured for the comparison
    only. "all float32": every float64 field cast to float32 first (what float32 everywhere would
    give, whatever the fields' errors)."""
    import h5py

    from rocksweep.atlas import check as atlas_check

    zlib = {"compression": "gzip", "shuffle": True}
    variants = [(f"zlib {level} + shuffle", dict(zlib, compression_opts=level), 1, False) for level in (1, 4, 6, 9)]
    variants += [(f"zlib 4 + shuffle, chunks 1/{n} as long", dict(zlib, compression_opts=4), n, False) for n in (4, 16)]
    variants += [("zlib 4 + shuffle, all float32", dict(zlib, compression_opts=4), 1, True),
                 ("zlib 9 + shuffle, all float32", dict(zlib, compression_opts=9), 1, True)]
    try:
        import hdf5plugin

        variants += [("zstd 9 + shuffle (hdf5plugin)", dict(shuffle=True, **hdf5plugin.Zstd(clevel=9)), 1, False),
                     ("blosc zstd 9 + bitshuffle (hdf5plugin)",
                      dict(**hdf5plugin.Blosc(cname="zstd", clevel=9, shuffle=hdf5plugin.Blosc.BITSHUFFLE)), 1, False)]
    except ImportError:
        pass
    rows = []
    with h5py.File(path, "r", locking=False) as source:
        names = atlas_check.cell_variables(source)
        for label, filters, shrink, as_float32 in variants:
            target = work / "variant.h5"
            started = time.perf_counter()
            with h5py.File(target, "w") as h5:
                stored = 0
                for name in names:
                    data = source[name][...]
                    if as_float32 and data.dtype == np.float64:
                        data = data.astype(np.float32)
                    chunks = tuple(source[name].chunks)
                    chunks = (max(1, chunks[0] // shrink),) + chunks[1:] if chunks[0] > 1 else \
                        chunks[:1] + (max(1, chunks[1] // shrink),) + chunks[2:]
                    dset = h5.create_dataset(name, data=data, chunks=chunks, fletcher32=True, **filters)
                    stored += dset.id.get_storage_size()
            seconds = time.perf_counter() - started
            rows.append({"variant": label, "bytes_per_cell": stored / cells, "seconds": seconds})
            print(f"  compaction variant {label}: {stored / cells:.1f} B a cell of cell variables, written in "
                  f"{seconds:.2f} s", flush=True)
            target.unlink()
    return rows


def section_candidates(work: Path, quick: bool) -> dict:
    """How a reader sees an atlas in parts, by candidate: the index's virtual datasets (through
    h5py and through xarray), the parts combined by xarray (``combine_nested``: what
    ``open_mfdataset`` does, without dask, which is not installed here), and the same cells in one
    file (what ``rocksweep compact`` makes). Each read: open, regime and lyapunov whole, close;
    best of three. Parallel HDF5 (an MPI-enabled h5py) and zarr are not installed: not measured."""
    import h5py
    import xarray as xr

    from rocksweep.atlas import parts as atlas_parts
    from rocksweep.atlas.compact import compact
    from rocksweep.atlas.writer import AtlasWriter
    from rocksweep.jobspec import load_job
    from rocksweep.sweep.engine import CellRecipe, record_fields

    n_ah, n_av = (100, 100) if quick else (1000, 1000)
    job = load_job(write_job(work, "candidates", grid_2d(n_ah, n_av)))
    index = work / "candidates.nc"
    layout = atlas_parts.prepare(index, job, record_fields(job), groups=4, restart=True)
    recipe = CellRecipe.from_job(job)
    for part in layout.parts:
        with AtlasWriter.open(part.path, part.job, record_fields(job)) as writer:
            cells = np.arange(math.prod(part.job.shape))
            for block in np.array_split(cells, max(1, cells.size // 4096)):
                result = instant_chunk(recipe, block)
                result.columns["lyapunov"] = (block + part.offset).astype(float)
                writer.write([result])

    def timed(read) -> float:
        best = math.inf
        for _ in range(3):
            started = time.perf_counter()
            values = read()
            best = min(best, time.perf_counter() - started)
        assert values.shape == (n_ah, n_av) and values[-1, -1] == n_ah * n_av - 1
        return best

    def through_h5py() -> np.ndarray:
        with h5py.File(index, "r", locking=False) as h5:
            h5["regime"][...]
            return h5["lyapunov"][...]

    def through_xarray(path: Path) -> np.ndarray:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds["regime"].values
            return ds["lyapunov"].values

    def combined() -> np.ndarray:
        pieces = [xr.open_dataset(p.path, engine="h5netcdf") for p in layout.parts]
        try:
            ds = xr.combine_nested(pieces, concat_dim="A_h", data_vars="all", coords="different", compat="equals",
                                   join="outer", combine_attrs="drop_conflicts")
            ds["regime"].values
            return ds["lyapunov"].values
        finally:
            for piece in pieces:
                piece.close()

    out = {"cells": n_ah * n_av, "parts": len(layout.parts),
           "index_h5py_seconds": timed(through_h5py), "index_xarray_seconds": timed(lambda: through_xarray(index)),
           "combine_nested_seconds": timed(combined)}
    compact(index)  # the parts joined into one file (compressed)
    out["one_file_compacted_xarray_seconds"] = timed(lambda: through_xarray(index))
    out["mpi_h5py"] = bool(h5py.get_config().mpi)
    print(f"candidates, {out['cells']} cells in {out['parts']} parts: index through h5py "
          f"{out['index_h5py_seconds']:.3f} s, through xarray {out['index_xarray_seconds']:.3f} s, xarray "
          f"combine_nested of the parts {out['combine_nested_seconds']:.3f} s, one compacted file "
          f"{out['one_file_compacted_xarray_seconds']:.3f} s (regime and lyapunov whole)", flush=True)
    return out


def chunk_sizes(cells: int, workers: int, cell_seconds: float) -> list[int]:
    """The chunks ``rocksweep.sweep.sizing.ChunkSizer`` hands out for ``cells`` cells of a known
    cost over ``workers`` workers (after each worker's first chunk)."""
    from rocksweep.sweep import sizing

    from rocksweep.sweep.engine import IN_FLIGHT_PER_WORKER

    sizer = sizing.ChunkSizer(workers, in_flight=IN_FLIGHT_PER_WORKER)
    for _ in range(workers):
        sizer.observe(sizing.FIRST_CHUNK_CELLS, 0.0)
    sizer.observe(1000, 1000 * cell_seconds)
    sizes, left = [], cells
    while left > 0:
        size = min(left, sizer.next_size(left))
        sizes.append(size)
        left -= size
    return sizes


def model(master_cpu_per_cell: float, master_cpu_per_task: float, skeleton_seconds_per_cell: float,
          ranks: int, cell_seconds: float, cells: int, ranks_per_group: int) -> dict:
    """Parallel efficiency of one run, from measured costs.

    The ranks are in groups of ``ranks_per_group`` (one master, the others workers); each group
    computes cells / groups cells. A group's time is the longest of its workers' compute time
    (cells x cost / workers) and its master's time (cells x CPU per cell + chunks x CPU per task,
    the chunks as ``ChunkSizer`` cuts them), plus its skeleton (written before the first chunk,
    at the measured seconds a cell: the file system is assumed to take the groups' skeletons in
    parallel), plus the tail: half the last chunk's time, the workers ending at random within it.
    The efficiency is the ideal time (cells x cost / ranks) over the longest group's time. Not in
    the model: the start-up of the ranks (Python, imports, the kernel's cache load), which is
    the same whatever rocksweep does.
    """
    groups = max(1, ranks // ranks_per_group)
    workers = ranks // groups - 1   # the ranks are spread over the groups; the smallest group decides
    group_cells = math.ceil(cells / groups)
    sizes = chunk_sizes(group_cells, workers, cell_seconds)
    compute = group_cells * cell_seconds / workers
    master = group_cells * master_cpu_per_cell + len(sizes) * master_cpu_per_task
    skeleton = group_cells * skeleton_seconds_per_cell
    tail = 0.5 * sizes[-1] * cell_seconds
    group_seconds = max(compute, master) + skeleton + tail
    ideal = cells * cell_seconds / ranks
    return {"ranks": ranks, "cell_seconds": cell_seconds, "cells": cells, "ranks_per_group": ranks // groups,
            "groups": groups, "chunks_per_group": len(sizes), "largest_chunk": max(sizes),
            "master_load": master / compute, "compute_seconds": compute, "skeleton_seconds": skeleton,
            "tail_seconds": tail, "run_seconds": group_seconds, "efficiency": ideal / group_seconds}


def section_model(report: dict) -> list[dict]:
    ranks = report.get("ranks")
    chunks = report.get("chunks")
    memory = [r for r in report.get("memory") or [] if r.get("shape", "plane") == "plane" and r.get("tree", "this") == "this"]
    if not ranks or not chunks or not memory:
        return []
    from rocksweep.sweep.engine import DEFAULT_RANKS_PER_GROUP

    # the master's CPU a cell at its chosen chunk size: the worst over the rank counts measured
    per_cell = max(r["master_cpu_per_cell_all_groups"] for r in ranks)
    # its CPU a task: what 16-cell chunks cost a cell beyond 4096-cell ones, times 16
    small, large = chunks[0], chunks[-1]
    per_task = max(0.0, (small["master_cpu_per_cell"] - large["master_cpu_per_cell"]) * small["chunk"])
    biggest = max(memory, key=lambda r: r["grid_cells"])
    skeleton = (biggest["wall_seconds"] - biggest["loop_seconds"]) / biggest["grid_cells"]
    rows = []
    for cell_seconds in MODEL_CELL_SECONDS:
        for n in MODEL_RANKS:
            row = model(per_cell, per_task, skeleton, n, cell_seconds, MODEL_CELLS, DEFAULT_RANKS_PER_GROUP)
            row.update(master_cpu_per_cell=per_cell, master_cpu_per_task=per_task, skeleton_seconds_per_cell=skeleton)
            best = max((model(per_cell, per_task, skeleton, n, cell_seconds, MODEL_CELLS, g) for g in GROUP_SIZES),
                       key=lambda r: r["efficiency"])
            row["best_ranks_per_group"], row["best_efficiency"] = best["ranks_per_group"], best["efficiency"]
            rows.append(row)
            print(f"model: {n} ranks, {cell_seconds * 1e3:g} ms cells, {MODEL_CELLS:.0e} cells, {row['groups']} "
                  f"group(s) of {row['ranks_per_group']}: efficiency {row['efficiency']:.3f} (compute "
                  f"{row['compute_seconds']:.1f} s, master load {row['master_load']:.2f}, skeleton "
                  f"{row['skeleton_seconds']:.1f} s, tail {row['tail_seconds']:.3f} s); best of {GROUP_SIZES} ranks a group: "
                  f"{row['best_ranks_per_group']}, efficiency {row['best_efficiency']:.3f}", flush=True)
    # the master's memory at 10^8 cells: its peak RSS grows with the cells by the slope measured
    # between 10^6 and 10^7 (a master of a group holds 10^8 / groups cells)
    if len(memory) >= 2:
        low, high = sorted(memory, key=lambda r: r["grid_cells"])[:2]
        slope = (high["peak_rss_mib"] - low["peak_rss_mib"]) / (high["grid_cells"] - low["grid_cells"])
        one_master = high["peak_rss_mib"] + slope * (MODEL_CELLS - high["grid_cells"])
        groups = 10 ** 4 // DEFAULT_RANKS_PER_GROUP
        per_group = high["peak_rss_mib"] + slope * (MODEL_CELLS / groups - high["grid_cells"])
        rows.append({"rss_mib_per_million_cells": slope * 1e6, "rss_mib_one_master_1e8_cells": one_master,
                     "rss_mib_group_master_1e8_cells_1e4_ranks": per_group})
        print(f"model: master peak RSS {slope * 1e6:.2f} MiB per 10^6 cells: {one_master:.0f} MiB for one master "
              f"of 10^8 cells, {per_group:.0f} MiB for each of the {groups} masters of 10^4 ranks in groups of "
              f"{DEFAULT_RANKS_PER_GROUP}", flush=True)
    return rows


SECTIONS = ("chunks", "serial", "ranks", "crowding", "job", "profile", "transport", "reply", "axes", "writes", "memory", "groups", "correct", "disk", "candidates",
            "model")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="small grids: a smoke run, not the figures")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--name", default="", help="suffix of the results file (e.g. _baseline)")
    parser.add_argument("--ranks-chunk", type=int, default=None, metavar="CELLS",
                        help="the ranks section at this fixed chunk size instead of the automatic one")
    parser.add_argument("--base", type=Path, nargs="+", default=[], metavar="TREE",
                        help="the ranks, axes, profile, job and memory (its long axis) sections also run in these source trees of rocksweep "
                             "(e.g. `git archive COMMIT | tar -x -C TREE`), each run right after this tree's, and compared")
    parser.add_argument("--split-from", nargs="+", default=None, metavar="JSON",
                        help="only the split of the ranks rows of these results files, together (printed)")
    parser.add_argument("--model-from", default=None, metavar="JSON",
                        help="only the model, from the measurements in a results file (written back into it)")
    parser.add_argument("--child-run", nargs="+", metavar="ARG", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.split_from:
        ranks_split([r for f in args.split_from for r in json.loads(Path(f).read_text())["ranks"]])
        return
    if args.model_from:
        path = Path(args.model_from)
        report = json.loads(path.read_text())
        report["model"] = section_model(report)
        path.write_text(json.dumps(report, indent=2, default=str) + "\n")
        print(f"written: {path}")
        return
    if args.child_run:
        job, out, result, fake, *extra = args.child_run
        child_run(job, out, result, fake, extra)
        return
    work = Path(tempfile.mkdtemp(prefix="master_ceiling_", dir=os.environ.get("TMPDIR", "/tmp")))
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"master_ceiling{args.name}{'_quick' if args.quick else ''}.json"
    # sections accumulate in the results file: each is written as soon as it is measured
    report: dict = json.loads(path.read_text()) if path.exists() else {}
    report.update(machine={"cpus": os.cpu_count(), "python": sys.version.split()[0],
                           "load_average_at_start": os.getloadavg()}, quick=args.quick)
    try:
        for name in args.only:
            if name != "model":
                if name == "ranks":
                    rows = section_ranks(work, args.quick, args.ranks_chunk, args.base)
                    report[name] = [r for r in rows if r["tree"] == "this"]   # what the model reads
                    report["ranks_split"] = ranks_split(report["ranks"])
                    report["ranks_other_trees"] = {}
                    for base in args.base:
                        label = base.resolve().name
                        print(f"the tree {label}:", flush=True)
                        other = [r for r in rows if r["tree"] == label]
                        report["ranks_other_trees"][label] = {"rows": other, "split": ranks_split(other),
                                                              "this_against_it": ranks_against_base(rows, label)}
                elif name == "axes":
                    rows = section_axes(work, args.quick, args.base)
                    report[name] = [r for r in rows if r["tree"] == "this"]
                    report["axes_other_trees"] = {
                        base.resolve().name: {"rows": [r for r in rows if r["tree"] == base.resolve().name],
                                              "this_against_it": axes_against_base(rows, base.resolve().name)}
                        for base in args.base}
                elif name == "profile":
                    report[name] = section_profile(work, args.quick, args.base)
                elif name in ("job", "memory"):
                    report[name] = globals()[f"section_{name}"](work, args.quick, args.base)
                else:
                    report[name] = globals()[f"section_{name}"](work, args.quick)
            else:
                report["model"] = section_model(report)
            path.write_text(json.dumps(report, indent=2, default=str) + "\n")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"written: {path}")


if __name__ == "__main__":
    main()
