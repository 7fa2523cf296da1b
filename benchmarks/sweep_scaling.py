"""Sweep scaling: cells/s serially and under mpiexec -n 2 / -n 3, the master's cost and memory.

    python benchmarks/sweep_scaling.py            # the full benchmark (a few minutes on 2 cores)
    python benchmarks/sweep_scaling.py --quick    # smaller grids, for a smoke run

What it measures, each in a fresh process (so that numba's cache load is counted alike):
1. Throughput of one job, best of two runs, (a coarse A_h x A_v grid at the paper's settings: e = 0.912,
   Omega = 15.708, transient 600, window 200, exponent on, the full protocol) serially, with -n 2 (master + one
   worker) and -n 3 (master + two workers). Parallel efficiency is cells/s divided by the serial
   cells/s times the number of workers (cores doing cells). The three atlases must be equal cell
   for cell. The master's CPU time over the run gives its idle fraction.
2. The master's time per chunk: under -n 3 with cells that end at once (no simulation), so that
   the master is as busy as it can be; its busy time (buffering, writing, flushing, progress) and
   its CPU time (all threads, so also the executor's MPI polling and unpickling) per chunk. With
   the mean compute time of a chunk of the job in (1), the ratio is the number of ranks one master
   keeps busy.
3. The master's peak RSS under -n 3 as the grid grows 10x and 100x, up to 10^6 cells, with
   cells that end at once (chunks of a whole grid row), and its RSS before the sweep began (the
   imports and the job).

Results are printed and written to benchmarks/results/sweep_scaling.{json,md}.
"""
from __future__ import annotations

import argparse
import json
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
REPEATS = 2
RESULTS = HERE / "results"

THROUGHPUT_JOB = """\
schema_version = 1
name = "sweep_scaling"
[block]
B = 1.0
H = 4.0
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = {{ start = 1.0, stop = {A_h_stop}, step = 0.5 }}
A_v = {{ start = 0.0, stop = 2.85, step = 0.15 }}
[settings]
transient = 600.0
window = 200.0
# the full protocol: cells of a representative cost (early-stopped ones take ~2 ms, and the
# whole job would end in the time the ranks take to start)
early_stop = false
[output]
lyapunov = true
"""

INSTANT_JOB = """\
schema_version = 1
name = "sweep_scaling_instant"
[block]
psi = 0.245
[parameters]
Omega = 15.708
[grid]
A_h = {{ start = 0.0, stop = 1.0, num = {n_ah} }}
A_v = {{ start = 0.0, stop = 1.0, num = {n_av} }}
[sweep]
chunk_size = {chunk_size}
flush_seconds = 2.0
"""


def instant_chunk(recipe, cells):
    """A chunk of cells that end at once, without simulating: for the master's cost and memory."""
    from rocksweep.regimes import REGIMES
    from rocksweep.status import STATUS_FINISHED
    from rocksweep.sweep.engine import empty_results

    out = empty_results(recipe, cells)
    out.columns["regime"][:] = REGIMES["undecided"]
    out.columns["status_code"][:] = STATUS_FINISHED
    out.columns["cpu_seconds"][:] = 0.0
    return out


def child_run(job_path: str, out: str, result: str, instant: bool) -> None:
    """One sweep in this process (under mpiexec: one rank); the master writes its summary."""
    from rocksweep.sweep import engine as sweep
    from rocksweep.jobspec import load_job

    kwargs = {"evaluate": instant_chunk} if instant else {}
    job = load_job(job_path)
    baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    summary = sweep.run(job, out=out, restart=True, progress=False, **kwargs)
    if summary is None:
        return
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # before reading the atlas back
    import h5py

    with h5py.File(out, "r") as h5:
        cell_cpu = float(np.nansum(h5["cpu_seconds"][...]))
    record = {
        "cells": summary.cells_computed, "chunks": summary.chunks, "chunk_size": summary.chunk_size,
        "ranks": summary.ranks, "workers": summary.workers, "wall_seconds": summary.wall_seconds,
        "cells_per_second": summary.cells_per_second, "master_cpu_seconds": summary.master_cpu_seconds,
        "master_busy_seconds": summary.master_busy_seconds,
        "master_busy_per_chunk": summary.master_seconds_per_chunk,
        "master_cpu_per_chunk": summary.master_cpu_per_chunk, "loop_seconds": summary.loop_seconds,
        "master_idle_fraction": summary.master_idle_fraction, "cell_cpu_seconds": cell_cpu,
        "peak_rss_mb": peak,
        "rss_before_sweep_mb": baseline,
    }
    Path(result).write_text(json.dumps(record))


