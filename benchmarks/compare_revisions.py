"""The kernel of two revisions side by side: CPU time per paper-standard cell, interleaved.

    python benchmarks/compare_revisions.py BASE [--head REV] [--method M] [--rounds 5] [--repeats 3] [--quick] [--out DIR]

BASE and --head (default: the working tree) are git revisions of this repository. Each is laid
out once per commit in a folder of its own (``git archive``, kept under the temporary folder for
the next comparison with it, ``_tree``; the working tree is used as it is), and for each round
a child process per revision imports *that* rocksweep, warms numba up (each tree compiles into
its own cache folder, keyed by its sources) and times every cell of ``CELLS`` ``--repeats``
times, CPU seconds of the child, the fastest kept. The rounds alternate the two revisions, so that
load from other work on a shared machine falls on both alike; the ratio head / base is the
median over rounds, per cell, and beside it the ratio of each tree's fastest round (robust to a
stretch of the machine at half speed that covers one tree's rounds more than the other's). Also compared: the counts (impacts, steps, right-hand sides) and
the outputs that should not move (state, impacts), so that a speed-up that changes the answer
shows.

Writes ``compare_revisions.json`` into ``--out`` (default benchmarks/results).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PSI = 0.24497866312686414  # atan(1/4)
OMEGA = 15.708
# name -> simulate keywords: the paper's headline cell, a (1, 1) orbit, a damped chaotic cell, the
# grazing/chattering cell, a cell near lift-off, a cell that falls at low frequency
CELLS = {
    "headline (3, 2.3)": dict(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA),
    "(1,1) orbit (3, 0)": dict(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA),
    "damped chaotic (4, 2.8)": dict(A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA),
    "grazing (1.03, 0)": dict(A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA),
    "near lift-off (6, 2.2)": dict(A_h=6.0, A_v=2.2, e=0.912, Omega=OMEGA),
    "falls (3, 0, Omega 2)": dict(A_h=3.0, A_v=0.0, e=0.912, Omega=2.0),
}

CHILD = r"""
import json, math, sys, time
import rocksweep
cells = json.loads(sys.argv[1]); repeats = int(sys.argv[2]); lyapunov = sys.argv[3] == "1"
t_end = float(sys.argv[4]); window_from = 0.75 * t_end
out = {}
for name, kw in cells.items():
    run = lambda: rocksweep.simulate(t_end=t_end, strobe_from=window_from, lyapunov=lyapunov,
                                     lyapunov_from=window_from, **kw)
    r = run()
    best = math.inf
    for _ in range(repeats):
        t = time.process_time(); r = run(); best = min(best, time.process_time() - t)
    out[name] = dict(seconds=best, state=r.state, n_impacts=r.n_impacts, n_steps=r.n_steps, n_rhs=r.n_rhs,
                     mu_required=r.mu_required, min_normal_force=r.min_normal_force)
