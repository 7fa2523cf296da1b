"""The cost of continuation per point, and the parameter derivative by central or forward differences.

    python benchmarks/continuation_cost.py [--quick] [--out DIR] [--repeat 3] [--base REV]

1. Accuracy of dP/dp at a periodic point (the (1, 1) orbit at Omega = 3, A_h = 3, paper's block):
   for A_h, A_v, e and Omega, central and forward differences at steps h = 1e-2 ... 1e-9 (times
   max(1, |p|)) against a Richardson extrapolation of central differences at h = 1e-3 and 5e-4
   (error O(h^4)), as the largest error over the two components relative to the largest component.
2. Cost of a branch of 1000 points (the point budget; the seed from a given point, so no run to an
   attractor is timed): the (1, 1) orbit at Omega = 3 in A_h from 1.5 (a symmetric orbit, through
   the half map) and the Fig. 13 orbit at Omega = 15.708 in A_v from 0 (the full map), each with
   central and forward differences, interleaved, best of ``--repeat``; wall and CPU seconds, kernel
   runs, Newton iterations per point. One process, one core.

Printed and written to DIR/continuation_cost.json (default benchmarks/results/).

``--base REV``: the branch costs alone (2.), in the tree of git revision REV and in the working tree
(laid out as ``compare_revisions.py`` does), a child process per tree and round, the trees
alternating for ``--repeat`` rounds; the fastest CPU of each branch per tree and the ratio head /
base, written to DIR/continuation_cost_base.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
STEPS = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
CASES = {
    "(1,1) at Omega=3 in A_h (half map)": dict(param="A_h", stop=50.0, cell=dict(A_h=1.5, Omega=3.0),
                                               point=(0.03949747, 0.83253943), max_step=0.004),
    "Fig. 13 (1,1) at Omega=15.708 in A_v": dict(param="A_v", stop=3.9, cell=dict(A_h=3.0, e=0.912),
                                                 point=(0.0018469, 0.2650000), max_step=0.0035),
}


def derivative_accuracy(quick: bool) -> list[dict[str, Any]]:
    from rocksweep.analysis.continuation import continuation
    from rocksweep.analysis.orbit_map import OrbitMap

    branch = continuation("A_h", 3.0, point=(0.03949747, 0.83253943), period=1, A_h=1.5, Omega=3.0)
    x = np.array([branch.theta[-1], branch.dtheta[-1]])
    base = OrbitMap.from_cell(A_h=3.0, Omega=3.0)
    rows = []
    for name in ("A_h",) if quick else ("A_h", "A_v", "e", "Omega"):
        def central(h):
            return base.parameter_derivative(x, 1, name, step=h)
        reference = (4.0 * central(5e-4) - central(1e-3)) / 3.0
        at = base.evaluate(x, 1, monodromy=False)
        scale = float(np.max(np.abs(reference)))
        for h in STEPS[::3] if quick else STEPS:
            forward = base.parameter_derivative(x, 1, name, forward=at, step=h)
            rows.append(dict(parameter=name, step=h,
                             central=float(np.max(np.abs(central(h) - reference))) / scale,
                             forward=float(np.max(np.abs(forward - reference))) / scale))
    return rows


def branch_cost(quick: bool, repeat: int) -> list[dict[str, Any]]:
    from rocksweep.analysis.continuation import continuation

    points = 100 if quick else 1000
    rows = []
    for label, case in CASES.items():
        best: dict[str, dict[str, Any]] = {}
        for _ in range(repeat):
            for difference in ("central", "forward"):      # interleaved: load falls on both alike
                wall, cpu = time.perf_counter(), time.process_time()
                b = continuation(case["param"], case["stop"], point=case["point"], period=1, max_points=points,
                                 first_step=case["max_step"], max_step=case["max_step"], difference=difference,
                                 **case["cell"])
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                row = dict(case=label, difference=difference, points=len(b), wall_seconds=wall, cpu_seconds=cpu,
                           kernel_runs=b.kernel_runs, newton_per_point=float(np.mean(b.newton_iterations)),
                           span=f"{b.value[0]:.4g} to {b.value[-1]:.4g}", end=b.end,
                           bifurcations=[f"{x.kind} {x.value:.10g}" for x in b.bifurcations])
                if difference not in best or cpu < best[difference]["cpu_seconds"]:
                    best[difference] = row
        rows += list(best.values())
    return rows


def warm_up() -> None:
    import rocksweep  # noqa: F401  (the numba cache folder first)
    from rocksweep.analysis.continuation import continuation

    continuation("A_h", 1.6, point=(0.03949747, 0.83253943), period=1, A_h=1.5, Omega=3.0)   # compile and warm up


def against_base(base: str, quick: bool, rounds: int, out: Path) -> int:
    """The branch costs in the tree of ``base`` and in the working tree, alternating (module doc)."""
    import os
    import subprocess
    import tempfile

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from compare_revisions import _tree

    best: dict[str, dict[str, dict[str, Any]]] = {"base": {}, "head": {}}
    trees = {"base": _tree(base), "head": ROOT}
    for _ in range(rounds):
        for which, tree in trees.items():
            env = dict(os.environ, PYTHONPATH=str(tree))
            env.pop("NUMBA_CACHE_DIR", None)
            done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child"] +
                                  (["--quick"] if quick else []), capture_output=True, text=True, env=env,
                                  cwd=tempfile.gettempdir(), check=True)
            for row in json.loads(done.stdout.strip().splitlines()[-1]):
                key = f"{row['case']} | {row['difference']}"
                if key not in best[which] or row["cpu_seconds"] < best[which][key]["cpu_seconds"]:
                    best[which][key] = row
    print(f"branch cost, CPU seconds (fastest of {rounds} interleaved rounds): base {base} -> working tree")
    ratios = {}
    for key, b in best["base"].items():
        h = best["head"][key]
        ratios[key] = h["cpu_seconds"] / b["cpu_seconds"]
        same = (b["points"], b["kernel_runs"], b["span"], b["bifurcations"]) == \
            (h["points"], h["kernel_runs"], h["span"], h["bifurcations"])
        print(f"{key}: {b['cpu_seconds']:.3f} s -> {h['cpu_seconds']:.3f} s ({ratios[key]:.3f}), "
              f"{h['points']} points, {h['kernel_runs']} kernel runs; same branch: {'yes' if same else 'NO'}")
    out.mkdir(parents=True, exist_ok=True)
    path = out / ("continuation_cost_base_quick.json" if quick else "continuation_cost_base.json")
    path.write_text(json.dumps(dict(base=base, rounds=rounds, best=best, ratio_head_over_base=ratios), indent=1) + "\n")
    print(f"\nwritten: {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="a smoke run: 100 points, one parameter")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--base", default=None, help="a git revision whose branch costs to time beside the working tree's")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.base:
        return against_base(args.base, args.quick, 1 if args.quick else args.repeat, args.out)
    warm_up()
    if args.child:    # one round of the branch costs, for against_base
        print(json.dumps(branch_cost(args.quick, 1), default=str))
        return 0
    accuracy = derivative_accuracy(args.quick)
    print("dP/dp error relative to its largest component (reference: Richardson on central differences)")
    print(f"{'parameter':>9} {'step':>8} {'central':>10} {'forward':>10}")
    for r in accuracy:
        print(f"{r['parameter']:>9} {r['step']:>8.0e} {r['central']:>10.2e} {r['forward']:>10.2e}")
    costs = branch_cost(args.quick, 1 if args.quick else args.repeat)
    print("\nbranch cost (best of the repeats)")
    for r in costs:
        print(f"{r['case']}: {r['difference']:>7}: {r['points']} points in {r['wall_seconds']:.3f} s wall, "
              f"{r['cpu_seconds']:.3f} s CPU ({1e3 * r['cpu_seconds'] / r['points']:.2f} ms a point), "
              f"{r['kernel_runs']} kernel runs ({r['kernel_runs'] / r['points']:.1f} a point), "
              f"{r['newton_per_point']:.2f} Newton iterations a point; {r['span']}, end {r['end']}; "
              f"{', '.join(r['bifurcations']) or 'no bifurcation'}")
    args.out.mkdir(parents=True, exist_ok=True)
    name = "continuation_cost_quick.json" if args.quick else "continuation_cost.json"
    (args.out / name).write_text(json.dumps(dict(derivative_accuracy=accuracy, branch_cost=costs), indent=1) + "\n")
    print(f"\nwritten: {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
