"""Does a kernel change move any answer? Every output of hard cells, two revisions, compared to the bit.

    python scripts/same_outputs.py BASE [--head REV] [--cells NAME ...]

For a restructuring that must not change the physics: each revision is laid out as
``benchmarks/compare_revisions.py`` lays it out (``git archive``; the working tree as it is), a
child process per revision runs every cell of ``CELLS`` with every method, the exponent off and on,
with a time history and strobes, and every field of the Response (time history, impacts, strobes,
the record's scalars, counts of steps and right-hand sides) is compared for exact equality, NaN
equal to NaN. The cells are the kernel's hard cases: rest, chattering, grazing, a fall, lift-off
while rocking and at the start, over-pivot, free rocking, damped and undamped chaos, a kicked start
with phases and two frequencies, the online periodicity test, the step and impact budgets, a
tight tolerance; and five cells classified as an atlas classifies them (``CLASSIFIED``: the
early stop, Newton's method and the Floquet multipliers continue trajectories from strobes). Prints one line per run that
differs and the count; exits 1 if any differs.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from compare_revisions import _tree  # noqa: E402

# name -> simulate keywords (t_end 200 unless given; the paper's scheme runs to min(t_end, 60))
CELLS = {
    "headline (3, 2.3)": dict(A_h=3.0, A_v=2.3, e=0.912),
    "(1,1) orbit (3, 0)": dict(A_h=3.0, e=0.912),
    "damped chaotic (4, 2.8)": dict(A_h=4.0, A_v=2.8, e=0.912),
    "undamped chaotic (3, 0, e=1)": dict(A_h=3.0, e=1.0, t_end=60.0),
    "grazing (1.03, 0)": dict(A_h=1.03, e=0.912),
    "free rocking, Theta0 = 0.5": dict(A_h=0.0, theta0=0.5, e=1.0, t_end=40.0),
    "rest (0.8, 0.3)": dict(A_h=0.8, A_v=0.3),
    "chattering (0.5, 2.5)": dict(A_h=0.5, A_v=2.5, e=0.912),
    "falls (8, 0, Omega 3)": dict(A_h=8.0, e=0.912, Omega=3.0),
    "lift-off at the start (2, 12)": dict(A_h=2.0, A_v=12.0, e=0.9),
    "lift-off while rocking (2, 3.9)": dict(A_h=2.0, A_v=3.9, e=0.9),
    "near lift-off (1.5, 3.5)": dict(A_h=1.5, A_v=3.5, e=0.9),
    "over the pivot (6, 0, Omega 5)": dict(A_h=6.0, e=0.9, overturn_criterion="over_pivot", Omega=5.0),
    "low restitution (2, 1, e=0.5)": dict(A_h=2.0, A_v=1.0, e=0.5),
    "kicked, phases, Omega_v 20": dict(A_h=2.5, A_v=1.2, e=0.85, theta0=0.2, dtheta0=-0.3, Phi_h=0.7, Phi_v=1.1,
                                       Omega_v=20.0),
    "online periodicity test": dict(A_h=3.0, e=0.912, periodic_candidates=16, candidate_after=100.0),
    "step budget (max_steps 700)": dict(A_h=3.0, A_v=2.3, e=0.912, max_steps=700),
    "impact budget (max_events 40)": dict(A_h=3.0, A_v=2.3, e=0.912, max_events=40),
    "Housner's e, tight tolerance": dict(A_h=3.5, A_v=1.0, rtol=1e-13, atol=1e-15, t_end=40.0),
}
METHODS = ("taylor", "dop853", "paper")
# cells also classified as an atlas classifies them (the default settings: the early stop, Newton's
# method and the Floquet multipliers, which continue the trajectory from a strobe with t_start,
# the tangent's unit vectors and the force extremes seeded)
CLASSIFIED = {
    "Fig. 18 cell (3, 2.3)": dict(A_h=3.0, A_v=2.3, e=0.912),
    "(1,1) orbit (3, 0)": dict(A_h=3.0, e=0.912),
    "damped chaotic (4, 2.8)": dict(A_h=4.0, A_v=2.8, e=0.912),
    "P3 at (5, 0)": dict(A_h=5.0, e=0.912),
    "chattering (0.5, 2.5)": dict(A_h=0.5, A_v=2.5, e=0.912),
}

CHILD = r"""
import json, pickle, sys
import numpy as np
import rocksweep
cells = json.loads(sys.argv[1]); methods = json.loads(sys.argv[2]); out = {}
for name, kw in cells.items():
    for method in methods:
        for lyapunov in (False, True):
            kw2 = dict(kw)
            kw2.setdefault("t_end", 200.0)
            if method == "paper":
                kw2["t_end"] = min(kw2["t_end"], 60.0)
            try:
                r = rocksweep.simulate(**kw2, method=method, lyapunov=lyapunov, strobe_from=0.0,
                                       t_eval=np.linspace(0.0, kw2["t_end"], 301))
                out[f"{name} | {method} | exponent {'on' if lyapunov else 'off'}"] = {
                    k: v for k, v in vars(r).items() if k not in ("parameters", "run")}
            except Exception as exc:  # the same refusal on both sides is the same answer
                out[f"{name} | {method} | exponent {'on' if lyapunov else 'off'}"] = repr(exc)
