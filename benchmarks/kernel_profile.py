"""Where the kernel's time goes, function by function: perf's sampling profile of the compiled kernel.

    python benchmarks/kernel_profile.py [--seconds 12] [--cells NAME ...] [--method taylor] [--exponent]
                                        [--out DIR] [--tag TAG]

Each cell runs in a child process under ``perf record -e cpu-clock`` (a software clock, so it
works where the machine has no hardware counters; Debian's ``linux-perf``). The child compiles the
kernel afresh into a temporary numba cache (a kernel loaded from the cache carries no symbol
table), writes perf's map of the JIT'd code (``/tmp/perf-PID.map``: every function of every
library the kernel links, at the address LLVM put it), then runs the cell again and again for
``--seconds`` CPU seconds. The samples in the JIT'd code and in libm (the sines, cosines and powers
the kernel calls) are its time; the Python around the calls, the compiler and the interpreter are
dropped, and the shares are of what is left.

A numba function that LLVM inlined into its caller counts as the caller's: what is named is what
was left a function of its own (the event loop's parts, the series, the bounds, the root searches
are). libm's functions are listed apart: who calls them is not recorded (no call graphs through
JIT'd code).

The cells are ``kernel_ablation.py``'s (the (1,1) orbit, the headline cell, free rocking: the
kernel's own settings, rtol 1e-10 unless ``--rtol``, strobes over the last quarter) and the damped and undamped
chaotic windows of ``work_precision.py``.

Printed and written (``kernel_profile[_TAG].json``): per cell, the samples, the kernel's share of
them and each function's share of the kernel's samples; then the shares of the kernel's parts
(``GROUPS``; ``--groups FILE`` prints them for a written profile). A sample is 1/4999 s of CPU: at the
default 12 s a share of 1 % is ~600 samples, so the shares are good to a few tenths of a percent.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

PSI = math.atan(0.25)
OMEGA = 15.708
FREQUENCY = 4999  # samples per CPU second (a prime: no beat with a periodic loop)
# name -> (A_h, A_v, e, theta0, dtheta0, t_end): kernel_ablation.py's cells and two chaotic windows
CELLS = {
    "(1,1) orbit (3, 0)": (3.0, 0.0, 0.912, 0.0, 0.1, 800.0),
    "headline (3, 2.3)": (3.0, 2.3, 0.912, 0.0, 0.1, 800.0),
    "free rocking, Theta0 = 0.5": (0.0, 0.0, 1.0, 0.5, 0.0, 105.5),
    "damped chaotic (4, 2.8)": (4.0, 2.8, 0.912, 0.0, 0.1, 8.0),
    # work_precision's undamped chaotic case, where heyoka leads most at equal error
    "undamped chaotic (3, 0, e = 1)": (3.0, 0.0, 1.0, 0.1, 0.5, 20.0),
}
# The kernel's parts, by the functions that do them (the first group whose prefix matches; libm's
# sines, cosines and powers apart, as their callers are not recorded)
GROUPS = (
    ("contact: screens, force series, scans", ("contact.", "taylor.force_", "taylor._force_", "taylor._split_size",
                                                "loop._scan_contact", "polynomial.minimum_bound",
                                                "polynomial.curvature_bound")),
    ("the state's series and its polynomial", ("taylor.", "polynomial.deflate")),
    ("events on the step: bounds, roots, peaks, samples", ("polynomial.", "loop._taylor_events", "loop._close_step",
                                                            "loop._find_", "loop._turning_height", "samples.")),
    ("the loop and its impacts", ("loop.", "impact.", "rest.", "tangent.", "candidates.", "records.", "dynamics.",
                                  "NRT_")),
)
LIBM = "sines, cosines, powers (libm)"
LIBRARIES = ("libm.so",)  # what the kernel calls besides itself: the sines, cosines and powers (libc is the interpreter's)


def _short_name(symbol: str) -> str:
    """rocksweep.kernel.taylor.series from numba's mangled symbol (a name of its own otherwise)."""
    match = re.match(r"(?:cfunc\.)?_ZN(?:\d+NumbaEnv)?(.*)", symbol)
    if not match:
        return symbol
    text, parts, i = match.group(1), [], 0
    while i < len(text) and text[i].isdigit():
        j = i
        while j < len(text) and text[j].isdigit():
            j += 1
        length = int(text[i:j])
        parts.append(text[j:j + length])
        i = j + length
    name = ".".join(parts) if parts else symbol
    return name.replace("_3clocals_3e", "<locals>")


