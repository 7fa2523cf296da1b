"""Do the Taylor and DOP853 kernels give a job's cells the same labels? Cell by cell, one process.

    python scripts/method_agreement.py [JOB] [--out benchmarks/results/method_agreement.json]

Every cell of the job (default: jobs/early_stop_check.toml, 260 paper-standard cells of an A_h x A_v
grid) is classified with the job's settings twice, ``method="taylor"`` and ``method="dop853"``,
and the labels (regime and period) are compared. Where they differ the script prints both, with
the exponents: a chaotic transient that ends on different attractors under two roundings is a
cell whose label is a property of the run, not of the cell (REPRODUCTION.md, "Coexisting
attractors"), and that is what the differences are checked for. CPU seconds of each method are
summed (time.process_time).
"""
from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

from rocksweep import classify_cell
from rocksweep.jobspec import load_job

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("job", nargs="?", default=str(ROOT / "jobs" / "early_stop_check.toml"))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "method_agreement.json")
    args = parser.parse_args()
    job = load_job(args.job)
    settings = job.classify_settings()
    indices = list(itertools.product(*(range(len(axis.values)) for axis in job.axes)))

    def cell_of(index: tuple[int, ...]) -> dict:
        cell = job.cell_kwargs(index)
        cell.pop("method", None)
        return cell

    for method in ("taylor", "dop853"):  # numba warm
        classify_cell(settings, **cell_of(indices[0]), method=method)
    rows, cpu = [], {"taylor": 0.0, "dop853": 0.0}
    for index in indices:
        cell = cell_of(index)
        labels = {}
        for method in ("taylor", "dop853"):
            start = time.process_time()
            c = classify_cell(settings, **cell, method=method)
            cpu[method] += time.process_time() - start
            labels[method] = (c.regime, c.period, c.lyapunov)
        same = labels["taylor"][:2] == labels["dop853"][:2]
        rows.append(dict(cell={k: v for k, v in cell.items() if k in job.axis_names}, same=same,
                         taylor=labels["taylor"], dop853=labels["dop853"]))
        if not same:
            print(f"  {rows[-1]['cell']}: taylor {labels['taylor'][0]} P{labels['taylor'][1]} "
                  f"({labels['taylor'][2]:+.3f}), dop853 {labels['dop853'][0]} P{labels['dop853'][1]} "
                  f"({labels['dop853'][2]:+.3f})", flush=True)
    identical = sum(r["same"] for r in rows)
    print(f"{identical}/{len(rows)} cells labelled alike; CPU taylor {cpu['taylor']:.2f} s, dop853 "
          f"{cpu['dop853']:.2f} s (dop853 / taylor {cpu['dop853'] / cpu['taylor']:.2f})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(dict(job=str(args.job), cells=len(rows), identical=identical, cpu_seconds=cpu,
                                        differences=[r for r in rows if not r["same"]]), indent=1, default=str))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
