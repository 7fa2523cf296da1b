"""Where a robustness atlas (a job with ``[robustness]``) is multistable: the numbers REPRODUCTION.md quotes.

    python scripts/multistability.py out/robustness_ah_av_e0912.nc [--bins 1 2 3 4 5 6 --bins_y 0 1 2 3]

Prints, over the cells computed: the share that is multistable (n_attractors > 1) by the cell's
own label (the run from its start), and a table of that share (and of the share with 3 or more
attractors) over blocks of the two axes (the
edges given, each block [low, high) with the last one closed), and the cells where a start came
to rest or fell while the cell's own run did not (label_agreement < 1 with one attractor at most).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("atlas")
    parser.add_argument("--bins", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                        help="edges along the first axis (default: 1 2 3 4 5 6)")
    parser.add_argument("--bins_y", type=float, nargs="+", default=[0.0, 1.0, 2.0, 3.0],
                        help="edges along the second axis (default: 0 1 2 3)")
    args = parser.parse_args(argv)

    import rocksweep
    from rocksweep.regimes import REGIMES

    ds = rocksweep.open_atlas(args.atlas)
    try:
        if "n_attractors" not in ds:
            print(f"{args.atlas}: no n_attractors: not a job with [robustness]", file=sys.stderr)
            return 2
        x, y = ds["regime"].dims
        regime = ds["regime"].transpose(x, y).values
        n = ds["n_attractors"].transpose(x, y).values
        agreement = ds["label_agreement"].transpose(x, y).values
        xs, ys = ds[x].values, ds[y].values
    finally:
        ds.close()
    done = np.isfinite(n) & (n >= 0)
    multi = done & (n > 1)
    print(f"{args.atlas}: {int(done.sum())} cells with robustness values; multistable (n_attractors > 1) "
          f"{int(multi.sum())} ({multi.sum() / done.sum():.3f})")
    for name in ("rest", "periodic", "chaotic", "quasi_periodic", "overturned", "invalid", "undecided"):
        cells = done & (regime == REGIMES[name])
        if cells.any():
            print(f"  cells whose own run is {name}: {int(cells.sum())}, multistable {int((cells & multi).sum())} "
                  f"({(cells & multi).sum() / cells.sum():.3f}), mean label_agreement {agreement[cells].mean():.3f}")
    other = done & (n <= 1) & (agreement < 1.0)
    print(f"  one attractor at most, but a start came to rest, fell or lifted off while the cell's own run "
          f"did not (or the reverse): {int(other.sum())} ({other.sum() / done.sum():.3f})")
    edges_x, edges_y = np.asarray(args.bins), np.asarray(args.bins_y)
    print(f"\nshare of multistable cells / of cells with 3 or more attractors (cells), {x} (rows) x {y} (columns):")
    header = [f"[{edges_y[j]:g}, {edges_y[j + 1]:g}{']' if j == len(edges_y) - 2 else ')'}"
              for j in range(len(edges_y) - 1)]
    print(f"| {x} \\ {y} | " + " | ".join(header) + " |")
    print("| --- |" + " --- |" * len(header))
    for i in range(len(edges_x) - 1):
        last_x = i == len(edges_x) - 2
        in_x = (xs >= edges_x[i]) & ((xs <= edges_x[i + 1]) if last_x else (xs < edges_x[i + 1]))
        cells = []
        for j in range(len(edges_y) - 1):
            last_y = j == len(edges_y) - 2
            in_y = (ys >= edges_y[j]) & ((ys <= edges_y[j + 1]) if last_y else (ys < edges_y[j + 1]))
            block = done[np.ix_(in_x, in_y)]
            share = multi[np.ix_(in_x, in_y)].sum() / block.sum() if block.any() else float("nan")
            three = (done & (n >= 3))[np.ix_(in_x, in_y)].sum() / block.sum() if block.any() else float("nan")
            cells.append(f"{share:.2f} / {three:.2f} ({int(block.sum())})")
        print(f"| [{edges_x[i]:g}, {edges_x[i + 1]:g}{']' if last_x else ')'} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