def write_perf_map(dispatcher) -> int:
    """perf's map of every function the compiled ``dispatcher`` links: /tmp/perf-PID.map, one line
    'start size name' per function (its size: up to the next function's start). Returns the count."""
    library = dispatcher.overloads[dispatcher.signatures[0]].library
    addresses: dict[int, str] = {}
    seen: set[int] = set()

    def walk(lib) -> None:
        if id(lib) in seen:
            return
        seen.add(id(lib))
        module = lib._final_module
        if module is None:
            raise RuntimeError("the kernel was loaded from numba's cache: it has no symbols to map")
        for function in module.functions:
            if not function.is_declaration:
                address = lib.get_pointer_to_function(function.name)
                if address:
                    addresses[address] = _short_name(function.name)
        for linked in lib._linking_libraries:
            walk(linked)

    walk(library)
    ordered = sorted(addresses.items())
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as out:
        for k, (address, name) in enumerate(ordered):
            size = ordered[k + 1][0] - address if k + 1 < len(ordered) else 1 << 16
            out.write(f"{address:x} {min(size, 1 << 20):x} {name}\n")
    return len(ordered)


def child(cell_name: str, seconds: float, method: str, exponent: bool, rtol: float) -> None:
    """Inside perf: compile, map, and run the cell for ``seconds`` of CPU time."""
    import numpy as np

    import rocksweep  # noqa: F401
    from rocksweep.cell import cell_run, parameter_vector
    from rocksweep.kernel import loop

    A_h, A_v, e, theta0, dtheta0, t_end = CELLS[cell_name]
    par = parameter_vector(A_h, A_v, e, OMEGA, OMEGA, 0.0, 0.0, PSI)
    strobes = np.arange(0.75 * t_end, t_end, 2 * math.pi / OMEGA)
    run = cell_run(par, method=method, rtol=rtol, atol=1e-2 * rtol)

    def once():
        return run.from_state(0.0, (theta0, dtheta0), t_end, strobes=strobes, lyapunov=exponent,
                              lyapunov_from=0.75 * t_end)[1]

    record = once()
    functions = write_perf_map(loop.simulate_cell)
    start = time.process_time()
    runs = 0
    while time.process_time() - start < seconds:
        once()
        runs += 1
    print(json.dumps(dict(pid=os.getpid(), steps=int(record["n_steps"]), runs=runs, functions=functions,
                          ms_per_run=(time.process_time() - start) / runs * 1e3)))


def shares(data: Path, pid_dso: str = "[JIT]") -> tuple[int, int, list[tuple[str, str, int]]]:
    """(all samples, the kernel's samples, [(where, function, samples)]) from ``perf report``."""
    text = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "--sort", "dso,symbol", "-F",
                           "sample,dso,symbol", "--field-separator", "\t"],
                          capture_output=True, text=True, check=True).stdout
    total, rows = 0, []
    for line in text.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split("\t")
        if len(fields) < 3:
            continue
        samples = int(fields[0].strip())
        dso = fields[1].strip()
        symbol = re.sub(r"^\[\.\]\s*", "", fields[2].strip())
        total += samples
        if dso.startswith(pid_dso):
            rows.append(("kernel", symbol, samples))
        elif any(dso.startswith(lib) for lib in LIBRARIES):
            rows.append((dso.split(".so")[0], symbol, samples))
    merged: dict[tuple[str, str], int] = {}
    for where, symbol, samples in rows:
        if where == "kernel":
            symbol = symbol.removeprefix("rocksweep.").removeprefix("kernel.")
        merged[(where, symbol)] = merged.get((where, symbol), 0) + samples
    ordered = sorted(((w, s, n) for (w, s), n in merged.items()), key=lambda row: -row[2])
    return total, sum(n for _, _, n in ordered), ordered