import dataclasses
for name, kw in json.loads(sys.argv[3]).items():
    out[f"{name} | classified"] = dataclasses.asdict(rocksweep.classify_cell(**kw))
sys.stdout.buffer.write(pickle.dumps(out))
"""


def outputs(tree: Path, cells: dict, classified: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cells), json.dumps(METHODS), json.dumps(classified)],
                          capture_output=True, env=env, cwd=tempfile.gettempdir(), check=True)
    return pickle.loads(done.stdout)


def same(x, y) -> bool:
    """Equal to the bit, NaN equal to NaN, through tuples, lists and dicts of arrays and numbers."""
    import numpy as np

    if isinstance(x, dict) or isinstance(y, dict):
        return isinstance(x, dict) and isinstance(y, dict) and x.keys() == y.keys() and all(
            same(x[k], y[k]) for k in x)
    if isinstance(x, (tuple, list)) or isinstance(y, (tuple, list)):
        return (isinstance(x, (tuple, list)) and isinstance(y, (tuple, list)) and len(x) == len(y)
                and all(same(a, b) for a, b in zip(x, y)))
    x, y = np.asarray(x), np.asarray(y)
    if x.shape != y.shape or x.dtype.kind != y.dtype.kind:
        return False
    if x.dtype.kind in "fc":
        return bool(np.array_equal(x, y, equal_nan=True))
    return bool(np.array_equal(x, y))


def differences(base: dict, head: dict) -> list[str]:
    """One line per field (or run) that is not the same to the bit."""
    lines = []
    for run in sorted(set(base) | set(head)):
        a, b = base.get(run), head.get(run)
        if isinstance(a, dict) and isinstance(b, dict):
            for field in sorted(set(a) | set(b)):
                if not same(a.get(field), b.get(field)):
                    lines.append(f"{run}: {field} differs")
        elif a != b:
            def said(x):
                return "a result" if isinstance(x, dict) else "no run" if x is None else x[:120]
            lines.append(f"{run}: {said(a)} against {said(b)}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--head", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--cells", nargs="*", default=None, help="names of CELLS to run (default: all)")
    args = parser.parse_args(argv)
    cells = {name: CELLS[name] for name in args.cells} if args.cells else CELLS
    classified = {} if args.cells else CLASSIFIED
    base = outputs(_tree(args.base), cells, classified)
    head = outputs(_tree(args.head), cells, classified)
    lines = differences(base, head)
    for line in lines:
        print(line)
    print(f"{len(base)} runs ({len(cells)} cells x {len(METHODS)} methods x exponent off/on, "
          f"{len(classified)} cells classified): "
          f"{len({line.split(':')[0] for line in lines})} differ, {len(lines)} fields in all")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
