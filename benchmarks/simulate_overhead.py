"""What a ``rocksweep.simulate`` call costs around the kernel, and what the sweep's per-cell path
costs: validation, the strobe times, the run description, the Response, against the kernel call.

    python benchmarks/simulate_overhead.py [--repeats 2000] [--rounds 7] [--base REV] [--out DIR]

A cell of the paper (A_h = 3, A_v = 2.3, e = 0.912) run to tau = 0.01: the kernel's own work is
then its set-up and one step, so that what is around it shows. Timed interleaved round by round
(CPU seconds, ``time.process_time``; the fastest round of each kept):

- ``simulate``: ``rocksweep.simulate``, a user's call, every input checked;
- ``1 sample``, ``100 samples``: the same call with ``t_eval`` a list of one time (as
  ``work_precision.py`` asks for the state at the horizon) and an array of 100 times (a time
  history): the sample times checked, and the kernel's samples written and returned;
- ``sweep cell``: what the sweep does for each run of a cell: the cell from the job's values
  checked once per job (``rocksweep.cell.JobCells.cell``, the ``default job``'s first cell with
  the paper cell's values) and its run (``CheckedCell.simulate``); in a tree without ``JobCells``,
  the ``simulate`` call the sweep made there for each run;
- ``cell run``: a further run of a cell already made (``CheckedCell.simulate``: the classifier's
  later runs of a cell, a candidate rejected or a window extended), where the tree has it;
- ``from_state``: ``Response.run.from_state`` with the same times, the kernel call alone with its
  argument conversion;
- ``simulate_cell``: ``rocksweep.kernel.loop.simulate_cell`` with every argument prepared, numba's
  dispatch and the kernel's set-up.

Printed and written (``simulate_overhead.json``): microseconds per call of each and, for each
path, its cost before and after the kernel (minus ``simulate_cell``). With ``--base REV`` the same
rows are timed in the tree of git revision REV too (laid out as ``compare_revisions.py`` does),
in child processes that alternate with the working tree's round by round, so that both see the
same load; the json then holds both trees' rows.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CELL = dict(A_h=3.0, A_v=2.3, e=0.912)
T_END = 0.01
# the sweep's cell: the default job's values with the paper cell's amplitudes (its run settings
# are the job's, as a sweep's are)
JOB = """
schema_version = 1
name = "overhead"
[block]
B = 1.0
H = 4.0
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = [3.0]
A_v = [2.3]
[settings]
transient = 100.0
window = 50.0
"""


def per_call(function, repeats: int) -> float:
    start = time.process_time()
    for _ in range(repeats):
        function()
    return (time.process_time() - start) / repeats


def rows() -> dict:
    """name -> a call with no argument, for the rows this tree has."""
    import numpy as np

    import rocksweep
    import rocksweep.cell as cell
    from rocksweep.jobspec import parse_job
    from rocksweep.kernel import loop
    from rocksweep.sweep.engine import CellRecipe

    response = rocksweep.simulate(t_end=T_END, **CELL)
    run = response.run
    strobes = response.strobe_times
    result = np.zeros(1, dtype=loop.RESULT)
    tangent = np.array([math.sqrt(0.5), math.sqrt(0.5)])
    force_seed = np.array(run.force_seed)
    empty = np.empty(0)
    recipe = CellRecipe.from_job(parse_job(JOB))
    index = (0, 0)

    def whole():
        rocksweep.simulate(t_end=T_END, **CELL)

    one_sample = [T_END]
    samples = np.linspace(0.0, T_END, 100)

    def sampled_once():
        rocksweep.simulate(t_end=T_END, t_eval=one_sample, **CELL)

    def sampled():
        rocksweep.simulate(t_end=T_END, t_eval=samples, **CELL)

    def kernel_call():
        run.from_state(0.0, (0.0, 0.0), T_END, strobes=strobes, lyapunov_from=0.75 * T_END)

    def raw():
        loop.simulate_cell(run.par, 0.0, 0.0, 0.0, tangent, T_END, empty, strobes, 0.75 * T_END, False, run.rtol,
                           run.atol, run.theta_overturn, run.over_pivot, run.max_steps, run.max_events, run.method,
                           run.paper_step, 0, 1e-5, 0.0, force_seed, result)

    timed = {"simulate": whole, "1 sample": sampled_once, "100 samples": sampled}
    if hasattr(cell, "JobCells"):
        job_cells = cell.JobCells(recipe.fixed, recipe.axes, recipe.run, recipe.settings)
        made = job_cells.cell(index)

        def sweep_cell():
            job_cells.cell(index).simulate(T_END)

        def cell_run():
            made.simulate(T_END)

        timed["sweep cell"] = sweep_cell
        timed["cell run"] = cell_run
    else:   # the sweep's path in a tree before JobCells: a validated simulate call per run
        kwargs = recipe.kwargs(index)

        def sweep_cell():
            cell.simulate(t_end=T_END, **kwargs)

        timed["sweep cell"] = sweep_cell
    timed["from_state"] = kernel_call
    timed["simulate_cell"] = raw
    return timed


def one_round(repeats: int) -> dict:
    """Microseconds per call of each row, one round."""
    timed = rows()
    for function in timed.values():   # warm: the strobe times' cache, numba's dispatch
        function()
    return {name: per_call(function, repeats) * 1e6 for name, function in timed.items()}


def in_tree(tree: Path, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", "--repeats", str(repeats)],
                          capture_output=True, text=True, env=env, cwd=tempfile.gettempdir(), check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(micro: dict) -> dict:
    kernel = micro["simulate_cell"]
    return {name: value - kernel for name, value in micro.items() if name != "simulate_cell"}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--base", default=None, help="a git revision to time beside the working tree")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(one_round(args.repeats)))
        return {}

    trees = {"head": None}
    if args.base:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from compare_revisions import _tree

        trees = {"base": _tree(args.base), "head": ROOT}
    best: dict[str, dict[str, float]] = {which: {} for which in trees}
    for _ in range(args.rounds):
        for which, tree in trees.items():
            micro = one_round(args.repeats) if tree is None else in_tree(tree, args.repeats)
            for name, value in micro.items():
                best[which][name] = min(best[which].get(name, math.inf), value)
    out = dict(cell=CELL, t_end=T_END, repeats=args.repeats, rounds=args.rounds, base=args.base,
               microseconds_per_call=best, around_the_kernel_microseconds={w: summary(m) for w, m in best.items()})
    for which, micro in best.items():
        label = f"{which} ({args.base})" if which == "base" else which
        print(f"{label}: microseconds per call (fastest of {args.rounds} rounds of {args.repeats})")
        around = summary(micro)
        for name, value in micro.items():
            extra = f"   around the kernel {around[name]:6.1f}" if name in around else ""
            print(f"  {name:>14}: {value:7.1f}{extra}")
    if "base" in best:
        print("head / base:", ", ".join(f"{name} {best['head'][name] / best['base'][name]:.2f}"
                                        for name in best["base"] if name in best["head"]))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "simulate_overhead.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
