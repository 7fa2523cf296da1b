"""Do two revisions give a job's cells the same labels? Every cell classified in each, compared.

    python scripts/label_revisions.py BASE [--head REV] [--job jobs/early_stop_check.toml] [--out FILE]

For a change that moves the kernel's last bits (a reordered sum, say), where ``same_outputs.py``
cannot be exact: each revision is laid out as ``same_outputs.py`` lays it out, a child process
per revision classifies every cell of the job (default: the 260 paper-standard cells of
jobs/early_stop_check.toml) with the job's settings, and the labels (regime and period) are
compared cell by cell. Also counted: per numeric field of the classification, the cells in which
it moved and its largest move relative to max(1, |base|). Prints the cells whose label differs and
the counts; exits 1 if a label differs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from compare_revisions import _tree  # noqa: E402

CHILD = r"""
import dataclasses, itertools, pickle, sys
from rocksweep import classify_cell
from rocksweep.jobspec import load_job
job = load_job(sys.argv[1])
settings = job.classify_settings()
out = {}
for index in itertools.product(*(range(len(axis.values)) for axis in job.axes)):
    cell = job.cell_kwargs(index)
    out[index] = dataclasses.asdict(classify_cell(settings, **cell))
sys.stdout.buffer.write(pickle.dumps(out))
"""


def labels(tree: Path, job: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", CHILD, str(job)], capture_output=True, env=env,
                          cwd=tempfile.gettempdir(), check=True)
    return pickle.loads(done.stdout)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--head", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--job", type=Path, default=ROOT / "jobs" / "early_stop_check.toml")
    parser.add_argument("--out", type=Path, default=None, help="write the counts as JSON here")
    args = parser.parse_args(argv)
    base = labels(_tree(args.base), args.job.resolve())
    head = labels(_tree(args.head), args.job.resolve())
    if base.keys() != head.keys():
        raise SystemExit("the two revisions classified different cells")
    differing, moved = [], {}
    for index in base:
        a, b = base[index], head[index]
        if (a["regime"], a["period"]) != (b["regime"], b["period"]):
            differing.append(index)
            print(f"  cell {index}: {a['regime']} P{a['period']} against {b['regime']} P{b['period']}")
        for field, value in a.items():
            other = b.get(field)
            if isinstance(value, float) and isinstance(other, float):
                if value == other or (math.isnan(value) and math.isnan(other)):
                    continue
                change = abs(other - value) / max(1.0, abs(value)) if math.isfinite(value - other) else math.inf
                count, largest = moved.get(field, (0, 0.0))
                moved[field] = (count + 1, max(largest, change))
    for field, (count, largest) in sorted(moved.items()):
        print(f"  {field}: moved in {count} cells, by up to {largest:.2g} relative")
    print(f"{args.base} against {args.head or 'the working tree'}, {args.job.name}: {len(base) - len(differing)}/"
          f"{len(base)} cells labelled alike")
    if args.out:
        args.out.write_text(json.dumps(dict(base=args.base, head=args.head, job=str(args.job), cells=len(base),
                                            label_differs=[list(i) for i in differing],
                                            moved={f: dict(cells=c, largest_relative=m) for f, (c, m) in
                                                   moved.items()}), indent=1))
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
