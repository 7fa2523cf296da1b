"""The numbers REPRODUCTION.md quotes of a basins file (``rocksweep basins``): how interleaved the
basins are, and where the falls are.

    python scripts/basins_numbers.py out/basins_ah5_basins.nc [more files]

Interleaving: of the pairs of neighbouring starts (along each axis) that both reached an
attractor, the share that reached different ones. Falls: the share of the overturned starts with
Theta0' < -0.3 and > 0.3.
"""
from __future__ import annotations

import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    import rocksweep
    from rocksweep.regimes import REGIMES

    for path in (sys.argv[1:] if argv is None else argv):
        ds = rocksweep.open_basins(path)
        try:
            ids = ds["attractor_id"].transpose("theta0", "dtheta0").values
            dtheta0 = ds["dtheta0"].values
        finally:
            ds.close()
        shares = []
        for axis in (0, 1):
            a, b = np.moveaxis(ids, axis, 0)[1:], np.moveaxis(ids, axis, 0)[:-1]
            both = (a >= 0) & (b >= 0)
            shares.append(float((a[both] != b[both]).mean()) if both.any() else float("nan"))
        falls = ids == -REGIMES["overturned"]
        low = (falls & (dtheta0[None, :] < -0.3)).sum() / max(1, falls.sum())
        high = (falls & (dtheta0[None, :] > 0.3)).sum() / max(1, falls.sum())
        print(f"{path}: neighbours on different attractors {shares[0]:.3f} along theta0, {shares[1]:.3f} along "
              f"dtheta0; falls {int(falls.sum())} of {ids.size}, with dtheta0 < -0.3 {low:.3f}, > 0.3 {high:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
