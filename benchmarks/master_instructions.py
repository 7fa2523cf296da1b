"""The MPI master's cost per cell counted in instructions (callgrind), across rank counts.

    python benchmarks/master_instructions.py            # every section (48 min on 2 shared cores beside other runs)
    python benchmarks/master_instructions.py --quick    # tiny grids: a smoke run, not the figures
    python benchmarks/master_instructions.py --only serial ranks --ranks 3 33

Why instructions: on a machine whose cores are shared (and oversubscribed by 17-33 ranks), the
master's CPU time per cell moves with the crowding of the cores, not only with its own work, so
time cannot say whether the master's work per cell grows with the ranks. The instructions it
executes can: ``valgrind --tool=callgrind`` counts them, the same for the same binary and inputs
whatever the load.

How: the run is ``benchmarks/master_ceiling.py``'s (the real ``sweep.run`` master, its transport
and ``AtlasWriter`` under ``mpiexec``, workers that hand back a precomputed result through
``run(evaluate=...)``), launched in mpiexec's MPMD form so that the master rank alone runs under
callgrind and the workers natively::

    mpiexec -n 1 valgrind --tool=callgrind ... python -m mpi4py THIS --child-run ... : -n K python -m mpi4py THIS --child-run ...

Callgrind instruments nothing until the master's loop begins (``--instr-atstart=no``: the
start-up, ~1.3·10^9 instructions of imports, runs uninstrumented, ~10 times faster), and counts
from there to the loop's end: the child calls, through ctypes, two functions of a small C library
built here with callgrind's client requests (``CALLGRIND_START_INSTRUMENTATION`` as the master's
mapper is first asked for a chunk; ``CALLGRIND_DUMP_STATS`` and ``CALLGRIND_STOP_INSTRUMENTATION``
as ``AtlasWriter.end_run`` begins, after the loop's last write). Each configuration runs at two
cell counts N1 < N2, and

    instructions per cell = (loop instructions at N2 - at N1) / (N2 - N1)

so that whatever does not grow with the cells (the first chunks, the tail, the last write's
share) cancels. The workers wait (asleep) for the master to reach ``sweep.run`` before they do:
MPICH's blocking collectives spin, and 32 workers spinning in the job's broadcast while the master
starts under valgrind would take the two cores from it for minutes.

What it means: under callgrind the master runs ~100 times slower than natively, and the native
instant workers answer at once, so the master is always the bottleneck: a reply is waiting nearly every time it polls, and its
count is its work per cell when it is saturated, which is what its ceiling is about. Idle polling
(empty ``Testsome`` passes and sleeps while it waits for workers), which the count would include,
is next to none of it; no cost of a worker's is in it.

Sections (each configuration in fresh processes, its two cell counts one after the other):
- ``serial``: one rank, no MPI (the fake worker called in the master's process: its copy of a
  template is in the count);
- ``ranks``: 3, 5, 9, 17 and 33 ranks, at the automatic chunk size and at a fixed one (4096);
  the spread across rank counts (max / min - 1) of each; the first configuration again at the
  end (its repeatability, in %);
- ``axes``: 3 ranks, the automatic chunk size, 10^2-long axes (a plane) against a 10^6-long axis
  (the second, short axis of 1 or 2 values gives the two cell counts);
- ``functions``: for each chunk setting of ``ranks``, the functions (C symbols, mpi4py's and
  h5py's Cython wrappers among them, and the interpreter's) whose instructions per cell differ most
  between the two extreme rank counts (``callgrind_annotate`` of the loop's dumps, self and
  inclusive).

Results: printed, and written to ``benchmarks/results/master_instructions[_quick].{json,log}``.
Needs valgrind (``apt-get install valgrind``, which brings ``callgrind.h``), a C compiler and the
``mpi`` extra.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import master_ceiling  # noqa: E402  (the same fake workers, job and child run)
from master_ceiling import RESULTS, ROOT, grid_1d, grid_2d, write_job  # noqa: E402

RANK_COUNTS = (3, 5, 9, 17, 33)
FIXED_CHUNK = 4096
TARGET_SPREAD = 0.20           # the target: within 20 % from 3 to 33 ranks
# the cell counts N1 < N2 of each configuration (the plane: N / 100 rows of 100 cells)
CELLS = {"full": (100_000, 200_000), "quick": (2_000, 6_000)}
AXIS_LENGTH = {"full": 10 ** 6, "quick": 10 ** 4}
# the client requests, called through ctypes (callgrind.h's macros are only usable from C)
MARKERS_C = """
#include <valgrind/callgrind.h>
void loop_begins(void) { CALLGRIND_START_INSTRUMENTATION; }
void loop_ends(void) { CALLGRIND_DUMP_STATS_AT("loop"); CALLGRIND_STOP_INSTRUMENTATION; }
"""
MARKERS_ENV = "MASTER_INSTRUCTIONS_MARKERS"   # the library's path, for the children
READY_ENV = "MASTER_INSTRUCTIONS_READY"       # a file the master makes as it enters sweep.run
FLUSH_SECONDS = 1e6   # writes by count (16384 cells), never by the clock, which callgrind slows


def valgrind_command(out_file: Path) -> list[str]:
    return ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}", "--dump-instr=no",
            "--instr-atstart=no", "--quiet"]


def build_markers(work: Path) -> Path:
    """The shared library of MARKERS_C, built in ``work``."""
    source, library = work / "markers.c", work / "libmarkers.so"
    source.write_text(MARKERS_C)
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        sys.exit("master_instructions: no C compiler (cc or gcc) to build the callgrind markers")
    subprocess.run([compiler, "-O1", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return library


def counted_job(work: Path, name: str, grid: str, chunk_size: int | None) -> Path:
    """master_ceiling's job, written by the cell count alone (see FLUSH_SECONDS)."""
    path = write_job(work, name, grid, chunk_size)
    text = path.read_text()
    assert "flush_seconds = 2.0" in text, "master_ceiling.JOB changed: its flush_seconds line is not found"
    path.write_text(text.replace("flush_seconds = 2.0", f"flush_seconds = {FLUSH_SECONDS:g}"))
    return path


