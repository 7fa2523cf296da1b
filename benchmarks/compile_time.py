"""How long the kernel takes to compile afresh, and to load from numba's cache, revision beside revision.

    python benchmarks/compile_time.py [REV ...] [--worktree] [--repeats 1] [--top 12] [--out DIR] [--tag TAG]

A user's first run and every fresh CI machine pay the kernel's compile once (numba caches it on
disk); a change that makes the kernel faster can make that wait much longer (inlining), so the two
are measured together: this script for the compile, ``compare_revisions.py`` for the kernel.

Each tree (REV as ``compare_revisions.py`` lays it out; ``--worktree`` or no REV: the working tree)
runs in a child process with NUMBA_CACHE_DIR pointed at an empty folder. The child imports
rocksweep, then runs a rocking cell by the Taylor kernel without and then with the
Lyapunov exponent, timing each first call (the tangent's code is compiled with the rest at the
first call: the second shows whatever a run with the exponent would still compile). numba's compile events give each function's compile time (inclusive of the
callees compiled inside it) and the time spent under the LLVM lock (optimisation and machine
code), the rest being numba's own passes (typing, inlining, lowering). A second child then loads
the same cache and runs the same calls: what a later run pays.

The trees run one after the other, ``--repeats`` times each, interleaved; printed are the medians.
Written: ``compile_time[_TAG].json`` under ``--out``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from compare_revisions import _tree, run_child  # noqa: E402

CHILD = r"""
import json, sys, time
from numba.core import event
sys.path.insert(0, sys.argv[1])
from compile_time import compile_seconds
recorder = event.RecordingListener()
for kind in ("numba:compile", "numba:llvm_lock"):
    event.register(kind, recorder)
start = time.perf_counter()
import rocksweep
imported = time.perf_counter()
kw = dict(A_h=0.12, A_v=0.05, Omega=8.0, t_end=40.0, method="taylor")
rocksweep.simulate(**kw)
without = time.perf_counter()
rocksweep.simulate(**kw, lyapunov=True)
with_exponent = time.perf_counter()
functions, llvm = compile_seconds(recorder.buffer)
print(json.dumps(dict(import_seconds=imported - start, first_call_seconds=without - imported,
                      exponent_call_seconds=with_exponent - without, llvm_seconds=llvm, functions=functions)))
"""


def compile_seconds(buffer: list) -> tuple[dict[str, float], float]:
    """From a numba event recorder's buffer of (time, event): each function's compile seconds
    (summed over its signatures, including the callees compiled inside it) and the seconds under
    the LLVM lock, summed over its intervals (an interval inside another counted once)."""
    started: dict[tuple[str, str], float] = {}
    functions: dict[str, float] = {}
    llvm, depth, llvm_start = 0.0, 0, 0.0
    for stamp, ev in buffer:
        if ev.kind == "numba:llvm_lock":
            if ev.is_start:
                depth += 1
                llvm_start = stamp if depth == 1 else llvm_start
            else:
                depth -= 1
                llvm += stamp - llvm_start if depth == 0 else 0.0
            continue
        if ev.kind != "numba:compile":
            continue
        function = ev.data["dispatcher"].py_func
        name = f"{function.__module__}.{function.__qualname__}"
        key = (name, str(ev.data["args"]))
        if ev.is_start:
            started[key] = stamp
        else:
            functions[name] = functions.get(name, 0.0) + stamp - started.pop(key)
    return functions, llvm


def measure(tree: Path) -> dict:
    with tempfile.TemporaryDirectory(prefix="rocksweep-compile-") as cache:
        fresh = run_child(tree, CHILD, str(ROOT / "benchmarks"), cache=Path(cache))
        cached = run_child(tree, CHILD, str(ROOT / "benchmarks"), cache=Path(cache))
    fresh["compile_seconds"] = fresh["first_call_seconds"] + fresh["exponent_call_seconds"]
    fresh["load_seconds"] = cached["first_call_seconds"] + cached["exponent_call_seconds"]
    fresh["load_import_seconds"] = cached["import_seconds"]
    return fresh


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("revisions", nargs="*", help="git revisions (none: the working tree)")
    parser.add_argument("--worktree", action="store_true", help="the working tree too, after the revisions")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--top", type=int, default=12, help="functions printed per tree")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--tag", default="")
    args = parser.parse_args(argv)
    names = list(args.revisions) + (["worktree"] if args.worktree or not args.revisions else [])
    runs: dict[str, list[dict]] = {name: [] for name in names}
    trees = {name: _tree(None if name == "worktree" else name) for name in names}
    for _ in range(args.repeats):
        for name in names:
            runs[name].append(measure(trees[name]))
    summary = {}
    fields = ("compile_seconds", "first_call_seconds", "exponent_call_seconds", "llvm_seconds", "load_seconds",
              "import_seconds")
    print(f"{'tree':>12} {'compile s':>10} {'no exp.':>8} {'exp.':>8} {'LLVM s':>8} {'numba s':>8} {'cached s':>9}")
    for name, measured in runs.items():
        median = {field: statistics.median(m[field] for m in measured) for field in fields}
        functions = {f: statistics.median(m["functions"].get(f, 0.0) for m in measured)
                     for f in measured[0]["functions"]}
        median["numba_seconds"] = median["compile_seconds"] - median["llvm_seconds"]
        summary[name] = dict(median=median, runs=measured)
        print(f"{name:>12} {median['compile_seconds']:10.1f} {median['first_call_seconds']:8.1f} "
              f"{median['exponent_call_seconds']:8.1f} {median['llvm_seconds']:8.1f} {median['numba_seconds']:8.1f} "
              f"{median['load_seconds']:9.2f}")
        for function, seconds in sorted(functions.items(), key=lambda kv: -kv[1])[:args.top]:
            print(f"{'':>14}{seconds:8.1f} s  {function} (with its callees)")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / (f"compile_time_{args.tag}.json" if args.tag else "compile_time.json")
    path.write_text(json.dumps(dict(trees=names, repeats=args.repeats, summary=summary), indent=1))
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