def group_shares(functions: list[dict]) -> dict[str, float]:
    """The kernel's share of each of GROUPS (and libm's, and the rest unnamed) from a cell's functions."""
    shares = {name: 0.0 for name, _ in GROUPS}
    shares[LIBM] = 0.0
    shares["other"] = 0.0
    for row in functions:
        if row["where"] != "kernel":
            shares[LIBM] += row["share"]
            continue
        for name, prefixes in GROUPS:
            if row["function"].startswith(prefixes):
                shares[name] += row["share"]
                break
        else:
            shares["other"] += row["share"]
    return shares


def print_groups(cells: list[dict]) -> None:
    """A table of the groups' shares, one column per cell."""
    names = [name for name, _ in GROUPS] + [LIBM, "other"]
    print("| part of the kernel | " + " | ".join(cell["cell"] for cell in cells) + " |")
    print("|---|" + "---|" * len(cells))
    tables = [group_shares(cell["functions"]) for cell in cells]
    for name in names:
        print(f"| {name} | " + " | ".join(f"{table[name] * 100:.1f} %" for table in tables) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--seconds", type=float, default=12.0, help="CPU seconds of runs per cell")
    parser.add_argument("--cells", nargs="+", choices=list(CELLS), default=list(CELLS))
    parser.add_argument("--method", default="taylor")
    parser.add_argument("--exponent", action="store_true", help="with the Lyapunov exponent's tangent")
    parser.add_argument("--rtol", type=float, default=1e-10, help="the kernel's rtol (atol: 1e-2 rtol)")
    parser.add_argument("--top", type=int, default=25, help="functions printed per cell")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--tag", default="", help="kernel_profile_TAG.json")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--groups", type=Path, metavar="JSON", help="print a written profile's groups, then exit")
    args = parser.parse_args()
    if args.groups:
        print_groups(json.loads(args.groups.read_text())["cells"])
        return
    if args.child:
        child(args.child, args.seconds, args.method, args.exponent, args.rtol)
        return
    if shutil.which("perf") is None:
        raise SystemExit("kernel_profile.py needs perf (Debian: apt-get install linux-perf)")
    results = []
    for cell_name in args.cells:
        with tempfile.TemporaryDirectory() as tmp:
            data = Path(tmp) / "perf.data"
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba_cache"))
            command = ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(FREQUENCY), "-o", str(data),
                       sys.executable, __file__, "--child", cell_name, "--seconds", str(args.seconds),
                       "--method", args.method, "--rtol", repr(args.rtol)] + (["--exponent"] if args.exponent else [])
            done = subprocess.run(command, env=env, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"perf record failed for {cell_name!r}:\n{done.stderr[-2000:]}")
            facts = json.loads(done.stdout.strip().splitlines()[-1])
            total, kernel, rows = shares(data)
            Path(f"/tmp/perf-{facts['pid']}.map").unlink(missing_ok=True)
        print(f"{cell_name}: {facts['steps']} steps, {facts['runs']} runs of {facts['ms_per_run']:.2f} ms; "
              f"{kernel} of {total} samples in the kernel and libm ({facts['functions']} functions mapped)")
        listed = []
        for where, symbol, samples in rows:
            share = samples / kernel
            listed.append(dict(where=where, function=symbol, samples=samples, share=share))
        for row in listed[:args.top]:
            label = row["function"] if row["where"] == "kernel" else f"{row['function']} ({row['where']})"
            print(f"  {row['share'] * 100:5.1f} %  {label}")
        results.append(dict(cell=cell_name, steps=facts["steps"], runs=facts["runs"],
                            ms_per_run=facts["ms_per_run"], samples=total, kernel_samples=kernel,
                            functions=listed))
    print_groups(results)
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"kernel_profile_{args.tag}.json" if args.tag else "kernel_profile.json"
    (args.out / name).write_text(json.dumps(dict(seconds=args.seconds, method=args.method, exponent=args.exponent, rtol=args.rtol,
                                                 frequency=FREQUENCY, cells=results), indent=1))
    print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
