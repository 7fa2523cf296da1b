"""What a run's renewed force extremes cost it: the run told its own final extremes up front.

    python benchmarks/seeded_extremes.py [--rounds 15] [--seconds 0.3] [--out DIR]

The kernel keeps the running minimum of N and maximum of |F|/N, and screens, builds the force
series for and scans a step only where its bounds leave room for N = 0 or for a new extreme
(``rocksweep.kernel.contact``). While the running extremes are still far from the run's final
ones, steps get that work that could beat the running extreme but not the final one. A run
seeded with its own final extremes (``CellRun.seeded``, as a continuation of a cell is) does it
only on the steps that could beat those. The seed is one ulp short of each (min N one ulp above,
max |F|/N one ulp below), so that the seeded run must still find both itself: it must end with
the unseeded run's extremes to the bit (``same_answers``; a seed equal to them would be reported
back whatever the run scanned). With the kernel's screens as they are, the time the seed saves
is what any scheme of deferred or reordered scans could save at most (keeping candidate steps
and scanning them later, most promising first, pays to keep them and still does the seeded
run's work); tighter or cheaper screens are another matter.

Timed interleaved, the order alternating round by round (CPU seconds per run, the fastest round
of each), on the cells of ``kernel_profile.py``. Written: ``seeded_extremes.json``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from kernel_profile import CELLS, OMEGA, PSI  # noqa: E402
from simulate_overhead import per_call  # noqa: E402

import rocksweep  # noqa: E402


def _same(a, b) -> bool:
    """Equal to the bit, NaN equal to NaN (t_liftoff is NaN where the block never lifts off)."""
    return a == b or (math.isnan(a) and math.isnan(b))


def measure(name: str, rounds: int, seconds: float) -> dict:
    A_h, A_v, e, theta0, dtheta0, t_end = CELLS[name]
    response = rocksweep.simulate(A_h=A_h, A_v=A_v, e=e, Omega=OMEGA, psi=PSI, theta0=theta0, dtheta0=dtheta0,
                                  t_end=t_end)
    unseeded = response.run
    seeded = unseeded.seeded(math.nextafter(response.min_normal_force, math.inf),
                             math.nextafter(response.mu_required, -math.inf))
    start = (theta0, dtheta0)
    _, plain_result = unseeded.from_state(0.0, start, t_end)
    _, seeded_result = seeded.from_state(0.0, start, t_end)
    same = all(_same(plain_result[k], seeded_result[k]) for k in ("min_normal_force", "mu_required", "t_liftoff",
                                                                        "theta_final", "dtheta_final", "n_steps"))
    t0 = time.process_time()
    unseeded.from_state(0.0, start, t_end)
    repeats = max(1, int(seconds / max(time.process_time() - t0, 1e-6)))
    best = {"unseeded": float("inf"), "seeded": float("inf")}
    calls = {"unseeded": lambda: unseeded.from_state(0.0, start, t_end),
             "seeded": lambda: seeded.from_state(0.0, start, t_end)}
    for i in range(rounds):
        for which in (("unseeded", "seeded") if i % 2 == 0 else ("seeded", "unseeded")):
            best[which] = min(best[which], per_call(calls[which], repeats))
    return dict(steps=int(response.n_steps), min_normal_force=response.min_normal_force,
                mu_required=response.mu_required, unseeded_ms=best["unseeded"] * 1e3,
                seeded_ms=best["seeded"] * 1e3, seeded_over_unseeded=best["seeded"] / best["unseeded"],
                same_answers=bool(same), repeats=repeats, rounds=rounds)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--seconds", type=float, default=0.3, help="CPU seconds of runs per cell and round")
    parser.add_argument("--cells", nargs="+", choices=list(CELLS), default=list(CELLS))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    out = {}
    print(f"seeded with its own final extremes / as it runs (CPU time per run, fastest of {args.rounds} "
          "interleaved rounds)")
    for name in args.cells:
        row = out[name] = measure(name, args.rounds, args.seconds)
        print(f"  {name:32} {row['steps']:6d} steps  as it runs {row['unseeded_ms']:8.3f} ms  seeded "
              f"{row['seeded_ms']:8.3f} ms  seeded / as it runs {row['seeded_over_unseeded']:.3f}  "
              f"same answers {row['same_answers']}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "seeded_extremes.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