def launch(ranks: int, job: Path, out: Path, result: Path, instant: bool = False) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), "--child-run", str(job), str(out), str(result)]
    if instant:
        command.append("--instant")
    if ranks > 1:
        mpiexec = shutil.which("mpiexec") or str(Path(sys.executable).parent / "mpiexec")
        command = [mpiexec, "-n", str(ranks), sys.executable, "-m", "mpi4py"] + command[1:]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=3600)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr}")
    record = json.loads(result.read_text())
    record["command_wall_seconds"] = wall
    return record


def same_cells(a: Path, b: Path) -> bool:
    import h5py

    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for name in fa:
            if name == "cpu_seconds":
                continue
            x, y = fa[name][...], fb[name][...]
            if not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="small grids: a smoke run, not the figures")
    parser.add_argument("--child-run", nargs=3, metavar=("JOB", "OUT", "RESULT"), help=argparse.SUPPRESS)
    parser.add_argument("--instant", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_run:
        child_run(*args.child_run, instant=args.instant)
        return

    work = Path(tempfile.mkdtemp(prefix="sweep_scaling_"))
    try:
        report = run_benchmark(work, quick=args.quick)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    RESULTS.mkdir(exist_ok=True)
    name = "sweep_scaling_quick" if args.quick else "sweep_scaling"
    (RESULTS / f"{name}.json").write_text(json.dumps(report, indent=2) + "\n")
    (RESULTS / f"{name}.md").write_text(render(report) + "\n")
    print(render(report))
    print(f"\nwritten: {RESULTS / (name + '.json')}, {RESULTS / (name + '.md')}")


def run_benchmark(work: Path, quick: bool) -> dict:
    report: dict = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}, "quick": quick}
    job = work / "throughput.toml"
    job.write_text(THROUGHPUT_JOB.format(A_h_stop=2.5 if quick else 5.5))
    runs = {}
    for ranks in (1, 2, 3):
        # best of REPEATS: on a shared machine the other users only ever slow a run down
        tries = [launch(ranks, job, work / f"t{ranks}.nc", work / f"t{ranks}.json") for _ in range(REPEATS)]
        runs[ranks] = max(tries, key=lambda r: r["cells_per_second"])
        runs[ranks]["tries_cells_per_second"] = [r["cells_per_second"] for r in tries]
        print(f"throughput, {ranks} rank(s): {runs[ranks]['tries_cells_per_second']} cells/s", flush=True)
    serial = runs[1]["cells_per_second"]
    for ranks, record in runs.items():
        record["parallel_efficiency"] = record["cells_per_second"] / (serial * record["workers"])
    report["throughput"] = {str(r): v for r, v in runs.items()}
    report["identical_cells"] = bool(same_cells(work / "t1.nc", work / "t2.nc")
                                     and same_cells(work / "t1.nc", work / "t3.nc"))
    chunk_seconds = runs[3]["cell_cpu_seconds"] / runs[3]["chunks"]
    report["job_chunk_compute_seconds"] = chunk_seconds

    n_ah, n_av = (50, 40) if quick else (1000, 100)
    instant_job = work / "instant_mpi.toml"
    instant_job.write_text(INSTANT_JOB.format(n_ah=n_ah, n_av=n_av, chunk_size=64))
    master = launch(3, instant_job, work / "instant_mpi.nc", work / "instant_mpi.json", instant=True)
    report["master_saturated"] = master
    per_chunk = max(master["master_busy_per_chunk"], master["master_cpu_per_chunk"])
    # a full 64-cell chunk of the throughput job, at its mean cost per cell
    cell_seconds = runs[3]["cell_cpu_seconds"] / runs[3]["cells"]
    report["mean_cell_seconds"] = cell_seconds
    report["rank_ceiling"] = {
        "master_seconds_per_chunk": per_chunk,
        "chunk_of_this_job": {"seconds": chunk_seconds, "ranks": chunk_seconds / per_chunk},
        "chunk_of_64_cells": {"seconds": 64 * cell_seconds, "ranks": 64 * cell_seconds / per_chunk},
    }
    print(f"master per chunk (saturated): {per_chunk * 1e3:.3f} ms", flush=True)

    memory = []
    sizes = [(100, 10), (100, 100), (1000, 100)] if quick else [(100, 100), (1000, 100), (1000, 1000)]
    for n_ah, n_av in sizes:
        path = work / f"mem_{n_ah}x{n_av}.toml"
        path.write_text(INSTANT_JOB.format(n_ah=n_ah, n_av=n_av, chunk_size=1000))
        record = launch(3, path, work / f"mem_{n_ah}x{n_av}.nc", work / f"mem_{n_ah}x{n_av}.json", instant=True)
        record["grid_cells"] = n_ah * n_av
        record["atlas_mb"] = (work / f"mem_{n_ah}x{n_av}.nc").stat().st_size / 2**20
        (work / f"mem_{n_ah}x{n_av}.nc").unlink()
        memory.append(record)
        print(f"memory, {n_ah * n_av} cells: master peak RSS {record['peak_rss_mb']:.1f} MB", flush=True)
    report["memory"] = memory
    return report


