"""What numba charges for each array a compiled function returns to Python, and how many times
``numba.core.serialize._numba_unpickle`` runs in one ``rocksweep.simulate`` call.

    python benchmarks/returned_arrays.py [--repeats 20000] [--rounds 7] [--out DIR]

Why it runs: numba boxes an array it returns through ``NRT_adapt_ndarray_to_python_acqref``, and
``pythonapi.nrt_adapt_ndarray_to_python`` hands it the array's Python type (``numpy.ndarray``),
embedded in the compiled code as a pickle that ``numba_unpickle`` (numba's ``_helperlib.c``) turns
back into the object at every call: two bytes objects and a call of ``_numba_unpickle``, which
finds the type in its memo (numba pull request #5922). So it runs once per array returned;
``simulate_cell`` returns six (the samples' Theta and Theta', the impact times and speeds, the
strobe points' Theta and Theta').

Timed interleaved (CPU seconds per call, the fastest of the rounds): three compiled functions
of one array argument that return nothing, one new empty array, six new empty arrays, and one
that fills six arrays it is given instead; and the number of ``_numba_unpickle`` calls in 200
``rocksweep.simulate`` calls (cProfile). Written: ``returned_arrays.json``.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import math
import pstats
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parent.parent


@njit(cache=False)
def returns_nothing(a):
    return 0


@njit(cache=False)
def returns_one(a):
    return np.empty(0)


@njit(cache=False)
def returns_six(a):
    return np.empty(0), np.empty(0), np.empty(0), np.empty(0), np.empty(0), np.empty(0)


@njit(cache=False)
def fills_six(a, b, c, d, e, f):
    a[:] = 0.0
    return 0


def per_call(function, repeats: int) -> float:
    start = time.process_time()
    for _ in range(repeats):
        function()
    return (time.process_time() - start) / repeats


def unpickle_calls(calls: int = 200) -> float:
    """``_numba_unpickle`` calls per ``rocksweep.simulate`` call (the paper cell to tau = 0.01)."""
    import rocksweep

    rocksweep.simulate(A_h=3.0, A_v=2.3, e=0.912, t_end=0.01)
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(calls):
        rocksweep.simulate(A_h=3.0, A_v=2.3, e=0.912, t_end=0.01)
    profile.disable()
    stats = pstats.Stats(profile).stats
    found = sum(record[1] for (path, _, name), record in stats.items()
                if name == "_numba_unpickle" and path.endswith("serialize.py"))
    return found / calls


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--repeats", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    a = np.empty(3)
    given = [np.empty(0) for _ in range(6)]
    timed = {"returns nothing": lambda: returns_nothing(a), "returns one array": lambda: returns_one(a),
             "returns six arrays": lambda: returns_six(a), "fills six given arrays": lambda: fills_six(*given)}
    for function in timed.values():   # compiled before timing
        function()
    best = {name: math.inf for name in timed}
    for _ in range(args.rounds):
        for name, function in timed.items():
            best[name] = min(best[name], per_call(function, args.repeats) * 1e9)
    per_array = (best["returns six arrays"] - best["returns nothing"]) / 6.0
    out = dict(repeats=args.repeats, rounds=args.rounds, nanoseconds_per_call=best,
               nanoseconds_per_returned_array=per_array, unpickle_calls_per_simulate=unpickle_calls())
    print(f"nanoseconds per call (fastest of {args.rounds} rounds of {args.repeats})")
    for name, value in best.items():
        print(f"  {name:>22}: {value:7.0f}")
    print(f"each returned array: {per_array:.0f} ns; _numba_unpickle calls per simulate: "
          f"{out['unpickle_calls_per_simulate']:g}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "returned_arrays.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
