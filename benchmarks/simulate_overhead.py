"""What a ``rocksweep.simulate`` call costs around the kernel: validation, the strobe times, the run
description, the Response, against the kernel call itself.

    python benchmarks/simulate_overhead.py [--repeats 2000] [--rounds 7] [--out DIR]

A cell of the paper (A_h = 3, A_v = 2.3, e = 0.912) run to tau = 0.01: the kernel's own work is
then its set-up and one step, so that what ``simulate`` adds shows. Timed in one process,
interleaved round by round (CPU seconds, ``time.process_time``; the fastest round of each kept):

- ``simulate``: the whole call, as an atlas cell makes it;
- ``from_state``: ``Response.run.from_state`` with the same times, the kernel call alone with its
  argument conversion;
- ``simulate_cell``: ``rocksweep.kernel.loop.simulate_cell`` with every argument prepared, numba's
  dispatch and the kernel's set-up.

Printed and written (``simulate_overhead.json``): microseconds per call of each, and the overhead
of ``simulate`` before and after the kernel (``simulate`` minus ``from_state``). An early-stopped
periodic atlas cell costs about 2 ms, so 90 us of overhead is 4 % of it.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CELL = dict(A_h=3.0, A_v=2.3, e=0.912)
T_END = 0.01


def per_call(function, repeats: int) -> float:
    start = time.process_time()
    for _ in range(repeats):
        function()
    return (time.process_time() - start) / repeats


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)

    import rocksweep
    from rocksweep.kernel import loop

    response = rocksweep.simulate(t_end=T_END, **CELL)
    run = response.run
    strobes = response.strobe_times
    result = np.zeros(1, dtype=loop.RESULT)
    tangent = np.array([math.sqrt(0.5), math.sqrt(0.5)])
    force_seed = np.array(run.force_seed)
    empty = np.empty(0)

    def whole():
        rocksweep.simulate(t_end=T_END, **CELL)

    def kernel_call():
        run.from_state(0.0, (0.0, 0.0), T_END, strobes=strobes, lyapunov_from=0.75 * T_END)

    def raw():
        loop.simulate_cell(run.par, 0.0, 0.0, 0.0, tangent, T_END, empty, strobes, 0.75 * T_END, False, run.rtol,
                           run.atol, run.theta_overturn, run.over_pivot, run.max_steps, run.max_events, run.method,
                           run.paper_step, 0, 1e-5, 0.0, force_seed, result)

    timed = {"simulate": whole, "from_state": kernel_call, "simulate_cell": raw}
    best = {name: math.inf for name in timed}
    for _ in range(args.rounds):
        for name, function in timed.items():
            best[name] = min(best[name], per_call(function, args.repeats))
    micro = {name: seconds * 1e6 for name, seconds in best.items()}
    out = dict(cell=CELL, t_end=T_END, repeats=args.repeats, rounds=args.rounds, microseconds_per_call=micro,
               overhead_microseconds=micro["simulate"] - micro["from_state"],
               argument_conversion_microseconds=micro["from_state"] - micro["simulate_cell"])
    for name, value in micro.items():
        print(f"{name:>14}: {value:7.1f} us per call")
    print(f"simulate's overhead around the kernel: {out['overhead_microseconds']:.1f} us "
          f"({micro['simulate'] / micro['from_state']:.2f}x the kernel call); from_state's argument conversion "
          f"{out['argument_conversion_microseconds']:.1f} us")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "simulate_overhead.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
