"""Is the machine itself slower at times? A fixed loop timed beside the kernel, pair by pair.

    python benchmarks/machine_speed.py [--pairs 30] [--processes 3] [--out DIR]

Each of ``--processes`` child processes alternates, ``--pairs`` times, a fixed numba loop (eight
independent multiply-add chains over a 1024-double array, 3e6 iterations: throughput-bound
arithmetic like the kernel's, with no memory traffic beyond L1) and one run of a rocking cell by
the Taylor kernel (A_h = 3, e = 1, tau to 800, strobes from 600), CPU seconds of each. If both
slow down together, in the same pairs, the time moved with the machine (another tenant on the
core, the host's frequency), not with the code or its memory layout; a benchmark that compares two
programs timed at different moments then compares the moments.

Prints, per process, the fixed loop's and the kernel's median, fastest and slowest times, the
fraction of pairs in which the fixed loop ran more than 1.3x its fastest, and the correlation of
the two series; writes ``machine_speed.json``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, sys, time
import numpy as np
from numba import njit
import rocksweep


@njit(cache=False)
def fixed_loop(a, n):
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    for i in range(n):
        j = i & 1023
        s0 += a[j] * 1.0001
        s1 += a[j ^ 1] * 0.9999
        s2 += a[j ^ 2] * 1.0002
        s3 += a[j ^ 3] * 0.9998
        s4 += a[j ^ 4] * 1.0003
        s5 += a[j ^ 5] * 0.9997
        s6 += a[j ^ 6] * 1.0004
        s7 += a[j ^ 7] * 0.9996
    return s0 + s1 + s2 + s3 + s4 + s5 + s6 + s7


a = np.linspace(0.5, 1.5, 1024)
fixed_loop(a, 10)
cell = dict(A_h=3.0, A_v=0.0, e=1.0, t_end=800.0, strobe_from=600.0, method="taylor")
rocksweep.simulate(**cell)
loop, kernel = [], []
for _ in range(int(sys.argv[1])):
    t = time.process_time(); fixed_loop(a, 3_000_000); loop.append(time.process_time() - t)
    t = time.process_time(); rocksweep.simulate(**cell); kernel.append(time.process_time() - t)
print(json.dumps(dict(loop=loop, kernel=kernel)))
"""


def summary(loop: list[float], kernel: list[float]) -> dict:
    loop_ms, kernel_ms = np.array(loop) * 1e3, np.array(kernel) * 1e3
    return dict(loop_median_ms=float(np.median(loop_ms)), loop_fastest_ms=float(loop_ms.min()),
                loop_slowest_ms=float(loop_ms.max()), kernel_median_ms=float(np.median(kernel_ms)),
                kernel_fastest_ms=float(kernel_ms.min()), kernel_slowest_ms=float(kernel_ms.max()),
                slow_pairs=float(np.mean(loop_ms > 1.3 * loop_ms.min())),
                correlation=float(np.corrcoef(loop_ms, kernel_ms)[0, 1]) if loop_ms.std() > 0 else float("nan"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--pairs", type=int, default=30)
    parser.add_argument("--processes", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    runs = []
    for process in range(args.processes):
        done = subprocess.run([sys.executable, "-c", CHILD, str(args.pairs)], capture_output=True, text=True,
                              cwd=tempfile.gettempdir(), check=True)
        measured = json.loads(done.stdout.strip().splitlines()[-1])
        measured["summary"] = summary(measured["loop"], measured["kernel"])
        runs.append(measured)
        s = measured["summary"]
        print(f"process {process + 1}: fixed loop {s['loop_median_ms']:.1f} ms median ({s['loop_fastest_ms']:.1f}"
              f"-{s['loop_slowest_ms']:.1f}), kernel {s['kernel_median_ms']:.1f} ms ({s['kernel_fastest_ms']:.1f}"
              f"-{s['kernel_slowest_ms']:.1f}); pairs with the loop > 1.3x its fastest {100 * s['slow_pairs']:.0f} %; "
              f"correlation {s['correlation']:.2f}")
    loop = [t for r in runs for t in r["loop"]]
    kernel = [t for r in runs for t in r["kernel"]]
    whole = summary(loop, kernel)
    print(f"all pairs: correlation {whole['correlation']:.2f}, the loop's slowest / fastest "
          f"{whole['loop_slowest_ms'] / whole['loop_fastest_ms']:.2f}, the kernel's "
          f"{whole['kernel_slowest_ms'] / whole['kernel_fastest_ms']:.2f}")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "machine_speed.json"
    path.write_text(json.dumps(dict(pairs=args.pairs, processes=runs, all_pairs=whole), indent=1))
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