print(json.dumps(out))
"""


def _tree(revision: str | None) -> Path:
    """The source tree of ``revision`` (None: the working tree): its ``rocksweep`` folder laid out
    once per commit under the system's temporary folder (``rocksweep-trees/SHA``) and reused, so
    that the kernel numba compiled for it (cached by its sources and its path) is loaded by the
    next script or run that compares against the same commit instead of compiled again. Laid out
    in a folder of its own and renamed into place: two scripts at once do not see half a tree."""
    if revision is None:
        return ROOT
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{revision}^{{commit}}"],
                         capture_output=True, text=True, check=True).stdout.strip()
    target = Path(tempfile.gettempdir()) / "rocksweep-trees" / sha
    if (target / "rocksweep").is_dir():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f"{sha[:12]}-", dir=target.parent))
    archive = staging / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), sha, "rocksweep"],
                   check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(staging, filter="data")
    archive.unlink()
    try:
        staging.rename(target)
    except OSError:  # another run laid it out first
        shutil.rmtree(staging, ignore_errors=True)
    return target


def run_child(tree: Path, code: str, *args: str, cache: Path | None = None) -> dict:
    """Run ``code`` in a child Python importing rocksweep from ``tree`` (its own numba cache, or
    ``cache`` as NUMBA_CACHE_DIR), with ``args``; the JSON of its last printed line."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    done = subprocess.run([sys.executable, "-c", code, *args],
                          capture_output=True, text=True, env=env, cwd=tempfile.gettempdir(), check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _measure(tree: Path, cells: dict, repeats: int, lyapunov: bool, t_end: float) -> dict:
    return run_child(tree, CHILD, json.dumps(cells), str(repeats), "1" if lyapunov else "0", str(t_end))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--head", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true",
                        help="two cells to tau = 50, one round, one repeat (a smoke run; writes *_quick.json)")
    parser.add_argument("--method", default=None,
                        help="integration method of both revisions (default: each revision's own default)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    cells = dict(list(CELLS.items())[:2]) if args.quick else CELLS
    if args.method:
        cells = {name: dict(kw, method=args.method) for name, kw in cells.items()}
    t_end = 50.0 if args.quick else 800.0
    if args.quick:
        args.rounds, args.repeats = 1, 1
    base_id = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.base], capture_output=True,
                             text=True, check=True).stdout.strip()
    head_id = args.head or subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                          capture_output=True, text=True, check=True).stdout.strip() + "+worktree"
    report: dict = {"base": base_id, "head": head_id, "method": args.method or "each revision's default",
                    "rounds": args.rounds, "repeats": args.repeats, "t_end": t_end, "cases": {}}
    trees = {"base": _tree(args.base), "head": _tree(args.head)}
    for lyapunov in (False, True):
        runs: dict[str, list[dict]] = {"base": [], "head": []}
        for _ in range(args.rounds):
            for which in ("base", "head"):
                runs[which].append(_measure(trees[which], cells, args.repeats, lyapunov, t_end))
        label = "exponent on" if lyapunov else "exponent off"
        print(f"\n{label}: head {head_id} / base {base_id}, CPU time per cell to tau = {t_end:g} "
              f"(median over {args.rounds} interleaved rounds of the best of {args.repeats})")
        print(f"{'cell':26s} {'base ms':>9s} {'head ms':>9s} {'ratio':>7s} {'fastest':>7s} {'rhs ratio':>9s}  same answer")
        for name in cells:
            ratios = [h[name]["seconds"] / b[name]["seconds"] for b, h in zip(runs["base"], runs["head"])]
            b, h = runs["base"][-1][name], runs["head"][-1][name]
            base_ms = statistics.median(r[name]["seconds"] for r in runs["base"]) * 1e3
            head_ms = statistics.median(r[name]["seconds"] for r in runs["head"]) * 1e3
            # the fastest round of each against the other's: a stretch of the machine at half speed
            # (benchmarks/machine_speed.py) that covers rounds of one tree more than the other's
            # moves the median of the ratios, not this, so long as each tree had a fast round
            fastest = (min(r[name]["seconds"] for r in runs["head"])
                       / min(r[name]["seconds"] for r in runs["base"]))
            same = b["state"] == h["state"] and b["n_impacts"] == h["n_impacts"]
            print(f"{name:26s} {base_ms:9.2f} {head_ms:9.2f} {statistics.median(ratios):7.3f} {fastest:7.3f} "
                  f"{h['n_rhs'] / max(b['n_rhs'], 1):9.3f}  {'yes' if same else 'NO'}"
                  f" ({b['state']}/{h['state']}, {b['n_impacts']}/{h['n_impacts']} impacts)")
            report["cases"].setdefault(name, {})[label] = dict(
                ratio_median=statistics.median(ratios), ratio_fastest=fastest, ratios=ratios, base_ms=base_ms,
                head_ms=head_ms,
                same_answer=same, base=b, head=h)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "compare_revisions" + (f"_{args.method}" if args.method else "")
    path = args.out / (f"{stem}_quick.json" if args.quick else f"{stem}.json")
    path.write_text(json.dumps(report, indent=1, default=float))
    print(f"\nwritten: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
