#!/usr/bin/env python
"""Does the stated error of the largest exponent cover the spread between trajectories?

    python scripts/exponent_coverage.py [--quick] [--out benchmarks/results/exponent_coverage.json]
    python scripts/exponent_coverage.py --damped    # the same errors on damped cells, against the kernel

On the paper's Fig. 3 (A_h = 2) and Fig. 4 (A_h = 3) cells (A_v = 0, e = 1, Omega = 15.708) the
exponent is measured over tau 2500-60000 (``--quick``: 2500-10000) on nine trajectories: three
tolerances (rtol 1e-9, 1e-10, 1e-12 with atol 100 times smaller) times three initial conditions
(from rest, and the paper's theta0 = 1e-5 and 4e-5 of Figs. 20-21). Each run states its exponent
with two errors computed from the same piece series (``rocksweep.analysis.lyapunov_error``): the kernel's
rule (10 batch rates) and the long-range error. The consensus is the mean of the runs that rocked
through the window; a run is *covered* when its 2 sigma reaches the consensus, and a pair of runs
when their difference is within 2 sqrt(sigma_1^2 + sigma_2^2). The kernel's own single-run
exponent (``simulate(lyapunov=True)``, one call, another trajectory) is printed beside them.

Prints a markdown table (REPRODUCTION.md, "Honest exponent errors") and writes the numbers as JSON.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep import simulate  # noqa: E402
from rocksweep.analysis.lyapunov_error import REPLICAS, honest_exponent, trajectory_exponent  # noqa: E402

CELLS = {"Fig. 3": dict(A_h=2.0, A_v=0.0, e=1.0), "Fig. 4": dict(A_h=3.0, A_v=0.0, e=1.0)}
TOLERANCES = ((1e-9, 1e-11), (1e-10, 1e-12), (1e-12, 1e-14))
INITIAL = (0.0, 1e-5, 4e-5)           # theta0: from rest, and the paper's Figs. 20 and 21
WINDOW = (2500.0, 60000.0)
QUICK_WINDOW = (2500.0, 10000.0)
SIGMAS = 2.0


def measure(cell: dict[str, float], t_from: float, t_to: float, tolerances=TOLERANCES,
            initial=INITIAL, kernel: bool = True, replicas: int = REPLICAS) -> dict[str, Any]:
    """Every run of one cell, the cell's estimate and the coverage of the errors (module doc)."""
    estimate = honest_exponent(t_from, t_to, replicas=replicas, **cell)
    runs = []
    for (rtol, atol), theta0 in itertools.product(tolerances, initial):
        one = trajectory_exponent(t_from, t_to, rtol=rtol, atol=atol, theta0=theta0, **cell)
        run = dict(rtol=rtol, theta0=theta0, state=one.state, t_stopped=one.t_stopped, lyapunov=one.lyapunov,
                   stderr=one.stderr, batch_stderr=one.batch_stderr, blocking_stderr=one.blocking_stderr,
                   slope=one.slope)
        if kernel:
            single = simulate(t_end=t_to, lyapunov=True, lyapunov_from=t_from, rtol=rtol, atol=atol,
                              theta0=theta0, **cell)
            run.update(kernel_lyapunov=single.lyapunov, kernel_stderr=single.lyapunov_stderr,
                       kernel_state=single.state)
        runs.append(run)
    rocked = [run for run in runs if run["state"] == "rocking"]
    consensus = sum(run["lyapunov"] for run in rocked) / len(rocked) if rocked else math.nan
    for run in rocked:
        deviation = abs(run["lyapunov"] - consensus)
        run["z_batch"] = deviation / run["batch_stderr"]
        run["z_run"] = deviation / run["stderr"]
        run["z_estimate"] = abs(run["lyapunov"] - estimate.lyapunov) / estimate.stderr
    pairs = list(itertools.combinations(rocked, 2))

    def pair_covered(key: str) -> int:
        return sum(abs(a["lyapunov"] - b["lyapunov"]) <= SIGMAS * math.hypot(a[key], b[key]) for a, b in pairs)

    return dict(cell=cell, t_from=t_from, t_to=t_to, runs=runs, consensus=consensus, n_rocked=len(rocked),
                estimate=dict(lyapunov=estimate.lyapunov, stderr=estimate.stderr, stderr_mean=estimate.stderr_mean,
                              spread=estimate.spread, within=estimate.within, replicas=replicas,
                              state=estimate.state, values=[run.lyapunov for run in estimate.runs]),
                covered_batch=sum(run["z_batch"] <= SIGMAS for run in rocked),
                covered_run=sum(run["z_run"] <= SIGMAS for run in rocked),
                covered_estimate=sum(run["z_estimate"] <= SIGMAS for run in rocked),
                kernel_rocked=sum(run.get("kernel_state") == "rocking" for run in runs),
                kernel_covered=sum(run.get("kernel_state") == "rocking" and estimate.covers(run["kernel_lyapunov"], SIGMAS)
                                   for run in runs),
                pairs=len(pairs), pairs_covered_batch=pair_covered("batch_stderr"),
                pairs_covered_run=pair_covered("stderr"))


