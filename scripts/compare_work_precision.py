"""Are two work-precision runs' errors the same? ``work_precision.py`` JSON of two trees, run by run.

    python scripts/compare_work_precision.py BASE.json HEAD.json

For a kernel change that moves last bits: every run (case, method, setting) of the two files is
matched, and its error fields (``error``, ``state_error``, ``impact_time_error``,
``rest_time_error``) and counts (steps, right-hand sides, impacts found and missed) compared.
Prints the runs that differ with head / base per error, and the counts; exits 1 if any error is
larger in HEAD by more than a factor of 1.5 or any impact is missed there that is not in BASE.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

ERRORS = ("error", "state_error", "impact_time_error", "rest_time_error")
COUNTS = ("n_steps", "n_rhs", "impacts_found", "impacts_missed", "impacts_spurious")
WORSE = 1.5


def runs(path: str) -> dict:
    rows = json.load(open(path))["rows"]
    return {(r["case"], r["method"], r["setting"], r["value"]): r for r in rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base")
    parser.add_argument("head")
    args = parser.parse_args(argv)
    base, head = runs(args.base), runs(args.head)
    if base.keys() != head.keys():
        raise SystemExit(f"the two files hold different runs: {sorted(set(base) ^ set(head))[:5]}")
    moved = worse = 0
    for key in base:
        a, b = base[key], head[key]
        changes = []
        for field in ERRORS:
            x, y = a.get(field), b.get(field)
            if x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)):
                continue
            ratio = y / x if x else math.inf
            changes.append(f"{field} {x:.3g} -> {y:.3g} (x{ratio:.3f})")
            if field == "error" and ratio > WORSE:
                worse += 1
        for field in COUNTS:
            if a.get(field) != b.get(field):
                changes.append(f"{field} {a.get(field)} -> {b.get(field)}")
                if field == "impacts_missed" and (b.get(field) or 0) > (a.get(field) or 0):
                    worse += 1
        if changes:
            moved += 1
            print(f"  {key[0]} | {key[1]} | {key[2]}={key[3]}: " + "; ".join(changes))
    print(f"{len(base)} runs: {moved} with an error or count that moved, {worse} worse "
          f"(error x{WORSE} or more, or an impact missed)")
    return 1 if worse else 0


if __name__ == "__main__":
    sys.exit(main())
