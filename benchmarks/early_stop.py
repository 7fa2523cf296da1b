"""The early stop against the paper's full protocol: labels and CPU, on the same cells.

    python benchmarks/early_stop.py [--job JOB.toml] [--quick] [--out DIR]
    python benchmarks/early_stop.py --atlases EARLY.nc FULL.nc [--recheck_from TAU] [--out DIR]

First form: every cell of the job (default ``jobs/early_stop_check.toml``, a paper-standard
A_h x A_v grid: transient 600, window 600-800) is classified twice in this process, with
``early_stop`` on and off, one right after the other (so that load from other work on a shared
machine falls on both alike); CPU seconds of the process per call. Second form: two atlases of
one job computed both ways (``rocksweep run``, the second with ``early_stop = false``), compared
cell by cell from their stored ``regime``, ``period`` and ``cpu_seconds``; with ``--recheck_from
TAU`` every cell whose labels differ is classified again under the full protocol over the window
of the job's length that starts at TAU (the atlas's own parameters, method and settings
otherwise), to tell a transient inside the window from a disagreement.

Printed and written (``early_stop.json``, or ``early_stop_atlases.json``): cells, labels identical
(regime, and period where periodic), every difference, CPU summed over the cells both ways and
its ratio, the ratio by regime, how many cells stopped early and the median stopping time, and
cells per CPU second of each protocol.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CLOCK = time.process_time


def compare_cells(job_path: Path, quick: bool) -> dict[str, Any]:
    import rocksweep  # noqa: F401  (the numba cache folder first)
    from rocksweep.analysis.classify import ClassifySettings, classify_cell
    from rocksweep.jobspec import load_job
    from rocksweep.sweep.engine import CellRecipe

    job = load_job(job_path)
    recipe = CellRecipe.from_job(job)
    early = recipe.settings
    full = ClassifySettings(**{**early.__dict__, "early_stop": False})
    indices = list(itertools.product(*(range(axis.size) for axis in job.axes)))
    if quick:
        indices = indices[:: max(1, len(indices) // 12)]
    classify_cell(full, **recipe.kwargs(indices[0]))        # compile and warm up
    classify_cell(early, **recipe.kwargs(indices[0]))
    rows = []
    for index in indices:
        kw = recipe.kwargs(index)
        t = CLOCK()
        a = classify_cell(early, **kw)
        t_early = CLOCK() - t
        t = CLOCK()
        b = classify_cell(full, **kw)
        t_full = CLOCK() - t
        cell = {axis.name: axis.values[i] for axis, i in zip(job.axes, index)}
        rows.append(dict(cell=cell, early=(a.regime, a.period), full=(b.regime, b.period), cpu_early=t_early,
                         cpu_full=t_full, t_stopped=a.t_stopped))
    source = job_path.relative_to(ROOT) if job_path.is_relative_to(ROOT) else job_path
    return _summary(rows, str(source))


def compare_atlases(early_path: Path, full_path: Path) -> dict[str, Any]:
    from rocksweep.atlas.writer import open_atlas

    early, full = open_atlas(early_path), open_atlas(full_path)
    try:
        dims = early["regime"].dims
        axes = {d: early[d].values for d in dims}
        regime_a, regime_b = early["regime"].values, full["regime"].values
        period_a = np.nan_to_num(early["period"].values).astype(int)
        period_b = np.nan_to_num(full["period"].values).astype(int)
        cpu_a, cpu_b = early["cpu_seconds"].values, full["cpu_seconds"].values
        stopped = early["t_stopped"].values if "t_stopped" in early else np.full(regime_a.shape, np.nan)
        from rocksweep.regimes import REGIME_NAMES

        rows = []
        for index in np.ndindex(regime_a.shape):
            cell = {d: float(axes[d][i]) for d, i in zip(dims, index)}
            rows.append(dict(cell=cell, early=(REGIME_NAMES[int(regime_a[index])], int(period_a[index])),
                             full=(REGIME_NAMES[int(regime_b[index])], int(period_b[index])),
                             cpu_early=float(cpu_a[index]), cpu_full=float(cpu_b[index]),
                             t_stopped=float(stopped[index])))
    finally:
        early.close()
        full.close()
    return _summary(rows, f"{early_path.name} vs {full_path.name}")


def recheck(early_path: Path, summary: dict[str, Any], start: float) -> None:
    """Each difference of ``summary`` classified again under the full protocol over the window that
    starts at ``start``; adds ``full_later`` (regime, period) to it."""
    from rocksweep.analysis.classify import ClassifySettings, classify_cell
    from rocksweep.atlas.writer import open_atlas

    ds = open_atlas(early_path)
    try:
        canonical = json.loads(ds.attrs["rocksweep_job_canonical"])
        fixed = {name: float(ds[name]) for name in ("e", "Omega", "Omega_v", "A_h", "A_v", "Phi_h", "Phi_v", "psi",
                                                    "theta0", "dtheta0")
                 if name in ds.variables and ds[name].ndim == 0}
    finally:
        ds.close()
    settings = ClassifySettings(**{**canonical["settings"], "transient": start, "early_stop": False})
    run = dict(canonical.get("run", {}))
    for difference in summary["differences"]:
        label = classify_cell(settings, **{**fixed, **run, **difference["cell"]})
        difference["full_later"] = (label.regime, int(label.period) if label.regime == "periodic" else 0)
    summary["recheck_from"] = start


def _same(row: dict[str, Any]) -> bool:
    (ra, pa), (rb, pb) = row["early"], row["full"]
    return ra == rb and (ra != "periodic" or pa == pb)


def _summary(rows: list[dict[str, Any]], source: str) -> dict[str, Any]:
    same = [r for r in rows if _same(r)]
    differ = [r for r in rows if not _same(r)]
    cpu_early = sum(r["cpu_early"] for r in rows)
    cpu_full = sum(r["cpu_full"] for r in rows)
    by_regime: dict[str, dict[str, float]] = {}
    for r in rows:
        entry = by_regime.setdefault(r["full"][0], {"cells": 0, "cpu_early": 0.0, "cpu_full": 0.0})
        entry["cells"] += 1
        entry["cpu_early"] += r["cpu_early"]
        entry["cpu_full"] += r["cpu_full"]
    for name, entry in by_regime.items():
        # medians per cell are robust to the one cell per worker that paid for compiling the kernel
        entry["median_early"] = statistics.median(r["cpu_early"] for r in rows if r["full"][0] == name)
        entry["median_full"] = statistics.median(r["cpu_full"] for r in rows if r["full"][0] == name)
    stopped = [r["t_stopped"] for r in rows if math.isfinite(r["t_stopped"])]
    return dict(source=source, cells=len(rows), identical=len(same), identical_fraction=len(same) / max(len(rows), 1),
                differences=[dict(cell=r["cell"], early=r["early"], full=r["full"], t_stopped=r["t_stopped"])
                             for r in differ],
                cpu_early=cpu_early, cpu_full=cpu_full, cpu_ratio=cpu_full / cpu_early if cpu_early else math.nan,
                cells_per_cpu_second_early=len(rows) / cpu_early if cpu_early else math.nan,
                cells_per_cpu_second_full=len(rows) / cpu_full if cpu_full else math.nan,
                by_regime=by_regime, stopped=len(stopped),
                median_t_stopped=statistics.median(stopped) if stopped else math.nan)


def report(summary: dict[str, Any]) -> None:
    print(f"{summary['source']}: {summary['cells']} cells")
    print(f"  labels identical (regime, and period where periodic): {summary['identical']} "
          f"({summary['identical_fraction']:.4f})")
    for d in summary["differences"][:40]:
        later = (f"; full from tau {summary['recheck_from']:g}: {tuple(d['full_later'])}" if "full_later" in d
                 else "")
        stopped = f" (stopped at tau {d['t_stopped']:.0f})" if math.isfinite(d.get("t_stopped", math.nan)) else ""
        print(f"    differs at {d['cell']}: early {d['early']}{stopped}, full {d['full']}{later}")
    if len(summary["differences"]) > 40:
        print(f"    ... and {len(summary['differences']) - 40} more")
    print(f"  CPU summed over the cells: full protocol {summary['cpu_full']:.2f} s, early stop "
          f"{summary['cpu_early']:.2f} s: {summary['cpu_ratio']:.2f}x less")
    print(f"  cells per CPU second: {summary['cells_per_cpu_second_full']:.1f} (full), "
          f"{summary['cells_per_cpu_second_early']:.1f} (early stop)")
    print(f"  stopped early: {summary['stopped']} cells, median at tau {summary['median_t_stopped']:.4g}")
    print("  by the full protocol's regime: cells, CPU full / early (sums), and the medians per cell")
    for name, entry in sorted(summary["by_regime"].items(), key=lambda kv: -kv[1]["cells"]):
        ratio = entry["cpu_full"] / entry["cpu_early"] if entry["cpu_early"] else math.nan
        median = entry["median_full"] / entry["median_early"] if entry["median_early"] else math.nan
        print(f"    {name:15s} {entry['cells']:6d}  {entry['cpu_full']:9.2f} s / {entry['cpu_early']:9.2f} s = "
              f"{ratio:6.2f}x   median {entry['median_full'] * 1e3:7.2f} ms / {entry['median_early'] * 1e3:7.2f} ms "
              f"= {median:6.2f}x")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--job", type=Path, default=ROOT / "jobs" / "early_stop_check.toml")
    parser.add_argument("--atlases", nargs=2, type=Path, metavar=("EARLY.nc", "FULL.nc"))
    parser.add_argument("--recheck_from", type=float, default=None, metavar="TAU",
                        help="with --atlases: classify each differing cell again, full protocol, from this transient")
    parser.add_argument("--quick", action="store_true", help="about a dozen cells of the job")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args(argv)
    if args.atlases:
        summary = compare_atlases(*args.atlases)
        if args.recheck_from is not None:
            recheck(args.atlases[0], summary, args.recheck_from)
        name = "early_stop_atlases.json"
        previous = json.loads((args.out / name).read_text()) if (args.out / name).exists() else {}
        previous[summary["source"]] = summary
        payload = previous
    else:
        summary = compare_cells(args.job.resolve(), args.quick)
        name = "early_stop_quick.json" if args.quick else "early_stop.json"
        payload = summary
    report(summary)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / name).write_text(json.dumps(payload, indent=1, default=float))
    print(f"written: {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
