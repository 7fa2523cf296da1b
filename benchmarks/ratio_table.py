"""The issue-10 ratio table from the runs of record: rocksweep against heyoka.py at equal error.

    python benchmarks/ratio_table.py [--results DIR]

Reads ``work_precision.json`` and ``kernel_throughput.json`` (written by the two benchmarks, the
same run's ratios) and prints, per work-precision case, heyoka's CPU time divided by rocksweep's
at the error levels 1e-8, 1e-10, 1e-12 and 1e-13 for every rocksweep adaptive method (> 1:
rocksweep is faster; "-": that method cannot reach the level); where the run has them, the
default method's ratios at the same levels taken round by round (``work_precision.paired_equal_error``);
per case and tolerance, the Taylor kernel's and heyoka's steps and CPU time per step
(``print_step_costs``); and, per throughput cell, heyoka / rocksweep on the paper-standard run with
the exponent off and on (and, where the run has it, the ratio taken pair by pair,
``kernel_throughput.paired_ratio``). A results folder without ``kernel_throughput.json`` gets the
work-precision tables alone. Nothing is measured here.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

LEVELS = ("1e-08", "1e-10", "1e-12", "1e-13")


def fmt(entry: dict | None) -> str:
    if not entry or entry.get("speedup") is None:
        return "-"
    kind = entry.get("kind", "=")
    return f"{'' if kind == '=' else kind}{entry['speedup']:.2f}"


def print_step_costs(wp: dict, methods: tuple[str, ...] = ("rocksweep taylor", "heyoka")) -> None:
    """Per case and tolerance, each method's steps and its whole call's median CPU time per step
    (microseconds): the cost of a step, order and all, with the call's fixed cost spread over the
    steps. Where the time hardly moves with the tolerance, a per-step cost that the order does
    not set (or the call's own) dominates."""
    print("\nsteps and microseconds per step (the whole call's median CPU time / its steps)")
    print("| case | tolerance | " + " | ".join(f"{m} steps | {m} us/step" for m in methods) + " |")
    print("|---|---|" + "---|---|" * len(methods))
    for name in wp["summary"]:
        rows = {(r["method"], r["value"]): r for r in wp["rows"] if r["case"] == name and r["method"] in methods}
        for value in sorted({v for _, v in rows}, reverse=True):
            cells = []
            for method in methods:
                r = rows.get((method, value))
                if r is None or not r.get("n_steps"):
                    cells += ["-", "-"]
                else:
                    cells += [str(r["n_steps"]), f"{r['seconds'] / r['n_steps'] * 1e6:.2f}"]
            print(f"| {name} | {value:.0e} | " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--results", type=Path, default=Path(__file__).resolve().parent / "results")
    args = parser.parse_args()
    wp = json.loads((args.results / "work_precision.json").read_text())
    methods = sorted({m for case in wp["summary"].values() for lv in case["levels"]
                      for m in (lv.get("vs_heyoka") or {})}, reverse=True)
    print("work-precision: heyoka's CPU time / rocksweep's at equal error (> 1: rocksweep faster)")
    print("| case | method | " + " | ".join(LEVELS) + " |")
    print("|---|---|" + "---|" * len(LEVELS))
    for name, case in wp["summary"].items():
        by_level = {lv["level"]: lv for lv in case["levels"]}
        for method in methods:
            cells = [fmt((by_level.get(level) or {}).get("vs_heyoka", {}).get(method)) for level in LEVELS]
            print(f"| {name} | {method} | " + " | ".join(cells) + " |")
    paired = {name: {lv["level"]: lv["vs_heyoka"][m]["paired"] for lv in case["levels"]
                     for m in (lv.get("vs_heyoka") or {}) if "paired" in lv["vs_heyoka"][m]}
              for name, case in wp["summary"].items()}
    if any(paired.values()):
        method = next(m for case in wp["summary"].values() for lv in case["levels"]
                      for m in (lv.get("vs_heyoka") or {}) if "paired" in lv["vs_heyoka"][m])
        print(f"\npaired ({method}): the rows that bracket each level timed back to back, round by round, "
              "the median of the rounds' ratios (work_precision.paired_equal_error)")
        print("| case | " + " | ".join(LEVELS) + " | rounds |")
        print("|---|" + "---|" * (len(LEVELS) + 1))
        for name, by_level in paired.items():
            rounds = {p["rounds"] for p in by_level.values()}
            print(f"| {name} | " + " | ".join(fmt(by_level.get(level)) for level in LEVELS)
                  + f" | {'/'.join(str(r) for r in sorted(rounds)) or '-'} |")
    print_step_costs(wp)
    if not (args.results / "kernel_throughput.json").exists():
        print(f"\nno kernel_throughput.json in {args.results}: no throughput table")
        return
    kt = json.loads((args.results / "kernel_throughput.json").read_text())
    rows = [r for r in kt["rows"] if r["method"] == "heyoka"]
    paired = any("heyoka_over_taylor_paired" in r for r in rows)
    print("\nthroughput (tau = 800, strobes 600-800): heyoka's CPU time / rocksweep's, same run (> 1: rocksweep faster)"
          + ("; paired: the median of the ratios of runs back to back" if paired else ""))
    print("| cell | exponent | " + " | ".join(m for m in methods) + (" | rocksweep taylor, paired |" if paired else " |"))
    print("|---|---|" + "---|" * (len(methods) + paired))
    for r in rows:
        ratios = [r.get(f"heyoka_over_{m.split()[-1]}") for m in methods] + (
            [r.get("heyoka_over_taylor_paired")] if paired else [])
        print(f"| {r['cell']} | {'on' if r['lyapunov'] else 'off'} | "
              + " | ".join("-" if x is None else f"{x:.2f}" for x in ratios) + " |")
    head = kt["headline_cell"]
    for r in kt["rows"]:
        if r["cell"] == head and r["method"] != "heyoka":
            print(f"  {head} {r['method']:7} exponent {'on ' if r['lyapunov'] else 'off'}: "
                  f"{r['cells_per_second']:.1f} cells/s/core (fastest repeat {1.0 / r['best_seconds']:.1f})"
                  + (f", x{r['overhead_vs_steps']:.2f} vs its steps' raw cost" if r.get("overhead_vs_steps") else ""))


if __name__ == "__main__":
    main()