def install_markers() -> None:
    """Start callgrind's instrumentation as the master's mapper is first asked for a chunk, dump
    and stop it as ``AtlasWriter.end_run`` begins (after the loop's last write), and make the
    READY_ENV file as the master enters ``sweep.run``. Wrappers in the benchmark's child,
    nothing in the engine."""
    import ctypes

    from rocksweep.atlas.writer import AtlasWriter
    from rocksweep.sweep import engine, transport

    markers = ctypes.CDLL(os.environ[MARKERS_ENV])

    def marked(mapper):
        def wrapped(*args):
            markers.loop_begins()
            yield from mapper(*args)
        return wrapped

    transport.Master.map = marked(transport.Master.map)
    engine._serial_map = marked(engine._serial_map)
    end_run = AtlasWriter.end_run

    def marked_end_run(self, *args, **kwargs):
        markers.loop_ends()
        return end_run(self, *args, **kwargs)

    AtlasWriter.end_run = marked_end_run
    run = engine.run

    def ready_run(*args, **kwargs):
        Path(os.environ[READY_ENV]).touch()
        return run(*args, **kwargs)

    engine.run = ready_run


def wait_for_master(seconds: float = 3600.0) -> None:
    """A worker: sleep until the master has started (its READY_ENV file), so as not to spin in
    MPI's collectives meanwhile."""
    from rocksweep.sweep import engine  # noqa: F401  (the imports done while the master does its own)

    ready, deadline = Path(os.environ[READY_ENV]), time.monotonic() + seconds
    while not ready.exists():
        if time.monotonic() > deadline:
            raise RuntimeError(f"the master did not start within {seconds:g} s ({ready} not made)")
        time.sleep(0.05)