def table(results: dict[str, dict[str, Any]]) -> str:
    lines = ["| cell | rtol | theta0 | exponent (pieces) | 10-batch error | long-range error | blocking slope | "
             "dev / 10-batch | dev / long-range | (value - estimate) / its error | kernel, one call |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, result in results.items():
        for run in result["runs"]:
            kernel = (f"{run['kernel_lyapunov']:+.3f} ± {run['kernel_stderr']:.3f}" if run.get("kernel_state") == "rocking"
                      else run.get("kernel_state", ""))
            if run["state"] != "rocking":
                lines.append(f"| {name} | {run['rtol']:g} | {run['theta0']:g} | {run['state']} at tau "
                             f"{run['t_stopped']:.0f} | | | | | | | {kernel} |")
                continue
            lines.append(f"| {name} | {run['rtol']:g} | {run['theta0']:g} | {run['lyapunov']:+.3f} | "
                         f"{run['batch_stderr']:.3f} | {run['stderr']:.3f} | {run['slope']:.2f} | "
                         f"{run['z_batch']:.1f} | {run['z_run']:.1f} | {run['z_estimate']:.1f} | {kernel} |")
    lines += ["", "| cell | window | the cell's estimate (3 replicas) | replicas | runs that rocked | consensus of the "
              "runs | runs covered: own 10-batch 2 sigma | own long-range 2 sigma | the estimate's 2 sigma | "
              "pairs covered: 10-batch | long-range | kernel one-call values covered by the estimate's 2 sigma |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in results.items():
        e = r["estimate"]
        lines.append(f"| {name} | {r['t_from']:g}-{r['t_to']:g} | {e['lyapunov']:+.3f} ± {e['stderr']:.3f} | "
                     f"{', '.join(f'{v:+.3f}' for v in e['values'])} | {r['n_rocked']} of {len(r['runs'])} | "
                     f"{r['consensus']:+.3f} | {r['covered_batch']} of {r['n_rocked']} | {r['covered_run']} of "
                     f"{r['n_rocked']} | {r['covered_estimate']} of {r['n_rocked']} | {r['pairs_covered_batch']} of "
                     f"{r['pairs']} | {r['pairs_covered_run']} of {r['pairs']} | {r['kernel_covered']} of {r['kernel_rocked']} |")
    return "\n".join(lines)


DAMPED = {"Fig. 16 (periodic)": dict(A_h=4.0, A_v=0.3, e=0.912), "Fig. 19 (chaotic)": dict(A_h=4.0, A_v=2.8, e=0.912),
          "strip (12 bands)": dict(A_h=4.4, A_v=0.9, e=0.912)}
DAMPED_WINDOW = (600.0, 10600.0)


def damped() -> str:
    """One run per damped cell: pieces with both errors and the blocking slope, against the kernel."""
    lines = [f"| cell | pieces, {DAMPED_WINDOW[0]:g}-{DAMPED_WINDOW[1]:g} | long-range error | 10-batch error | "
             "blocking slope | kernel, one call |", "| --- | --- | --- | --- | --- | --- |"]
    for name, cell in DAMPED.items():
        one = trajectory_exponent(*DAMPED_WINDOW, **cell)
        single = simulate(t_end=DAMPED_WINDOW[1], lyapunov=True, lyapunov_from=DAMPED_WINDOW[0], **cell)
        lines.append(f"| {name} | {one.lyapunov:+.4f} | {one.stderr:.4f} | {one.batch_stderr:.4f} | {one.slope:.2f} | "
                     f"{single.lyapunov:+.4f} ± {single.lyapunov_stderr:.4f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help=f"window {QUICK_WINDOW[0]:g}-{QUICK_WINDOW[1]:g}")
    parser.add_argument("--damped", action="store_true", help="only the damped cells (one run each, printed)")
    parser.add_argument("--out", type=Path, default=None, help="JSON output (default: "
                        "benchmarks/results/exponent_coverage[_quick].json)")
    args = parser.parse_args(argv)
    if args.damped:
        print(damped())
        return 0
    t_from, t_to = QUICK_WINDOW if args.quick else WINDOW
    out = args.out or ROOT / "benchmarks" / "results" / f"exponent_coverage{'_quick' if args.quick else ''}.json"
    started = time.time()
    results = {name: measure(cell, t_from, t_to) for name, cell in CELLS.items()}
    print(table(results))
    print(f"\n({time.time() - started:.0f} s)")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=float) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
