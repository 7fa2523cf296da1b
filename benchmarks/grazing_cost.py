"""The grazing case's CPU time at each tolerance in two revisions, interleaved (issue #19, 1e-13).

    python benchmarks/grazing_cost.py BASE [--head REV] [--rounds 5] [--min-seconds 0.2] [--out DIR]

The grazing cell of ``_cases.CASES`` (A_h = 1.03, from rest, to its work-precision horizon
tau = 0.8) with the Taylor method at rtol 1e-8 ... 1e-15 (atol = rtol/100, as
``work_precision.py`` runs it; rtol 1e-10 is the default tolerance, atol 1e-12). Each revision is
laid out as ``compare_revisions.py`` lays it out and timed in a child process of its own; the
rounds alternate the two, each timing the median CPU time of as many runs as fill
``--min-seconds``; the ratio head / base is the median over rounds, per tolerance. The answers
that the fix may move (the time at rest, the impacts listed) are printed beside.

Writes ``grazing_cost.json`` into ``--out`` (default benchmarks/results).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compare_revisions import ROOT, _tree, run_child  # noqa: E402

RTOLS = [1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14, 1e-15]
HORIZON = 0.8  # two forcing periods, the case's work-precision horizon

CHILD = r"""
import json, statistics, sys, time
import rocksweep
rtols = json.loads(sys.argv[1]); min_seconds = float(sys.argv[2]); horizon = float(sys.argv[3])
kw = dict(A_h=1.03, A_v=0.0, e=0.912, Omega=15.708, theta0=0.0, dtheta0=0.0, t_end=horizon,
          t_eval=[horizon], method="taylor")
out = {}
for rtol in rtols:
    run = lambda: rocksweep.simulate(rtol=rtol, atol=rtol * 1e-2, **kw)
    r = run()
    times = []
    while sum(times) < min_seconds or len(times) < 3:
        t = time.process_time(); r = run(); times.append(time.process_time() - t)
    out[repr(rtol)] = dict(seconds=statistics.median(times), repeats=len(times), n_impacts=r.n_impacts,
                           n_steps=r.n_steps, time_at_rest=r.time_at_rest, n_rest=r.n_rest)
print(json.dumps(out))
"""


def _measure(tree: Path, min_seconds: float) -> dict:
    return run_child(tree, CHILD, json.dumps(RTOLS), str(min_seconds), str(HORIZON))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--head", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--min-seconds", type=float, default=0.2)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    rev = lambda r: subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", r], capture_output=True,
                                   text=True, check=True).stdout.strip()
    base_id = rev(args.base)
    head_id = rev(args.head) if args.head else rev("HEAD") + "+worktree"
    runs: dict[str, list[dict]] = {"base": [], "head": []}
    trees = {"base": _tree(args.base), "head": _tree(args.head)}
    for which in ("base", "head"):  # warm (compile into each tree's cache), not kept
        _measure(trees[which], 0.0)
    for _ in range(args.rounds):
        for which in ("base", "head"):
            runs[which].append(_measure(trees[which], args.min_seconds))
    print(f"grazing case to tau = {HORIZON:g}, Taylor method, atol = rtol/100: head {head_id} / base {base_id}, "
          f"CPU time (median over {args.rounds} interleaved rounds of the median over >= {args.min_seconds:g} s)")
    print(f"{'rtol':>7s} {'base ms':>9s} {'head ms':>9s} {'ratio':>7s}  {'impacts':>9s}  time at rest: base, head - base")
    report: dict = {"base": base_id, "head": head_id, "rounds": args.rounds, "horizon": HORIZON, "rtol": {}}
    for rtol in RTOLS:
        key = repr(rtol)
        ratios = [h[key]["seconds"] / b[key]["seconds"] for b, h in zip(runs["base"], runs["head"])]
        b, h = runs["base"][-1][key], runs["head"][-1][key]
        base_ms = statistics.median(r[key]["seconds"] for r in runs["base"]) * 1e3
        head_ms = statistics.median(r[key]["seconds"] for r in runs["head"]) * 1e3
        label = f"{rtol:.0e}" + (" (default)" if rtol == 1e-10 else "")
        print(f"{label:>7s} {base_ms:9.3f} {head_ms:9.3f} {statistics.median(ratios):7.3f}  "
              f"{b['n_impacts']:4d}/{h['n_impacts']:<4d}  {b['time_at_rest']:.17g}, "
              f"{h['time_at_rest'] - b['time_at_rest']:+.2e}")
        report["rtol"][key] = dict(ratio_median=statistics.median(ratios), ratios=ratios, base_ms=base_ms,
                                   head_ms=head_ms, base=b, head=h)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "grazing_cost.json"
    path.write_text(json.dumps(report, indent=1))
    print(f"\nwritten: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