def child_run(args: list[str]) -> None:
    if int(os.environ.get("PMI_RANK", "0")) == 0:
        install_markers()
    else:
        wait_for_master()
    job, out, result, fake, *extra = args
    master_ceiling.child_run(job, out, result, fake, extra)


def command(ranks: int, job: Path, out: Path, result: Path, counts: Path) -> list[str]:
    """The master (rank 0) under callgrind, the other ranks native (mpiexec's MPMD form)."""
    child = [str(Path(__file__).resolve()), "--child-run", str(job), str(out), str(result), "instant"]
    master = valgrind_command(counts) + [sys.executable]
    if ranks == 1:
        return master + child
    mpiexec = shutil.which("mpiexec") or str(Path(sys.executable).parent / "mpiexec")
    return ([mpiexec, "-n", "1"] + master + ["-m", "mpi4py"] + child
            + [":", "-n", str(ranks - 1), sys.executable, "-m", "mpi4py"] + child)


def read_totals(path: Path) -> int:
    """The instructions (Ir) a callgrind output file counts."""
    for line in path.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise ValueError(f"{path}: no `summary:` or `totals:` line: not a callgrind output")


def count(ranks: int, job: Path, work: Path, tag: str, markers: Path) -> dict:
    """One run: the master's instructions in its loop, its callgrind file, its record."""
    out, result, counts, ready = (work / f"{tag}.nc", work / f"{tag}.json", work / f"{tag}.callgrind",
                                  work / f"{tag}.ready")
    for old in list(work.glob(f"{tag}.callgrind*")) + list(work.glob(f"{tag}.json.*")) + [ready]:
        old.unlink(missing_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    env.update({"PYTHONHASHSEED": "0", MARKERS_ENV: str(markers), READY_ENV: str(ready)})
    started = time.perf_counter()
    done = subprocess.run(command(ranks, job, out, result, counts), capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=3600)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise RuntimeError(f"{tag}: the run failed:\n{done.stderr[-4000:]}")
    record = json.loads(Path(f"{result}.0").read_text())
    # the dump at the loop's end is .1; the file without a number holds what ran after it (nothing
    # instrumented: the instrumentation is stopped there)
    loop = work / f"{tag}.callgrind.1"
    if not loop.exists():
        raise RuntimeError(f"{tag}: callgrind made no dump at the loop's end "
                           f"({sorted(p.name for p in work.glob(tag + '.callgrind*'))})")
    row = {"ranks": ranks, "cells": record["cells"], "chunks": record["chunks"], "chunk_size": record["chunk_size"],
           "batches": record["batches"], "blocks": record["blocks"], "loop_instructions": read_totals(loop),
           "after_loop_instructions": read_totals(counts), "wall_seconds": wall,
           "loop_seconds": record["loop_seconds"], "master_cpu_seconds": record["master_cpu_seconds"],
           "loop_file": str(loop)}
    return row


def configuration(label: str, ranks: int, grids: tuple[str, str], chunk: int | None, work: Path,
                  markers: Path) -> dict:
    """Instructions per cell of one configuration from its two cell counts."""
    rows = []
    for i, grid in enumerate(grids):
        job = counted_job(work, f"job{i}", grid, chunk)
        rows.append(count(ranks, job, work, f"{label}_{ranks}_{i}".replace(" ", "_").replace(",", ""), markers))
    low, high = rows
    per_cell = (high["loop_instructions"] - low["loop_instructions"]) / (high["cells"] - low["cells"])
    out = {"label": label, "ranks": ranks, "chunk": chunk or "automatic", "runs": rows, "per_cell": per_cell}
    print(f"{label}, {ranks} rank(s): {per_cell:.1f} instructions a cell (loop {low['loop_instructions']:.4g} -> "
          f"{high['loop_instructions']:.4g} for {low['cells']} -> {high['cells']} cells, chunks {low['chunks']} -> "
          f"{high['chunks']} of {high['chunk_size']}, batches {low['batches']} -> {high['batches']}; wall under "
          f"callgrind {low['wall_seconds']:.0f} + {high['wall_seconds']:.0f} s, master loop "
          f"{low['loop_seconds']:.1f} + {high['loop_seconds']:.1f} s)", flush=True)
    return out


def spread(values: list[float]) -> float:
    return max(values) / min(values) - 1.0


# callgrind_annotate's lines: "1,234,567 (12.34%)  file:function [object]" (valgrind 3.19)
ANNOTATE_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.+?)\s*$")