def render(report: dict) -> str:
    lines = ["# Sweep scaling" + (" (quick)" if report["quick"] else ""), "",
             f"{report['machine']['cpus']} CPUs, Python {report['machine']['python']}.", "",
             "## Throughput of one job (paper settings, exponent on)", "",
             "| ranks | workers | cells | chunk size | cells/s | parallel efficiency | master idle | "
             "sweep wall (s) | command wall (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for ranks, r in report["throughput"].items():
        lines.append(f"| {ranks} | {r['workers']} | {r['cells']} | {r['chunk_size']} | {r['cells_per_second']:.2f} | "
                     f"{r['parallel_efficiency']:.3f} | {r['master_idle_fraction']:.3f} | {r['wall_seconds']:.2f} | "
                     f"{r['command_wall_seconds']:.2f} |")
    lines += ["", "Best of " + str(REPEATS) + " runs each; all runs (cells/s): " + "; ".join(
        f"{ranks} rank(s): {', '.join(f'{v:.2f}' for v in r['tries_cells_per_second'])}"
        for ranks, r in report["throughput"].items()) + ".",
              "", f"Atlases identical cell for cell (serial, -n 2, -n 3): {report['identical_cells']}.",
              "'master idle' is 1 - master CPU time / time from the first chunk to the last write (with 1 rank "
              "the master computes the cells).",
              "", "## The master's cost per chunk (-n 3, cells that end at once)", ""]
    m = report["master_saturated"]
    ceiling = report["rank_ceiling"]
    lines += [f"- {m['chunks']} chunks of {m['chunk_size']} cells in {m['wall_seconds']:.2f} s "
              f"({m['cells_per_second']:.0f} cells/s)",
              f"- busy time (buffer, write, flush, progress) per chunk: {m['master_busy_per_chunk'] * 1e3:.3f} ms",
              f"- CPU time (all master threads) per chunk: {m['master_cpu_per_chunk'] * 1e3:.3f} ms",
              f"- mean cost of a cell of the job above: {report['mean_cell_seconds'] * 1e3:.1f} ms; a chunk of that "
              f"job ({report['throughput']['3']['chunk_size']} cells): {ceiling['chunk_of_this_job']['seconds']:.3f} s "
              f"-> one master keeps {ceiling['chunk_of_this_job']['ranks']:.0f} ranks busy",
              f"- with 64-cell chunks: {ceiling['chunk_of_64_cells']['seconds']:.2f} s "
              f"per chunk -> {ceiling['chunk_of_64_cells']['ranks']:.0f} ranks",
              "", "## The master's peak memory (-n 3, cells that end at once)", "",
              "| cells | master RSS before the sweep (MiB) | master peak RSS (MiB) | atlas file (MiB) | wall (s) |",
              "|---|---|---|---|---|"]
    for r in report["memory"]:
        lines.append(f"| {r['grid_cells']} | {r['rss_before_sweep_mb']:.1f} | {r['peak_rss_mb']:.1f} | "
                     f"{r['atlas_mb']:.1f} | {r['wall_seconds']:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