def function_costs(path: Path, inclusive: bool) -> dict[str, int]:
    done = subprocess.run(["callgrind_annotate", f"--inclusive={'yes' if inclusive else 'no'}", "--threshold=100",
                           str(path)], capture_output=True, text=True, check=True)
    costs: dict[str, int] = {}
    body = False
    for line in done.stdout.splitlines():
        if re.match(r"^\s*Ir\s+file:function", line):
            body = True
            continue
        match = ANNOTATE_LINE.match(line) if body else None
        if match:
            # "file:function [object]" -> "function" (callgrind puts an inlined function's lines under
            # one file or object or another from run to run: by its name alone they add up alike)
            name = re.sub(r"\s+\[[^\]]*\]$", "", match.group(2)).split(":", 1)[-1]
            costs[name] = costs.get(name, 0) + int(match.group(1).replace(",", ""))
    return costs


def growing_functions(low_config: dict, high_config: dict, top: int = 12) -> dict:
    """The functions whose instructions per cell in the loop differ most between two
    configurations (each per cell from its own N1 and N2 runs), self and inclusive."""
    out = {}
    for kind, inclusive in (("self", False), ("inclusive", True)):
        per = []
        for config in (low_config, high_config):
            a, b = config["runs"]
            ca, cb = function_costs(Path(a["loop_file"]), inclusive), function_costs(Path(b["loop_file"]), inclusive)
            cells = b["cells"] - a["cells"]
            per.append({name: (cb.get(name, 0) - ca.get(name, 0)) / cells for name in set(ca) | set(cb)})
        names = set(per[0]) | set(per[1])
        rows = sorted(({"function": n, "low": per[0].get(n, 0.0), "high": per[1].get(n, 0.0),
                        "growth": per[1].get(n, 0.0) - per[0].get(n, 0.0)} for n in names),
                      key=lambda r: -abs(r["growth"]))[:top]
        out[kind] = rows
        print(f"instructions a cell in the loop by function ({kind}), {low_config['label']} at {low_config['ranks']} "
              f"against {high_config['ranks']} ranks, the largest differences:", flush=True)
        for r in rows:
            print(f"  {r['growth']:+9.1f}  ({r['low']:9.1f} -> {r['high']:9.1f})  {r['function'][:110]}", flush=True)
    return out


def plane(cells: int) -> str:
    return grid_2d(cells // 100, 100)


def section_serial(work: Path, size: str, markers: Path) -> dict:
    n1, n2 = CELLS[size]
    return configuration("serial", 1, (plane(n1), plane(n2)), None, work, markers)


def section_ranks(work: Path, size: str, rank_counts: tuple[int, ...], markers: Path,
                  repeat: tuple[str, int] | None = None, chunks: tuple[str, ...] = ("automatic", "fixed")) -> dict:
    """Each rank count at the automatic chunk size, then each at FIXED_CHUNK (``chunks`` says
    which of the two); then one configuration again (its repeatability): ``repeat`` = (chunk
    setting, ranks), by default the first one."""
    n1, n2 = CELLS[size]
    grids = (plane(n1), plane(n2))
    out: dict = {"configurations": [], "spread": {}}
    settings = {"automatic": ("automatic chunk", None), "fixed": (f"chunk {FIXED_CHUNK}", FIXED_CHUNK)}
    for label, chunk in (settings[c] for c in chunks):
        rows = [configuration(label, ranks, grids, chunk, work, markers) for ranks in rank_counts]
        out["configurations"] += rows
        values = [r["per_cell"] for r in rows]
        out["spread"][label] = spread(values)
        print(f"{label}: " + ", ".join(f"{r['ranks']} ranks {r['per_cell']:.1f}" for r in rows)
              + f" instructions a cell; across the rank counts max/min - 1 = {spread(values) * 100:.2f} %", flush=True)
    first = out["configurations"][0] if repeat is None else next(
        c for c in out["configurations"] if (c["chunk"] == "automatic") == (repeat[0] == "automatic")
        and c["ranks"] == repeat[1])
    again = configuration(first["label"] + ", again", first["ranks"], grids,
                          None if first["chunk"] == "automatic" else first["chunk"], work, markers)
    out["repeat"] = {"ranks": first["ranks"], "label": first["label"], "first": first["per_cell"], "again": again["per_cell"],
                     "percent": (again["per_cell"] / first["per_cell"] - 1.0) * 100,
                     "runs_percent": [(b["loop_instructions"] / a["loop_instructions"] - 1.0) * 100
                                      for a, b in zip(first["runs"], again["runs"])],
                     "runs": again["runs"]}
    print(f"repeatability, {first['label']} at {first['ranks']} ranks run again: {out['repeat']['percent']:+.3f} % "
          "a cell; each run's loop instructions " + ", ".join(f"{p:+.3f} %" for p in out["repeat"]["runs_percent"]),
          flush=True)
    return out


def section_axes(work: Path, size: str, markers: Path) -> dict:
    """3 ranks, the automatic chunk size: one long axis (after a short one of 1 or 2 values, so
    that a chunk runs along it in C order) against a plane of 10^2-long axes, the same cells."""
    length = AXIS_LENGTH[size]
    flat = configuration("10^2-long axes", 3, (plane(length), plane(2 * length)), None, work, markers)
    axis = configuration(f"one {length}-long axis", 3,
                         tuple(f"A_v = {{ start = 0.0, stop = 2.0, num = {k} }}\n" + grid_1d(length) for k in (1, 2)),
                         None, work, markers)
    ratio = axis["per_cell"] / flat["per_cell"]
    print(f"axes: the long axis over the plane, instructions a cell: {ratio:.3f}", flush=True)
    return {"plane": flat, "axis": axis, "axis_over_plane": ratio}


SECTIONS = ("serial", "ranks", "axes", "functions")


class Tee:
    """stdout also into the log file."""

    def __init__(self, path: Path) -> None:
        self.file, self.stdout = open(path, "w"), sys.stdout

    def write(self, text: str) -> None:
        self.stdout.write(text)
        self.file.write(text)

    def flush(self) -> None:
        self.stdout.flush()
        self.file.flush()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="tiny grids: a smoke run, not the figures")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--ranks", nargs="+", type=int, default=list(RANK_COUNTS), help="the rank counts of `ranks`")
    parser.add_argument("--chunks", nargs="+", choices=("automatic", "fixed"), default=["automatic", "fixed"],
                        help="the chunk settings of `ranks`: the automatic size, FIXED_CHUNK cells, or both")
    parser.add_argument("--repeat", nargs=2, metavar=("CHUNK", "RANKS"), default=None,
                        help="the configuration of `ranks` run again: `automatic` or `fixed`, and a rank count "
                             "(by default the first one)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="the directory of the results files")
    parser.add_argument("--name", default="", help="a suffix of the results files' name")
    parser.add_argument("--child-run", nargs="+", metavar="ARG", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_run:
        child_run(args.child_run)
        return
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        sys.exit("master_instructions: valgrind is not installed (apt-get install valgrind)")
    size = "quick" if args.quick else "full"
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"master_instructions{args.name}{'_quick' if args.quick else ''}"
    repeat = None if args.repeat is None else (args.repeat[0], int(args.repeat[1]))
    if repeat is not None and (repeat[0] not in args.chunks or repeat[1] not in args.ranks):
        parser.error(f"--repeat: CHUNK is one of --chunks {args.chunks} and RANKS one of --ranks {args.ranks} "
                     f"(got {args.repeat})")
    sys.stdout = Tee(stem.with_suffix(".log"))
    work = Path(tempfile.mkdtemp(prefix="master_instructions_", dir=os.environ.get("TMPDIR", "/tmp")))
    report: dict = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                                "load_average_at_start": os.getloadavg()},
                    "quick": args.quick, "cells": CELLS[size], "valgrind": subprocess.run(
                        ["valgrind", "--version"], capture_output=True, text=True).stdout.strip()}
    print(f"master_instructions: cells N1, N2 = {CELLS[size]}, {report['valgrind']}, load average "
          f"{report['machine']['load_average_at_start']}", flush=True)
    try:
        markers = build_markers(work)
        if "serial" in args.only:
            report["serial"] = section_serial(work, size, markers)
        if "ranks" in args.only:
            report["ranks"] = section_ranks(work, size, tuple(args.ranks), markers, repeat, tuple(args.chunks))
        if "axes" in args.only:
            report["axes"] = section_axes(work, size, markers)
        if "functions" in args.only and "ranks" in report:
            # every chunk setting, within 20 % or not: what grows with the ranks, however little
            report["functions"] = {}
            configs = report["ranks"]["configurations"]
            for label in dict.fromkeys(c["label"] for c in configs):
                mine = [c for c in configs if c["label"] == label]
                low, high = min(mine, key=lambda c: c["ranks"]), max(mine, key=lambda c: c["ranks"])
                report["functions"][label] = growing_functions(low, high)
        table(report)
        for config in _configurations(report):
            for run in config["runs"]:
                run.pop("loop_file", None)
        stem.with_suffix(".json").write_text(json.dumps(report, indent=2) + "\n")
        print(f"written: {stem.with_suffix('.json')}, {stem.with_suffix('.log')}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def table(report: dict) -> None:
    """The instructions a cell of every configuration, as a markdown table."""
    if "ranks" in report:
        configs = report["ranks"]["configurations"]
        counts = sorted({c["ranks"] for c in configs})
        print("\n| instructions a cell, master's loop | " + " | ".join(f"{n} ranks" for n in counts)
              + " | max/min - 1 |\n|---|" + "---|" * (len(counts) + 1))
        for label, value in report["ranks"]["spread"].items():
            by = {c["ranks"]: c for c in configs if c["label"] == label}
            print(f"| {label} | " + " | ".join(f"{by[n]['per_cell']:.1f} ({by[n]['runs'][1]['chunks']} chunks)"
                                               for n in counts) + f" | {value * 100:.2f} % |")
        r = report["ranks"]["repeat"]
        print(f"| repeat at {r['ranks']} ranks ({r['label']}) | {r['again']:.1f}: {r['percent']:+.3f} % |")
    if "serial" in report:
        print(f"| serial (no MPI) | {report['serial']['per_cell']:.1f} |")
    if "axes" in report:
        a = report["axes"]
        print(f"| 3 ranks, 10^2-long axes / one long axis | {a['plane']['per_cell']:.1f} / {a['axis']['per_cell']:.1f}: "
              f"{a['axis_over_plane']:.3f} |")
    print(flush=True)


def _configurations(report: dict) -> list[dict]:
    out = [report["serial"]] if "serial" in report else []
    out += report.get("ranks", {}).get("configurations", [])
    out += [report["ranks"]["repeat"]] if "ranks" in report else []
    out += [report["axes"][k] for k in ("plane", "axis")] if "axes" in report else []
    return out


if __name__ == "__main__":
    main()
